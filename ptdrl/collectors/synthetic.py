"""A synthetic world-model dataset, in the collector's format, for tests and CI smoke runs.

No simulator, no planner: per episode a robot drives along a heading with the speed of a random
parameter set (switched like :class:`~ptdrl.collectors.random_switch.RandomSwitchPolicy`), among
2-3 static walls (a corridor in half of the episodes) and up to ``max_humans`` discs that walk
with constant speed and slowly turning headings. Each step's cost-map is rendered with the real
cost function: obstacle cells (the discs' rims and the walls, as lidar hits would mark them; no
occlusion) go through :func:`~ptdrl.envs.navstack.costmap.inflate` with the inflation radius of the
set in force, the world-aligned rolling window of ``conf/costmap``, ROS's 0-100 translation, and
the zero padding to ``env.episode.observation_size``. The window follows the robot and the
humans move, so consecutive maps drift smoothly: a next-step predictor has something to learn.

The layout and the row semantics are those of :mod:`ptdrl.collectors.dataset` (``meta.json``
plus a memory-mapped TensorDict in ``data/``; read it with
:func:`~ptdrl.collectors.dataset.load_dataset`). Row ``t`` of an episode: ``costmap`` uint8
``[1, 64, 64]`` (0-100) and ``velocity`` ``(v, ω)`` observed before acting, ``context``, the
``action`` (set index), then what the step produced: ``cmd_vel`` ``(v, ω)`` commanded,
``inflation_radius`` (m) of the chosen set, ``reward`` (the paper's
``|v| (-w if min_dist < d else 1) - v_max``), ``done`` / ``terminated`` / ``truncated``. Every
episode lasts ``steps_per_episode`` steps and ends in a time-out (truncated, never terminated).
``context`` is a rough label (``obstacles`` when a human is within ``human_distance``, else
``corridor`` inside a narrow corridor, else ``open``; never ``curve``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from ptdrl.collectors.dataset import DATA, META, load_dataset
from ptdrl.collectors.random_switch import RandomSwitchPolicy
from ptdrl.envs.contexts import CORRIDOR, OBSTACLES, OPEN
from ptdrl.envs.navstack.costmap import (
    CostmapConfig,
    inflate,
    to_occupancy_grid,
    window_origin,
)
from ptdrl.envs.world.build import config_from_mapping
from ptdrl.params import INFLATION_RADIUS, MAX_VEL_THETA, MAX_VEL_X, parameter_sets_from_config

_WALLS = 3  # wall segments per episode (a corridor uses two of them)


def make_synthetic_costmap_dataset(
    path: str | Path,
    n_episodes: int = 32,
    steps_per_episode: int = 50,
    seed: int = 0,
    *,
    nav_cfg: Mapping[str, Any] | None = None,
    max_humans: int = 6,
    chunk: int = 256,
) -> TensorDictBase:
    """Write ``n_episodes * steps_per_episode`` synthetic rows to ``path``; returns them
    (memory-mapped, batch ``[N]``, episode-major: row ``e * T + t``).

    ``nav_cfg``: a resolved ``conf/nav.yaml`` mapping (cost-map, parameter sets, ``dt``,
    observation size, reward, robot); ``None`` composes the repository's defaults. ``path`` must
    not hold files yet. ``chunk``: cost-maps rendered at once (memory ~ ``chunk * 60² * humans``).
    """
    if n_episodes < 1 or steps_per_episode < 1 or max_humans < 0 or chunk < 1:
        raise ValueError(
            "need n_episodes >= 1, steps_per_episode >= 1, max_humans >= 0 and chunk >= 1, got "
            f"{n_episodes}, {steps_per_episode}, {max_humans}, {chunk}"
        )
    path = Path(path)
    if path.exists() and any(path.iterdir()):
        raise FileExistsError(f"{path}: not empty; the synthetic dataset needs a new folder")
    if nav_cfg is None:
        from ptdrl.config import compose_config

        nav_cfg = compose_config("nav")
    episode_cfg, reward_cfg, robot_cfg = (
        nav_cfg["env"]["episode"],
        nav_cfg["reward"],
        nav_cfg["robot"],
    )
    costmap_cfg = config_from_mapping(CostmapConfig, nav_cfg["costmap"], "costmap")
    sets = parameter_sets_from_config(nav_cfg["params"])
    obs_size = int(episode_cfg["observation_size"])
    if obs_size < costmap_cfg.size_cells:
        raise ValueError("env.episode.observation_size must be at least costmap.size_cells")

    g = torch.Generator().manual_seed(seed)
    dt = float(episode_cfg["dt"])
    scene = _sample_scenes(n_episodes, steps_per_episode, dt, max_humans, sets.table, g)
    traj = _simulate(
        scene,
        sets.table,
        steps_per_episode,
        dt=dt,
        acc_lim=(float(robot_cfg["acc_lim_x"]), float(robot_cfg["acc_lim_theta"])),
        initial_set=int(episode_cfg["initial_set"]),
        seed=seed,
        g=g,
    )
    e, t = n_episodes, steps_per_episode
    n = e * t
    v_max = reward_cfg["v_max"]
    v_max = float(sets.column("max_vel_x").max() if v_max is None else v_max)
    robot_radius = float(robot_cfg["radius"])
    contexts_cfg = nav_cfg["env"]["contexts"]

    # Geometry of every row: robot position, humans, walls (rows of one episode share walls).
    ep = torch.arange(e).repeat_interleave(t)
    pos, next_pos = traj["pos"].reshape(n, 2), traj["next_pos"].reshape(n, 2)
    humans = traj["humans"].reshape(n, max_humans, 2)
    next_humans = traj["next_humans"].reshape(n, max_humans, 2)
    radius, present, walls = scene["human_radius"][ep], scene["present"][ep], scene["walls"][ep]

    # Reward and context from exact distances (the lidar's min range is the nearest surface).
    next_dist = _surface_distance(next_pos, next_humans, radius, present, walls)
    speed = traj["next_velocity"].reshape(n, 2)[:, 0].abs()
    close = next_dist < float(reward_cfg["d"])
    reward = speed * torch.where(close, -float(reward_cfg["w"]), 1.0) - v_max
    gap = (humans - pos[:, None]).norm(dim=-1) - radius - robot_radius
    near_human = (present & (gap < float(contexts_cfg["human_distance"]))).any(-1)
    in_corridor = scene["corridor"][ep] & (
        scene["corridor_width"][ep] < float(contexts_cfg["corridor_width"])
    )
    context = torch.where(
        near_human,
        OBSTACLES,
        torch.where(in_corridor & _between_walls(pos, walls), CORRIDOR, OPEN),
    ).long()

    # Cost-maps, in chunks of rows.
    costmaps = torch.zeros(n, 1, obs_size, obs_size, dtype=torch.uint8)
    radius_in_force = sets.table[traj["set_in_force"].reshape(n), INFLATION_RADIUS]
    lo = (obs_size - costmap_cfg.size_cells) // 2
    hi = obs_size - costmap_cfg.size_cells - lo
    for start in range(0, n, chunk):
        rows = slice(start, min(start + chunk, n))
        obstacles = _obstacle_cells(
            pos[rows], humans[rows], radius[rows], present[rows], walls[rows], costmap_cfg
        )
        costs = inflate(obstacles, radius_in_force[rows], costmap_cfg)
        grid = to_occupancy_grid(costs).clamp_min(0).to(torch.uint8)
        costmaps[rows, 0] = torch.nn.functional.pad(grid, (lo, hi, lo, hi))

    last = (torch.arange(n) % t == t - 1)[:, None]
    action = traj["action"].reshape(n)
    rows_td = TensorDict(
        {
            "costmap": costmaps,
            "velocity": traj["velocity"].reshape(n, 2),
            "cmd_vel": traj["cmd_vel"].reshape(n, 2),
            "inflation_radius": sets.table[action, INFLATION_RADIUS][:, None],
            "action": action,
            "reward": reward[:, None].float(),
            "done": last.clone(),
            "terminated": torch.zeros(n, 1, dtype=torch.bool),
            "truncated": last.clone(),
            "context": context,
            "episode": ep.long(),
            "step": torch.arange(t).repeat(e).long(),
        },
        batch_size=[n],
    )
    path.mkdir(parents=True, exist_ok=True)
    rows_td.memmap(path / DATA)
    meta = {
        "rows": n,
        "total_frames": n,
        "next_episode": e,
        "resumes": 0,
        "synthetic": {
            "n_episodes": n_episodes,
            "steps_per_episode": steps_per_episode,
            "seed": seed,
            "max_humans": max_humans,
        },
    }
    (path / META).write_text(json.dumps(meta, indent=1))
    return load_dataset(path)


def _uniform(shape: tuple[int, ...], lo: float, hi: float, g: torch.Generator) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, generator=g)


def _sample_scenes(
    e: int, t: int, dt: float, k: int, table: torch.Tensor, g: torch.Generator
) -> dict[str, torch.Tensor]:
    """Per episode: initial heading, speed factor, walls ``[E, 3, 2, 2]`` (m, segment end points,
    robot starts at the origin), humans (``start [E, K, 2]``, ``heading``, ``speed``,
    ``human_radius`` ``[E, K]``, ``present`` mask)."""
    heading = _uniform((e,), -math.pi, math.pi, g)
    fwd = torch.stack([heading.cos(), heading.sin()], -1)
    left = torch.stack([-heading.sin(), heading.cos()], -1)
    speed_factor = _uniform((e,), 0.5, 1.0, g)
    reach = float(table[:, MAX_VEL_X].max()) * t * dt + 2.0  # m ahead that the robot may see

    # Random walls: centre ahead of the robot, off its path, any orientation, 0.5-3 m long.
    along = _uniform((e, _WALLS), -1.0, reach, g)
    side = torch.where(torch.rand(e, _WALLS, generator=g) < 0.5, -1.0, 1.0)
    across = side * _uniform((e, _WALLS), 0.6, 2.0, g)
    centre = along[..., None] * fwd[:, None] + across[..., None] * left[:, None]
    angle = _uniform((e, _WALLS), -math.pi, math.pi, g)
    half = _uniform((e, _WALLS), 0.25, 1.5, g)[..., None] * torch.stack(
        [angle.cos(), angle.sin()], -1
    )
    walls = torch.stack([centre - half, centre + half], -2)
    # Corridors: walls 0 and 1 run along the heading, width apart.
    corridor = torch.rand(e, generator=g) < 0.5
    width = _uniform((e,), 1.2, 3.0, g)
    for i, s in enumerate((-0.5, 0.5)):
        off = (s * width)[:, None] * left
        seg = torch.stack([off - 2.0 * fwd, off + reach * fwd], -2)
        walls[:, i] = torch.where(corridor[:, None, None], seg, walls[:, i])

    # Humans: ahead of the robot within ±2 m of its path (inside the corridor if there is one).
    h_along = _uniform((e, k), 0.0, reach, g)
    h_across = _uniform((e, k), -2.0, 2.0, g)
    lateral = (0.5 * width - 0.35).clamp_min(0.0)[:, None]
    h_across = torch.where(corridor[:, None], h_across.clamp(-lateral, lateral), h_across)
    start = h_along[..., None] * fwd[:, None] + h_across[..., None] * left[:, None]
    h_heading = torch.where(
        corridor[:, None],  # along the corridor, either way
        heading[:, None] + torch.where(torch.rand(e, k, generator=g) < 0.5, 0.0, math.pi),
        _uniform((e, k), -math.pi, math.pi, g),
    )
    count = torch.randint(0, k + 1, (e,), generator=g)
    return {
        "heading": heading,
        "speed_factor": speed_factor,
        "walls": walls,
        "corridor": corridor,
        "corridor_width": width,
        "start": start,
        "human_heading": h_heading,
        "human_speed": _uniform((e, k), 0.3, 1.2, g),
        "human_radius": _uniform((e, k), 0.15, 0.3, g),
        "present": torch.arange(k)[None] < count[:, None],
    }


def _simulate(
    scene: dict[str, torch.Tensor],
    table: torch.Tensor,
    t: int,
    dt: float,
    acc_lim: tuple[float, float],
    initial_set: int,
    seed: int,
    g: torch.Generator,
) -> dict[str, torch.Tensor]:
    """Roll every episode forward ``t`` steps (vectorised over episodes). Returns per step
    ``[E, T, ...]``: robot ``pos``/``next_pos``, ``humans``/``next_humans``, ``velocity``
    (before acting) and ``next_velocity``, ``cmd_vel``, ``action``, ``set_in_force``."""
    e, k = scene["start"].shape[:2]
    policy = RandomSwitchPolicy(table.shape[0], e, seed=seed)
    pos, heading = torch.zeros(e, 2), scene["heading"].clone()
    vel = torch.zeros(e, 2)
    humans, h_heading = scene["start"].clone(), scene["human_heading"].clone()
    set_in_force = torch.full((e,), initial_set, dtype=torch.long)
    turn = torch.zeros(e)
    out: dict[str, list[torch.Tensor]] = {
        key: []
        for key in (
            "pos",
            "next_pos",
            "humans",
            "next_humans",
            "velocity",
            "next_velocity",
            "cmd_vel",
            "action",
            "set_in_force",
        )
    }
    acc = torch.tensor(acc_lim) * dt
    for _ in range(t):
        out["pos"].append(pos)
        out["humans"].append(humans)
        out["velocity"].append(vel)
        out["set_in_force"].append(set_in_force)
        action = policy(TensorDict({}, batch_size=[e]))["action"].clone()
        # Command: the set's top speed (scaled per episode), a wandering turn rate pulled back
        # towards the initial heading, within the set's max_vel_theta.
        turn = 0.9 * turn + 0.3 * torch.randn(e, generator=g)
        drift = torch.atan2((scene["heading"] - heading).sin(), (scene["heading"] - heading).cos())
        w_max = table[action, MAX_VEL_THETA]
        cmd = torch.stack(
            [
                table[action, MAX_VEL_X] * scene["speed_factor"],
                torch.maximum(torch.minimum(1.5 * drift + turn, w_max), -w_max),
            ],
            -1,
        )
        vel = vel + torch.maximum(torch.minimum(cmd - vel, acc), -acc)  # acceleration limits
        heading = heading + vel[:, 1] * dt
        pos = pos + vel[:, :1] * dt * torch.stack([heading.cos(), heading.sin()], -1)
        h_heading = h_heading + 0.1 * torch.randn(e, k, generator=g)
        h_dir = torch.stack([h_heading.cos(), h_heading.sin()], -1)
        humans = humans + scene["human_speed"][..., None] * dt * h_dir
        set_in_force = action
        out["cmd_vel"].append(cmd)
        out["action"].append(action)
        out["next_pos"].append(pos)
        out["next_humans"].append(humans)
        out["next_velocity"].append(vel)
    return {key: torch.stack(vals, 1) for key, vals in out.items()}


def _segment_distance(points: torch.Tensor, walls: torch.Tensor) -> torch.Tensor:
    """Distance (m) from ``points [n, ..., 2]`` to each segment ``walls [n, W, 2, 2]``:
    ``[n, ..., W]``."""
    shape = (walls.shape[0],) + (1,) * (points.dim() - 2) + walls.shape[1:2]
    a, b = walls[:, :, 0].reshape(*shape, 2), walls[:, :, 1].reshape(*shape, 2)
    ab = b - a
    ap = points[..., None, :] - a
    s = ((ap * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(1e-9)).clamp(0.0, 1.0)
    return (ap - s[..., None] * ab).norm(dim=-1)


def _surface_distance(
    pos: torch.Tensor,
    humans: torch.Tensor,
    radius: torch.Tensor,
    present: torch.Tensor,
    walls: torch.Tensor,
) -> torch.Tensor:
    """Distance ``[n]`` from the robot centre to the nearest wall or human surface (m)."""
    to_humans = ((humans - pos[:, None]).norm(dim=-1) - radius).clamp_min(0.0)
    to_humans = torch.where(present, to_humans, math.inf)
    to_walls = _segment_distance(pos[:, None], walls)[:, 0]
    return torch.minimum(to_humans.amin(-1), to_walls.amin(-1))


def _between_walls(pos: torch.Tensor, walls: torch.Tensor) -> torch.Tensor:
    """Whether ``pos [n, 2]`` lies between corridor walls 0 and 1 (on opposite sides)."""
    side = []
    for i in (0, 1):
        a, b = walls[:, i, 0], walls[:, i, 1]
        d, p = b - a, pos - a
        side.append(d[:, 0] * p[:, 1] - d[:, 1] * p[:, 0])
    return side[0] * side[1] < 0


def _obstacle_cells(
    pos: torch.Tensor,
    humans: torch.Tensor,
    radius: torch.Tensor,
    present: torch.Tensor,
    walls: torch.Tensor,
    cfg: CostmapConfig,
) -> torch.Tensor:
    """Obstacle grid ``[n, S, S]`` (row = y, column = x) of the rolling window around each
    ``pos``: cells whose centre is within half a cell diagonal of a human's rim or a wall."""
    s, res = cfg.size_cells, cfg.resolution
    origin = window_origin(pos, cfg)
    ij = (torch.arange(s, dtype=torch.float32) + 0.5) * res
    gy, gx = torch.meshgrid(ij, ij, indexing="ij")
    centres = origin[:, None, None] + torch.stack([gx, gy], -1)  # [n, S, S, 2]
    band = res * math.sqrt(0.5)
    rim = (centres[..., None, :] - humans[:, None, None]).norm(dim=-1) - radius[:, None, None]
    on_human = ((rim.abs() <= band) & present[:, None, None]).any(-1)
    on_wall = (_segment_distance(centres, walls) <= band).any(-1)
    return on_human | on_wall
