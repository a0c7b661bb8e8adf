"""The DDQN parameter tuner: TorchRL collector -> prioritized replay -> Double-DQN updates.

Everything is TorchRL's except the loop itself: a :class:`~torchrl.collectors.Collector` over a
batched env whose observations hold ``state`` (e.g. NavEnv + ``WorldModelTransform``),
:class:`~torchrl.objectives.DQNLoss` with ``double_dqn=True, delay_value=True`` (online argmax,
target evaluation), :class:`~torchrl.objectives.HardUpdate` / ``SoftUpdate``, a
:class:`~torchrl.data.TensorDictPrioritizedReplayBuffer` and a TorchRL logger. The loop is ours
(not ``torchrl.trainers.Trainer``) because resuming a SIGKILLed run to the same frame and update
counts needs the counters, the replay buffer, the target updater's counter and the RNG states in
one atomic checkpoint, which the generic trainer does not keep together.

Counting, chosen so that a resumed run ends where an uninterrupted one does:

* frames = env steps over all ``B`` envs; a run collects ``ceil(total_frames / frames_per_batch)``
  batches of ``frames_per_batch = B * steps_per_batch``;
* after each batch the run has done ``floor(updates_per_frame * (frames - learning_starts))``
  gradient updates in total (none before ``learning_starts``), each on ``batch_size`` transitions;
* priorities are ``|δ| + priority_eps`` (TorchRL's ``td_error`` is ``δ²``; Schaul et al. use
  ``|δ|``), raised to ``alpha`` by the sampler; β is annealed linearly over the run's frames.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer
from torchrl.data.postprocs import MultiStep
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate
from torchrl.record.loggers import Logger
from tqdm import tqdm

from ptdrl.config import bind
from ptdrl.io import atomic_torch_save, atomic_write_csv
from ptdrl.modules.qnet import make_exploration_policy, make_q_actor, set_epsilon
from ptdrl.policies.learned import (
    CHECKPOINT,
    CHECKPOINT_VERSION,
    CheckpointError,
    read_ddqn_checkpoint,
)
from ptdrl.training.loop import stage_logger
from ptdrl.training.schedules import EpsilonSchedule, linear_anneal

TRANSITION_KEYS = (
    "state",
    "action",
    ("next", "state"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)
DONE_KEYS = (("next", "done"), ("next", "terminated"), ("next", "truncated"))
EPISODE_FIELDS = ("frames", "reward", "steps", "success", "collision")


@dataclass(frozen=True)
class DDQNConfig:
    """The DDQN algorithm's hyper-parameters: the ``ddqn`` section (``conf/stage/ddqn.yaml``,
    the one source of their defaults) less the stage's own keys; frames count env steps over all
    envs."""

    total_frames: int
    steps_per_batch: int  # env steps per env between update phases
    learning_starts: int  # frames before the first update (ε-greedy data only)
    updates_per_frame: float  # gradient updates per collected frame (may be < 1)
    batch_size: int  # transitions per update
    lr: float  # Adam
    grad_clip: float  # max global gradient norm
    gamma: float
    loss_function: str  # l2 | smooth_l1 | l1 (TorchRL's names)
    target_update: str  # hard: copy every hard_update_interval updates; soft: Polyak
    hard_update_interval: int
    soft_update_tau: float
    buffer_capacity: int
    alpha: float
    beta_start: float
    beta_end: float
    priority_eps: float
    qnet_hidden: tuple[int, ...]
    qnet_activation: str
    dueling: bool  # dueling Q-network (V + A - mean A)
    n_step: int  # n-step returns (1: one-step TD)
    reward_scale: float  # rewards are multiplied by this before they are learned
    exploration: EpsilonSchedule
    checkpoint_every: int  # frames between checkpoints (and one at the end)
    seed: int
    compile: bool  # torch.compile the gradient step and the world model's encoder

    def __post_init__(self) -> None:
        checks = {
            "total_frames": self.total_frames > 0,
            "steps_per_batch": self.steps_per_batch > 0,
            "learning_starts": self.learning_starts >= 0,
            "updates_per_frame": self.updates_per_frame >= 0,
            "batch_size": self.batch_size > 0,
            "lr": self.lr > 0,
            "grad_clip": self.grad_clip > 0,
            "gamma": 0.0 <= self.gamma < 1.0,
            "hard_update_interval": self.hard_update_interval > 0,
            "soft_update_tau": 0.0 < self.soft_update_tau <= 1.0,
            "buffer_capacity": self.buffer_capacity >= self.batch_size,
            "alpha": self.alpha >= 0,
            "beta_start": 0.0 <= self.beta_start <= 1.0,
            "beta_end": 0.0 <= self.beta_end <= 1.0,
            "priority_eps": self.priority_eps > 0,
            "checkpoint_every": self.checkpoint_every > 0,
            "target_update": self.target_update in ("hard", "soft"),
            "loss_function": self.loss_function in ("l2", "smooth_l1", "l1"),
            "n_step": self.n_step >= 1,
            "reward_scale": math.isfinite(self.reward_scale) and self.reward_scale > 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            values = {name: getattr(self, name) for name in bad}
            raise ValueError(f"config 'ddqn': invalid values {values}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> DDQNConfig:
        """From the ``ddqn`` section's algorithm keys (:func:`ptdrl.config.bind`: unknown,
        missing and mistyped keys are errors that name them)."""
        return bind(cls, values, "ddqn")


@dataclass
class Counters:
    """Progress of a run; saved in every checkpoint."""

    frames: int = 0
    updates: int = 0
    batches: int = 0
    episodes: int = 0
    elapsed_s: float = 0.0  # wall-clock of collection + updates, over all resumes


@dataclass
class DDQNResult:
    counters: Counters
    out_dir: Path
    episodes: list[dict]  # one row per finished training episode (EPISODE_FIELDS)
    history: list[dict]  # one row per batch
    loss_module: DQNLoss
    greedy: list[dict] = dataclasses.field(default_factory=list)  # greedy evaluations


class DDQNTrainer:
    """Builds the policy, loss, target updater, optimizer and replay buffer for ``env``'s specs.

    ``make_env(seed)`` must return a batched env (batch ``[B]``) whose observation spec holds
    ``state`` ``[B, S]`` and whose action spec is ``Categorical(N)``; ``RewardSum``'s
    ``episode_reward`` and NavEnv's ``success`` / ``collision`` / ``episode_step`` are logged
    per finished episode when present.
    """

    def __init__(
        self,
        make_env: Callable[[int], EnvBase],
        cfg: DDQNConfig,
        out_dir: str | Path,
        *,
        logger: str = "csv",
        progress: bool = True,
        device: str | torch.device = "cpu",
        tuner: dict | None = None,
        greedy_eval: Callable[[torch.nn.Module], dict[str, float]] | None = None,
        eval_every: int = 0,
    ) -> None:
        """``greedy_eval(actor) -> {metric: value}``: scores the greedy online network (e.g. on
        fixed held-out routes), every ``eval_every`` frames and at the end; the rows (with
        ``frames`` and ``eval_s``) go to ``greedy.csv``, the logger and the checkpoint."""
        self.make_env, self.cfg, self.out_dir = make_env, cfg, Path(out_dir)
        self.tuner = dict(tuner or {})  # saved with the weights: what the state is (tuner.state)
        if eval_every < 0:
            raise ValueError(f"eval_every must be >= 0 frames, got {eval_every}")
        self.greedy_eval, self.eval_every = greedy_eval, int(eval_every)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.device = torch.device(device)
        self.progress = progress
        self.logger_kind = logger
        _seed_everything(cfg.seed)
        probe = make_env(cfg.seed)
        self.num_envs = int(probe.batch_size.numel())
        self.state_dim = int(probe.observation_spec["state"].shape[-1])
        self.num_actions = int(probe.action_spec.space.n)
        probe.close()
        self.frames_per_batch = self.num_envs * cfg.steps_per_batch
        self.total_batches = math.ceil(cfg.total_frames / self.frames_per_batch)
        self.total_frames = self.total_batches * self.frames_per_batch

        self.actor = make_q_actor(
            self.state_dim,
            self.num_actions,
            cfg.qnet_hidden,
            cfg.qnet_activation,
            dueling=cfg.dueling,
        ).to(self.device)
        self.policy = make_exploration_policy(self.actor, self.num_actions).to(self.device)
        self.loss = DQNLoss(
            self.actor,
            loss_function=cfg.loss_function,
            delay_value=True,
            double_dqn=True,
            action_space="categorical",
        )
        self.loss.make_value_estimator(gamma=cfg.gamma)
        # n-step returns: TorchRL's MultiStep on each collected batch [B, T] (reward summed with
        # γ over up to n steps inside an episode and the batch, `next` the state k <= n steps on,
        # and `steps_to_next_obs` = k, which the TD(0) estimator turns into γ^k). The last n - 1
        # steps of each env in a batch get shorter returns (the batch ends there), still correct
        # targets. MultiStep leaves the done flags of the first step in place; `transitions` takes
        # those of the window's last step, so a window that ends an episode does not bootstrap.
        self.multistep = MultiStep(cfg.gamma, cfg.n_step) if cfg.n_step > 1 else None
        self.transition_keys = TRANSITION_KEYS + (("steps_to_next_obs",) if self.multistep else ())
        if cfg.target_update == "hard":
            self.updater = HardUpdate(
                self.loss, value_network_update_interval=cfg.hard_update_interval
            )
        else:
            self.updater = SoftUpdate(self.loss, tau=cfg.soft_update_tau)
        # fused: one kernel for all parameters (~3x cheaper step than the per-tensor default on
        # CPU; the tiny Q-network makes the update overhead-bound).
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr, fused=True)
        self.buffer = TensorDictPrioritizedReplayBuffer(
            alpha=cfg.alpha,
            beta=cfg.beta_start,
            eps=cfg.priority_eps,
            priority_key="priority",
            storage=LazyTensorStorage(cfg.buffer_capacity, device=self.device),
            batch_size=cfg.batch_size,
        )
        # As TorchRL's sota-implementations: the loss, backward and optimizer step compiled as
        # one function (~1.5x faster on CPU: the tiny Q-network makes the step overhead-bound;
        # equal to eager to float rounding). Compiles at the first update (~10 s). DQNLoss builds
        # its key list lazily, at its first call: built here, else the compiled first update
        # builds it, fails its own guard on it and compiles a second time.
        _ = self.loss.in_keys
        self._learn = torch.compile(self._learn_eager) if cfg.compile else self._learn_eager
        self.counters = Counters()
        self.episodes: list[dict] = []
        self.history: list[dict] = []
        self.greedy: list[dict] = []  # one row per greedy evaluation

    # ------------------------------------------------------------------ schedules
    def target_updates(self, frames: int) -> int:
        """Total gradient updates due after ``frames`` collected frames."""
        return max(0, math.floor(self.cfg.updates_per_frame * (frames - self.cfg.learning_starts)))

    def epsilon(self) -> float:
        return self.cfg.exploration(self.counters.episodes, self.counters.frames)

    # ------------------------------------------------------------------ the loop
    def train(self, resume: bool = False) -> DDQNResult:
        """Run (or, with ``resume``, continue from ``out_dir/checkpoint.pt``) to the end."""
        ckpt_path = self.out_dir / CHECKPOINT
        if resume:
            self.load_checkpoint(ckpt_path)
        elif ckpt_path.exists():
            raise CheckpointError(
                f"{ckpt_path} exists: pass resume=true to continue that run, or use a new folder"
            )
        logger = self._logger()
        remaining = self.total_batches - self.counters.batches
        if remaining <= 0:
            return self._finish()
        # A resumed run gets fresh env seeds (the episodes in flight at the kill are lost).
        env = self.make_env(self.cfg.seed + 1 + self.counters.batches)
        set_epsilon(self.policy, self.epsilon())
        collector = Collector(
            env,
            self.policy,
            frames_per_batch=self.frames_per_batch,
            total_frames=remaining * self.frames_per_batch,
            device=self.device,
            storing_device=self.device,
            exploration_type=ExplorationType.RANDOM,
            auto_register_policy_transforms=False,
        )
        bar = tqdm(
            total=self.total_frames,
            initial=self.counters.frames,
            unit="frame",
            desc="ddqn",
            disable=not self.progress,
            dynamic_ncols=True,
        )
        last_ckpt = self.counters.frames
        t_batch = time.perf_counter()
        try:
            for batch in collector:
                t_collected = time.perf_counter()
                row = self._consume(batch)
                row["collect_s"] = t_collected - t_batch
                row["update_s"] = time.perf_counter() - t_collected
                wall = row["collect_s"] + row["update_s"]
                row["fps"] = self.frames_per_batch / max(wall, 1e-9)
                self.counters.elapsed_s += wall
                self.history.append(row)
                self._log(logger, row)
                bar.update(self.frames_per_batch)
                bar.set_postfix(
                    eps=f"{row['epsilon']:.2f}",
                    ret=f"{row['episode_reward']:.0f}" if row["episodes"] else "-",
                    fps=f"{row['fps']:.0f}",
                )
                set_epsilon(self.policy, self.epsilon())
                self._maybe_evaluate(logger, final=False)
                if self.counters.frames - last_ckpt >= self.cfg.checkpoint_every:
                    self.save_checkpoint(ckpt_path)
                    last_ckpt = self.counters.frames
                t_batch = time.perf_counter()
        finally:
            bar.close()
            collector.shutdown()
        self._maybe_evaluate(logger, final=True)
        self.save_checkpoint(ckpt_path)
        return self._finish()

    def _maybe_evaluate(self, logger: Logger | None, final: bool) -> None:
        """The greedy evaluation, when a multiple of ``eval_every`` frames was passed since the
        last one (or at the end, unless the last one was at the final frame count)."""
        if self.greedy_eval is None or self.eval_every <= 0:
            return
        last = self.greedy[-1]["frames"] if self.greedy else 0
        frames = self.counters.frames
        due = frames // self.eval_every > last // self.eval_every
        if not (due or (final and last != frames)):
            return
        t0 = time.perf_counter()
        self.actor.eval()
        metrics = self.greedy_eval(self.actor)
        self.actor.train()
        row = {"frames": frames, **metrics, "eval_s": time.perf_counter() - t0}
        self.greedy.append(row)
        self._log(logger, {"frames": frames, **{f"greedy_{k}": v for k, v in metrics.items()}})

    def _consume(self, batch: TensorDictBase) -> dict:
        """Store one collector batch ``[B, T]``, record its episodes, run the updates due."""
        flat = batch.reshape(-1)
        self.buffer.extend(self.transitions(batch).to(self.device))
        self.counters.frames += flat.numel()
        self.counters.batches += 1
        finished = self._record_episodes(flat)

        losses = []
        due = self.target_updates(self.counters.frames) - self.counters.updates
        if due > 0 and len(self.buffer) >= self.cfg.batch_size:
            progress = self.counters.frames / self.total_frames
            self.buffer.sampler.beta = linear_anneal(
                self.cfg.beta_start, self.cfg.beta_end, progress
            )
            for _ in range(due):
                losses.append(self._update())
        row = {
            "frames": self.counters.frames,
            "updates": self.counters.updates,
            "episodes_total": self.counters.episodes,
            "epsilon": float(self.policy[-1].eps),
            "beta": float(self.buffer.sampler.beta),
            "loss": float(np.mean(losses)) if losses else float("nan"),
            "episodes": len(finished),
        }
        for key in ("reward", "steps", "success", "collision"):
            row[f"episode_{key}"] = (
                float(np.mean([e[key] for e in finished])) if finished else float("nan")
            )
        return row

    def transitions(self, batch: TensorDictBase) -> TensorDictBase:
        """What the replay buffer stores of a collector batch ``[B, T]``: its transitions
        (``[B * T]``), n-step (``n_step``) and with the reward scaled by ``reward_scale``."""
        if self.multistep is not None:
            flags = [k for k in DONE_KEYS if k in batch.keys(True)]
            batch = self.multistep(batch.select(*TRANSITION_KEYS, *flags).clone())
            t = torch.arange(batch.shape[-1], device=batch.device)
            last = t + batch.get("steps_to_next_obs").reshape(batch.shape) - 1  # [B, T]
            for key in flags:
                flag = batch.get(key)
                index = last.reshape(*last.shape, *[1] * (flag.ndim - last.ndim)).expand_as(flag)
                batch.set(key, flag.gather(1, index))
        flat = batch.reshape(-1).select(*self.transition_keys)
        if self.cfg.reward_scale != 1.0:
            flat.set(("next", "reward"), flat.get(("next", "reward")) * self.cfg.reward_scale)
        return flat

    def _update(self) -> float:
        sample = self.buffer.sample()
        loss, td_error = self._learn(sample)
        sample.set("priority", td_error.sqrt())  # |δ|, see the module docstring
        self.buffer.update_tensordict_priority(sample)
        self.updater.step()
        self.counters.updates += 1
        return float(loss)

    def _learn_eager(self, sample: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """One gradient step on ``sample``; returns the loss and the squared TD errors ``[n]``."""
        loss = self.loss(sample)["loss"]
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.cfg.grad_clip)
        self.optimizer.step()
        return loss.detach(), sample.get("td_error")

    def _record_episodes(self, flat: TensorDictBase) -> list[dict]:
        nxt = flat.get("next")
        done = nxt.get("done").reshape(-1)
        if not done.any():
            return []
        cols: dict[str, torch.Tensor] = {}
        for name, key in (
            ("reward", "episode_reward"),
            ("steps", "episode_step"),
            ("success", "success"),
            ("collision", "collision"),
        ):
            if key in nxt.keys():
                cols[name] = nxt.get(key).reshape(-1)[done].float().cpu()
        n = int(done.sum())
        rows = []
        for i in range(n):
            row = {"frames": self.counters.frames}
            for name in EPISODE_FIELDS[1:]:
                row[name] = float(cols[name][i]) if name in cols else float("nan")
            rows.append(row)
        self.counters.episodes += n
        self.episodes.extend(rows)
        return rows

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path: str | Path) -> None:
        """Everything to resume, in one file written atomically (:mod:`ptdrl.io`)."""
        state = {
            "version": CHECKPOINT_VERSION,
            "config": dataclasses.asdict(self.cfg),
            "shape": {"state_dim": self.state_dim, "num_actions": self.num_actions},
            "tuner": self.tuner,
            "counters": dataclasses.asdict(self.counters),
            "actor": self.actor.state_dict(),  # the online network alone (for load_q_actor)
            "loss_module": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updater_counter": getattr(self.updater, "counter", 0),
            "buffer": self.buffer.state_dict(),
            "episodes": self.episodes,
            "history": self.history,
            "greedy": self.greedy,
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": np.random.get_state(),  # noqa: NPY002 (PER samples with it)
                "python": random.getstate(),
            },
        }
        atomic_torch_save(state, path)
        self._write_tables()

    def load_checkpoint(self, path: str | Path) -> None:
        """Restore a run from :meth:`save_checkpoint`'s file (errors name the file and field)."""
        state = read_ddqn_checkpoint(path)
        saved_cfg = state["config"]
        saved_cfg = {**saved_cfg, "exploration": EpsilonSchedule(**saved_cfg["exploration"])}
        saved_cfg["qnet_hidden"] = tuple(saved_cfg["qnet_hidden"])
        if saved_cfg != dataclasses.asdict(self.cfg) | {"exploration": self.cfg.exploration}:
            mine = dataclasses.asdict(self.cfg) | {"exploration": self.cfg.exploration}
            diff = sorted(k for k in mine if mine[k] != saved_cfg.get(k))
            raise CheckpointError(f"{path}: field 'config' differs from this run's in {diff}")
        shape = {"state_dim": self.state_dim, "num_actions": self.num_actions}
        if state["shape"] != shape:
            raise CheckpointError(f"{path}: field 'shape' is {state['shape']}, this env {shape}")
        try:
            self.loss.load_state_dict(state["loss_module"])
            self.optimizer.load_state_dict(state["optimizer"])
            self.buffer.load_state_dict(state["buffer"])
        except (RuntimeError, KeyError, ValueError, TypeError) as err:
            raise CheckpointError(f"{path}: networks or replay buffer do not load: {err}") from err
        if hasattr(self.updater, "counter"):
            self.updater.counter = int(state["updater_counter"])
        self.counters = Counters(**state["counters"])
        self.episodes, self.history = list(state["episodes"]), list(state["history"])
        self.greedy = list(state.get("greedy") or [])  # (older checkpoints have none)
        torch.set_rng_state(state["rng"]["torch"])
        np.random.set_state(state["rng"]["numpy"])  # noqa: NPY002
        random.setstate(state["rng"]["python"])
        _truncate_scalar_logs(self.out_dir / "logs", self.counters.frames)

    # ------------------------------------------------------------------ outputs
    def _logger(self) -> Logger | None:
        if not self.logger_kind:
            return None
        return stage_logger(self.logger_kind, self.out_dir, "ddqn", dataclasses.asdict(self.cfg))

    def _log(self, logger: Logger | None, row: dict) -> None:
        if logger is None:
            return
        for key, value in row.items():
            if key != "frames" and not (isinstance(value, float) and math.isnan(value)):
                logger.log_scalar(key, value, step=row["frames"])

    def _write_tables(self) -> None:
        atomic_write_csv(
            self.out_dir / "episodes.csv", self.episodes, EPISODE_FIELDS, extrasaction="ignore"
        )
        if self.history:
            atomic_write_csv(
                self.out_dir / "metrics.csv",
                self.history,
                tuple(self.history[0]),
                extrasaction="ignore",
            )

        if self.greedy:
            atomic_write_csv(self.out_dir / "greedy.csv", self.greedy, tuple(self.greedy[0]))

    def _finish(self) -> DDQNResult:
        self._write_tables()
        return DDQNResult(
            self.counters, self.out_dir, self.episodes, self.history, self.loss, self.greedy
        )


def _seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 (TorchRL PER draws from it)
    random.seed(seed)


def _truncate_scalar_logs(log_dir: Path, max_step: int) -> None:
    """Drop rows logged after the checkpoint (a killed run logged them; the resume redoes them)
    from TorchRL CSVLogger's ``step,value`` files."""
    for file in log_dir.glob("**/scalars/*.csv"):
        with contextlib.suppress(OSError):
            lines = file.read_text().splitlines()
            kept = [ln for ln in lines if ln and int(float(ln.split(",")[0])) <= max_step]
            file.write_text("".join(ln + "\n" for ln in kept))
