"""The training loop the VAE, the MDN-RNN and the context classifier share.

A run is a sequence of *rounds* (an epoch over the data, or a fixed number of gradient steps),
each a training pass then a held-out evaluation. :func:`fit` runs them and does what every
stage did by hand: a tqdm bar, one row of ``metrics.csv`` per round (rewritten atomically, so
it can be read while training runs), an error on a non-finite loss, best tracking on one
monitored metric (the checkpoint of the best round, through a callback) and early stopping.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torchrl.record.loggers import Logger, get_logger
from tqdm import tqdm

from ptdrl.config import config_key
from ptdrl.devices import resolve_device
from ptdrl.io import atomic_torch_save, atomic_write_csv

Metrics = dict[str, Any]
_log = logging.getLogger(__name__)
LOGGERS = ("", "csv", "tensorboard", "wandb")  # TorchRL loggers a stage may write to ("": none)
RESUME = "resume.pt"  # a stage folder's saved run (Resume), while the stage has not finished


# The package each logger needs (the optional extras of pyproject.toml).
_LOGGER_PACKAGES = {"tensorboard": "tensorboard", "wandb": "wandb"}


def check_logger(kind: str | None, key: str = "logger") -> None:
    """A ``ValueError`` naming the config ``key`` for a logger that is not one of
    :data:`LOGGERS`, or whose package is not installed: at launch, not at the stage's first
    log line."""
    if (kind or "") not in LOGGERS:
        raise ValueError(f"config '{key}': must be one of {LOGGERS}, got {kind!r}")
    package = _LOGGER_PACKAGES.get(kind or "")
    if package and importlib.util.find_spec(package) is None:
        raise ValueError(
            f"config '{key}': {kind!r} needs the '{package}' package, which is not installed "
            f"(pip install {package}); or choose csv"
        )


def stage_logger(
    kind: str | None, out_dir: str | Path, name: str, hparams: Mapping[str, Any] | None = None
) -> Logger | None:
    """The TorchRL logger ``kind`` of a stage (``out_dir/logs``, experiment ``name``), with the
    run's hyper-parameters logged (nested keys flattened to ``a.b``); ``None`` for ``""``."""
    check_logger(kind)
    if not kind:
        return None
    logger = get_logger(kind, logger_name=str(Path(out_dir) / "logs"), experiment_name=name)
    if hparams:
        logger.log_hparams(_flat(hparams))
    return logger


def _flat(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, Mapping):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            simple = isinstance(value, int | float | str | bool) or value is None
            out[f"{prefix}{key}"] = value if simple else str(value)
    return out


class MetricsCSV:
    """``metrics.csv``: a header of ``fields``, one line per :meth:`record` (fields a row lacks
    are left empty); the whole file is rewritten atomically after each row. With a TorchRL
    ``logger``, each row's numbers are also logged as scalars at step ``row[step_key]`` (or the
    row's index)."""

    def __init__(
        self,
        path: str | Path,
        fields: Sequence[str],
        logger: Logger | None = None,
        step_key: str | None = None,
    ) -> None:
        self.path, self.fields = Path(path), tuple(fields)
        self.logger, self.step_key = logger, step_key
        self.rows: list[Metrics] = []

    def restore(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Start again from ``rows`` (a resumed run's): the file rewritten with them; the
        TorchRL logger, which holds them already, is not written to."""
        self.rows = [dict(row) for row in rows]
        atomic_write_csv(self.path, self.rows, self.fields)

    def record(self, row: Mapping[str, Any]) -> None:
        self.rows.append(dict(row))
        atomic_write_csv(self.path, self.rows, self.fields)
        if self.logger is not None:
            step = int(row[self.step_key]) if self.step_key else len(self.rows) - 1
            for key, value in row.items():
                if key != self.step_key and isinstance(value, int | float):
                    if math.isfinite(float(value)):
                        self.logger.log_scalar(key, float(value), step=step)


class EarlyStopping:
    """Best tracking on one metric: a value improves on the best when it is below
    ``best - min_delta`` (``mode="min"``) or above ``best + min_delta`` (``mode="max"``);
    :attr:`should_stop` after ``patience`` updates in a row without improvement (never if
    ``patience`` is ``None``). ``best_round``: the round of the best value (0 before any)."""

    def __init__(
        self, patience: int | None = None, min_delta: float = 0.0, mode: str = "min"
    ) -> None:
        if mode not in ("min", "max"):
            raise ValueError(f"EarlyStopping: mode must be 'min' or 'max', got {mode!r}")
        if patience is not None and patience < 0:
            raise ValueError(f"EarlyStopping: patience must be >= 0 or None, got {patience}")
        self.patience, self.min_delta, self.mode = patience, float(min_delta), mode
        self.best = math.inf if mode == "min" else -math.inf
        self.best_round = 0
        self.bad = 0  # updates since the last improvement

    def update(self, value: float, round_: int) -> bool:
        """Take round ``round_``'s value; ``True`` if it is the new best."""
        if self.mode == "min":
            improved = value < self.best - self.min_delta
        else:
            improved = value > self.best + self.min_delta
        if improved:
            self.best, self.best_round, self.bad = value, round_, 0
        else:
            self.bad += 1
        return improved

    @property
    def should_stop(self) -> bool:
        return self.patience is not None and self.bad >= self.patience


@dataclass
class Resume:
    """A :func:`fit` run that goes on after a kill. After every round, :func:`fit` saves
    ``state()`` (the caller's: model, optimiser, scheduler and every random generator the rounds
    draw from) with its own (the round, the stopper, the rows of ``metrics.csv``, the best row)
    to ``path``, atomically. A run that finds ``path`` calls ``load(saved state)`` and goes on from
    the round after the saved one: with the same thread count, the rows and weights of an
    uninterrupted run, bit for bit. A finished run's file says so (:func:`fit` then returns its
    result without training); the caller removes it once its own outputs are written. An
    unreadable file is moved aside to ``<name>.unreadable`` with a warning, and the run starts
    over. ``config``: what the run trains by (:func:`run_identity` of it is kept in the file); a
    file of another config is an error, not a run to go on with. Written here because TorchRL's
    trainers checkpoint RL runs, not this loop."""

    path: Path
    state: Callable[[], dict]
    load: Callable[[dict], None]
    config: Mapping[str, Any] | None = None

    @property
    def identity(self) -> str:
        return run_identity(self.config or {})

    def read(self) -> dict | None:
        """The saved run, or ``None`` (none, or unreadable: moved aside)."""
        if not self.path.is_file():
            return None
        try:
            saved = torch.load(self.path, map_location="cpu", weights_only=False)
            if not isinstance(saved, dict) or "round" not in saved:
                raise ValueError("not a saved run of fit()")
        except Exception as err:  # (a damaged pickle raises many kinds)
            aside = self.path.with_name(f"{self.path.name}.unreadable")
            self.path.replace(aside)
            _log.warning(
                "%s: unreadable (%s): moved to %s; training starts over", self.path, err, aside
            )
            return None
        if saved.get("identity") != self.identity:
            raise ValueError(
                f"{self.path}: a killed run of another config (the folder's run was trained with "
                f"other settings); delete the file to start over, or use another folder"
            )
        return saved


def random_state(device: torch.device) -> dict:
    """The global random generators' states (torch's, and CUDA's on a CUDA ``device``): what a
    :class:`Resume` state holds besides the caller's own generators."""
    cuda = torch.cuda.get_rng_state_all() if device.type == "cuda" else None
    return {"torch": torch.get_rng_state(), "cuda": cuda}


def restore_random_state(state: Mapping[str, Any]) -> None:
    """Set the global random generators to a :func:`random_state`."""
    torch.set_rng_state(state["torch"])
    if state["cuda"] is not None:
        torch.cuda.set_rng_state_all(state["cuda"])


# Settings that change how fast a run goes or where it reports, not what it trains.
UNTRAINED_KEYS = ("progress", "num_threads", "follow_load", "logger")


def run_identity(config: Mapping[str, Any]) -> str:
    """The :func:`~ptdrl.config.config_key` of ``config`` without :data:`UNTRAINED_KEYS`: two
    runs with the same key train the same."""
    return config_key({k: v for k, v in config.items() if k not in UNTRAINED_KEYS})


@dataclass
class FitResult:
    """What :func:`fit` ran: ``history`` (the rows of ``metrics.csv``, round 0 first if there
    was an initial evaluation), ``best_row`` (the row of the best round, ``None`` if no round
    improved on the start), ``best`` and ``best_round`` (the monitored metric's best value and
    its round, 0 if none), ``initial`` (the initial evaluation's metrics, or ``None``),
    ``rounds_run`` and ``stopped_early``."""

    history: list[Metrics]
    best_row: Metrics | None
    best: float
    best_round: int
    initial: Metrics | None
    rounds_run: int
    stopped_early: bool


def training_device(name: str, key: str = "device") -> torch.device:
    """The device a config names (its ``key`` in errors): ``"auto"`` is CUDA if available, else
    the CPU (:func:`ptdrl.devices.resolve_device`)."""
    return resolve_device(name, key)


def fit(
    train: Callable[[int], Mapping[str, Any]],
    evaluate: Callable[[int], Mapping[str, Any]],
    *,
    rounds: int,
    monitor: str,
    stopper: EarlyStopping,
    log: MetricsCSV,
    on_best: Callable[[Metrics], None] | None = None,
    initial: Callable[[], Mapping[str, Any]] | None = None,
    finite: Sequence[str] = (),
    name: str = "training",
    round_key: str | None = "epoch",
    time_key: str = "seconds",
    best_key: str | None = None,
    postfix: Callable[[Metrics, EarlyStopping], Mapping[str, Any]] | None = None,
    bar: tqdm | None = None,
    progress: bool = True,
    resume: Resume | None = None,
) -> FitResult:
    """Run rounds ``1..rounds``: ``train(r)`` then ``evaluate(r)``, each returning the metrics
    of the round under their ``metrics.csv`` names (e.g. ``train_loss``, ``val_loss``).

    Per round: a metric named in ``finite`` that is not finite raises ``FloatingPointError``
    (``"<name>: non-finite <metric> in <round_key> <r>"``); the row ``{round_key: r} | train
    metrics | eval metrics | {time_key: seconds since the start}`` (plus ``{best_key: the best
    monitored value so far}``) goes to ``log``; the eval metric ``monitor`` updates ``stopper``
    and, on an improvement, ``on_best(row)`` runs (it saves the checkpoint); the run ends when
    ``stopper.should_stop``.

    ``initial()``, if given, evaluates the untrained model first: its metrics are row 0 (time
    0), not a candidate for the best. ``bar``: a tqdm the caller advances itself (e.g. per
    gradient step; :func:`fit` sets its postfix and closes it); by default a bar over the rounds
    (hidden unless ``progress``). ``postfix(row, stopper)``: the bar's postfix after a round.
    ``resume``: save the run after every round and go on from a saved one (:class:`Resume`).
    """
    saved = resume.read() if resume is not None else None
    best_row: Metrics | None = None
    first, finished, elapsed = 1, False, 0.0
    if saved is not None:  # a killed (or finished) run: its state, rows and stopper
        resume.load(saved["caller"])
        initial_metrics, best_row = saved["initial"], saved["best_row"]
        vars(stopper).update(saved["stopper"])
        log.restore(saved["rows"])
        first, finished, elapsed = saved["round"] + 1, saved["finished"], saved["seconds"]
        _log.info(
            "%s: going on after %s %d (%s)", name, round_key or "round", first - 1, resume.path
        )
    else:
        initial_metrics = None
        if initial is not None:
            initial_metrics = dict(initial())
            log.record(_row(round_key, 0, initial_metrics, {time_key: 0.0}))
    start = time.perf_counter() - elapsed
    own_bar = bar is None
    if own_bar:
        bar = tqdm(total=rounds, desc=f"{round_key or 'round'}s", disable=not progress)
        bar.update(first - 1)
    r = first - 1

    def save(done: bool) -> None:
        if resume is not None:
            state = {
                "round": r,
                "identity": resume.identity,
                "finished": done,
                "seconds": time.perf_counter() - start,
                "caller": resume.state(),
                "stopper": dict(vars(stopper)),
                "initial": initial_metrics,
                "best_row": best_row,
                "rows": log.rows,
            }
            atomic_torch_save(state, resume.path)

    try:
        if not finished:
            for r in range(first, rounds + 1):
                train_m = dict(train(r))
                _check_finite(train_m, finite, name, round_key, r)
                eval_m = dict(evaluate(r))
                _check_finite(eval_m, finite, name, round_key, r)
                improved = stopper.update(float(eval_m[monitor]), r)
                row = _row(round_key, r, train_m, eval_m, {time_key: time.perf_counter() - start})
                if best_key is not None:
                    row[best_key] = stopper.best
                if improved:
                    best_row = row
                    if on_best is not None:
                        on_best(row)
                log.record(row)
                if own_bar:
                    bar.update(1)
                if postfix is not None:
                    bar.set_postfix(postfix(row, stopper), refresh=False)
                if stopper.should_stop:
                    break
                save(done=False)
            save(done=True)
    finally:
        bar.close()
    return FitResult(
        history=log.rows,
        best_row=best_row,
        best=stopper.best,
        best_round=stopper.best_round,
        initial=initial_metrics,
        rounds_run=r,
        stopped_early=r < rounds,
    )


def _row(round_key: str | None, r: int, *parts: Mapping[str, Any]) -> Metrics:
    row: Metrics = {round_key: r} if round_key is not None else {}
    for part in parts:
        row.update(part)
    return row


def _check_finite(
    metrics: Mapping[str, Any], keys: Sequence[str], name: str, round_key: str | None, r: int
) -> None:
    for key in keys:
        if key in metrics and not math.isfinite(float(metrics[key])):
            raise FloatingPointError(f"{name}: non-finite {key} in {round_key or 'round'} {r}")
