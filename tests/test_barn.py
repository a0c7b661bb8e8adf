"""BARN support: fixed routes from a map's sidecar (map.routes), the open ground past a BARN field
(map.outside_is=free), the BARN score in the records and tables, the BARN configs.

The worlds are the shared BARN maps (../shared/barn/, world_N.yaml + world_N.json); the score's
cases are computed by hand from the challenge's formula (../shared/barn/README.md)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import torch
from conftest import REPO, compose_config
from tensordict import TensorDict

from ptdrl.envs.factory import check_nav_config, make_nav_env
from ptdrl.envs.world.build import build_world, load_map, plan_fields
from ptdrl.envs.world.maps import MapError
from ptdrl.envs.world.world import WALL
from ptdrl.evaluation.rollout import barn_score, rollout_episodes
from ptdrl.evaluation.tables import barn_table
from ptdrl.params import parameter_sets_from_config

BARN = REPO.parent / "shared" / "barn"
WORLDS = (1, 100)
pytestmark = pytest.mark.skipif(not BARN.is_dir(), reason="../shared/barn is not there")


def barn_cfg(world: int | Path, *overrides: str) -> dict:
    """The BARN preset (a Jackal, no people, map=barn: routes from the sidecar) on a world."""
    path = world if isinstance(world, Path) else BARN / f"world_{world}.yaml"
    return compose_config("nav", ["+preset=barn", f"map.path={path}", *overrides])


def sidecar(world: int) -> dict:
    return json.loads((BARN / f"world_{world}.json").read_text())


def world_copy(tmp_path: Path, world: int, route: dict | None = None) -> Path:
    """``world_N`` copied into ``tmp_path`` with ``route`` (default: its own) as its sidecar."""
    for suffix in (".yaml", ".png"):
        shutil.copy(BARN / f"world_{world}{suffix}", tmp_path / f"world_{world}{suffix}")
    text = json.dumps(sidecar(world) if route is None else route)
    (tmp_path / f"world_{world}.json").write_text(text)
    return tmp_path / f"world_{world}.yaml"


def route(
    start=(3.25, 14.0, math.pi / 2), goal=(3.25, 15.5), tolerance=1.0, limit=100.0, t_opt=5.0
):
    """A route as a sidecar holds it; by default from above the field (y 10.5 m) northwards."""
    return {
        "start": dict(zip("x y yaw".split(), start, strict=True)),
        "goal": dict(zip("x y".split(), goal, strict=True)),
        "goal_tolerance_m": tolerance,
        "time_limit_s": limit,
        "barn_optimal_time_s": t_opt,
    }


def set_index(env, name: str) -> int:
    return env.param_sets.names.index(name)


# --- routes from the map ---------------------------------------------------------------------


@pytest.mark.parametrize("world", WORLDS)
def test_every_env_starts_at_the_sidecar_start_facing_its_yaw(world):
    """The one route of the sidecar in all 3 envs: start, yaw, goal, 1 m tolerance and the
    100 s limit in steps (dt 0.1 s: 1000, not env.episode.max_steps); a partial reset puts the
    env back at the start, the other envs drive on."""
    cfg = barn_cfg(world)
    assert cfg["env"]["episode"]["max_steps"] == 2000 and cfg["env"]["episode"]["dt"] == 0.1
    side = sidecar(world)
    env = make_nav_env(cfg, batch_size=3, seed=0)
    w = env.world
    start = torch.tensor([side["start"]["x"], side["start"]["y"]])
    goal = torch.tensor([side["goal"]["x"], side["goal"]["y"]])
    td = env.reset()
    assert torch.equal(w.robot.pos, start.expand(3, 2))
    assert torch.allclose(w.robot.heading, torch.full((3,), side["start"]["yaw"]), atol=1e-6)
    assert torch.equal(w.goal_xy, goal.expand(3, 2))
    assert torch.equal(env.goal_tolerance, torch.ones(3))
    assert env.episode_max_steps.tolist() == [1000] * 3
    # the global plan runs from the start into the goal's tolerance
    assert float((env.plan.goal - goal).norm(dim=-1).max()) <= 1.0
    for _ in range(5):
        td["action"] = torch.full((3,), set_index(env, "0"))
        td = env.step(td)["next"]
    moved = w.robot.pos.clone()
    assert bool(((moved - start).norm(dim=-1) > 0.05).all())
    env.reset(TensorDict({"_reset": torch.tensor([[False], [True], [False]])}, batch_size=[3]))
    assert torch.equal(w.robot.pos[1], start) and torch.equal(w.robot.pos[[0, 2]], moved[[0, 2]])
    assert math.isclose(float(w.robot.heading[1]), side["start"]["yaw"], abs_tol=1e-6)


def test_env_i_drives_route_i_mod_n(tmp_path):
    two = {"routes": [route(start=(3.25, 4.0, 1.57)), route(start=(2.5, 3.0, 0.0), limit=50.0)]}
    (tmp_path / "routes.json").write_text(json.dumps(two))
    env = make_nav_env(barn_cfg(1, f"map.routes={tmp_path / 'routes.json'}"), batch_size=3)
    env.reset()
    w = env.world
    assert w.route_index.tolist() == [0, 1, 0]
    assert w.robot.pos.tolist() == [[3.25, 4.0], [2.5, 3.0], [3.25, 4.0]]
    assert env.episode_max_steps.tolist() == [1000, 500, 1000]
    copies = make_nav_env(barn_cfg(1, f"map.routes={tmp_path / 'routes.json'}"), 6, replicas=2)
    copies.reset()  # (each copy of 3 envs drives routes 0, 1, 0, as a batch of 3 does)
    assert copies.world.route_index.tolist() == [0, 1, 0, 0, 1, 0]
    assert torch.equal(copies.world.robot.pos, w.robot.pos.repeat(2, 1))
    assert copies.episode_max_steps.tolist() == [1000, 500, 1000] * 2


def test_the_route_sets_the_arrival_distance_and_the_time_out(tmp_path):
    """A goal 1.02 m ahead: reached on the first step (the robot drives 0.05 m in it) with the
    route's 1 m tolerance (not with env.episode.goal_tolerance's 0.3 m); a 0.5 s limit truncates
    at step 5 (not 2000)."""
    near = route(start=(3.25, 12.0, math.pi / 2), goal=(3.25, 13.02), tolerance=1.0)
    env = make_nav_env(barn_cfg(world_copy(tmp_path, 1, near)), batch_size=1)
    td = env.reset()
    td["action"] = torch.zeros(1, dtype=torch.long)
    out = env.step(td)["next"]
    assert bool(out["success"]) and bool(out["terminated"]) and out["episode_step"].item() == 1

    short = route(start=(3.25, 4.0, math.pi / 2), goal=(3.25, 14.0), limit=0.5, t_opt=0.4)
    env = make_nav_env(barn_cfg(world_copy(tmp_path, 1, short)), batch_size=1)
    td = env.reset()
    for step in range(1, 6):
        td["action"] = torch.zeros(1, dtype=torch.long)
        td = env.step(td)["next"]
        assert bool(td["truncated"]) == (step == 5) and not bool(td["terminated"])


@pytest.mark.parametrize("outside_is", ["free", "occupied"])
def test_the_robot_leaves_the_field_through_its_open_end(tmp_path, outside_is):
    """Driving straight out of the top of the map (y = 16 m) at 1 m/s for 3 s: open ground with
    outside_is=free (no contact, past the edge), a wall at the edge with outside_is=occupied."""
    out = route(start=(3.25, 14.0, math.pi / 2))
    cfg = barn_cfg(world_copy(tmp_path, 100, out), f"map.outside_is={outside_is}")
    world = build_world(cfg["map"], cfg["crowd"], cfg["robot"], cfg["lidar"], batch_size=1)
    for _ in range(30):
        world.step_robot(torch.ones(1), torch.zeros(1), 0.1)
    y = float(world.robot.pos[0, 1])
    if outside_is == "free":
        assert not bool(world.collided[0]) and y > 16.5
    else:
        assert bool(world.collided[0]) and int(world.collision_kind[0]) == WALL and y < 16.0


def test_auto_without_a_sidecar_samples_routes(tmp_path):
    for suffix in (".yaml", ".png"):
        shutil.copy(BARN / f"world_1{suffix}", tmp_path / f"world_1{suffix}")
    env = make_nav_env(barn_cfg(tmp_path / "world_1.yaml"), batch_size=2)
    assert env.world.routes is None and env.max_steps == 2000


def _wall_x(cfg: dict, y: float) -> float:
    """x (m) of the centre of the first occupied cell along the row at ``y`` (the U's left wall)."""
    occ = load_map(cfg["map"])
    xs = torch.arange(0.025, 6.5, 0.05)
    hit = occ.is_occupied(torch.stack([xs, torch.full_like(xs, y)], -1))
    return float(xs[hit.nonzero()[0, 0]])


def test_bad_sidecars_are_named_with_file_and_field(tmp_path):
    def error(entry, match):
        cfg = barn_cfg(world_copy(tmp_path, 1, entry))
        with pytest.raises(MapError, match=match) as err:
            make_nav_env(cfg, batch_size=1)
        assert str(tmp_path / "world_1.json") in str(err.value)
        with pytest.raises(MapError, match=match):  # already when a stage checks its config
            check_nav_config(cfg)

    missing = sidecar(1)
    del missing["goal_tolerance_m"]
    error(missing, r"field 'goal_tolerance_m' is missing")
    nan_yaw = sidecar(1)
    nan_yaw["start"]["yaw"] = math.nan  # json writes NaN, which json.loads reads back
    error(nan_yaw, r"field 'start.yaw' must be finite, got nan")
    negative = sidecar(1) | {"time_limit_s": -1}
    error(negative, r"field 'time_limit_s' must be > 0, got -1")
    error(sidecar(1) | {"goal": {"x": "a"}}, r"field 'goal.x' must be a number, got 'a'")
    error({"routes": [route(), {"start": {"x": 1}}]}, r"field 'routes\[1\].goal' is missing")
    error(
        route(start=(3.25, 14.0, 90.0)), r"'start.yaw' = 90.0 is beyond ±2π: the yaw is in radians"
    )
    error(route(limit=4.0, t_opt=5.0), r"'time_limit_s' = 4 s is shorter than its barn_optimal")
    error(route() | {"routes": [route()]}, r"both a 'routes' list and a route of its own")


def test_routes_the_world_or_the_env_cannot_drive_are_refused_or_named(tmp_path, caplog):
    """A start within the goal tolerance arrives before it moves; a time limit under one control
    step (0.1 s) times out before it; more routes than envs leave some undriven (a warning)."""

    def error(entry, match):
        with pytest.raises(MapError, match=match):
            make_nav_env(barn_cfg(world_copy(tmp_path, 1, entry)), batch_size=1)

    # 1 m from the goal: a tolerance of 1.0 m already holds at the start, 0.9 m does not
    one_m = route(goal=(3.25, 15.0), tolerance=1.0)
    error(one_m, r"route 0: the start \(3.25, 14\) m is already within the goal")
    make_nav_env(barn_cfg(world_copy(tmp_path, 1, one_m | {"goal_tolerance_m": 0.9})), batch_size=1)
    no_t_opt = route(limit=0.05)
    del no_t_opt["barn_optimal_time_s"]
    error(no_t_opt, r"route 0: time_limit_s 0.05 s is shorter than one control step")
    three = {"routes": [route(tolerance=0.5), route(tolerance=0.6), route(tolerance=0.7)]}
    with caplog.at_level("WARNING", logger="ptdrl.envs.world.world"):
        env = make_nav_env(barn_cfg(world_copy(tmp_path, 1, three)), batch_size=2)
    assert env.world.route_index.tolist() == [0, 1]
    assert "3 routes, but only the first 2 are driven" in caplog.text


def test_routes_in_walls_or_beyond_reach_are_refused(tmp_path):
    wall = _wall_x(barn_cfg(1), 4.0)

    def error(entry, match):
        with pytest.raises(MapError, match=match) as err:
            make_nav_env(barn_cfg(world_copy(tmp_path, 1, entry)), batch_size=1)
        assert "world_1.json: route 0: " in str(err.value)

    error(route(goal=(wall, 4.0)), r"the goal \(.*\) m lies in an obstacle")
    error(route(start=(wall, 4.0, 0.0)), r"the start \(.*\) m is not free")
    error(route(start=(wall + 0.2, 4.0, 0.0)), r"the start \(.*\) m is not free")  # disk 0.215 m
    # free, 0.125 m from the wall: paths keep 0.3 m (map.planning_clearance), beyond a 0.1 m
    # tolerance (a 1 m one is fine: the robot arrives within it)
    error(route(goal=(wall + 0.15, 4.0), tolerance=0.1), r"paths end 0\.\d+ m from the goal")
    make_nav_env(barn_cfg(world_copy(tmp_path, 1, route(goal=(wall + 0.15, 4.0)))), batch_size=1)
    with pytest.raises(MapError, match=r"world_1.yaml: the goal \(3.25, 17.5\) m of route 0 of "):
        make_nav_env(
            barn_cfg(world_copy(tmp_path, 1, route(goal=(3.25, 17.5))), "map.outside_is=occupied"),
            batch_size=1,
        )


def test_a_start_walled_in_has_no_path(tmp_path):
    """A closed box (walls 0.15 m thick, 1.2 m inside) drawn around the start, above the field."""
    from PIL import Image

    path = world_copy(tmp_path, 1, route(start=(3.25, 13.0, 0.0), goal=(3.25, 15.0)))
    image = Image.open(path.with_suffix(".png"))
    row, col = round((16.0 - 13.0) / 0.05), round(3.25 / 0.05)  # the image's top row is y = 16 m
    image.paste(0, (col - 15, row - 15, col + 15, row + 15))
    image.paste(255, (col - 12, row - 12, col + 12, row + 12))
    image.save(path.with_suffix(".png"))
    with pytest.raises(MapError, match=r"world_1.json: route 0: the planner finds no path"):
        make_nav_env(barn_cfg(path), batch_size=1)


def test_a_missing_routes_file_is_an_error_naming_the_key(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(MapError, match=r"field 'routes' = '.*nope\.json': no such file"):
        check_nav_config(barn_cfg(1, f"map.routes={missing}"))


# --- the BARN configs ------------------------------------------------------------------------


def test_the_barn_preset_drives_a_jackal_among_no_people_with_the_challenges_default():
    cfg = compose_config("evaluate", ["+preset=barn", f"map.path={BARN / 'world_1.yaml'}"])
    assert cfg["robot"]["radius"] == 0.215 and cfg["crowd"]["num_humans"] == 0
    assert cfg["map"]["routes"] == "auto" and cfg["map"]["outside_is"] == "free"
    assert cfg["evaluate"]["default_set"] == "barn_default"
    sets = parameter_sets_from_config(cfg["evaluate"]["env_params"])
    row = sets.table[sets.names.index("barn_default")].tolist()
    assert row == pytest.approx([0.5, 1.57, 6, 20, 2.0, 0.75, 1.0, 0.3])
    with pytest.raises(MapError, match="kind 'ros' needs the field 'path'"):  # which world?
        check_nav_config(compose_config("nav", ["map=barn"]))


def test_the_default_maps_sample_their_routes():
    for name in ("hospital", "aws_hospital", "aws_small_house"):
        assert compose_config("nav", [f"map={name}"])["map"]["routes"] is None


# --- the BARN score --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("success", "time_s", "expected"),
    [
        (True, 1.0, 0.5),  # T < 2 T_opt: clipped up to 2 T_opt
        (True, 4.0 * 2.5, 0.25),  # T = 4 T_opt
        (True, 8.0 * 2.5, 0.125),  # T = 8 T_opt
        (True, 50.0, 0.125),  # T > 8 T_opt (within the limit): clipped down to 8 T_opt
        (False, 10.0, 0.0),  # a collision or a time-out
    ],
)
def test_barn_score_by_hand(success, time_s, expected):
    """T_opt = 2.5 s: success * T_opt / clip(T, 5, 20)."""
    assert barn_score(success, time_s, 2.5) == pytest.approx(expected, abs=1e-12)
    assert math.isnan(barn_score(success, time_s, math.nan))  # a route without T_opt


def test_records_carry_the_route_and_its_score(tmp_path):
    """Env 0 arrives on its first step (1.02 m from a goal of 1 m tolerance: T = 0.1 s < 2 T_opt
    = 0.2 s: 1/2); env 1 (T_opt 0.0125 s: 8 T_opt = 0.1 s) also on its first step: 1/8; env 2
    runs out of its 0.3 s: 0."""
    near = route(start=(3.25, 12.0, math.pi / 2), goal=(3.25, 13.02), t_opt=0.1)
    late = near | {"barn_optimal_time_s": 0.0125}
    far = route(start=(3.25, 4.0, math.pi / 2), goal=(3.25, 14.0), limit=0.3, t_opt=0.2)
    (tmp_path / "routes.json").write_text(json.dumps({"routes": [near, late, far]}))
    env = make_nav_env(barn_cfg(1, f"map.routes={tmp_path / 'routes.json'}"), batch_size=3)
    records, _ = rollout_episodes(
        env, lambda td: td.set("action", torch.zeros(3).long()), "m", progress=False
    )
    assert [r["outcome"] for r in records] == ["success", "success", "timeout"]
    assert [r["route"] for r in records] == [0, 1, 2]
    assert [r["time_limit_s"] for r in records] == pytest.approx([100.0, 100.0, 0.3])
    assert [r["barn_score"] for r in records] == pytest.approx([0.5, 0.125, 0.0])


def test_barn_table_means_with_ci_and_per_route():
    def rec(method, route, outcome, score):
        return {"method": method, "route": route, "outcome": outcome, "barn_score": score}

    records = [
        rec("A", 0, "success", 0.5),
        rec("A", 1, "success", 0.25),
        rec("A", 0, "collision", 0.0),
        rec("A", 1, "timeout", 0.0),
        rec("B", 0, "success", 0.125),
        {"method": "C", "outcome": "success"},  # sampled routes: no score
    ]
    table = barn_table(records, ["A", "B", "C"])
    rows = {line.split(" | ")[0].strip("| "): line for line in table.splitlines()[2:]}
    # A: mean 0.1875, sd 0.2394, t(0.975, 3) = 3.1824: half-width 0.381
    assert "| A | 4 | 0.188 ± 0.381 | 0.50 [" in rows["A"]
    assert rows["A"].endswith("| 0.25 | 0.25 | 0: 0.250, 1: 0.125 |")
    assert "| B | 1 | 0.125 ± — | 1.00 [" in rows["B"]
    assert rows["C"] == "| C | 0 | — | — | — | — | — |"


# --- moving obstacles: people who cross the field (conf/preset/dynabarn.yaml) -----------------

DYNABARN_PLACES = {
    "start_west": (1.8, 5.0),
    "start_east": (4.7, 5.0),
    "west": (-2.0, 13.0),
    "east": (8.5, 13.0),
}


def test_map_places_become_goal_places_and_bad_ones_are_named():
    cfg = compose_config("nav", ["+preset=dynabarn", f"map.path={BARN / 'world_1.yaml'}"])
    assert cfg["crowd"]["num_humans"] == 4
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    # the route's goal first, then the four places (num_goals 5: no sampled goal place)
    assert fields.goal_names[0] == "route_0" and len(fields.goal_names) == 5
    for name, (x, y) in DYNABARN_PLACES.items():
        k = fields.goal_names.index(name)
        assert math.dist(fields.goals[k].tolist(), (x, y)) <= 0.5, name  # snapped to a cell
    in_wall = {**cfg["map"], "places": {"in_the_side_wall": [1.0, 3.0]}}  # x = 1.0: the wall
    with pytest.raises(MapError, match=r"'places' \['in_the_side_wall'\]"):
        plan_fields(load_map(in_wall), in_wall, cfg["robot"]["radius"])
    for bad in ([1.0], [1.0, math.nan], "west"):
        with pytest.raises(MapError, match="field 'places' entry 'p' must be \\[x, y\\]"):
            load_map({**cfg["map"], "places": {"p": bad}})


def test_dynabarn_people_walk_into_the_cylinder_field():
    """In 8 envs x 200 steps (20 s) of the dynabarn preset, people walk into the cylinder field
    (x 1.0-5.4 m, y 6.2-11 m; an entry: outside at one step, inside at the next, not across a
    reset): they walk between the places inside the containment and those past the field's far
    end, through the robot's way."""
    cfg = compose_config(
        "nav", ["+preset=dynabarn", f"map.path={BARN / 'world_1.yaml'}", "env.compile=false"]
    )
    env = make_nav_env(cfg, batch_size=8, seed=0)

    def in_field() -> torch.Tensor:  # [8, 4]
        x, y = env.world.crowd.pos[..., 0], env.world.crowd.pos[..., 1]
        return (x > 1.0) & (x < 5.4) & (y > 6.2) & (y < 11.0)

    td, before = env.reset(), in_field()
    entered = torch.zeros(8, dtype=torch.bool)
    for _ in range(200):
        td["action"] = torch.full((8,), set_index(env, "0"))
        td = env.step(td)["next"].clone()
        now = in_field()
        entered |= (now & ~before).any(1)
        if bool(td["done"].any()):  # (a reset puts new people anywhere: no entry)
            td = env.reset(td.exclude("done", "terminated", "truncated").set("_reset", td["done"]))
        before = in_field()
    assert int(entered.sum()) >= 4, entered  # in most envs somebody walked into the field
