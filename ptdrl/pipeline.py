"""The staged PTDRL pipeline: collect -> vae -> mdnrnn -> appld -> baselines -> ddqn -> evaluate,
with stage outputs reused.

Each stage writes into ``stages_dir/<stage>-<key>/``, where ``key`` hashes the stage's own
config together with the keys of the stages it reads. So a rerun with an unchanged config reuses
every stage, a sweep over ``reward.*`` (which the world model never sees: the dataset, VAE and
MDN-RNN do not depend on the reward) shares one world model between its jobs, and a changed
crowd re-collects everything. A stage folder counts as finished once it holds ``done.json``
(written last); an unfinished one is resumed (collect, ddqn, applr: from their checkpoints) or
redone (the others). Concurrent jobs (a parallel launcher, SLURM jobs on a shared file system)
that need the same stage take turns on its lock: one computes it, the others wait and reuse it.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ptdrl.config import config_key
from ptdrl.io import atomic_write_json
from ptdrl.params import inline_parameter_config
from ptdrl.provenance import git_state
from ptdrl.stage_lock import StageLock
from ptdrl.stages import STAGES, WORLD_GROUPS, nav_config, stage_module

# Bump when the simulator's or a stage's behaviour changes under an unchanged config, so that old
# stage folders are not reused (2: global paths keep map.planning_clearance from walls everywhere).
DATA_VERSION = 2
DONE = "done.json"
STAGE_CONFIG = "stage.json"
_log = logging.getLogger(__name__)


class StageStore:
    """Stage folders under ``root``: ``<stage>-<key>/`` with ``stage.json`` and ``done.json``."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"config 'stages_dir': {self.root} is a file, not a folder")

    def folder(self, stage: str, payload: Mapping[str, Any]) -> Path:
        folder = self.root / f"{stage}-{config_key(payload)}"
        cfg_file = folder / STAGE_CONFIG
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if not cfg_file.exists():
                # A finished stage whose stage.json went missing: the code that computed it is
                # not known, and the code of now would be a false record of it.
                finished = (folder / DONE).exists()
                record = {"config": payload, "git": None if finished else git_state()}
                _write_json(cfg_file, record)
        except PermissionError as err:  # (a read-only stages_dir: reusing stages needs no write)
            raise ValueError(
                f"config 'stages_dir': cannot write the {stage} stage's folder {folder} "
                f"({err.strerror}); the pipeline writes every stage it computes there: set "
                f"stages_dir to a folder you can write"
            ) from err
        return folder

    @staticmethod
    def git(folder: Path) -> dict | None:
        """The git state recorded in ``folder``'s ``stage.json`` (the code that started it)."""
        file = folder / STAGE_CONFIG
        try:
            return json.loads(file.read_text()).get("git")
        except (OSError, json.JSONDecodeError, AttributeError) as err:
            if file.exists():  # (a missing one is recorded as unknown where it goes missing)
                _log.warning("%s: unreadable (%s): the code that computed it is unknown", file, err)
            return None

    @staticmethod
    def summary(folder: Path) -> dict | None:
        """The ``done.json`` of a finished stage, else ``None``."""
        done = folder / DONE
        if not done.is_file():
            return None
        try:
            return json.loads(done.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{done}: unreadable stage summary ({err}); delete the file") from err

    @staticmethod
    def finish(folder: Path, summary: Mapping[str, Any]) -> None:
        _write_json(folder / DONE, summary)


def _write_json(path: Path, payload: Any) -> None:
    atomic_write_json(path, payload, indent=1, sort_keys=True, default=str)


# Keys of a stage's section that do not change what it computes: how fast it runs and where it
# reports (a changed thread count or logger reuses the stage).
UNKEYED = ("num_threads", "logger")
# Keys added to a stage's section later whose null is what the stage did before: left out when
# null, so that the stage folders computed before they existed are reused.
SECTION_UNKEYED_IF_NULL = ("maps", "ddqn_weights")


def _section(cfg: Mapping[str, Any], stage: str) -> dict:
    """The stage's section as it enters the stage key: without the :data:`UNKEYED` keys (and
    the :data:`SECTION_UNKEYED_IF_NULL` ones that are null)."""
    return {
        k: v
        for k, v in cfg[stage].items()
        if k not in UNKEYED and not (k in SECTION_UNKEYED_IF_NULL and v is None)
    }


# Config keys added later whose null is what the stages did before (dotted paths): left out of
# the stage keys when null, so that the stage folders computed before they existed are reused.
UNKEYED_IF_NULL = ("map.pool", "map.places", "env.episode.route_speed")


def _without(groups: Mapping[str, Any], path: str, only_if_null: bool) -> dict[str, Any]:
    """``groups`` (nested mappings) without the dotted ``path`` (only where it is null, with
    ``only_if_null``); copies the mappings it changes."""
    head, _, rest = path.partition(".")
    if head not in groups:
        return dict(groups)
    out = dict(groups)
    if rest:
        if isinstance(groups[head], Mapping):
            out[head] = _without(groups[head], rest, only_if_null)
    elif not only_if_null or groups[head] is None:
        del out[head]
    return out


def _map_keyed(groups: Mapping[str, Any], drives_pool: bool) -> dict[str, Any]:
    """``groups`` with the :data:`UNKEYED_IF_NULL` keys left out when null, and ``map.pool``
    also for stages that drive the map group's own map (appld, baselines, evaluate; only collect
    and the tuner stages drive the pool)."""
    out = dict(groups)
    for path in UNKEYED_IF_NULL:
        out = _without(out, path, only_if_null=True)
    return out if drives_pool else _without(out, "map.pool", only_if_null=False)


def stage_configs(cfg: Mapping[str, Any]) -> dict[str, dict]:
    """The payload (hashed config) of every stage from the resolved ``conf/pipeline.yaml``: its
    own section, the config groups it depends on and the keys of the stages it reads. The
    ``params`` group enters by value (its sets, inline), so a stage is keyed by the sets it used
    and an invalid selection or user file is an error here, before any stage runs."""
    cfg = {**cfg, "params": inline_parameter_config(cfg["params"])}
    world = _map_keyed({g: cfg[g] for g in WORLD_GROUPS}, drives_pool=False)
    world_pool = _map_keyed({g: cfg[g] for g in WORLD_GROUPS}, drives_pool=True)
    nav, nav_pool = (_map_keyed(nav_config(cfg), pooled) for pooled in (False, True))
    collect = {"version": DATA_VERSION, "world": world_pool, "collect": _section(cfg, "collect")}
    vae = {"collect": config_key(collect), "vae": _section(cfg, "vae")}
    mdnrnn = {"vae": config_key(vae), "mdnrnn": _section(cfg, "mdnrnn")}
    appld = {"version": DATA_VERSION, "world": world, "appld": _section(cfg, "appld")}
    baselines = {
        "version": DATA_VERSION,
        "world": world,
        "reward": cfg["reward"],
        "baselines": _section(cfg, "baselines"),
    }
    ddqn = {
        "mdnrnn": config_key(mdnrnn),
        "baselines": config_key(baselines),  # the learning curve's lines
        "nav": nav_pool,
        "ddqn": _section(cfg, "ddqn"),
    }
    applr: dict[str, Any] = {"enabled": False}  # off: one empty stage folder for every job
    if cfg["applr"]["enabled"]:
        applr = {
            "mdnrnn": config_key(mdnrnn),
            "baselines": config_key(baselines),  # the learning curve's lines
            "nav": nav_pool,
            "applr": _section(cfg, "applr"),
        }
    evaluate = {
        "ddqn": config_key(ddqn),
        "appld": config_key(appld),
        "baselines": config_key(baselines),
        "nav": nav,
        "evaluate": _section(cfg, "evaluate"),
    }
    if cfg["applr"]["enabled"]:  # (only then: a pipeline without it keeps its evaluate key)
        evaluate["applr"] = config_key(applr)
    return {
        "collect": collect,
        "vae": vae,
        "mdnrnn": mdnrnn,
        "ddqn": ddqn,
        "applr": applr,
        "appld": appld,
        "baselines": baselines,
        "evaluate": evaluate,
    }


def run_pipeline(
    cfg: Mapping[str, Any], run_dir: str | Path, log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Run (or reuse) every stage of :data:`ptdrl.stages.STAGES` in order, each through its
    ``run(cfg, folder, inputs)`` with the folders of the stages it reads; write
    ``pipeline.json`` and links to the stage folders in ``run_dir``; return
    ``{stage: {"folder", "reused", "wall_s", "summary", "git"}}`` (``git``: the commit and dirty
    flag of the code that computed the stage). Progress goes to ``log`` (default: this module's
    :mod:`logging` logger, which a Hydra job writes to its log file)."""
    log = log or _log.info
    for name in STAGES:  # every section checked at launch, before an hour of work
        stage_module(name).check(cfg)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    store = StageStore(cfg["stages_dir"])
    lock_cfg = {k: float(v) for k, v in cfg["stage_lock"].items()}
    payloads = stage_configs(cfg)
    folders = {name: store.folder(name, payload) for name, payload in payloads.items()}
    results: dict[str, Any] = {}
    for name in STAGES:
        module = stage_module(name)
        folder = folders[name]
        summary = store.summary(folder)
        t0 = time.perf_counter()
        if summary is None:
            # One job computes a stage; the others wait for it and reuse it (a killed holder's
            # lock is taken over, ptdrl/stage_lock.py).
            with StageLock(folder, log=log, **lock_cfg) as lock:
                summary = store.summary(folder)  # finished while this job waited
                if summary is None:
                    log(f"[pipeline] {name}: running in {folder}")
                    inputs = {dep: folders[dep] for dep in module.INPUTS}
                    summary = module.run(cfg, folder, inputs)
                    lock.check_held()
                    store.finish(folder, summary)
                    reused = False
                else:
                    reused = True
        else:
            reused = True
            StageLock(folder, log=log, **lock_cfg).clear_stale()  # a holder killed after finishing
        if reused:
            log(f"[pipeline] {name}: reusing {folder}")
        wall = time.perf_counter() - t0
        results[name] = {
            "folder": str(folder),
            "reused": reused,
            "wall_s": wall,
            "summary": summary,
            "git": git_state() if not reused else store.git(folder),
        }
        _link(run_dir / name, folder)
        _write_json(run_dir / "pipeline.json", results)
        if not reused:
            log(f"[pipeline] {name}: done in {wall / 60:.1f} min")
    return results


def _link(link: Path, target: Path) -> None:
    """``link`` -> ``target`` (a symlink; replaced if present)."""
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(target.resolve(), target_is_directory=True)
