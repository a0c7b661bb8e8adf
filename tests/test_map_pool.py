"""Training on several maps in turn (``map.pool``, ptdrl/envs/world/pool.py): the pool's maps
from overrides or a glob with a split rule, bad pools refused at launch, the envs moving on to
the next map every ``every`` batch steps with the episodes in flight truncated, and the runtime
state continuing a pooled run bit for bit. The maps are the shared BARN worlds; the reference
for "the env drives world N" is an env built on world N alone."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
from conftest import REPO, compose_config
from torchrl.envs.utils import step_mdp

from ptdrl.envs.factory import check_nav_config, make_nav_env
from ptdrl.envs.world.build import load_map_pool
from ptdrl.envs.world.maps import MapError
from ptdrl.envs.world.pool import pool_map_configs, pool_maps_driven

BARN = REPO.parent / "shared" / "barn"
needs_barn = pytest.mark.skipif(not BARN.is_dir(), reason="../shared/barn is not there")


def barn_worlds(tmp_path: Path, worlds: tuple[int, ...]) -> Path:
    """BARN worlds (map, image, sidecar) copied into ``tmp_path``."""
    for n in worlds:
        for suffix in (".yaml", ".png", ".json"):
            shutil.copy(BARN / f"world_{n}{suffix}", tmp_path / f"world_{n}{suffix}")
    return tmp_path


def pooled_cfg(first: Path, pool: str, *overrides: str) -> dict:
    return compose_config(
        "nav", ["+preset=barn", f"map.path={first}", f"map.pool={pool}", *overrides]
    )


def test_pool_maps_from_overrides_keep_the_other_keys():
    base = compose_config("nav", [])["map"]
    got = pool_map_configs({**base, "pool": {"every": 10, "maps": [{"seed": 4}, {"seed": 9}]}})
    assert [c["seed"] for c in got] == [4, 9]
    for c in got:
        assert "pool" not in c
        assert {k: v for k, v in c.items() if k != "seed"} == {
            k: v for k, v in base.items() if k not in ("seed", "pool")
        }


def test_a_glob_is_taken_in_natural_order_and_split_by_its_rule(tmp_path):
    for n in range(1, 13):
        (tmp_path / f"world_{n}.yaml").write_text("")
    base = compose_config("nav", [])["map"]
    pattern = str(tmp_path / "world_*.yaml")
    every = pool_map_configs({**base, "pool": {"every": 1, "glob": pattern}})
    assert [Path(c["path"]).name for c in every] == [f"world_{n}.yaml" for n in range(1, 13)]
    assert all(c["kind"] == "ros" for c in every)
    split = {"modulo": 5, "keep": [0, 3]}  # files 0, 3, 5, 8, 10 of the natural order
    kept = pool_map_configs({**base, "pool": {"every": 1, "glob": pattern, "split": split}})
    assert [Path(c["path"]).name for c in kept] == [f"world_{n}.yaml" for n in (1, 4, 6, 9, 11)]


@pytest.mark.parametrize(
    ("pool", "message"),
    [
        ({"every": 0, "maps": [{"seed": 1}]}, "'every' must be an integer >= 1"),
        ({"every": "often", "maps": [{"seed": 1}]}, "'every' must be an integer >= 1"),
        ({"maps": [{"seed": 1}]}, "'every' is required"),
        ({"every": 5, "maps": [{"seed": 1}], "size": 3}, r"unknown keys \['size'\]"),
        ({"every": 5}, "exactly one of 'maps'"),
        ({"every": 5, "maps": [{"seed": 1}], "glob": "*.yaml"}, "exactly one of 'maps'"),
        ({"every": 5, "maps": []}, "'maps' must be a non-empty list"),
        ({"every": 5, "maps": [3]}, r"maps\[0\] must be a mapping"),
        ({"every": 5, "maps": [{"sede": 1}]}, r"not map keys: \['sede'\]"),
        ({"every": 5, "maps": [{"seed": 1}], "split": {"modulo": 2, "keep": [0]}}, "'glob' only"),
        ({"every": 5, "glob": "/no/such/dir/*.yaml"}, "matches no file"),
        ({"every": 5, "glob": "{here}/*.yaml", "split": {"modulo": 0, "keep": [0]}}, "modulo"),
        ({"every": 5, "glob": "{here}/*.yaml", "split": {"modulo": 3, "keep": [3]}}, "0..2"),
        ({"every": 5, "glob": "{here}/*.yaml", "split": {"modulo": 3}}, "'split' must be"),
        ({"every": 5, "maps": [{"kind": "ros", "path": None}]}, "needs the field 'path'"),
        ({"every": 5, "maps": [{"seed": "x"}]}, "expected an integer"),
    ],
)
def test_bad_pools_are_refused_at_launch_naming_the_key(tmp_path, pool, message):
    (tmp_path / "a.yaml").write_text("")
    if isinstance(pool.get("glob"), str):
        pool = {**pool, "glob": pool["glob"].replace("{here}", str(tmp_path))}
    cfg = compose_config("nav", [])
    cfg = {**cfg, "map": {**cfg["map"], "pool": pool}}
    with pytest.raises(MapError, match=message) as err:
        check_nav_config(cfg)
    assert "map.pool" in str(err.value)


def drive(env, steps: int, actions: torch.Tensor, td=None) -> list:
    """``steps`` steps with ``actions[t]``, auto-reset; per step the ``next`` output and the
    world driven after the reset that follows it."""
    td = env.reset() if td is None else td
    out = []
    for t in range(steps):
        td["action"] = actions[t]
        td = env.step(td)
        nxt = td["next"].clone()
        td = env.maybe_reset(step_mdp(td))
        out.append((nxt, env.world_index, td.clone()))
    return out


@needs_barn
def test_the_envs_move_to_the_next_map_every_n_steps_truncating_the_episodes(tmp_path):
    here = barn_worlds(tmp_path, (1, 2, 3))
    pool = f"{{every: 6, glob: '{here}/world_*.yaml', split: {{modulo: 2, keep: [0]}}}}"
    cfg = pooled_cfg(here / "world_1.yaml", pool, "env.compile=false")
    maps = load_map_pool(cfg["map"], cfg["robot"]["radius"])
    assert [Path(m.map_cfg["path"]).name for m in maps] == ["world_1.yaml", "world_3.yaml"]
    b = 3
    env = make_nav_env(cfg, batch_size=b, seed=0, pool=maps)
    actions = torch.randint(
        0, len(env.param_sets), (18, b), generator=torch.Generator().manual_seed(1)
    )
    steps = drive(env, 18, actions)
    for t, (nxt, world_index, _) in enumerate(steps):
        moves = (t + 1) % 6 == 0
        assert bool(nxt["done"].all()) == moves or bool(nxt["terminated"].any()), t
        if moves:
            assert bool((nxt["truncated"] | nxt["terminated"]).all())
        assert world_index == ((t + 1) // 6) % 2, t
    # After the first move the envs start world_3's route: the observation of its reset is that
    # of an env built on world_3 alone.
    alone = make_nav_env(
        compose_config(
            "nav", ["+preset=barn", f"map.path={here / 'world_3.yaml'}", "env.compile=false"]
        ),
        batch_size=b,
        seed=1,
    )
    first = alone.reset()
    after_move = steps[5][2]
    for key in ("scan", "costmap", "distance_to_goal", "velocity"):
        torch.testing.assert_close(after_move[key], first[key], msg=key)
    # ... and back on world_1 after the second.
    home = make_nav_env(
        compose_config(
            "nav", ["+preset=barn", f"map.path={here / 'world_1.yaml'}", "env.compile=false"]
        ),
        batch_size=b,
        seed=0,
    )
    torch.testing.assert_close(steps[11][2]["scan"], home.reset()["scan"])


@needs_barn
def test_a_pooled_run_continues_from_its_runtime_state_bit_for_bit(tmp_path):
    here = barn_worlds(tmp_path, (1, 2))
    cfg = pooled_cfg(
        here / "world_1.yaml",
        f"{{every: 5, glob: '{here}/world_*.yaml'}}",
        "env.compile=false",
        "crowd.num_humans=2",  # (people: the worlds' random generators matter)
    )
    maps = load_map_pool(cfg["map"], cfg["robot"]["radius"])
    b = 2
    actions = torch.randint(0, 8, (16, b), generator=torch.Generator().manual_seed(2))
    env = make_nav_env(cfg, batch_size=b, seed=3, pool=maps)
    first = drive(env, 7, actions)  # past the first move
    state, td = env.runtime_state(), first[-1][2]
    rest = drive(env, 9, actions[7:], td.clone())  # and past the second

    again = make_nav_env(cfg, batch_size=b, seed=3, pool=maps)
    again.load_runtime_state(state)
    assert again.world is again.worlds[state["world_index"]] and state["world_index"] == 1
    resumed = drive(again, 9, actions[7:], td.clone())
    for (want, want_world, _), (got, got_world, _) in zip(rest, resumed, strict=True):
        assert got_world == want_world
        for key in ("scan", "reward", "done", "truncated", "velocity", "distance_to_goal"):
            assert torch.equal(got[key], want[key]), key


def test_pool_maps_driven_counts_the_rotations_of_a_run():
    """A run of S batch steps rotates at steps every, 2 every, ... <= S: S // every + 1 maps, one
    more for the reset after the last step; None without a pool."""
    base = compose_config("nav", [])["map"]
    assert pool_maps_driven(base, 1000) is None
    pooled = {**base, "pool": {"every": 1000, "maps": [{"seed": 1}]}}
    assert [pool_maps_driven(pooled, s) for s in (1, 999, 1000, 12500)] == [2, 2, 3, 14]


@needs_barn
def test_a_pool_cut_to_the_maps_a_run_drives_drives_them_alike_and_never_past_them(tmp_path):
    """The first 2 of a pool of 3 maps (every 4 steps): the same steps as the whole pool while
    the run stays on them (8 steps: worlds 1 and 2), then an error where the whole pool would
    move on to the third, never a silent return to the first."""
    here = barn_worlds(tmp_path, (1, 2, 3))
    cfg = pooled_cfg(
        here / "world_1.yaml",
        f"{{every: 4, glob: '{here}/world_*.yaml'}}",
        "env.compile=false",
        "crowd.num_humans=2",
    )
    whole = load_map_pool(cfg["map"], cfg["robot"]["radius"])
    cut = load_map_pool(cfg["map"], cfg["robot"]["radius"], max_maps=2)
    assert len(whole) == 3 and len(cut) == 2
    b = 2
    actions = torch.randint(0, 8, (12, b), generator=torch.Generator().manual_seed(4))
    full_steps = drive(make_nav_env(cfg, batch_size=b, seed=5, pool=whole), 12, actions)
    env = make_nav_env(cfg, batch_size=b, seed=5, pool=cut)
    cut_steps = drive(env, 7, actions)
    for (want, want_world, _), (got, got_world, _) in zip(full_steps, cut_steps, strict=False):
        assert got_world == want_world
        for key in ("scan", "reward", "done", "velocity", "distance_to_goal"):
            assert torch.equal(got[key], want[key]), key
    assert [w for _, w, _ in full_steps[6:8]] == [1, 2]  # the whole pool moves on at step 8
    with pytest.raises(RuntimeError, match=r"holds the first 2 of the pool's 3 maps"):
        drive(env, 1, actions[7:], cut_steps[-1][2])
