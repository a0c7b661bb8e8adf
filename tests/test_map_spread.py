"""Several maps at once (``map.pool.every: spread``, ptdrl/envs/world/spread.py). The reference
for "the composite world is each map" is each map loaded and planned alone: on the composite
map, map ``t`` must be that map moved by one rigid shift (its occupancy, distance field, lidar
ranges, goal fields, waypoints and paths), its goals out of reach from every other map, and an
env must keep its robot, its route and its people in map ``i mod N`` of the pool."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import SMALL_HOUSE, compose_config
from torchrl.envs.utils import step_mdp

from ptdrl.envs.factory import check_nav_config, make_nav_env
from ptdrl.envs.world import spread
from ptdrl.envs.world.build import load_map, load_map_pool, plan_fields
from ptdrl.envs.world.lidar import raycast_static
from ptdrl.envs.world.maps import MapError
from ptdrl.envs.world.pool import pool_map_configs


def write_room(tmp_path: Path) -> Path:
    """A 12 m x 7 m map_server map (0.05 m/px, origin (3, -4) m): outer walls, an inner wall
    with a 1.2 m door, a 1 m block; another shape and origin than the AWS small house."""
    free = np.full((140, 240), 254, dtype=np.uint8)  # row 0 = top of the image
    free[:4], free[-4:], free[:, :4], free[:, -4:] = 0, 0, 0, 0
    free[:, 118:122] = 0
    free[60:84, 118:122] = 254  # the door
    free[30:50, 180:200] = 0  # the block
    (tmp_path / "room.pgm").write_bytes(b"P5\n240 140\n255\n" + free.tobytes())
    yaml = tmp_path / "room.yaml"
    yaml.write_text(
        "image: room.pgm\nresolution: 0.05\norigin: [3.0, -4.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return yaml


def spread_cfg(tmp_path: Path, *overrides: str) -> dict:
    room = write_room(tmp_path)
    pool = f"{{every: spread, maps: [{{seed: 0}}, {{path: '{room}', num_goals: 6}}]}}"
    return compose_config("nav", [*SMALL_HOUSE, f"map.pool={pool}", *overrides])


@pytest.fixture(scope="module")
def composed(tmp_path_factory):
    """The composite map and fields, and each map with its fields planned alone."""
    cfg = spread_cfg(tmp_path_factory.mktemp("spread"), "crowd.num_humans=3")
    radius = cfg["robot"]["radius"]
    [whole] = load_map_pool(cfg["map"], radius)
    alone = []
    for map_cfg in pool_map_configs(cfg["map"]):
        occ = load_map(map_cfg)
        alone.append((occ, plan_fields(occ, map_cfg, radius)))
    return cfg, whole, alone


def shift_of(whole, t: int, fields) -> torch.Tensor:
    """The rigid shift (m) of map ``t``: that of its first goal (the others are checked)."""
    first = int(whole.fields.tile_goal_offset[t])
    return whole.fields.goals[first] - fields.goals[0]


def test_each_map_is_its_own_map_moved_by_one_shift(composed):
    _, whole, alone = composed
    occ_all, fields_all = whole.occ_map, whole.fields
    assert fields_all.num_tiles == 2
    for t, (occ, fields) in enumerate(alone):
        s = shift_of(whole, t, fields)
        goals = fields_all.goal_tile == t
        torch.testing.assert_close(fields_all.goals[goals] - s, fields.goals, atol=1e-4, rtol=0)
        # every cell of the map: occupancy, and the distance field wherever it is free
        h, w = occ.shape
        rows, cols = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        centres = occ.cell_center(torch.stack([rows, cols], -1).reshape(-1, 2))
        assert torch.equal(occ_all.is_occupied(centres + s), occ.is_occupied(centres))
        free = ~occ.is_occupied(centres)
        d_all, g_all = occ_all.distance(centres[free] + s)
        d, g = occ.distance(centres[free])
        torch.testing.assert_close(d_all, d, atol=1e-4, rtol=0)
        torch.testing.assert_close(g_all, g, atol=1e-3, rtol=0)
        # lidar ranges from random free points (static map)
        gen = torch.Generator().manual_seed(t)
        pick = centres[free][torch.randint(int(free.sum()), (64,), generator=gen)]
        angle = torch.rand(64, generator=gen) * 2 * torch.pi
        dirs = torch.stack([angle.cos(), angle.sin()], -1)
        torch.testing.assert_close(
            raycast_static(occ_all, pick + s, dirs, 8.0),
            raycast_static(occ, pick, dirs, 8.0),
            atol=1e-3,
            rtol=0,
        )


def test_goal_fields_per_map_match_the_map_planned_alone(composed):
    _, whole, alone = composed
    tiled = whole.fields
    for t, (_, fields) in enumerate(alone):
        s = shift_of(whole, t, fields)
        cells = fields.traversable.reshape(-1).nonzero()[:, 0]
        xy = fields.cell_xy(cells)  # [N, 2] every traversable planning cell of the map
        for g in range(fields.num_goals):
            goal = torch.full((len(cells),), g)
            mine = goal + int(tiled.tile_goal_offset[t])
            torch.testing.assert_close(
                tiled.distance_to_goal(mine, xy + s), fields.distance_to_goal(goal, xy)
            )
            torch.testing.assert_close(
                tiled.waypoint(mine, xy + s) - s, fields.waypoint(goal, xy), atol=1e-4, rtol=0
            )
        some = torch.randint(len(cells), (16,), generator=torch.Generator().manual_seed(3))
        goal = torch.arange(16) % fields.num_goals
        points, lengths = fields.extract_paths(goal, xy[some])
        points_all, lengths_all = tiled.extract_paths(
            goal + int(tiled.tile_goal_offset[t]), xy[some] + s
        )
        assert torch.equal(lengths_all, lengths)
        for i, n in enumerate(lengths.tolist()):
            torch.testing.assert_close(points_all[i, :n] - s, points[i, :n], atol=1e-4, rtol=0)
        # the goals of the other map are out of reach; distance_to_goals says the same
        table = tiled.distance_to_goals(tiled.flat_cell(xy + s))  # [N, K]
        other = tiled.goal_tile != t
        assert torch.isinf(table[:, other]).all()
        elsewhere = other.nonzero()[:, 0]
        assert torch.isinf(tiled.distance_to_goal(elsewhere[:1].expand(len(cells)), xy + s)).all()
        torch.testing.assert_close(table[:, ~other], fields.distance_to_goals(fields.flat_cell(xy)))


def test_each_env_keeps_to_its_map_with_its_route_and_its_people(tmp_path):
    cfg = spread_cfg(
        tmp_path,
        "crowd.num_humans=3",
        "env.episode.max_steps=150",
        "env.episode.goals_per_episode=2",
    )
    pool = load_map_pool(cfg["map"], cfg["robot"]["radius"])
    b = 4
    env = make_nav_env(cfg, batch_size=b, seed=0, pool=pool)
    world, fields = env.world, env.world.fields
    mine = torch.arange(b) % 2
    # the rectangle of each map on the composite grid, from its first goal's shift
    alone = [load_map(c) for c in pool_map_configs(cfg["map"])]
    boxes = []
    for t, occ in enumerate(alone):
        planned = plan_fields(occ, pool_map_configs(cfg["map"])[t], cfg["robot"]["radius"])
        s = shift_of(pool[0], t, planned)
        lo = torch.tensor(occ.origin) + s
        boxes.append((lo, lo + torch.tensor(occ.size_m)))
    lo = torch.stack([boxes[t][0] for t in mine.tolist()])
    hi = torch.stack([boxes[t][1] for t in mine.tolist()])

    def inside(xy: torch.Tensor) -> bool:  # [B, ..., 2] within each env's map
        shape = (b,) + (1,) * (xy.dim() - 2) + (2,)
        return bool(((xy >= lo.view(shape)) & (xy <= hi.view(shape))).all())

    td = env.reset()
    gen = torch.Generator().manual_seed(0)
    episodes = 0
    for _ in range(400):
        td["action"] = torch.randint(len(env.param_sets), (b,), generator=gen)
        td = env.step(td)
        episodes += int(td["next", "done"].sum())
        td = env.maybe_reset(step_mdp(td))
        assert inside(world.robot.pos) and inside(world.crowd.pos)
        assert torch.equal(fields.goal_tile[world.goal], mine)
        assert torch.equal(fields.goal_tile[world.crowd.goal], mine[:, None].expand(-1, 3))
        assert torch.isfinite(world.distance_to_goal()).all()
    assert episodes >= b  # (routes were sampled again after the first episodes ended)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ({"maps": [{"seed": 0}]}, "needs >= 2 maps"),
        ({"maps": [{"seed": 0}, {"routes": "auto"}]}, r"maps \[1\] set 'routes'"),
        ({"maps": [{"seed": 0}, {"resolution": 0.1}]}, "needs one 'resolution'"),
        ({"maps": [{"seed": 0}, {"planning_resolution": 0.2}]}, "one 'planning_resolution'"),
    ],
)
def test_bad_spread_pools_are_refused_at_launch(extra, message):
    cfg = compose_config("nav", [])
    cfg = {**cfg, "map": {**cfg["map"], "pool": {"every": "spread", **extra}}}
    with pytest.raises(MapError, match=message) as err:
        check_nav_config(cfg)
    assert "map.pool" in str(err.value)


def test_a_composite_grid_past_the_cell_limit_is_refused(composed, monkeypatch):
    _, _, alone = composed
    monkeypatch.setattr(spread, "MAX_GRID_CELLS", 100_000)
    with pytest.raises(MapError, match="more than 100,000"):
        spread.compose_maps(alone)
