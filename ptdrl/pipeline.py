"""The staged PTDRL pipeline: collect -> vae -> mdnrnn -> ddqn -> appld -> evaluate, with stage
outputs reused.

Each stage writes into ``stages_dir/<stage>-<key>/``, where ``key`` hashes the stage's own
config together with the keys of the stages it reads. So a rerun with an unchanged config reuses
every stage, a sweep over ``reward.*`` (which the world model never sees: the dataset, VAE and
MDN-RNN do not depend on the reward) shares one world model between its jobs, and a changed
crowd re-collects everything. A stage folder counts as finished once it holds ``done.json``
(written last); an unfinished one is resumed (collect, ddqn) or redone (the others).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ptdrl.collectors.stage import run_collect
from ptdrl.evaluation.stage import run_evaluate
from ptdrl.training.context_classifier import CHECKPOINT as CLASSIFIER_CHECKPOINT
from ptdrl.training.context_classifier import collect_context_data, train_context_classifier
from ptdrl.training.ddqn import CHECKPOINT as DDQN_CHECKPOINT
from ptdrl.training.ddqn_stage import run_ddqn
from ptdrl.training.mdnrnn import CHECKPOINT as MDNRNN_CHECKPOINT
from ptdrl.training.mdnrnn import encode_dataset, train_mdnrnn
from ptdrl.training.vae import CHECKPOINT as VAE_CHECKPOINT
from ptdrl.training.vae import train_vae

# Bump when the simulator's or a stage's behaviour changes under an unchanged config, so that old
# stage folders are not reused (2: global paths keep map.planning_clearance from walls everywhere).
DATA_VERSION = 2
DONE = "done.json"
STAGE_CONFIG = "stage.json"
# NavEnv groups that shape the collected data (everything but the reward).
WORLD_GROUPS = ("map", "crowd", "robot", "lidar", "costmap", "dwa", "params", "env")
NAV_GROUPS = (*WORLD_GROUPS, "reward")


def config_key(payload: Mapping[str, Any]) -> str:
    """12 hex digits of the SHA-1 of ``payload`` as canonical JSON."""
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


class StageStore:
    """Stage folders under ``root``: ``<stage>-<key>/`` with ``stage.json`` and ``done.json``."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def folder(self, stage: str, payload: Mapping[str, Any]) -> Path:
        folder = self.root / f"{stage}-{config_key(payload)}"
        folder.mkdir(parents=True, exist_ok=True)
        cfg_file = folder / STAGE_CONFIG
        if not cfg_file.exists():
            _write_json(cfg_file, payload)
        return folder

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
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1, sort_keys=True, default=str))
    os.replace(tmp, path)


def stage_configs(cfg: Mapping[str, Any]) -> dict[str, dict]:
    """The payload (hashed config) of every stage from the resolved ``conf/pipeline.yaml``."""
    world = {g: cfg[g] for g in WORLD_GROUPS}
    collect = {"version": DATA_VERSION, "world": world, "collect": cfg["collect"]}
    vae = {"collect": config_key(collect), "vae": cfg["vae"]}
    mdnrnn = {"vae": config_key(vae), "mdnrnn": cfg["mdnrnn"]}
    ddqn = {
        "mdnrnn": config_key(mdnrnn),
        "nav": {g: cfg[g] for g in NAV_GROUPS},
        "ddqn": cfg["ddqn"],
        "train_ddqn": cfg["train_ddqn"],
    }
    appld = {"version": DATA_VERSION, "world": world, "appld": cfg["appld"]}
    evaluate = {
        "ddqn": config_key(ddqn),
        "appld": config_key(appld),
        "nav": {g: cfg[g] for g in NAV_GROUPS},
        "evaluate": cfg["evaluate"],
    }
    return {
        "collect": collect,
        "vae": vae,
        "mdnrnn": mdnrnn,
        "ddqn": ddqn,
        "appld": appld,
        "evaluate": evaluate,
    }


def run_pipeline(
    cfg: Mapping[str, Any], run_dir: str | Path, log: Callable[[str], None] = print
) -> dict[str, Any]:
    """Run (or reuse) every stage; write ``pipeline.json`` and links to the stage folders in
    ``run_dir``; return ``{stage: {"folder", "reused", "wall_s", "summary"}}``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    store = StageStore(cfg["stages_dir"])
    payloads = stage_configs(cfg)
    results: dict[str, Any] = {}
    folders = {name: store.folder(name, payload) for name, payload in payloads.items()}

    def stage(name: str, body: Callable[[Path], dict]) -> dict:
        folder = folders[name]
        summary = store.summary(folder)
        t0 = time.perf_counter()
        if summary is not None:
            log(f"[pipeline] {name}: reusing {folder}")
            reused = True
        else:
            log(f"[pipeline] {name}: running in {folder}")
            summary = body(folder)
            store.finish(folder, summary)
            reused = False
        wall = time.perf_counter() - t0
        results[name] = {
            "folder": str(folder),
            "reused": reused,
            "wall_s": wall,
            "summary": summary,
        }
        _link(run_dir / name, folder)
        _write_json(run_dir / "pipeline.json", results)
        if not reused:
            log(f"[pipeline] {name}: done in {wall / 60:.1f} min")
        return summary

    def collect(folder: Path) -> dict:
        data = run_collect(cfg, cfg["collect"], folder / "dataset", bool(cfg["progress"]))
        return {"rows": int(data.shape[0]), "episodes": int(data["episode"].unique().numel())}

    def vae(folder: Path) -> dict:
        vcfg = payloads["vae"]["vae"] | {
            "data": str(folders["collect"] / "dataset"),
            "progress": bool(cfg["progress"]),
        }
        metrics = train_vae(vcfg, folder)
        return {k: v for k, v in metrics.items() if isinstance(v, int | float | str)}

    def mdnrnn(folder: Path) -> dict:
        mcfg = payloads["mdnrnn"]["mdnrnn"]
        latents = encode_dataset(
            mcfg,
            folders["collect"] / "dataset",
            folders["vae"] / VAE_CHECKPOINT,
            folder / "latents.pt",
            progress=bool(cfg["progress"]),
        )
        res = train_mdnrnn(mcfg, latents, folder, progress=bool(cfg["progress"]))
        return {k: v for k, v in res.items() if isinstance(v, int | float | str)}

    def ddqn(folder: Path) -> dict:
        dcfg = {g: cfg[g] for g in NAV_GROUPS} | dict(cfg["train_ddqn"])
        dcfg |= {
            "ddqn": cfg["ddqn"],
            "vae": str(folders["vae"] / VAE_CHECKPOINT),
            "mdnrnn": str(folders["mdnrnn"] / MDNRNN_CHECKPOINT),
            "resume": (folder / DDQN_CHECKPOINT).is_file(),
            "num_threads": cfg["num_threads"],
            "progress": cfg["progress"],
        }
        if dcfg["resume"]:
            log(f"[pipeline] ddqn: resuming {folder / DDQN_CHECKPOINT}")
        return run_ddqn(dcfg, folder)

    def appld(folder: Path) -> dict:
        acfg = dict(cfg["appld"]) | {"lidar": cfg["lidar"], "progress": bool(cfg["progress"])}
        data = collect_context_data(
            cfg,
            int(acfg["total_frames"]),
            int(acfg["batch_size"]),
            int(acfg["seed"]),
            int(acfg["min_hold"]),
            int(acfg["max_hold"]),
            progress=bool(cfg["progress"]),
        )
        res = train_context_classifier(acfg, data, folder)
        return {k: v for k, v in res.items() if isinstance(v, int | float | str)}

    def evaluate(folder: Path) -> dict:
        ecfg = {g: cfg[g] for g in NAV_GROUPS} | dict(cfg["evaluate"])
        sets = [str(s["name"]) for s in cfg["params"]["sets"]]
        ecfg["classifier"] = str(folders["appld"] / CLASSIFIER_CHECKPOINT)
        ecfg["ptdrl"] = [
            {
                "name": f"PTDRL-{len(sets)}",
                "ddqn": str(folders["ddqn"] / DDQN_CHECKPOINT),
                "vae": str(folders["vae"] / VAE_CHECKPOINT),
                "mdnrnn": str(folders["mdnrnn"] / MDNRNN_CHECKPOINT),
                "sets": sets,
            }
        ]
        ecfg["progress"] = bool(cfg["progress"])
        return run_evaluate(ecfg, folder)

    stage("collect", collect)
    stage("vae", vae)
    stage("mdnrnn", mdnrnn)
    stage("ddqn", ddqn)
    stage("appld", appld)
    stage("evaluate", evaluate)
    return results


def _link(link: Path, target: Path) -> None:
    """``link`` -> ``target`` (a symlink; replaced if present)."""
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(target.resolve(), target_is_directory=True)
