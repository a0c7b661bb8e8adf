"""The off-policy training loop the tuners share: TorchRL collector -> replay buffer -> updates.

:class:`OffPolicyTrainer` is the loop (collection, the update schedule, n-step transitions,
episode records, greedy evaluations, atomic checkpoints and resume, tables and logger);
a subclass supplies the learner (:class:`ptdrl.training.ddqn.DDQNTrainer`: Double DQN over set
indices; :class:`ptdrl.training.td3.TD3Trainer`: TD3 over continuous parameters). The loop is ours
(not ``torchrl.trainers.Trainer``) because resuming a SIGKILLed run to the same frame and update
counts needs the counters, the replay buffer, the target updater's counter and the RNG states in
one atomic checkpoint, which the generic trainer does not keep together.

A resumed run continues the episodes in flight where the checkpoint left them (the envs, the
collector's carrier and the RNG states, :mod:`ptdrl.collectors.resume`), so on one thread it
repeats an uninterrupted run bit for bit (test: ``tests/test_ddqn_resume.py``); a checkpoint of an
older version without them resumes with fresh env seeds, and says so.

Counting, chosen so that a resumed run ends where an uninterrupted one does:

* frames = env steps over all ``B`` envs; a run collects ``ceil(total_frames / frames_per_batch)``
  batches of ``frames_per_batch = B * steps_per_batch``;
* after each batch the run has done ``floor(updates_per_frame * (frames - learning_starts))``
  gradient updates in total (none before ``learning_starts``), each on ``batch_size`` transitions.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import random
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.data.postprocs import MultiStep
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.record.loggers import Logger
from tqdm import tqdm

from ptdrl import threads
from ptdrl.collectors.resume import restore_rollout, rollout_state
from ptdrl.io import atomic_torch_save, atomic_write_csv
from ptdrl.policies.learned import BEST_CURVE, CHECKPOINT, CHECKPOINT_VERSION, CheckpointError
from ptdrl.training.loop import stage_logger

log = logging.getLogger(__name__)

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


@dataclass
class Counters:
    """Progress of a run; saved in every checkpoint."""

    frames: int = 0
    updates: int = 0
    batches: int = 0
    episodes: int = 0
    elapsed_s: float = 0.0  # wall-clock of collection + updates, over all resumes


@dataclass
class TrainResult:
    counters: Counters
    out_dir: Path
    episodes: list[dict]  # one row per finished training episode (EPISODE_FIELDS)
    history: list[dict]  # one row per batch
    loss_module: torch.nn.Module
    greedy: list[dict] = dataclasses.field(default_factory=list)  # greedy evaluations


class OffPolicyTrainer(ABC):
    """The loop around a learner; ``cfg`` is the algorithm's config dataclass, with at least
    ``total_frames``, ``steps_per_batch``, ``learning_starts``, ``updates_per_frame``,
    ``batch_size``, ``gamma``, ``n_step``, ``reward_scale``, ``checkpoint_every`` and ``seed``.

    ``make_env(seed)`` must return a batched env (batch ``[B]``) whose observation spec holds
    ``state [B, S]``; ``RewardSum``'s ``episode_reward`` and NavEnv's ``success`` /
    ``collision`` / ``episode_step`` are logged per finished episode when present.

    An abstract base: a subclass sets ``NAME`` and implements :meth:`_probe` (the action's shape from the env),
    :meth:`_build` (``self.actor``: the greedy policy, ``self.policy``: the exploring one,
    ``self.loss``, ``self.buffer``), :meth:`_explore` (exploration for the current counters),
    :meth:`_update` (one gradient update, returns its loss), :meth:`_row_extras` and the
    learner's part of the checkpoint (:meth:`_learner_state`, :meth:`_load_learner_state`).
    """

    NAME = "off_policy"

    def __init__(
        self,
        make_env: Callable[[int], EnvBase],
        cfg: Any,
        out_dir: str | Path,
        *,
        logger: str = "csv",
        progress: bool = True,
        device: str | torch.device = "cpu",
        tuner: dict | None = None,
        greedy_eval: Callable[[torch.nn.Module], dict[str, float]] | None = None,
        eval_every: int = 0,
    ) -> None:
        """``greedy_eval(actor) -> {metric: value}``: scores the greedy policy (e.g. on fixed
        held-out routes), every ``eval_every`` frames and at the end; the rows (with ``frames``
        and ``eval_s``) go to ``greedy.csv``, the logger and the checkpoint, and the weights of
        the row with the highest ``reward`` so far to ``best_curve.pt`` (the checkpoint's
        fields but the buffer, episodes, RNG and rollout, with that ``greedy_row``). ``tuner``:
        saved with the weights (what the state is, the parameters the actions mean). Torch's
        threads follow the machine's load once per collector batch when the stage asked for it
        (:func:`ptdrl.threads.use_threads`)."""
        self.make_env, self.cfg, self.out_dir = make_env, cfg, Path(out_dir)
        self.tuner = dict(tuner or {})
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
        self._probe(probe)
        probe.close()
        self.frames_per_batch = self.num_envs * cfg.steps_per_batch
        self.total_batches = math.ceil(cfg.total_frames / self.frames_per_batch)
        self.total_frames = self.total_batches * self.frames_per_batch
        # n-step returns: TorchRL's MultiStep on each collected batch [B, T] (reward summed with
        # γ over up to n steps inside an episode and the batch, `next` the state k <= n steps on,
        # and `steps_to_next_obs` = k, which the TD(0) estimator turns into γ^k). The last n - 1
        # steps of each env in a batch get shorter returns (the batch ends there), still correct
        # targets. MultiStep leaves the done flags of the first step in place; `transitions` takes
        # those of the window's last step, so a window that ends an episode does not bootstrap.
        self.multistep = MultiStep(cfg.gamma, cfg.n_step) if cfg.n_step > 1 else None
        self.transition_keys = TRANSITION_KEYS + (("steps_to_next_obs",) if self.multistep else ())
        self._build()
        self.counters = Counters()
        self.episodes: list[dict] = []
        self.history: list[dict] = []
        self.greedy: list[dict] = []  # one row per greedy evaluation
        self._collector: Collector | None = None  # while train() collects
        self._resume: dict[str, Any] | None = None  # a loaded checkpoint's rollout and RNG states

    # ------------------------------------------------------------------ the learner (subclass)
    @abstractmethod
    def _probe(self, env: EnvBase) -> None:
        """Read the action's shape from ``env`` (a probe env, closed afterwards)."""

    @abstractmethod
    def _build(self) -> None:
        """Build ``actor``, ``policy``, ``loss``, the optimizers and ``buffer``."""

    @abstractmethod
    def _explore(self) -> None:
        """Set the exploring policy's noise (ε, σ) for the current counters."""

    def _before_updates(self) -> None:  # noqa: B027 (an optional hook: nothing by default)
        """Called once before each batch's updates (e.g. PER's β annealing); by default nothing."""

    @abstractmethod
    def _update(self) -> float:
        """One gradient update on a sample of ``buffer`` (counts it); returns its loss."""

    def _row_extras(self) -> dict[str, float]:
        """Per-batch figures of the learner (``metrics.csv`` and the logger)."""
        return {}

    def _postfix(self, row: dict) -> dict[str, str]:
        return {}

    @property
    @abstractmethod
    def shape(self) -> dict[str, int]:
        """The sizes the networks were built for (checked when a checkpoint is loaded)."""

    @abstractmethod
    def _learner_state(self) -> dict[str, Any]:
        """The learner's part of a checkpoint (networks, optimizers, target counters)."""

    @abstractmethod
    def _load_learner_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`_learner_state`'s part from a checkpoint dict."""

    @abstractmethod
    def _read_checkpoint(self, path: Path) -> dict[str, Any]:
        """The checkpoint at ``path``, checked field by field (a CheckpointError otherwise)."""

    # ------------------------------------------------------------------ schedules
    def target_updates(self, frames: int) -> int:
        """Total gradient updates due after ``frames`` collected frames."""
        return max(0, math.floor(self.cfg.updates_per_frame * (frames - self.cfg.learning_starts)))

    # ------------------------------------------------------------------ the loop
    def train(self, resume: bool = False) -> TrainResult:
        """Run (or, with ``resume``, continue from ``out_dir/checkpoint.pt``) to the end."""
        ckpt_path = self.out_dir / CHECKPOINT
        if resume:
            self.load_checkpoint(ckpt_path)
        elif ckpt_path.exists():
            raise CheckpointError(
                f"{ckpt_path} exists: pass resume=true to continue that run, or use a new folder"
            )
        else:  # a run killed before its first checkpoint logged rows that this one redoes
            _truncate_scalar_logs(self.out_dir / "logs", 0)
        logger = self._logger()
        remaining = self.total_batches - self.counters.batches
        if remaining <= 0:
            return self._finish()
        env = self.make_env(self.cfg.seed + 1 + self.counters.batches)
        self._explore()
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
        if self._resume is not None:
            self._continue_rollout(collector)
        self._collector = collector
        bar = tqdm(
            total=self.total_frames,
            initial=self.counters.frames,
            unit="frame",
            desc=self.NAME,
            disable=not self.progress,
            dynamic_ncols=True,
        )
        last_ckpt = self.counters.frames
        t_batch = time.perf_counter()
        try:
            for batch in collector:
                threads.tick()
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
                    **self._postfix(row),
                    ret=f"{row['episode_reward']:.0f}" if row["episodes"] else "-",
                    fps=f"{row['fps']:.0f}",
                )
                self._explore()
                self._maybe_evaluate(logger, final=False)
                if self.counters.frames - last_ckpt >= self.cfg.checkpoint_every:
                    self.save_checkpoint(ckpt_path)
                    last_ckpt = self.counters.frames
                t_batch = time.perf_counter()
        finally:
            bar.close()
            collector.shutdown()
            self._collector = None
        self._maybe_evaluate(logger, final=True)
        self.save_checkpoint(ckpt_path)
        return self._finish()

    def _continue_rollout(self, collector: Collector) -> None:
        """A resumed run: the checkpoint's rollout in flight and RNG states (set again after the
        collector's construction, which may draw from them), or fresh env seeds without one."""
        rollout, rng = self._resume["rollout"], self._resume["rng"]
        self._resume = None
        if rollout is None:
            log.warning("checkpoint without the rollout in flight: resuming with fresh env seeds")
        else:
            restore_rollout(collector, rollout, self.policy)
        _set_rng(rng)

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
        best = max((g["reward"] for g in self.greedy if "reward" in g), default=-math.inf)
        self.greedy.append(row)
        if "reward" in metrics and metrics["reward"] > best:
            self.save_policy(self.out_dir / BEST_CURVE, greedy_row=row)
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
            self._before_updates()
            # One thread, whatever the governor chose: a gradient step's float rounding depends
            # on the thread count, so the networks would follow the machine's load
            # (ptdrl/threads.py; tests/test_ddqn.py).
            with threads.pinned_threads(1):
                for _ in range(due):
                    losses.append(self._update())
        row = {
            "frames": self.counters.frames,
            "updates": self.counters.updates,
            "episodes_total": self.counters.episodes,
            **self._row_extras(),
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
    def _policy_state(self) -> dict[str, Any]:
        """The weights now with what they mean: version, config, shape, tuner, counters and the
        learner's part (:meth:`_learner_state`); a policy is loaded from these."""
        return {
            "version": CHECKPOINT_VERSION,
            "config": dataclasses.asdict(self.cfg),
            "shape": self.shape,
            "tuner": self.tuner,
            "counters": dataclasses.asdict(self.counters),
            **self._learner_state(),
        }

    def save_checkpoint(self, path: str | Path) -> None:
        """Everything to resume, in one file written atomically (:mod:`ptdrl.io`)."""
        state = {
            **self._policy_state(),
            "buffer": self.buffer.state_dict(),
            "episodes": self.episodes,
            "history": self.history,
            "greedy": self.greedy,
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": np.random.get_state(),  # noqa: NPY002 (PER samples with it)
                "python": random.getstate(),
            },
            # the episodes in flight (none after the last batch: nothing is left to collect)
            "rollout": None
            if self._collector is None
            else rollout_state(self._collector, self.policy),
        }
        atomic_torch_save(state, path)
        self._write_tables()

    def save_policy(self, path: str | Path, greedy_row: dict) -> None:
        """:meth:`_policy_state` (without what only a resume needs) and ``greedy_row`` (the
        curve point the weights scored), written atomically."""
        atomic_torch_save({**self._policy_state(), "greedy_row": dict(greedy_row)}, path)

    def load_checkpoint(self, path: str | Path) -> None:
        """Restore a run from :meth:`save_checkpoint`'s file (errors name the file and field)."""
        state = self._read_checkpoint(Path(path))
        mine, saved = _plain(dataclasses.asdict(self.cfg)), _plain(state["config"])
        if mine != saved:
            diff = sorted(k for k in mine if mine[k] != saved.get(k))
            raise CheckpointError(f"{path}: field 'config' differs from this run's in {diff}")
        if state["shape"] != self.shape:
            raise CheckpointError(
                f"{path}: field 'shape' is {state['shape']}, this env {self.shape}"
            )
        try:
            self._load_learner_state(state)
            self.buffer.load_state_dict(state["buffer"])
        except (RuntimeError, KeyError, ValueError, TypeError) as err:
            raise CheckpointError(f"{path}: networks or replay buffer do not load: {err}") from err
        self.counters = Counters(**state["counters"])
        self.episodes, self.history = list(state["episodes"]), list(state["history"])
        self.greedy = list(state.get("greedy") or [])  # (older checkpoints have none)
        _set_rng(state["rng"])
        self._resume = {"rollout": state.get("rollout"), "rng": state["rng"]}
        _truncate_scalar_logs(self.out_dir / "logs", self.counters.frames)

    # ------------------------------------------------------------------ outputs
    def _logger(self) -> Logger | None:
        if not self.logger_kind:
            return None
        return stage_logger(self.logger_kind, self.out_dir, self.NAME, dataclasses.asdict(self.cfg))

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

    def _finish(self) -> TrainResult:
        self._write_tables()
        return TrainResult(
            self.counters, self.out_dir, self.episodes, self.history, self.loss, self.greedy
        )


def _plain(values: dict) -> dict:
    """A config dict in JSON's terms (tuples as lists), so a saved one compares with a new one."""
    return json.loads(json.dumps(values))


def _set_rng(rng: dict[str, Any]) -> None:
    torch.set_rng_state(rng["torch"])
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    random.setstate(rng["python"])


def _seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 (TorchRL PER draws from it)
    random.seed(seed)


def _truncate_scalar_logs(log_dir: Path, max_step: int) -> None:
    """Drop rows logged after step ``max_step`` (the checkpoint's frames, or 0 for a fresh start:
    a killed run logged them; this one redoes them) from TorchRL CSVLogger's ``step,value``
    files."""
    for file in log_dir.glob("**/scalars/*.csv"):
        with contextlib.suppress(OSError):
            lines = file.read_text().splitlines()
            kept = [ln for ln in lines if ln and int(float(ln.split(",")[0])) <= max_step]
            file.write_text("".join(ln + "\n" for ln in kept))
