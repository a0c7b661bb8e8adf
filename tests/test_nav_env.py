"""NavEnv: specs, the task on a corridor, the speed/safety trade-off, reward, resets, seeds."""

from __future__ import annotations

import inspect
import itertools
import math

import pytest
import torch
from conftest import SMALL_HOUSE, compose_config, corridor_map
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.navstack.costmap import build_costmap, to_occupancy_grid
from ptdrl.envs.world.build import plan_fields, planning_clearance
from ptdrl.envs.world.robot import RobotConfig
from ptdrl.params import INFLATION_RADIUS, inline_parameter_config, param_ranges_from_config


@pytest.fixture(scope="module")
def nav_cfg():
    return compose_config("nav", ["params=all"])


@pytest.fixture(scope="module")
def corridor(nav_cfg):
    """A 2.4 m x 20 m corridor: routes run 15+ m from one end to the other."""
    m = corridor_map(width=2.4, length=20.0)
    mc = dict(nav_cfg["map"], num_goals=2, route_min_length=15.0)
    return m, plan_fields(m, mc, planning_clearance(mc, RobotConfig(**nav_cfg["robot"]))), mc


def set_index(env, name: str) -> int:
    return env.param_sets.names.index(name)


def run_fixed(env, name: str, steps: int):
    """Hold one set; return (first-done step per env or -1, td of the last step, min human gap)."""
    b = env.batch_size[0]
    td = env.reset()
    end = torch.full((b,), -1)
    gap = torch.full((b,), math.inf)
    for i in range(steps):
        td["action"] = torch.full((b,), set_index(env, name))
        td = env.step(td)["next"]
        alive = end < 0
        gap = torch.where(alive, torch.minimum(gap, env.world.nearest_human_distance()), gap)
        end = torch.where(alive & td["done"][:, 0], i + 1, end)
        if bool((end >= 0).all()):
            break
    return end, td, gap


def corridor_env(nav_cfg, corridor, batch=2, humans=0, seed=0):
    m, f, mc = corridor
    cfg = dict(nav_cfg, map=mc, crowd=dict(nav_cfg["crowd"], num_humans=humans))
    return make_nav_env(cfg, batch_size=batch, seed=seed, occ_map=m, fields=f)


@pytest.mark.parametrize("batch", [1, 16])
def test_check_env_specs(nav_cfg, hospital, batch):
    m, f = hospital
    env = make_nav_env(nav_cfg, batch_size=batch, seed=0, occ_map=m, fields=f)
    check_env_specs(env, seed=0)


def test_default_set_reaches_a_goal_15_m_down_an_empty_corridor(nav_cfg, corridor):
    env = corridor_env(nav_cfg, corridor)
    assert float(env.world.distance_to_goal().min()) >= 15.0
    end, td, _ = run_fixed(env, "default", 900)
    assert torch.all(end > 0) and torch.all(td["success"]), (end, td["collision"])
    assert env.planner_failures.sum() <= 5


def test_fast_set_is_faster_on_an_empty_route(nav_cfg):
    m = corridor_map(width=2.4, length=12.0)  # routes of 8+ m: the slow set needs ~40 s
    mc = dict(nav_cfg["map"], num_goals=2, route_min_length=8.0)
    short = m, plan_fields(m, mc, planning_clearance(mc, RobotConfig(**nav_cfg["robot"]))), mc
    fast, _, _ = run_fixed(corridor_env(nav_cfg, short), "0", 600)
    slow, _, _ = run_fixed(corridor_env(nav_cfg, short), "3", 600)
    slow = torch.where(slow < 0, 10_000, slow)  # a time-out counts as slow
    assert torch.all(fast > 0) and torch.all(fast < 0.6 * slow), (fast, slow)


@pytest.mark.long  # (~6 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_slow_set_keeps_more_distance_near_a_crowd(nav_cfg, hospital):
    """The trade-off PTDRL exploits: on the same routes among 20 people, the slow careful set
    (3) keeps a larger minimum distance to people than the fast one (0)."""
    m, f = hospital

    def gaps(name):
        env = make_nav_env(nav_cfg, batch_size=16, seed=5, occ_map=m, fields=f)
        _, _, gap = run_fixed(env, name, 150)
        return gap

    fast, slow = gaps("0"), gaps("3")
    assert float(slow.mean()) > float(fast.mean()), (slow, fast)


def test_inflation_radius_of_the_chosen_set_changes_the_costmap(nav_cfg, hospital):
    m, f = hospital
    counts = {}
    for name in ("4", "7"):  # inflation 0.15 m vs 0.60 m, same state
        env = make_nav_env(nav_cfg, batch_size=4, seed=3, occ_map=m, fields=f)
        td = env.reset()
        td["action"] = torch.full((4,), set_index(env, name))
        td = env.step(td)["next"]
        assert torch.allclose(
            td["inflation_radius"], torch.tensor(float(name == "7") * 0.45 + 0.15)
        )
        counts[name] = int((td["costmap"] > 0).sum())
    assert counts["7"] > 1.5 * counts["4"]


def test_dwa_plans_on_the_costmap_inflated_with_the_previous_radius(nav_cfg, hospital):
    """The inflation lag (``NavEnv._plan_local``): step t's DWA gets a_t's parameters but plans
    on the cost-map built after step t-1 with a_{t-1}'s inflation radius (at reset, the initial
    set's); a_t's radius shapes the cost-map built after step t, as move_base's inflation layer
    applies a new radius on its next update."""
    m, f = hospital
    env = make_nav_env(nav_cfg, batch_size=4, seed=3, occ_map=m, fields=f)
    table = env.param_sets.table
    small, large = set_index(env, "4"), set_index(env, "7")  # inflation 0.15 m vs 0.60 m
    seen = []  # (cost-map costs, params) of every DWA call
    plan = env.planner.plan

    def spy(cmap, *args, **kwargs):
        bound = inspect.signature(plan).bind(cmap, *args, **kwargs)
        seen.append((cmap.costs.clone(), bound.arguments["params"].clone()))
        return plan(cmap, *args, **kwargs)

    env.planner.plan = spy

    def rebuilt(set_idx: int) -> torch.Tensor:
        """Cost-map costs of the world as it is now, with set ``set_idx``'s radius."""
        w = env.world
        radius = table[set_idx, INFLATION_RADIUS].expand(4)
        args = (w.robot.pos, w.robot.heading, w.ranges, w.beam_angles, w.lidar_cfg.max_range)
        return build_costmap(*args, radius, env.costmap_cfg).costs

    td = env.reset()
    at_reset = rebuilt(env.episode_cfg.initial_set)
    td["action"] = torch.full((4,), small)
    td = env.step(td)["next"]
    after_small = {k: rebuilt(k) for k in (small, large)}
    assert not torch.equal(after_small[small], after_small[large])  # the radius shows
    td["action"] = torch.full((4,), large)
    td = env.step(td)["next"]
    after_large = rebuilt(large)
    (costs_1, params_1), (costs_2, params_2) = seen
    assert torch.equal(costs_1, at_reset) and torch.equal(params_1, table[[small] * 4])
    # Step 2 plans with set "7"'s DWA parameters on the cost-map inflated with set "4"'s radius.
    assert torch.equal(params_2, table[[large] * 4])
    assert torch.equal(costs_2, after_small[small])
    # Set "7"'s radius shapes the cost-map built after step 2: the observation and the next plan.
    assert torch.equal(env.local_costmap.costs, after_large)
    lo = (env.episode_cfg.observation_size - env.costmap_cfg.size_cells) // 2
    s = env.costmap_cfg.size_cells
    grid = td["costmap"][:, 0, lo : lo + s, lo : lo + s]
    assert torch.equal(grid, to_occupancy_grid(after_large).to(torch.uint8))


def test_reward_matches_hand_computation(nav_cfg, hospital):
    m, f = hospital
    env = make_nav_env(nav_cfg, batch_size=8, seed=2, occ_map=m, fields=f)
    td = env.reset()
    w, d, gamma = nav_cfg["reward"]["w"], nav_cfg["reward"]["d"], nav_cfg["reward"]["gamma"]
    v_max = max(float(s["max_vel_x"]) for s in inline_parameter_config(nav_cfg["params"])["sets"])
    assert env.v_max == pytest.approx(v_max)
    for _ in range(30):
        td["action"] = torch.randint(0, 9, (8,))
        td = env.step(td)["next"]
        v = td["velocity"][:, 0].abs()
        close = td["scan"].min(1).values < d
        expect = torch.where(close, -w * v, v) - v_max
        assert torch.allclose(td["step_reward"][:, 0], expect, atol=1e-5)
        penalty = v_max * (1 + w) / (1 - gamma) * td["collision"][:, 0].float()
        assert torch.allclose(td["reward"][:, 0], expect - penalty, atol=1e-4)
        assert torch.all(td["step_reward"] <= 1e-6)  # every step costs, as the paper says
        td = env.reset(td.clone().set("_reset", td["done"].clone())) if td["done"].any() else td


def test_collision_ends_the_episode_with_the_penalty(nav_cfg, corridor):
    env = corridor_env(nav_cfg, corridor, batch=1)
    td = env.reset()
    world = env.world
    world.robot.pos[:] = torch.tensor([[10.0, 0.35]])  # 0.25 m from the lower wall's face
    world.robot.heading[:] = -math.pi / 2
    world.robot.v[:] = 0.5
    world.step(torch.tensor([0.5]), torch.tensor([0.0]), 0.1)
    assert bool(world.collided[0])
    td["action"] = torch.tensor([0])
    td = env.step(td)["next"]
    assert bool(td["terminated"][0]) and bool(td["collision"][0]) and not bool(td["truncated"][0])
    assert float(td["reward"][0]) < -300


def test_timeout_is_a_truncation(nav_cfg, corridor):
    cfg = dict(
        nav_cfg, env=dict(nav_cfg["env"], episode=dict(nav_cfg["env"]["episode"], max_steps=5))
    )
    m, f, mc = corridor
    env = make_nav_env(
        dict(cfg, map=mc, crowd=dict(cfg["crowd"], num_humans=0)), 2, occ_map=m, fields=f
    )
    td = env.reset()
    for _ in range(5):
        td["action"] = torch.zeros(2, dtype=torch.long)
        td = env.step(td)["next"]
    assert torch.all(td["truncated"]) and not torch.any(td["terminated"]) and torch.all(td["done"])


def test_partial_reset_leaves_the_other_envs_untouched(nav_cfg, hospital):
    m, f = hospital
    env = make_nav_env(nav_cfg, batch_size=6, seed=4, occ_map=m, fields=f)
    td = env.reset()
    for _ in range(5):
        td["action"] = torch.randint(0, 9, (6,))
        td = env.step(td)["next"]
    mask = torch.tensor([False, True, False, False, True, False])
    # TorchRL's contract: the input holds the current data; only the masked envs are replaced.
    after = env.reset(td.clone().set("_reset", mask[:, None]))
    keys = [
        "costmap",
        "scan",
        "velocity",
        "cmd_vel",
        "distance_to_goal",
        "inflation_radius",
        "episode_step",
    ]
    for k in keys:
        assert torch.equal(after[k][~mask], td[k][~mask]), k
    assert torch.all(after["episode_step"][mask] == 0)
    assert not torch.equal(after["scan"][mask], td["scan"][mask])


def test_a_skipped_env_stands_until_it_is_reset(nav_cfg, hospital):
    """NavEnv.skip_envs: a skipped env gets no plan (no samples, zero command) and its cost-map
    stays; a partial reset makes the reset env plan again, the others stay skipped."""
    m, f = hospital
    env = make_nav_env(nav_cfg, batch_size=4, seed=3, occ_map=m, fields=f)
    td = env.reset()
    for _ in range(3):  # (the robots move off)
        td["action"] = torch.zeros(4, dtype=torch.long)
        td = env.step(td)["next"]
    skip = torch.tensor([True, True, False, False])
    env.skip_envs(skip)
    costs = env.costmap.costs.clone()
    td["action"] = torch.zeros(4, dtype=torch.long)
    td = env.step(td)["next"]
    dwa = env.last_dwa
    assert torch.equal(dwa.num_samples[:2], torch.zeros(2, dtype=dwa.num_samples.dtype))
    assert bool((dwa.num_samples[2:] > 0).all())
    assert torch.equal(env.cmd[:2], torch.zeros(2, 2))
    assert torch.equal(env.costmap.costs[:2], costs[:2])
    assert not torch.equal(env.costmap.costs[2:], costs[2:])
    env.reset(td.clone().set("_reset", torch.tensor([True, False, False, False])[:, None]))
    assert torch.equal(env.skipped, torch.tensor([False, True, False, False]))
    td = env.step(td.set("action", torch.zeros(4, dtype=torch.long)))["next"]
    assert int(env.last_dwa.num_samples[0]) > 0 and int(env.last_dwa.num_samples[1]) == 0


def test_same_seed_and_actions_give_identical_trajectories(nav_cfg, hospital):
    m, f = hospital

    def rollout(seed):
        env = make_nav_env(nav_cfg, batch_size=4, seed=seed, occ_map=m, fields=f)
        env.set_seed(seed)
        g = torch.Generator().manual_seed(0)
        td, poses = env.reset(), []
        for _ in range(25):
            td["action"] = torch.randint(0, 9, (4,), generator=g)
            td = env.step(td)["next"]
            poses.append(torch.cat([env.world.robot.pos, td["scan"]], 1))
        return torch.stack(poses)

    a, b = rollout(11), rollout(11)
    assert torch.equal(a, b)
    assert not torch.equal(a, rollout(12))


def test_several_goals_per_episode(nav_cfg, corridor):
    m, f, mc = corridor
    episode = dict(nav_cfg["env"]["episode"], goals_per_episode=2)
    cfg = dict(
        nav_cfg,
        map=mc,
        crowd=dict(nav_cfg["crowd"], num_humans=0),
        env=dict(nav_cfg["env"], episode=episode),
    )
    env = make_nav_env(cfg, batch_size=1, seed=0, occ_map=m, fields=f)
    td = env.reset()
    first_goal = env.plan.goal.clone()
    arrived = False
    for _ in range(900):
        td["action"] = torch.tensor([set_index(env, "0")])
        td = env.step(td)["next"]
        if int(env.goals_done[0]) == 1 and not arrived:
            arrived = True
            assert not bool(td["done"][0])
            assert float((env.plan.goal - first_goal).norm()) > 10.0  # sent back down the corridor
        if bool(td["done"][0]):
            break
    assert arrived and bool(td["success"][0])


def test_shared_fields_plan_the_same_routes_as_the_env_alone(nav_cfg, hospital):
    """Stages plan the map once and pass it in: with the same seed they must get the routes the
    env plans for itself (global paths keep map.planning_clearance, not just the robot radius)."""
    m, shared = hospital  # conftest: plan_fields(m, nav_cfg["map"], robot radius), as stages do
    assert nav_cfg["map"]["planning_clearance"] > nav_cfg["robot"]["radius"]
    alone = make_nav_env(nav_cfg, batch_size=3, seed=17)
    given = make_nav_env(nav_cfg, batch_size=3, seed=17, occ_map=m, fields=shared)
    alone.reset()
    given.reset()
    assert torch.equal(alone.world.robot.pos, given.world.robot.pos)
    assert torch.equal(alone.world.goal, given.world.goal)
    assert torch.equal(alone.plan.points, given.plan.points)


def test_safety_layer_scales_the_dwa_command_by_its_zone(nav_cfg, corridor):
    """``safety=enabled``: the command sent to the base is the DWA's (free), 0.4 x it (slow-down)
    or its turn alone (stop), as ``safety_zone`` says; people in a corridor make it slow down (a
    stop is rarer: ``tests/test_safety.py`` checks the zones themselves). With the layer disabled
    the base gets the DWA's command and the zone is always free."""
    m, f, mc = corridor
    for enabled in (True, False):
        safety = compose_config("nav", ["safety=enabled" if enabled else "safety=disabled"])
        cfg = dict(nav_cfg, map=mc, crowd=dict(nav_cfg["crowd"], num_humans=10))
        cfg["safety"] = safety["safety"]
        env = make_nav_env(cfg, batch_size=8, seed=3, occ_map=m, fields=f)
        ratio = float(safety["safety"]["slow_ratio"])
        td, seen = env.reset(), set()
        for _ in range(120 if enabled else 30):
            td["action"] = torch.full((8,), set_index(env, "0"))  # the fastest set
            td = env.step_and_maybe_reset(td)[1]
            zone, cmd = env.safety_zone, env.cmd
            dwa_v, dwa_w = env.last_dwa.cmd_v, env.last_dwa.cmd_w
            want_v = torch.where(zone == 0, dwa_v, torch.where(zone == 1, ratio * dwa_v, 0.0))
            want_w = torch.where(zone == 1, ratio * dwa_w, dwa_w)
            torch.testing.assert_close(cmd, torch.stack([want_v, want_w], -1))
            seen |= set(zone.tolist())
        assert {0, 1} <= seen if enabled else seen == {0}, seen


@pytest.mark.parametrize("ignore_static_map", [True, False])
def test_safety_layer_ignores_mapped_walls_but_not_people(nav_cfg, corridor, ignore_static_map):
    """Hand-placed scenes in the corridor (inner wall faces at y = 0.1 and 2.5 m), command
    0.5 m/s straight ahead. Env 0 faces the wall 0.35 m from its centre: after 0.5 s it is 0.1 m
    from it, inside the 0.25 m stop disc, so the layer stops it unless the wall, which is on the
    static map, is ignored. Env 1 faces a person 0.55 m ahead on the corridor's axis (walls 1.2 m
    away): the person is not on the map, so it stops either way."""
    m, f, mc = corridor
    safety = compose_config("nav", ["safety=enabled"])["safety"]
    cfg = dict(nav_cfg, map=mc, crowd=dict(nav_cfg["crowd"], num_humans=1))
    cfg["safety"] = dict(safety, ignore_static_map=ignore_static_map)
    env = make_nav_env(cfg, batch_size=2, seed=0, occ_map=m, fields=f)
    env.reset()
    w = env.world
    w.robot.pos[:] = torch.tensor([[5.0, 0.45], [5.0, 1.3]])
    w.robot.heading[:] = torch.tensor([-math.pi / 2, math.pi / 2])
    w.crowd.pos[:, 0] = torch.tensor([[12.0, 1.3], [5.0, 1.3 + 0.55]])
    w.crowd.radius[:] = 0.25
    w.update_scan()
    env.cmd = torch.tensor([[0.5, 0.0], [0.5, 0.0]])
    env._limit_speed()
    wall_zone = 0 if ignore_static_map else 2
    assert env.safety_zone.tolist() == [wall_zone, 2]
    assert env.cmd[:, 0].tolist() == [0.5 if ignore_static_map else 0.0, 0.0]


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (torch.tensor([99, 0]), r"action \[99\] is not a set index \(0\.\.8\)"),
        (torch.tensor([0, -1]), r"action \[-1\] is not a set index"),
        (torch.tensor([1.7, 0.0]), "must hold set indices .integers., got torch.float32"),
    ],
)
def test_bad_actions_are_refused_before_the_step(nav_cfg, corridor, action, message):
    env = corridor_env(nav_cfg, corridor)
    td = env.reset()
    pos = env.world.robot.pos.clone()
    td["action"] = action
    with pytest.raises(ValueError, match=message):
        env._step(td)
    assert torch.equal(env.world.robot.pos, pos)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("env.episode.dt=0", r"env\.episode\.dt must be > 0 s, got 0"),
        ("env.episode.max_steps=0", r"env\.episode\.max_steps must be >= 1, got 0"),
        ("reward.w=-1", r"reward\.w must be >= 0 .a negative w pays for closeness"),
        ("reward.d=0", r"reward\.d must be > 0 m, got 0"),
        ("reward.gamma=1", r"reward\.gamma must be in \[0, 1\), got 1"),
        ("crowd.radius=0", r"crowd\.radius must be > 0, got 0"),
    ],
)
def test_bad_config_values_are_refused_at_launch(override, message):
    from ptdrl.envs.factory import check_nav_config

    with pytest.raises(ValueError, match=message):
        check_nav_config(compose_config("nav", [override]))


def test_a_world_of_no_envs_is_refused(nav_cfg, corridor):
    with pytest.raises(ValueError, match="batch_size must be >= 1 environment, got 0"):
        corridor_env(nav_cfg, corridor, batch=0)


# --- continuous parameters (the APPLR-style action) --------------------------------------------

WIDE = {  # ranges that hold every library set (so a set's row is a legal continuous action)
    "max_vel_x": [0.1, 2.0],
    "max_vel_theta": [0.3, 3.2],
    "vx_samples": [1, 20],
    "vtheta_samples": [1, 60],
    "occdist_scale": [0.01, 3.0],
    "path_distance_bias": [0.1, 40.0],
    "goal_distance_bias": [0.1, 40.0],
    "inflation_radius": [0.1, 0.7],
}


def test_continuous_parameters_equal_to_a_set_drive_as_that_set(nav_cfg, hospital):
    """The reference is the set-index interface: giving each env its set's 8 values (perturbed
    below the rounding of the sample counts) must give the very same trajectories and scans as
    choosing the set by index, step for step, with a crowd."""
    m, f = hospital
    g = torch.Generator().manual_seed(0)
    choices = torch.randint(0, 9, (30, 4), generator=g)

    def rollout(ranges):
        env = make_nav_env(nav_cfg, batch_size=4, seed=5, occ_map=m, fields=f, param_ranges=ranges)
        td, out = env.reset(), []
        for k in choices:
            row = env.param_sets.table[k]
            if ranges is None:
                td["action"] = k
            else:
                td["action"] = row + torch.tensor([0, 0, 0.3, -0.3, 0, 0, 0, 0])  # rounds back
            td = env.step(td)["next"]
            out.append(torch.cat([env.world.robot.pos, td["scan"], td["params"]], 1))
            assert td["param_set"].tolist() == k.tolist()
        return torch.stack(out)

    assert torch.equal(rollout(None), rollout(param_ranges_from_config(WIDE)))


def test_continuous_parameters_outside_their_range_are_refused(nav_cfg, corridor):
    m, f, mc = corridor
    cfg = dict(nav_cfg, map=mc, crowd=dict(nav_cfg["crowd"], num_humans=0))
    ranges = param_ranges_from_config(WIDE)
    env = make_nav_env(cfg, batch_size=2, seed=0, occ_map=m, fields=f, param_ranges=ranges)
    td = env.reset()
    good = env.param_sets.table[[0, 1]]
    for col, value, name in ((0, 2.5, "max_vel_x"), (7, float("nan"), "inflation_radius")):
        bad = good.clone()
        bad[1, col] = value
        td["action"] = bad
        with pytest.raises(ValueError, match=rf"'{name}' = {value} \(env 1\) is outside"):
            env._step(td)
    td["action"] = good[:, :7]
    with pytest.raises(ValueError, match=r"must be \[B, 8\]"):
        env._step(td)
    # a value off its bound by float rounding is clamped in; a sample count is rounded
    edge = good.clone()
    edge[0, 0] = 2.0 + 1e-6
    edge[0, 2] = 6.4
    td["action"] = edge
    out = env.step(td)["next"]
    assert out["params"][0, 0] == 2.0 and out["params"][0, 2] == 6.0
    assert out["param_set"].tolist() == [-1, 1]  # env 0's values are no set any more


def _route_speed_env(nav_cfg, corridor, **episode):
    m, f, mc = corridor
    cfg = dict(
        nav_cfg,
        map=mc,
        crowd=dict(nav_cfg["crowd"], num_humans=0),
        env=dict(nav_cfg["env"], episode=dict(nav_cfg["env"]["episode"], **episode)),
    )
    return make_nav_env(cfg, batch_size=3, seed=0, occ_map=m, fields=f)


def test_route_speed_gives_each_route_the_time_its_plan_needs(nav_cfg, corridor):
    """``env.episode.route_speed`` 20 m/s, ``max_steps`` 3: a route of L m times out after
    ceil(L / (20 m/s x 0.1 s)) steps (8-10 for the corridor's 15+ m routes), L the plan's polyline
    length summed here by hand; a partial reset gives only the reset env a new time-out."""
    env = _route_speed_env(nav_cfg, corridor, max_steps=3, route_speed=20.0)
    assert _route_speed_env(nav_cfg, corridor).episode_max_steps.tolist() == [2000] * 3

    def expected() -> list[int]:
        out = []
        for i in range(3):
            pts = env.plan.points[i, : int(env.plan.lengths[i])].double()
            length = sum(float((b - a).norm()) for a, b in itertools.pairwise(pts))
            straight = float((pts[-1] - pts[0]).norm())
            assert straight - 1e-6 <= length <= 1.1 * straight  # a corridor: nearly straight
            out.append(max(3, math.ceil(length / (20.0 * 0.1))))
        return out

    td = env.reset()
    limits = expected()
    assert env.episode_max_steps.tolist() == limits and min(limits) >= 8
    first = [-1] * 3
    for step in range(1, max(limits) + 2):
        td["action"] = torch.full((3,), set_index(env, "4"))  # crawling: never arrives
        td = env.step(td)["next"]
        for i in range(3):
            if bool(td["truncated"][i]) and first[i] < 0:
                first[i] = step
        assert not bool(td["terminated"].any())
    assert first == limits
    env.reset(TensorDict({"_reset": torch.tensor([[False], [True], [False]])}, batch_size=[3]))
    now = expected()
    assert env.episode_max_steps.tolist() == now and [now[0], now[2]] == [limits[0], limits[2]]


@pytest.mark.parametrize(
    ("episode", "message"),
    [
        ({"route_speed": 0.0}, "env.episode.route_speed must be null or > 0 m/s, got 0.0"),
        ({"route_speed": float("nan")}, "env.episode.route_speed must be null or > 0 m/s"),
        (
            {"route_speed": 0.25, "goals_per_episode": 2},
            "env.episode.route_speed needs goals_per_episode 1",
        ),
    ],
)
def test_bad_route_speeds_are_refused(nav_cfg, corridor, episode, message):
    with pytest.raises(ValueError, match=message):
        _route_speed_env(nav_cfg, corridor, **episode)


@pytest.mark.parametrize(
    "overrides",
    [[], ["params=ptdrl4"], ["params=all", "reward.v_max=0.8"]],
)
def test_sets_and_v_max_without_a_world_are_those_of_the_built_env(overrides):
    """nav_sets_and_v_max (what the evaluation's tables use, no world built) gives the sets and
    v_max of the NavEnv that make_nav_env builds from the same config."""
    from ptdrl.envs.factory import make_nav_env, nav_sets_and_v_max

    cfg = compose_config("nav", [*SMALL_HOUSE, "env.compile=false", *overrides])
    env = make_nav_env(cfg, batch_size=2, seed=0)
    sets, v_max = nav_sets_and_v_max(cfg)
    assert sets.names == env.param_sets.names
    assert torch.equal(sets.table, env.param_sets.table.cpu())
    assert v_max == env.v_max
    expected = 0.8 if "reward.v_max=0.8" in overrides else float(sets.table[:, 0].max())
    assert v_max == pytest.approx(expected)
