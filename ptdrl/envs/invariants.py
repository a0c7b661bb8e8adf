"""What must hold after every NavEnv step, checked on the world's ground truth (issue 20).

:class:`StepInvariants` counts, per step and batched over the envs, the violations of:

- ``observation``: an observation that is not finite or not inside ``observation_spec``;
- ``robot_in_wall``: the robot's centre inside a wall (its body more than its radius deep) on a
  step that did not report ``collision``;
- ``human_in_wall``: a human's body deeper in a wall than half a map cell (the distance field's
  accuracy);
- ``humans_overlap``: two humans of one env closer than half the sum of their radii (overlapping
  by more than half);
- ``robot_human_overlap``: the robot and a human overlapping by more than ``overlap_tolerance``
  (5 cm) on a step that did not report ``collision``;
- ``speed``: a robot speed beyond the robot's envelope (the largest ``max_vel_x`` and
  ``max_vel_theta`` of the env's sets), or a change of speed faster than ``robot.acc_lim_*``
  (steps that end in a collision stop the robot at once and are not checked for it).

Counts are env-steps (one env on one step) except ``observation``, which counts (step, key)
pairs where any env fails. :func:`random_play` drives an env with random set switching and
auto-reset and checks every step: ``tests/test_invariants.py`` (short runs) and
``benchmarks/invariants.py`` (the long run, >= 200,000 env-steps).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import step_mdp

from ptdrl.envs.nav_env import NavEnv
from ptdrl.params import MAX_VEL_THETA, MAX_VEL_X

INVARIANTS = (
    "observation",
    "robot_in_wall",
    "human_in_wall",
    "humans_overlap",
    "robot_human_overlap",
    "speed",
)


class StepInvariants:
    """Violation counts of :data:`INVARIANTS` over the steps given to :meth:`check`.

    ``overlap_tolerance`` (m): the robot–human overlap allowed without a reported collision;
    ``speed_tolerance``: slack on the speed limits (m/s and rad/s; float rounding)."""

    def __init__(
        self, env: NavEnv, overlap_tolerance: float = 0.05, speed_tolerance: float = 1e-4
    ) -> None:
        self.env = env
        self.overlap_tolerance = overlap_tolerance
        self.speed_tolerance = speed_tolerance
        table = env.param_sets.table
        self.v_limit = float(table[:, MAX_VEL_X].max())
        self.w_limit = float(table[:, MAX_VEL_THETA].max())
        self.counts = dict.fromkeys(INVARIANTS, 0)
        self.first: dict[str, int] = {}  # the step of each invariant's first violation
        self.steps = 0
        self.env_steps = 0
        self.episodes = 0  # episodes ended (done) on the checked steps ...
        self.collisions = 0  # ... and those that ended in a collision
        self.mark()

    def mark(self) -> None:
        """Remember the robots' speeds (call after a reset: the next step's reference)."""
        robot = self.env.world.robot
        self._v, self._w = robot.v.clone(), robot.w.clone()

    def check(self, next_td: TensorDictBase) -> dict[str, torch.Tensor]:
        """Check the world right after a step whose output is ``next_td`` (``td["next"]``,
        before any reset): the violations of this step, ``{name: [B] bool}`` (``observation``:
        ``[K]``, one per observation key); adds them to :attr:`counts`."""
        env, world = self.env, self.env.world
        collided = next_td["collision"].reshape(-1)
        bad = {
            "observation": self._observations(next_td),
            "robot_in_wall": (world.map.distance(world.robot.pos)[0] < 0) & ~collided,
            "human_in_wall": self._humans_in_walls(),
            "humans_overlap": self._humans_overlap(),
            "robot_human_overlap": self._robot_human_overlap() & ~collided,
            "speed": self._speed(collided),
        }
        for name, flags in bad.items():
            n = int(flags.sum())
            if n and name not in self.first:
                self.first[name] = self.steps
            self.counts[name] += n
        self.steps += 1
        self.env_steps += env.batch_size[0]
        self.episodes += int(next_td["done"].sum())
        self.collisions += int(collided.sum())
        self.mark()
        return bad

    # --- the checks --------------------------------------------------------------------------

    def _observations(self, next_td: TensorDictBase) -> torch.Tensor:
        spec = self.env.observation_spec
        bad = []
        for key in spec.keys(True, True):
            value = next_td.get(key)
            finite = bool(torch.isfinite(value).all()) if value.is_floating_point() else True
            bad.append(not (finite and spec[key].is_in(value)))
        return torch.tensor(bad)

    def _humans_in_walls(self) -> torch.Tensor:
        world = self.env.world
        crowd = world.crowd
        if crowd.pos.shape[1] == 0:
            return torch.zeros(self.env.batch_size[0], dtype=torch.bool, device=crowd.pos.device)
        sdf = world.map.distance(crowd.pos)[0] - crowd.radius  # [B, H], negative: inside
        return (sdf < -0.5 * world.map.resolution).any(-1)

    def _humans_overlap(self) -> torch.Tensor:
        crowd = self.env.world.crowd
        h = crowd.pos.shape[1]
        dist = torch.cdist(crowd.pos, crowd.pos)  # [B, H, H]
        half = 0.5 * (crowd.radius[:, :, None] + crowd.radius[:, None, :])
        off_diagonal = ~torch.eye(h, dtype=torch.bool, device=dist.device)
        return ((dist < half) & off_diagonal).flatten(1).any(-1)

    def _robot_human_overlap(self) -> torch.Tensor:
        world = self.env.world
        crowd, robot = world.crowd, world.robot
        if crowd.pos.shape[1] == 0:
            return torch.zeros_like(robot.v, dtype=torch.bool)
        gap = (crowd.pos - robot.pos[:, None]).norm(dim=-1) - crowd.radius
        gap = gap - world.robot_cfg.radius  # [B, H] body to body, negative: overlap
        return (gap < -self.overlap_tolerance).any(-1)

    def _speed(self, collided: torch.Tensor) -> torch.Tensor:
        world, tol = self.env.world, self.speed_tolerance
        robot, cfg = world.robot, world.robot_cfg
        dt = self.env.episode_cfg.dt
        envelope = (robot.v.abs() > self.v_limit + tol) | (robot.w.abs() > self.w_limit + tol)
        accel = ((robot.v - self._v).abs() > cfg.acc_lim_x * dt + tol) | (
            (robot.w - self._w).abs() > cfg.acc_lim_theta * dt + tol
        )
        return envelope | (accel & ~collided)

    def report(self) -> dict[str, object]:
        """The counts, the first violating step of each, the steps and env-steps checked, and
        the episodes that ended on them (with how many in a collision)."""
        return {
            "violations": dict(self.counts),
            "first_step": dict(self.first),
            "steps": self.steps,
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "collisions": self.collisions,
        }


def random_play(
    env: NavEnv,
    steps: int,
    seed: int = 0,
    switch_prob: float = 0.2,
    on_step: Callable[[int], None] | None = None,
) -> StepInvariants:
    """``steps`` steps of ``env`` (all its envs) with random set switching — each env changes
    to a uniformly drawn set with probability ``switch_prob`` per step — and auto-reset of the
    envs that are done, every step checked by :class:`StepInvariants` (returned).
    ``on_step(t)`` after each step (a progress bar)."""
    b, n = env.batch_size[0], len(env.param_sets)
    gen = torch.Generator(device="cpu").manual_seed(seed)
    env.set_seed(seed)
    td = env.reset()
    checker = StepInvariants(env)
    action = torch.randint(0, n, (b,), generator=gen)
    for t in range(steps):
        switch = torch.rand(b, generator=gen) < switch_prob
        action = torch.where(switch, torch.randint(0, n, (b,), generator=gen), action)
        td["action"] = action.to(env.device)
        td = env.step(td)
        checker.check(td["next"])
        td = env.maybe_reset(step_mdp(td))
        checker.mark()  # reset envs start from rest
        if on_step is not None:
            on_step(t)
    return checker
