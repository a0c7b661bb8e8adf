"""The ROS-free part of the tuner node (:mod:`ptdrl.ros.node`): an OccupancyGrid as the tuner's
array, the check against the training cost-map (or resampling to it), stale input, the fallback
set, change detection and the dynamic_reconfigure values. Unit-tested without ROS.

Each :meth:`TunerLoop.tick` ends with one ``reason`` (published in the node's ``~context``):

* ``tuner``: the tuner's greedy set for the latest cost-map and odometry;
* ``fallback:stale``: no cost-map or odometry yet, or the last one is older than ``stale_after``;
* ``fallback:geometry``: the cost-map is not the training window (size, resolution within a
  relative tolerance, frame where one is required) and is not resampled;
* ``fallback:error``: the tuner refused the input (e.g. a cost-map value outside -1..100).

A fallback tick breaks the tuner's route: the next ``tuner`` tick calls ``reset()`` (new memory)
and starts again without ``cmd_vel``, since the memory of the steps before a gap describes
another situation. The set is reconfigured only when it differs from the one applied last (and
once at start); a failed reconfigure is retried at the next tick.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ptdrl.params import PARAM_NAMES

# PARAM_NAMES -> DWAPlannerROS's dynamic_reconfigure names (ROS Noetic dwa_local_planner; the
# older max_rot_vel is max_vel_theta since Melodic) and the inflation layer's.
DWA_NAMES: dict[str, str] = {
    "max_vel_x": "max_vel_x",
    "max_vel_theta": "max_vel_theta",
    "vx_samples": "vx_samples",
    "vtheta_samples": "vth_samples",
    "occdist_scale": "occdist_scale",
    "path_distance_bias": "path_distance_bias",
    "goal_distance_bias": "goal_distance_bias",
}
INFLATION_NAMES: dict[str, str] = {"inflation_radius": "inflation_radius"}
INTEGER_PARAMS = frozenset({"vx_samples", "vtheta_samples"})
# Resampling takes n x n samples per training cell (n: how many times finer the source is): a
# bound on n keeps a cost-map of absurd resolution (1e-4 m: 1.8 GB of samples) out.
MAX_RESAMPLE = 64

# The node's private ROS parameters (~name, or _name:=value): name -> (default, meaning).
PARAMS: dict[str, tuple[Any, str]] = {
    "run": ("", "trained run folder (its vae, mdnrnn, ddqn stage links)"),
    "vae": ("", "VAE checkpoint (instead of run, with mdnrnn and ddqn)"),
    "mdnrnn": ("", "MDN-RNN checkpoint"),
    "ddqn": ("", "DDQN checkpoint"),
    "ensemble": (
        "",
        "more DDQN checkpoints, comma-separated (other seeds, same world model): mean Q",
    ),
    "device": ("cpu", "torch device of the tuner"),
    "threads": (1, "torch intra-op threads (the step is small; the robot needs its cores)"),
    "costmap_topic": ("/move_base/local_costmap/costmap", "nav_msgs/OccupancyGrid in"),
    "odom_topic": ("/odom", "nav_msgs/Odometry in"),
    "cmd_vel_topic": ("/cmd_vel", "geometry_msgs/Twist in (the commands the base gets)"),
    "rate": (10.0, "Hz: the tick (the planner rate; the watchdog's with trigger costmap)"),
    "trigger": ("timer", "timer: tick at rate; costmap: one tick per cost-map"),
    "sync_timeout": (0.0, "s a costmap tick waits for its odometry and twist (0: no wait)"),
    "stale_after": (0.5, "s without cost-map or odometry before the fallback set"),
    "costmap_frame": ("", "required cost-map frame_id ('': any)"),
    "resolution_tolerance": (0.01, "relative tolerance on the cost-map resolution"),
    "resample": (False, "resample another size or resolution (max-pool) instead of falling back"),
    "fallback_set": ("", "name of the fallback set ('': the lowest max_vel_x)"),
    "dwa_server": ("/move_base/DWAPlannerROS", "dynamic_reconfigure server of the DWA ('': off)"),
    "inflation_server": (
        "/move_base/local_costmap/inflation_layer",
        "dynamic_reconfigure server of the inflation layer ('': off)",
    ),
    "dwa_names": (DWA_NAMES, "our parameter names -> the DWA server's (merged; '' drops one)"),
    "inflation_names": (INFLATION_NAMES, "our names -> the inflation layer's"),
    "reconfigure_timeout": (5.0, "s to wait for a dynamic_reconfigure server"),
}


class TunerLike(Protocol):
    """What :class:`TunerLoop` needs of :class:`ptdrl.tuner.inference.Tuner`."""

    names: tuple[str, ...]
    table: Any  # [N, 8] (columns PARAM_NAMES)

    def reset(self) -> None: ...

    def step(self, costmap: np.ndarray, velocity: Any, cmd_vel: Any = None) -> Any: ...


@dataclass(frozen=True)
class Costmap:
    """One received ``nav_msgs/OccupancyGrid``: ``data`` (``width * height`` values -1..100,
    row-major from the origin cell, rows along +y), ``resolution`` m/cell, the header's
    ``frame`` and ``stamp`` (s)."""

    data: np.ndarray | Sequence[int]
    width: int
    height: int
    resolution: float
    frame: str = ""
    stamp: float = 0.0


@dataclass(frozen=True)
class Geometry:
    """The training cost-map: ``size_cells`` square, ``resolution`` m/cell; ``frame`` the
    required ``header.frame_id`` ("" any); ``tolerance`` relative, on the resolution."""

    size_cells: int
    resolution: float
    frame: str = ""
    tolerance: float = 0.01

    def mismatch(self, costmap: Costmap) -> tuple[str, bool] | None:
        """Why ``costmap`` is not the training window (None: it is) and whether resampling can
        fix it (size and resolution can, the frame cannot)."""
        frame = costmap.frame.lstrip("/")
        same_size = costmap.width == costmap.height == self.size_cells
        same_res = abs(costmap.resolution - self.resolution) <= self.tolerance * self.resolution
        same_frame = not self.frame or frame == self.frame.lstrip("/")
        if same_size and same_res and same_frame:
            return None
        want = f"{self.size_cells} x {self.size_cells} cells at {self.resolution:g} m"
        want += f" in frame '{self.frame}'" if self.frame else ""
        got = f"{costmap.width} x {costmap.height} cells at {costmap.resolution:g} m"
        got += f" in frame '{frame}'"
        return f"the cost-map is {got}, the tuner was trained on {want}", same_frame


def grid_from_occupancy(data: np.ndarray | Sequence[int], width: int, height: int) -> np.ndarray:
    """``OccupancyGrid.data`` as ``[height, width]`` int16 (-1 unknown kept): row ``i`` is
    ``y = i`` cells from the origin, as the tuner reads it (rows bottom-up, no flip)."""
    x = np.asarray(data)
    if x.ndim != 1 or x.size != width * height:
        raise ValueError(
            f"OccupancyGrid data holds {x.size} values, info says {width} x {height} cells"
        )
    return x.astype(np.int16).reshape(height, width)


def resample_grid(grid: np.ndarray, resolution: float, geometry: Geometry) -> np.ndarray:
    """``grid [H, W]`` at ``resolution`` m -> ``[S, S]`` int16 at the training resolution, both
    centred on the window's centre (a rolling local cost-map keeps the robot there). Each
    training cell is the max over ``n x n`` samples, ``n = ceil(its size / a source cell's)``:
    a max-pool over the source cells it covers for a finer source (obstacles never vanish), the
    nearest cell for a coarser one. Cells outside the source are unknown (-1)."""
    h, w = grid.shape
    s, res = geometry.size_cells, geometry.resolution
    n = max(1, math.ceil(res / resolution - 1e-6))
    offset = ((np.arange(s * n) + 0.5) / n - s / 2) * res  # m from the centre
    rows = np.floor(offset / resolution + h / 2).astype(np.int64)
    cols = np.floor(offset / resolution + w / 2).astype(np.int64)
    in_r, in_c = (rows >= 0) & (rows < h), (cols >= 0) & (cols < w)
    samples = np.full((s * n, s * n), -1, dtype=np.int16)
    samples[np.ix_(in_r, in_c)] = grid[np.ix_(rows[in_r], cols[in_c])]
    return samples.reshape(s, n, s, n).max(axis=(1, 3))


def name_map(given: Mapping[str, Any] | None, default: Mapping[str, str]) -> dict[str, str]:
    """``default`` updated by ``given`` (our PARAM_NAMES -> the server's names); a name mapped
    to "" is not sent."""
    if given is not None and not isinstance(given, Mapping):
        raise ValueError(
            f"ROS parameter names must be a mapping {{tuner name: ROS name}}, got {given!r}"
        )
    given = dict(given or {})
    unknown = sorted(set(given) - set(PARAM_NAMES))
    if unknown:
        raise ValueError(f"parameter names {unknown} are not the tuner's {list(PARAM_NAMES)}")
    bad = {k: v for k, v in given.items() if not isinstance(v, str)}
    if bad:
        raise ValueError(f"ROS parameter names must be strings, got {bad}")
    return {k: v for k, v in {**default, **given}.items() if v}


def ros_config(params: Mapping[str, float], names: Mapping[str, str]) -> dict[str, int | float]:
    """The dynamic_reconfigure update of one server: ``{ros name: value}``; integer parameters
    as ``int``, the others as the shortest float that reads back as the stored float32 (1.59,
    not 1.590000033378601)."""
    out: dict[str, int | float] = {}
    for ours, ros in names.items():
        value = params[ours]
        out[ros] = round(float(value)) if ours in INTEGER_PARAMS else float(str(np.float32(value)))
    return out


def fallback_index(names: Sequence[str], table: Any, fallback_set: str | None = None) -> int:
    """The conservative set: ``fallback_set`` by name, or ("" / None) the set with the lowest
    ``max_vel_x`` (the first of equals)."""
    if fallback_set:
        if str(fallback_set) not in names:
            raise ValueError(
                f"fallback_set {fallback_set!r} is not a set of the checkpoint (its sets: "
                f"{list(names)})"
            )
        return list(names).index(str(fallback_set))
    if len(names) == 0:
        raise ValueError("fallback_index: the tuner has no parameter sets")
    speeds = np.asarray(table, dtype=np.float32)[:, PARAM_NAMES.index("max_vel_x")]
    return int(np.argmin(speeds))


@dataclass(frozen=True)
class Tick:
    """One decision: the set (``index``, ``name``, ``params``), why (``reason``, ``detail``),
    the tuner's ``q_values`` (None on a fallback), ``reset`` (a new route started), ``apply``
    (the targets to reconfigure: the set differs from the one they have), the inputs used and
    ``log``: ``(level, message)`` once per change of reason, else None."""

    index: int
    name: str
    params: dict[str, float]
    reason: str
    detail: str = ""
    q_values: tuple[float, ...] | None = None
    reset: bool = False
    apply: tuple[str, ...] = ()
    costmap_stamp: float | None = None
    velocity: tuple[float, float] | None = None
    cmd_vel: tuple[float, float] | None = None
    cmd_vel_source: str | None = None
    log: tuple[str, str] | None = None

    def context(self) -> dict[str, Any]:
        """The JSON-able record of the node's ``~context``."""
        return {
            "set": self.name,
            "index": self.index,
            "reason": self.reason,
            "detail": self.detail,
            "q_values": None if self.q_values is None else list(self.q_values),
            "reset": self.reset,
            "costmap_stamp": self.costmap_stamp,
            "velocity": None if self.velocity is None else list(self.velocity),
            "cmd_vel": None if self.cmd_vel is None else list(self.cmd_vel),
            "cmd_vel_source": self.cmd_vel_source,
        }


class TunerLoop:
    """The node's decisions, without ROS (see the module). ``tuner``: a
    :class:`~ptdrl.tuner.inference.Tuner` (or anything with its ``names``, ``table``,
    ``reset``, ``step``); ``fallback``: the fallback set's index; ``stale_after`` s;
    ``targets``: the reconfigured servers' labels; the topics name the inputs in messages."""

    def __init__(
        self,
        tuner: TunerLike,
        geometry: Geometry,
        fallback: int,
        stale_after: float = 0.5,
        resample: bool = False,
        targets: Sequence[str] = ("dwa", "inflation"),
        costmap_topic: str = "the cost-map topic",
        odom_topic: str = "the odometry topic",
    ) -> None:
        self.tuner, self.geometry, self.fallback = tuner, geometry, int(fallback)
        self.stale_after, self.resample, self.targets = float(stale_after), resample, tuple(targets)
        self.costmap_topic, self.odom_topic = costmap_topic, odom_topic
        self.names = tuple(tuner.names)
        self.table = np.asarray(tuner.table, dtype=np.float32)
        if not 0 <= self.fallback < len(self.names):
            raise ValueError(f"fallback index {fallback} out of range for {len(self.names)} sets")
        self.running = False  # the tuner's route goes on (the last tick was the tuner's)
        self.applied: dict[str, int] = {}  # target -> the set it has
        self._key: str | None = None  # the last tick's reason (for the log)

    def params(self, index: int) -> dict[str, float]:
        """The 8 values of set ``index`` by PARAM_NAMES (the tuner's Choice.params)."""
        return dict(zip(PARAM_NAMES, self.table[index].tolist(), strict=True))

    def stale(self, now: float, costmap_time: float | None, odom_time: float | None) -> str:
        """Why the input is stale at ``now`` (s, the clock of the receipt times), "" if not."""
        for what, topic, t in (
            ("cost-map", self.costmap_topic, costmap_time),
            ("odometry", self.odom_topic, odom_time),
        ):
            if t is None:
                return f"no {what} received yet on {topic}"
            if now - t > self.stale_after:
                return (
                    f"the last {what} on {topic} is {now - t:.2f} s old "
                    f"(stale_after {self.stale_after:g} s)"
                )
        return ""

    def tick(
        self,
        now: float,
        costmap: Costmap | None,
        costmap_time: float | None,
        velocity: tuple[float, float] | None,
        odom_time: float | None,
        cmd_vel: tuple[float, float] | None = None,
    ) -> Tick:
        """The set for ``now`` (s): ``costmap`` the latest cost-map received at
        ``costmap_time``, ``velocity`` (v m/s, ω rad/s) the latest odometry received at
        ``odom_time``, ``cmd_vel`` (v, ω) the last twist sent since the previous tick (None:
        none was, the odometry velocity stands in for it)."""
        reason, detail, grid = self._grid(now, costmap, costmap_time, odom_time)
        choice, reset, cmd, source = None, False, None, None
        if grid is not None:
            reset = not self.running
            if reset:
                self.tuner.reset()
            else:
                cmd, source = (cmd_vel, "twist") if cmd_vel is not None else (velocity, "odometry")
            try:
                choice = self.tuner.step(grid, velocity, cmd)
            except (ValueError, RuntimeError) as err:  # (a torch error too: the robot goes on)
                reason, detail = "fallback:error", f"the tuner refused the input: {err}"
        self.running = choice is not None
        if choice is None:
            index, q = self.fallback, None
            name, params = self.names[index], self.params(index)
        else:
            index, name, params = int(choice.index), choice.name, dict(choice.params)
            q = tuple(float(v) for v in choice.q_values)
        return Tick(
            index=index,
            name=name,
            params=params,
            reason=reason,
            detail=detail,
            q_values=q,
            reset=reset and choice is not None,
            apply=tuple(t for t in self.targets if self.applied.get(t) != index),
            costmap_stamp=None if costmap is None else float(costmap.stamp),
            velocity=None if velocity is None else (float(velocity[0]), float(velocity[1])),
            cmd_vel=None if cmd is None else (float(cmd[0]), float(cmd[1])),
            cmd_vel_source=source,
            log=self._log(reason, detail, name),
        )

    def mark_applied(self, target: str, index: int) -> None:
        """``target`` now has set ``index`` (its reconfigure succeeded)."""
        self.applied[target] = int(index)

    def _grid(
        self,
        now: float,
        costmap: Costmap | None,
        costmap_time: float | None,
        odom_time: float | None,
    ) -> tuple[str, str, np.ndarray | None]:
        """``(reason, detail, grid for the tuner or None)``."""
        why = self.stale(now, None if costmap is None else costmap_time, odom_time)
        if why:
            return "fallback:stale", why, None
        assert costmap is not None
        res, w, h = costmap.resolution, costmap.width, costmap.height
        if not (math.isfinite(res) and res > 0) or w < 1 or h < 1:
            return "fallback:geometry", f"the cost-map is {w} x {h} cells at {res} m", None
        if res < self.geometry.resolution / MAX_RESAMPLE:
            return (
                "fallback:geometry",
                f"the cost-map's {res:g} m cells are over {MAX_RESAMPLE}x finer than the "
                f"training's {self.geometry.resolution:g} m: not resampled",
                None,
            )
        try:
            grid = grid_from_occupancy(costmap.data, w, h)
        except ValueError as err:
            return "fallback:geometry", str(err), None
        mismatch = self.geometry.mismatch(costmap)
        if mismatch is None:
            return "tuner", "", grid
        text, fixable = mismatch
        if not (fixable and self.resample):
            return "fallback:geometry", text, None
        return "tuner", f"resampled: {text}", resample_grid(grid, costmap.resolution, self.geometry)

    def _log(self, reason: str, detail: str, name: str) -> tuple[str, str] | None:
        """A message when the reason changes (resampling counts as a reason of its own)."""
        key = "tuner:resampled" if detail.startswith("resampled") else reason
        before, self._key = self._key, key
        if key == before:
            return None
        if reason != "tuner":
            return "warn", f"{reason}: {detail}; applying the fallback set '{name}'"
        if key == "tuner:resampled":
            return "info", f"{detail}: resampling it to the training window (max-pool)"
        if before is not None:
            return "info", "the input is valid again: the tuner starts a new route (reset)"
        return None
