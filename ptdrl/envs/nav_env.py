"""NavEnv: the batched TorchRL environment of PTDRL. The action picks a parameter set (or sets the
parameters themselves).

One ``step`` for all ``B`` envs (tensors only, ``../shared/DESIGN.md``):

1. the action (an index into the parameter sets) picks each env's set; an env built with
   ``param_ranges`` takes the 8 parameters themselves instead (continuous, APPLR-style);
2. the DWA scores its trajectories on the current cost-map and outputs ``cmd_vel``, which the
   safety layer (``conf/safety/``, off by default) slows down or stops where the lidar sees
   something in its zones along the commanded arc (:mod:`ptdrl.envs.navstack.safety`);
3. the robot (acceleration limits) and the social-force crowd advance by ``dt``;
4. the lidar scans; the cost-map is rebuilt with the chosen set's inflation radius; collisions,
   goal arrival and time-outs are detected;
5. the reward and the step's ground-truth context are computed.

``_step`` runs these five phases as named methods. A step plans with the action's DWA weights on
the cost-map built at the end of the previous step, i.e. inflated with the previous action's
radius; the chosen radius shapes the cost-map rebuilt after the world step, for the next step
(see :meth:`NavEnv._plan_local`).

Reward per step (``conf/reward/``): the paper's ``r = |v| * (-w if min_dist < d else 1) - v_max``
(:func:`ptdrl.envs.reward.step_reward`), plus a collision penalty (default
``-v_max (1 + w) / (1 - gamma)``) on a crash and ``success_reward`` on arrival. The
``step_reward`` observation holds the paper's per-step part alone.

The ``costmap`` observation is ROS's ``OccupancyGrid`` unit: uint8 0-100 (unknown as 0), as a
robot publishes it; the VAE's input conversion (``ptdrl.modules.vae.costmap_to_unit``) is the one
place that scales it to [0, 1].
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ptdrl.config import require
from ptdrl.envs import runtime_state
from ptdrl.envs.contexts import CONTEXTS, ContextConfig, ground_truth_contexts
from ptdrl.envs.lookup import select_rows
from ptdrl.envs.navstack.costmap import (
    CostmapConfig,
    LocalCostmap,
    build_costmap,
    to_occupancy_grid_uint8,
)
from ptdrl.envs.navstack.dwa import DWAConfig, DWAPlanner, DWAResult, reachable_from
from ptdrl.envs.navstack.global_planner import (
    GlobalPlan,
    local_goal,
    merge_plans,
    path_in_window,
    plan_paths,
    update_progress,
)
from ptdrl.envs.navstack.safety import ZONE_STOP, SafetyConfig, limit_speed
from ptdrl.envs.processes import check_process
from ptdrl.envs.reward import RewardConfig, step_reward
from ptdrl.envs.world.maps import MapError
from ptdrl.envs.world.world import COLLISION_KINDS, World
from ptdrl.params import (
    INFLATION_RADIUS,
    MAX_VEL_X,
    PARAM_NAMES,
    ParameterSetError,
    ParameterSets,
    ParamRanges,
)

log = logging.getLogger(__name__)


class _EpisodeEnds(NamedTuple):
    """How each env's step ended, all ``[B]`` bool."""

    collision: torch.Tensor
    success: torch.Tensor  # reached its last goal
    terminated: torch.Tensor  # collision | success
    truncated: torch.Tensor  # time-out (and not terminated)


@dataclass(frozen=True)
class EpisodeConfig:
    """Task parameters; defaults in ``conf/env/``."""

    dt: float  # s per control step (10 Hz)
    max_steps: int  # time-out (truncation); with fixed routes (map.routes) the route's limit
    goal_tolerance: float  # m, arrival distance to the final goal (fixed routes: the route's)
    goals_per_episode: int  # goals visited in a row before the episode ends
    initial_set: (
        int  # parameter set in force at reset (its inflation radius shapes the 1st cost-map)
    )
    observation_size: int  # cost-map observation is zero-padded to this many cells per side
    progress_horizon: int  # path points searched ahead for the robot's progress
    # m/s: a sampled route's time-out is at least its global plan's length over this speed
    # (routes longer than max_steps allows, in large buildings); None: max_steps for every route
    route_speed: float | None

    def __post_init__(self) -> None:
        speed = self.route_speed
        checks = {
            "dt": (self.dt > 0, "> 0 s"),
            "max_steps": (self.max_steps >= 1, ">= 1"),
            "goal_tolerance": (self.goal_tolerance > 0, "> 0 m"),
            "goals_per_episode": (self.goals_per_episode >= 1, ">= 1"),
            "initial_set": (self.initial_set >= 0, "a set index >= 0"),
            "observation_size": (self.observation_size >= 1, ">= 1 cells"),
            "progress_horizon": (self.progress_horizon >= 1, ">= 1 path points"),
            "route_speed": (speed is None or speed > 0, "null or > 0 m/s"),
        }
        require("env.episode", self, checks)
        if speed is not None and self.goals_per_episode != 1:
            raise ValueError(
                "env.episode.route_speed needs goals_per_episode 1 (the time-out is set from the"
                f" route at the reset), got goals_per_episode {self.goals_per_episode}"
            )


def check_sets_translate(param_sets: ParameterSets, dwa: DWAConfig) -> None:
    """A ``ParameterSetError`` for a set whose ``max_vel_x`` is below ``dwa.min_vel_trans``:
    the DWA drops every sample that translates less than that and does not turn, so with such a
    set the robot never drives forward."""
    slow = param_sets.table[:, MAX_VEL_X] < dwa.min_vel_trans
    if bool(slow.any()):
        k = int(slow.nonzero()[0])
        raise ParameterSetError(
            f"{param_sets.source}: set '{param_sets.names[k]}': max_vel_x "
            f"{float(param_sets.table[k, MAX_VEL_X]):g} m/s is below dwa.min_vel_trans "
            f"{dwa.min_vel_trans:g} m/s: the DWA would never drive forward with it"
        )


class NavEnv(EnvBase):
    """Batched navigation among people; the action is the parameter-set index of each env."""

    batch_locked = True
    # What changes as the envs step (ptdrl.envs.runtime_state: a checkpoint's copy continues the
    # episodes in flight bit for bit). ``last_dwa`` is left out: only the renderer reads it.
    RUNTIME_STATE = (
        "step_count",
        "goals_done",
        "param_set",
        "params",
        "fail_streak",
        "planner_failures",
        "cmd",
        "safety_zone",
        "route_length",
        "plan",
        "costmap",
    )
    RUNTIME_CHILDREN = ("world",)

    def __init__(
        self,
        world: World,
        param_sets: ParameterSets,
        costmap: CostmapConfig,
        dwa: DWAConfig,
        episode: EpisodeConfig,
        reward: RewardConfig,
        contexts: ContextConfig,
        safety: SafetyConfig,
        param_ranges: ParamRanges | None = None,
        pool: Sequence[World] = (),
        rotate_every: int = 0,
        pool_total: int = 0,
    ) -> None:
        """``param_ranges``: the action is continuous parameters ``[B, 8]`` inside these ranges
        (an APPLR-style tuner) instead of set indices; ``param_sets`` then still give the
        parameters in force at a reset (``env.initial_set``'s) and ``v_max`` of the reward, so
        that its episodes stay paired with those of the set-choosing methods.

        ``pool``: more worlds (other maps, built like ``world``) to drive in turn, ``world``
        first (``map.pool``): every ``rotate_every`` steps of the batch, every episode in flight
        is truncated, and at the reset of all envs that follows they move on to the next world
        (:meth:`_rotate`). ``pool_total``: the size of the whole pool where ``world`` and
        ``pool`` are only its first maps (those the run drives): moving past them is an error,
        never a silent return to the first."""
        check_process("NavEnv")
        b = world.batch_size
        super().__init__(device=world.device, batch_size=torch.Size([b]))
        self.world = world
        self.param_sets = param_sets.to(world.device)
        self.param_ranges = None if param_ranges is None else param_ranges.to(world.device)
        self.costmap_cfg, self.episode_cfg, self.reward_cfg, self.context_cfg = (
            costmap,
            episode,
            reward,
            contexts,
        )
        self._init_pool(world, pool, rotate_every)
        self.pool_total = max(int(pool_total), len(self.worlds))
        self.planner = DWAPlanner(dwa, compile=world.compile)
        self.safety_cfg = safety
        if not 0 <= episode.initial_set < len(param_sets):
            raise ValueError(
                f"env.initial_set {episode.initial_set} is not a set index (0..{len(param_sets) - 1})"
            )
        if episode.observation_size < costmap.size_cells:
            raise ValueError("env.observation_size must be at least costmap.size_cells")
        check_sets_translate(self.param_sets, dwa)
        self._episode_limits(world, episode)
        self.v_max = reward.resolve_v_max(self.param_sets.table[:, MAX_VEL_X])
        self.collision_penalty = reward.resolve_collision_penalty(self.v_max)
        self._make_specs()
        dev = world.device
        self.step_count = torch.zeros(b, dtype=torch.long, device=dev)
        self.goals_done = torch.zeros(b, dtype=torch.long, device=dev)
        self.param_set = torch.full((b,), episode.initial_set, dtype=torch.long, device=dev)
        self.params = self.param_sets.table[self.param_set]  # [B, 8]: the values in force
        self.fail_streak = torch.zeros(b, dtype=torch.long, device=dev)
        self.planner_failures = torch.zeros(b, dtype=torch.long, device=dev)
        self.cmd = torch.zeros(b, 2, device=dev)
        self.safety_zone = torch.zeros(b, dtype=torch.long, device=dev)
        self.route_length = torch.ones(b, device=dev)
        self.plan: GlobalPlan = plan_paths(world.fields, world.goal, world.robot.pos)
        self.last_dwa: DWAResult | None = None
        self.skipped: torch.Tensor | None = None  # [B] bool: see skip_envs
        self._rebuild_costmap()

    def _init_pool(self, world: World, pool: Sequence[World], rotate_every: int) -> None:
        """The worlds driven in turn (``worlds``: ``world`` first) and the rotation's state.
        With a pool, the runtime state also holds every world's and the rotation's counters."""
        self.worlds = [world, *pool]
        if pool and rotate_every < 1:
            raise ValueError(f"map.pool.every must be >= 1 batch step, got {rotate_every}")
        for other in pool:
            if other.batch_size != world.batch_size or other.device != world.device:
                raise ValueError("the worlds of a pool need the same batch size and device")
        self.rotate_every = int(rotate_every) if pool else 0
        self.world_index = 0  # which of ``worlds`` is driven
        self.batch_steps = 0  # steps of the batch since the start (the rotation's clock)
        self.rotation_due = False  # every episode was truncated: the next full reset rotates
        if pool:
            self.RUNTIME_STATE = (
                *type(self).RUNTIME_STATE,
                "world_index",
                "batch_steps",
                "rotation_due",
            )
            self.RUNTIME_CHILDREN = tuple(f"pool_world_{i}" for i in range(len(self.worlds)))
            for i, w in enumerate(self.worlds):
                setattr(self, f"pool_world_{i}", w)

    def _rotate(self) -> None:
        """Drive the next world of the pool (all envs are being reset)."""
        if self.world_index + 1 == len(self.worlds) < self.pool_total:
            raise RuntimeError(
                f"map pool: this env holds the first {len(self.worlds)} of the pool's "
                f"{self.pool_total} maps (those its run was to drive) and cannot move on to "
                f"map {len(self.worlds) + 1}: build it with more (load_map_pool max_maps)"
            )
        self.world_index = (self.world_index + 1) % len(self.worlds)
        self.world = self.worlds[self.world_index]
        log.info(
            "map pool: batch step %d, map %d/%d (%s)",
            self.batch_steps,
            self.world_index + 1,
            len(self.worlds),
            self.world.map.name,
        )
        self._episode_limits(self.world, self.episode_cfg)
        self.rotation_due = False

    def _episode_limits(self, world: World, episode: EpisodeConfig) -> None:
        """Each env's arrival distance and time-out: ``env.episode``'s ``goal_tolerance`` (m) and
        ``max_steps`` for sampled routes; with fixed routes (``map.routes``) the route's own,
        ``goal_tolerance [B]`` m and ``max_steps [B]`` = ``ceil(time_limit_s / dt)`` steps, the
        arrival measured to the route's goal itself."""
        routes = world.routes
        if routes is None:
            self.goal_tolerance: torch.Tensor | float = episode.goal_tolerance
            self.max_steps: torch.Tensor | int = episode.max_steps
            return
        if episode.goals_per_episode != 1:
            raise ValueError(
                f"env.episode.goals_per_episode must be 1 with fixed routes ({routes.source}, "
                f"map.routes), got {episode.goals_per_episode}"
            )
        short = routes.time_limit_s < episode.dt
        if bool(short.any()):
            k = int(short.nonzero()[0])
            raise MapError(
                f"{routes.source}: route {k}: time_limit_s {float(routes.time_limit_s[k]):g} s is "
                f"shorter than one control step (env.episode.dt {episode.dt} s)"
            )
        which = world.route_index
        self.goal_tolerance = routes.goal_tolerance[which]
        steps = (routes.time_limit_s.double() / episode.dt - 1e-9).ceil().long()
        self.max_steps = steps.clamp_min(1)[which]

    def _time_outs(self) -> torch.Tensor | int:
        """The time-out in steps, per env ``[B]`` or one for all: :attr:`episode_max_steps`."""
        speed = self.episode_cfg.route_speed
        if speed is None or self.world.routes is not None:
            return self.max_steps
        # the length (m) of the episode's global plan, made at the reset, over route_speed
        steps = (self.plan.path_length.double() / (speed * self.episode_cfg.dt) - 1e-9).ceil()
        return steps.long().clamp_min(self.episode_cfg.max_steps)

    @property
    def episode_max_steps(self) -> torch.Tensor:
        """Each env's time-out in steps ``[B]`` (int64): ``env.episode.max_steps``; with
        ``env.episode.route_speed`` at least ``ceil(plan length / (route_speed dt))`` for the
        global plan of the current episode; with fixed routes, the route's time limit over
        ``dt``."""
        b = self.batch_size[0]
        return torch.as_tensor(self._time_outs(), device=self.device).expand(b).clone()

    # --- specs -----------------------------------------------------------------------------------

    def _make_specs(self) -> None:
        b, dev = self.batch_size[0], self.device
        size = self.episode_cfg.observation_size
        beams = self.world.lidar_cfg.num_beams

        def scalar(low: float | None = None, high: float | None = None) -> Bounded | Unbounded:
            if low is None:
                return Unbounded(shape=(b, 1), device=dev)
            return Bounded(low=low, high=high, shape=(b, 1), device=dev)

        self.observation_spec = Composite(
            costmap=Bounded(  # ROS OccupancyGrid values, unknown as 0
                0, 100, shape=(b, 1, size, size), dtype=torch.uint8, device=dev
            ),
            scan=Bounded(0.0, self.world.lidar_cfg.max_range, shape=(b, beams), device=dev),
            velocity=Unbounded(shape=(b, 2), device=dev),
            cmd_vel=Unbounded(shape=(b, 2), device=dev),
            inflation_radius=scalar(),
            min_dist=scalar(0.0, self.world.lidar_cfg.max_range),
            human_gap=scalar(0.0, self.world.lidar_cfg.max_range),  # privileged (oracle state)
            distance_to_goal=scalar(),
            progress=scalar(),
            context=Categorical(len(CONTEXTS), shape=(b,), dtype=torch.long, device=dev),
            param_set=self._param_set_spec(),
            params=Unbounded(shape=(b, len(PARAM_NAMES)), device=dev),  # the values in force
            safety_zone=Categorical(  # the safety layer's zone: 0 free, 1 slow-down, 2 stop
                ZONE_STOP + 1, shape=(b,), dtype=torch.long, device=dev
            ),
            step_reward=scalar(),
            collision=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            collision_kind=Categorical(  # who moved at the contact: world.COLLISION_KINDS
                len(COLLISION_KINDS), shape=(b,), dtype=torch.long, device=dev
            ),
            success=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            planner_failed=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            episode_step=Unbounded(shape=(b, 1), dtype=torch.long, device=dev),
            shape=(b,),
            device=dev,
        )
        if self.param_ranges is None:
            self.action_spec = Categorical(
                len(self.param_sets), shape=(b,), dtype=torch.long, device=dev
            )
        else:
            r = self.param_ranges
            self.action_spec = Bounded(
                r.low.expand(b, -1), r.high.expand(b, -1), shape=(b, len(PARAM_NAMES)), device=dev
            )
        self.reward_spec = Unbounded(shape=(b, 1), device=dev)
        self.done_spec = Composite(
            done=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            terminated=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            truncated=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            shape=(b,),
            device=dev,
        )

    def _param_set_spec(self) -> Categorical | Bounded:
        """``param_set``: the index of the set in force; with continuous parameters the set
        whose values the last action gave exactly, -1 for none (the reset's set until then)."""
        b, n, dev = self.batch_size[0], len(self.param_sets), self.device
        if self.param_ranges is None:
            return Categorical(n, shape=(b,), dtype=torch.long, device=dev)
        return Bounded(-1, n - 1, shape=(b,), dtype=torch.long, device=dev)

    # --- TorchRL hooks ---------------------------------------------------------------------------

    def runtime_state(self) -> dict:
        """A copy of everything that changes as the envs step (the world's random generator
        included): :meth:`load_runtime_state` of an env built from the same config continues
        from it bit for bit. Plain tensors and dicts (``torch.save``-able)."""
        return runtime_state.capture(self)

    def load_runtime_state(self, state: dict) -> None:
        """Continue from :meth:`runtime_state`'s copy (``RuntimeStateError`` names the attribute
        that does not fit)."""
        runtime_state.restore(self, state)
        if len(self.worlds) > 1:
            self.world = self.worlds[self.world_index]
            self._episode_limits(self.world, self.episode_cfg)
        self.last_dwa = None

    def _set_seed(self, seed: int | None) -> None:
        for i, world in enumerate(self.worlds):  # (pool world i: seed + i, as it was built)
            world.seed((0 if seed is None else int(seed)) + i)

    def skip_envs(self, mask: torch.Tensor | None) -> None:
        """Leave the envs in ``mask [B]`` (bool; None: none) out of the local planner and the
        cost-map of the steps that follow, each until it is reset: their robots get a
        zero command and their cost-maps stay as they are. For an evaluation, whose finished
        episodes nobody reads: every other env steps exactly as it would have (no env's planner,
        cost-map or world depends on another env's, and the random draws keep their shapes),
        at about the cost of the envs still running."""
        if mask is not None:
            mask = mask.reshape(self.batch_size[0]).to(self.device, torch.bool)
            if not bool(mask.any()):
                mask = None
        self.skipped = mask

    def _stepping_rows(self) -> torch.Tensor | None:
        """The indices of the envs :meth:`skip_envs` keeps (None: all of them)."""
        return None if self.skipped is None else (~self.skipped).nonzero().squeeze(1)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b, dev = self.batch_size[0], self.device
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = (
            torch.ones(b, dtype=torch.bool, device=dev) if mask is None else mask.reshape(b).to(dev)
        )
        if self.rotation_due and bool(mask.all()):
            self._rotate()
        if self.skipped is not None:  # (a reset env steps again)
            self.skip_envs(self.skipped & ~mask)
        if bool(mask.any()):
            self.world.reset(mask)
            self._replan(mask)
            for counter in (
                self.step_count,
                self.goals_done,
                self.fail_streak,
                self.planner_failures,
            ):
                counter[mask] = 0
            self.param_set[mask] = self.episode_cfg.initial_set
            self.params[mask] = self.param_sets.table[self.episode_cfg.initial_set]
            self.cmd[mask] = 0.0
            self.safety_zone[mask] = 0
            self._rebuild_costmap(mask)
        zeros = torch.zeros(b, 1, dtype=torch.bool, device=dev)
        return self._observation(
            step_reward=torch.zeros(b, 1, device=dev),
            collision=zeros,
            success=zeros,
            planner_failed=zeros,
        ).update({"done": zeros.clone(), "terminated": zeros.clone(), "truncated": zeros.clone()})

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """One control step of every env: the five phases of the module docstring."""
        params = self._choose_sets(tensordict.get("action"))  # 1. [B, 8]
        dwa = self._plan_local(params)  # 2. cmd_vel, on the cost-map of the previous step
        self._limit_speed()  # 2. the safety layer on cmd_vel
        self._advance_world()  # 3. robot and crowd, dt
        self._sense(params[:, INFLATION_RADIUS])  # 4. new scan -> cost-map with a_t's radius
        ends = self._episode_ends()  # 4. collision, arrival, time-out
        per_step, reward = self._reward(ends)  # 5. (the context is part of the observation)
        out = self._observation(
            step_reward=per_step[:, None],
            collision=ends.collision[:, None],
            success=ends.success[:, None],
            planner_failed=(~dwa.valid)[:, None],
        )
        out.update(
            {
                "reward": reward[:, None],
                "done": (ends.terminated | ends.truncated)[:, None],
                "terminated": ends.terminated[:, None],
                "truncated": ends.truncated[:, None],
            }
        )
        return out

    # --- the phases of a step --------------------------------------------------------------------

    def _choose_sets(self, action: torch.Tensor) -> torch.Tensor:
        """1. ``action`` -> the parameters in force ``[B, 8]`` (``params``): set indices ``[B]``
        pick rows of the sets (``param_set``); with ``param_ranges``, the action is the values
        ``[B, 8]`` themselves (checked and the sample counts rounded, ParamRanges.apply)."""
        if self.param_ranges is not None:
            self.params = self.param_ranges.apply(action.reshape(self.batch_size[0], -1))
            self.param_set = self._matching_set(self.params)
            return self.params
        action = action.reshape(-1)
        n = len(self.param_sets)
        if action.dtype.is_floating_point or action.dtype == torch.bool:
            raise ValueError(f"NavEnv action must hold set indices (integers), got {action.dtype}")
        outside = (action < 0) | (action >= n)
        if bool(outside.any()):
            raise ValueError(
                f"NavEnv action {action[outside].tolist()} is not a set index (0..{n - 1})"
            )
        action = action.long()
        self.param_set = action.clone()
        self.params = self.param_sets.table[action]
        return self.params

    def _matching_set(self, params: torch.Tensor) -> torch.Tensor:
        """Per env ``[B]``, the index of the set whose values ``params [B, 8]`` are (-1: none)."""
        same = (params[:, None] == self.param_sets.table[None]).all(-1)  # [B, N]
        first = same.long().argmax(1)
        return torch.where(same.any(1), first, -1)

    def _plan_local(self, params: torch.Tensor) -> DWAResult:
        """2. The DWA, with the chosen sets ``params [B, 8]`` (weights, velocity limits, sample
        counts), scores its rollouts on ``self.costmap`` and sets ``cmd`` (v, ω).

        Inflation lag: ``self.costmap`` was built at the end of the previous step (or at reset)
        with the inflation radius of the set in force then, a_{t-1}'s (``initial_set``'s on an
        episode's first step). So step t plans with a_t's DWA parameters on a cost-map inflated
        with a_{t-1}'s radius; a_t's radius shapes the cost-map that :meth:`_sense` rebuilds
        after the world step, which step t+1 plans on. This is what move_base does: a new
        ``inflation_radius`` (dynamic_reconfigure) takes effect when the inflation layer next
        updates the cost-map, while the DWA's new parameters apply to the next velocity command.
        ``tests/test_nav_env.py::test_dwa_plans_on_the_costmap_inflated_with_the_previous_radius``
        shows it."""
        r, rows = self.world.robot, self._stepping_rows()
        plan, cmap, fail_streak = self.plan, self.costmap, self.fail_streak
        pos, heading, v, w = r.pos, r.heading, r.v, r.w
        if rows is not None:  # (skip_envs: the others only)
            plan, cmap = select_rows(plan, rows), select_rows(cmap, rows)
            pos, heading, v, w, params, fail_streak = (
                x.index_select(0, rows) for x in (pos, heading, v, w, params, fail_streak)
            )
        idx = torch.arange(plan.points.shape[1], device=self.device)[None]
        path_valid = (idx >= plan.progress[:, None]) & (idx < plan.lengths[:, None])
        path_xy = path_in_window(plan, cmap)  # for the local goal and the DWA
        mode, reach = self.planner.cfg.local_goal, None
        if mode == "reachable":
            cc, rounds = self.costmap_cfg, self.planner.cfg.wavefront_rounds
            radius = math.ceil((cc.inscribed_radius + cc.footprint_padding) / cc.resolution)

            def reach(mask: torch.Tensor) -> torch.Tensor:
                return reachable_from(cmap, pos, radius, rounds, mask)

        goal = local_goal(plan, cmap, path_xy=path_xy, free=mode != "path", reachable=reach)
        result = self.planner.plan(
            cmap, pos, heading, v, w, plan.points, path_valid, goal, params, fail_streak, path_xy
        )
        if rows is not None:
            result = self._all_rows(result, rows)
        self.last_dwa = result
        self.fail_streak = result.fail_streak
        self.planner_failures += (~result.valid).long()
        self.cmd = torch.stack([result.cmd_v, result.cmd_w], -1)
        return result

    def _all_rows(self, result: DWAResult, rows: torch.Tensor) -> DWAResult:
        """``result`` of the envs ``rows`` spread over the batch; a skipped env gets a zero
        command, a valid plan (no planner failure counted) of cost inf and no samples, and keeps
        its failure streak."""
        r, b = self.world.robot, self.batch_size[0]

        def spread(x: torch.Tensor, fill: torch.Tensor) -> torch.Tensor:
            return fill.index_copy(0, rows, x)  # (a new tensor: fill is left as it is)

        times = result.times.new_full((b, result.times.shape[1]), self.planner.cfg.sim_time)
        return DWAResult(
            cmd_v=spread(result.cmd_v, torch.zeros_like(r.v)),
            cmd_w=spread(result.cmd_w, torch.zeros_like(r.w)),
            valid=spread(result.valid, torch.ones_like(self.fail_streak, dtype=torch.bool)),
            cost=spread(result.cost, torch.full_like(r.v, torch.inf)),
            num_samples=spread(result.num_samples, torch.zeros_like(self.fail_streak)),
            fail_streak=spread(result.fail_streak, self.fail_streak),
            pos=r.pos,
            heading=r.heading,
            times=spread(result.times, times),
        )

    def _limit_speed(self) -> None:
        """2. The safety layer: ``cmd`` slowed down or stopped where the current scan has a point
        in a zone along the commanded arc (nothing to do when ``safety.enabled`` is false: the
        zone stays free)."""
        if not self.safety_cfg.enabled:
            return
        w = self.world
        ignored = None
        if self.safety_cfg.ignore_static_map:
            bearing = w.robot.heading[:, None] + w.beam_angles  # [B, N], world frame
            reach = w.ranges.clamp_max(w.lidar_cfg.max_range)
            hits = w.robot.pos[:, None] + reach[..., None] * torch.stack(
                [bearing.cos(), bearing.sin()], -1
            )
            ignored = w.map.distance(hits)[0] < self.safety_cfg.static_tolerance
        v, om, zone = limit_speed(
            self.safety_cfg,
            self.cmd[:, 0],
            self.cmd[:, 1],
            w.ranges,
            w.beam_angles,
            w.lidar_cfg.max_range,
            w.robot_cfg.radius,
            ignored,
        )
        self.cmd = torch.stack([v, om], -1)
        self.safety_zone = zone.long()

    def _advance_world(self) -> None:
        """3. Robot (acceleration limits) and crowd advance by ``dt`` under ``cmd``."""
        self.world.step(self.cmd[:, 0], self.cmd[:, 1], self.episode_cfg.dt)
        self.step_count += 1

    def _sense(self, inflation_radius: torch.Tensor) -> None:
        """4. The stack reads the new pose and scan: progress along the global path, and the
        rolling cost-map rebuilt with the chosen sets' ``inflation_radius [B]`` (m), which the
        next step plans on (see :meth:`_plan_local`)."""
        pos = self.world.robot.pos
        self.plan.progress = update_progress(self.plan, pos, self.episode_cfg.progress_horizon)
        self._rebuild_costmap(None if self.skipped is None else ~self.skipped, inflation_radius)

    def _episode_ends(self) -> _EpisodeEnds:
        """4. Collisions, goal arrivals and time-outs. An env that reaches a goal with more to
        visit gets its next goal and global plan; one that reaches its last goal succeeds."""
        world, cfg = self.world, self.episode_cfg
        collision = world.collided.clone()
        goal = self.plan.goal if world.routes is None else world.goal_xy
        to_goal = (world.robot.pos - goal).norm(dim=-1)
        at_goal = (to_goal <= self.goal_tolerance) & ~collision
        self.goals_done += at_goal.long()
        more = at_goal & (self.goals_done < cfg.goals_per_episode)
        if self.skipped is not None:  # (an env left out by skip_envs has ended its episode)
            more &= ~self.skipped
        if cfg.goals_per_episode > 1:  # (every step: see World.new_goals)
            world.new_goals(more)
        if bool(more.any()):
            self._replan(more)
        success = at_goal & ~more
        terminated = collision | success
        timed_out = self.step_count >= self._time_outs()
        if self.rotate_every:  # the pool moves on: every episode in flight ends here
            self.batch_steps += 1
            if self.batch_steps % self.rotate_every == 0:
                self.rotation_due = True
                timed_out = torch.ones_like(timed_out)
        truncated = timed_out & ~terminated
        return _EpisodeEnds(collision, success, terminated, truncated)

    def _reward(self, ends: _EpisodeEnds) -> tuple[torch.Tensor, torch.Tensor]:
        """5. The paper's per-step reward ``[B]`` (:func:`ptdrl.envs.reward.step_reward` of the
        speed and the smallest lidar range) and the step's reward ``[B]``: that, minus the
        collision penalty on a crash, plus ``success_reward`` on the last arrival."""
        rcfg, w = self.reward_cfg, self.world
        per_step = step_reward(w.robot.v.abs(), w.ranges.amin(1), rcfg.w, rcfg.d, self.v_max)
        reward = (
            per_step
            - self.collision_penalty * ends.collision.float()
            + rcfg.success_reward * ends.success.float()
        )
        return per_step, reward

    # --- helpers ---------------------------------------------------------------------------------

    def _replan(self, mask: torch.Tensor) -> None:
        """New global plans for the envs in ``mask`` (after a reset or a new goal)."""
        w = self.world
        new = plan_paths(w.fields, w.goal[mask], w.robot.pos[mask])
        self.plan = merge_plans(self.plan, new, mask)
        self.route_length[mask] = w.distance_to_goal()[mask].clamp_min(1e-6)

    def _rebuild_costmap(
        self, mask: torch.Tensor | None = None, radius: torch.Tensor | None = None
    ) -> None:
        """Cost-map from the current scan with the inflation radius of the set in force
        (``radius [B]``, m; by default ``params``'), for the envs in ``mask [B]`` (None: all)."""
        w = self.world
        if radius is None:
            radius = self.params[:, INFLATION_RADIUS]
        if not hasattr(self, "costmap"):
            mask = None
        envs = slice(None) if mask is None else mask.nonzero().squeeze(1)
        cmap = build_costmap(
            w.robot.pos[envs],
            w.robot.heading[envs],
            w.ranges[envs],
            w.beam_angles,
            w.lidar_cfg.max_range,
            radius[envs],
            self.costmap_cfg,
        )
        if mask is None:
            self.costmap = cmap
            return
        for name in ("costs", "origin", "yaw", "center", "distance_sq"):
            getattr(self.costmap, name)[envs] = getattr(cmap, name)

    def ground_truth_contexts(self, human_gap: torch.Tensor | None = None) -> torch.Tensor:
        """Context index ``[B]`` of every env's current state (``ptdrl.envs.contexts``);
        ``human_gap [B]``: ``world.nearest_human_distance()`` if the caller has it."""
        w = self.world
        # The scan's side rays serve the corridor test when they reach its threshold.
        sides = (
            w.side_clearance if w.lidar_cfg.max_range >= self.context_cfg.corridor_width else None
        )
        return ground_truth_contexts(
            self.context_cfg,
            w.map,
            w.robot.pos,
            w.robot.heading,
            w.nearest_human_distance() if human_gap is None else human_gap,
            self.plan,
            sides,
        )

    def _observation(self, **extra: torch.Tensor) -> TensorDict:
        """The observation of every env now; ``costmap [B, 1, size, size]`` uint8 is ROS's
        OccupancyGrid (0-100, unknown as 0), zero-padded to ``observation_size``."""
        w, b = self.world, self.batch_size[0]
        size, s = self.episode_cfg.observation_size, self.costmap_cfg.size_cells
        grid = to_occupancy_grid_uint8(self.costmap.costs)
        lo = (size - s) // 2
        if size > s:
            grid = torch.nn.functional.pad(grid, (lo, size - s - lo, lo, size - s - lo))
        costmap = grid[:, None]
        remaining = w.distance_to_goal()
        gap = w.nearest_human_distance()  # (once per step: the context and human_gap read it)
        context = self.ground_truth_contexts(gap)
        obs = {
            "costmap": costmap,
            "scan": w.ranges.clone(),
            "velocity": torch.stack([w.robot.v, w.robot.w], -1),
            "cmd_vel": self.cmd.clone(),
            "inflation_radius": self.params[:, INFLATION_RADIUS][:, None],
            "min_dist": w.ranges.amin(1, keepdim=True),
            # the gap (m) to the nearest person's body, capped at the lidar's range (also with
            # nobody there): ground truth the robot cannot sense, for the oracle state only
            "human_gap": gap.clamp(0.0, w.lidar_cfg.max_range)[:, None],
            "distance_to_goal": remaining[:, None],
            "progress": (1 - remaining / self.route_length).clamp(max=1.0)[:, None],
            "context": context,
            "param_set": self.param_set.clone(),
            "params": self.params.clone(),
            "safety_zone": self.safety_zone.clone(),
            "collision_kind": w.collision_kind.long(),
            "episode_step": self.step_count[:, None].clone(),
            **extra,
        }
        return TensorDict(obs, batch_size=[b], device=self.device)

    @property
    def local_costmap(self) -> LocalCostmap:
        """The rolling cost-map the DWA will plan on next."""
        return self.costmap
