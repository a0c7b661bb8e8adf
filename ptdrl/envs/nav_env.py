"""NavEnv: the batched TorchRL environment of PTDRL. The action picks a parameter set.

One ``step`` for all ``B`` envs (tensors only, ``../shared/DESIGN.md``):

1. the action (an index into the parameter sets) picks each env's set;
2. the DWA scores its trajectories on the current cost-map and outputs ``cmd_vel``;
3. the robot (acceleration limits) and the social-force crowd advance by ``dt``;
4. the lidar scans; the cost-map is rebuilt with the chosen set's inflation radius; collisions,
   goal arrival and time-outs are detected;
5. the reward and the step's ground-truth context are computed.

Reward per step (``conf/reward/``): ``r = |v| * (-w if min_dist < d else 1) - v_max``, plus a
collision penalty (default ``-v_max (1 + w) / (1 - gamma)``) on a crash and ``success_reward`` on
arrival. ``step_reward`` holds the paper's per-step part alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ptdrl.envs.contexts import CONTEXTS, ContextConfig, ground_truth_contexts
from ptdrl.envs.navstack.costmap import (
    CostmapConfig,
    LocalCostmap,
    build_costmap,
    to_unit_occupancy,
)
from ptdrl.envs.navstack.dwa import DWAConfig, DWAPlanner, DWAResult
from ptdrl.envs.navstack.global_planner import (
    GlobalPlan,
    local_goal,
    merge_plans,
    path_in_window,
    plan_paths,
    update_progress,
)
from ptdrl.envs.world.world import World
from ptdrl.params import INFLATION_RADIUS, MAX_VEL_X, ParameterSets


@dataclass(frozen=True)
class EpisodeConfig:
    """Task parameters; defaults in ``conf/env/``."""

    dt: float  # s per control step (10 Hz)
    max_steps: int  # time-out (truncation)
    goal_tolerance: float  # m, arrival distance to the final goal
    goals_per_episode: int  # goals visited in a row before the episode ends
    initial_set: (
        int  # parameter set in force at reset (its inflation radius shapes the 1st cost-map)
    )
    observation_size: int  # cost-map observation is zero-padded to this many cells per side
    progress_horizon: int  # path points searched ahead for the robot's progress


@dataclass(frozen=True)
class RewardConfig:
    """Reward parameters; defaults in ``conf/reward/``. ``None`` means derived (see module)."""

    w: float
    d: float  # m
    v_max: float | None  # m/s; None: the largest max_vel_x among the sets
    collision_penalty: float | None  # None: v_max (1 + w) / (1 - gamma)
    success_reward: float
    gamma: float


class NavEnv(EnvBase):
    """Batched navigation among people; the action is the parameter-set index of each env."""

    batch_locked = True

    def __init__(
        self,
        world: World,
        param_sets: ParameterSets,
        costmap: CostmapConfig,
        dwa: DWAConfig,
        episode: EpisodeConfig,
        reward: RewardConfig,
        contexts: ContextConfig,
    ) -> None:
        b = world.batch_size
        super().__init__(device=world.device, batch_size=torch.Size([b]))
        self.world = world
        self.param_sets = param_sets.to(world.device)
        self.costmap_cfg, self.episode_cfg, self.reward_cfg, self.context_cfg = (
            costmap,
            episode,
            reward,
            contexts,
        )
        self.planner = DWAPlanner(dwa, compile=world.compile)
        if not 0 <= episode.initial_set < len(param_sets):
            raise ValueError(
                f"env.initial_set {episode.initial_set} is not a set index (0..{len(param_sets) - 1})"
            )
        if episode.observation_size < costmap.size_cells:
            raise ValueError("env.observation_size must be at least costmap.size_cells")
        self.v_max = (
            float(reward.v_max)
            if reward.v_max is not None
            else float(self.param_sets.table[:, MAX_VEL_X].max())
        )
        self.collision_penalty = (
            float(reward.collision_penalty)
            if reward.collision_penalty is not None
            else self.v_max * (1 + reward.w) / (1 - reward.gamma)
        )
        self._make_specs()
        dev = world.device
        self.step_count = torch.zeros(b, dtype=torch.long, device=dev)
        self.goals_done = torch.zeros(b, dtype=torch.long, device=dev)
        self.param_set = torch.full((b,), episode.initial_set, dtype=torch.long, device=dev)
        self.fail_streak = torch.zeros(b, dtype=torch.long, device=dev)
        self.planner_failures = torch.zeros(b, dtype=torch.long, device=dev)
        self.cmd = torch.zeros(b, 2, device=dev)
        self.route_length = torch.ones(b, device=dev)
        self.plan: GlobalPlan = plan_paths(world.fields, world.goal, world.robot.pos)
        self.last_dwa: DWAResult | None = None
        self._rebuild_costmap()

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
            costmap=Bounded(0.0, 1.0, shape=(b, 1, size, size), device=dev),
            scan=Bounded(0.0, self.world.lidar_cfg.max_range, shape=(b, beams), device=dev),
            velocity=Unbounded(shape=(b, 2), device=dev),
            cmd_vel=Unbounded(shape=(b, 2), device=dev),
            inflation_radius=scalar(),
            min_dist=scalar(0.0, self.world.lidar_cfg.max_range),
            distance_to_goal=scalar(),
            progress=scalar(),
            context=Categorical(len(CONTEXTS), shape=(b,), dtype=torch.long, device=dev),
            param_set=Categorical(len(self.param_sets), shape=(b,), dtype=torch.long, device=dev),
            step_reward=scalar(),
            collision=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            success=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            planner_failed=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            episode_step=Unbounded(shape=(b, 1), dtype=torch.long, device=dev),
            shape=(b,),
            device=dev,
        )
        self.action_spec = Categorical(
            len(self.param_sets), shape=(b,), dtype=torch.long, device=dev
        )
        self.reward_spec = Unbounded(shape=(b, 1), device=dev)
        self.done_spec = Composite(
            done=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            terminated=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            truncated=Binary(1, shape=(b, 1), dtype=torch.bool, device=dev),
            shape=(b,),
            device=dev,
        )

    # --- TorchRL hooks ---------------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        self.world.seed(0 if seed is None else int(seed))

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b, dev = self.batch_size[0], self.device
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = (
            torch.ones(b, dtype=torch.bool, device=dev) if mask is None else mask.reshape(b).to(dev)
        )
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
            self.cmd[mask] = 0.0
            self._rebuild_costmap(mask)
        zeros = torch.zeros(b, 1, dtype=torch.bool, device=dev)
        return self._observation(
            step_reward=torch.zeros(b, 1, device=dev),
            collision=zeros,
            success=zeros,
            planner_failed=zeros,
        ).update({"done": zeros.clone(), "terminated": zeros.clone(), "truncated": zeros.clone()})

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        world, cfg, rcfg = self.world, self.episode_cfg, self.reward_cfg
        action = tensordict.get("action").reshape(-1).long()
        params = self.param_sets.table[action]
        self.param_set = action.clone()
        # 2. DWA on the current cost-map.
        r = world.robot
        idx = torch.arange(self.plan.points.shape[1], device=self.device)[None]
        path_valid = (idx >= self.plan.progress[:, None]) & (idx < self.plan.lengths[:, None])
        path_xy = path_in_window(self.plan, self.costmap)  # for the local goal and the DWA
        goal = local_goal(self.plan, self.costmap, path_xy=path_xy)
        result = self.planner.plan(
            self.costmap,
            r.pos,
            r.heading,
            r.v,
            r.w,
            self.plan.points,
            path_valid,
            goal,
            params,
            self.fail_streak,
            path_xy,
        )
        self.last_dwa = result
        self.fail_streak = result.fail_streak
        self.planner_failures += (~result.valid).long()
        self.cmd = torch.stack([result.cmd_v, result.cmd_w], -1)
        # 3. World.
        world.step(result.cmd_v, result.cmd_w, cfg.dt)
        self.step_count += 1
        # 4. Navigation stack sees the new scan; arrival, collision, time-out.
        self.plan.progress = update_progress(self.plan, r.pos, cfg.progress_horizon)
        self._rebuild_costmap(radius=params[:, INFLATION_RADIUS])
        collision = world.collided.clone()
        at_goal = ((r.pos - self.plan.goal).norm(dim=-1) <= cfg.goal_tolerance) & ~collision
        self.goals_done += at_goal.long()
        more = at_goal & (self.goals_done < cfg.goals_per_episode)
        if bool(more.any()):
            world.new_goals(more)
            self._replan(more)
        success = at_goal & ~more
        terminated = collision | success
        truncated = (self.step_count >= cfg.max_steps) & ~terminated
        # 5. Reward.
        min_dist = world.ranges.amin(1)
        speed = r.v.abs()
        step_reward = speed * torch.where(min_dist < rcfg.d, -rcfg.w, 1.0) - self.v_max
        reward = (
            step_reward
            - self.collision_penalty * collision.float()
            + rcfg.success_reward * success.float()
        )
        out = self._observation(
            step_reward=step_reward[:, None],
            collision=collision[:, None],
            success=success[:, None],
            planner_failed=(~result.valid)[:, None],
        )
        out.update(
            {
                "reward": reward[:, None],
                "done": (terminated | truncated)[:, None],
                "terminated": terminated[:, None],
                "truncated": truncated[:, None],
            }
        )
        return out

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
        """Cost-map from the current scan with the inflation radius of the set in force."""
        w = self.world
        if radius is None:
            radius = self.param_sets.table[self.param_set, INFLATION_RADIUS]
        cmap = build_costmap(
            w.robot.pos,
            w.robot.heading,
            w.ranges,
            w.beam_angles,
            w.lidar_cfg.max_range,
            radius,
            self.costmap_cfg,
        )
        if mask is None or not hasattr(self, "costmap"):
            self.costmap = cmap
            return
        for name in ("costs", "origin", "yaw", "center", "distance_sq"):
            getattr(self.costmap, name)[mask] = getattr(cmap, name)[mask]

    def ground_truth_contexts(self) -> torch.Tensor:
        """Context index ``[B]`` of every env's current state (``ptdrl.envs.contexts``)."""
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
            w.nearest_human_distance(),
            self.plan,
            sides,
        )

    def _observation(self, **extra: torch.Tensor) -> TensorDict:
        w, b = self.world, self.batch_size[0]
        size, s = self.episode_cfg.observation_size, self.costmap_cfg.size_cells
        grid = to_unit_occupancy(self.costmap.costs)
        lo = (size - s) // 2
        if size > s:
            grid = torch.nn.functional.pad(grid, (lo, size - s - lo, lo, size - s - lo))
        costmap = grid[:, None]
        remaining = w.distance_to_goal()
        context = self.ground_truth_contexts()
        obs = {
            "costmap": costmap,
            "scan": w.ranges.clone(),
            "velocity": torch.stack([w.robot.v, w.robot.w], -1),
            "cmd_vel": self.cmd.clone(),
            "inflation_radius": self.param_sets.table[self.param_set, INFLATION_RADIUS][:, None],
            "min_dist": w.ranges.amin(1, keepdim=True),
            "distance_to_goal": remaining[:, None],
            "progress": (1 - remaining / self.route_length).clamp(max=1.0)[:, None],
            "context": context,
            "param_set": self.param_set.clone(),
            "episode_step": self.step_count[:, None].clone(),
            **extra,
        }
        return TensorDict(obs, batch_size=[b], device=self.device)

    @property
    def local_costmap(self) -> LocalCostmap:
        """The rolling cost-map the DWA will plan on next."""
        return self.costmap
