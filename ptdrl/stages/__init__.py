"""The eight stages of PTDRL, one module each, all of one shape.

Every stage module defines ``NAME`` (its name in the config, the stage folder, ``conf/stage/`` and
``experiments/``), ``INPUTS`` (the stages whose output folders it reads),

    check(cfg) -> its section bound to a dataclass (unknown, missing, mistyped keys: errors)
    run(cfg, out_dir, inputs) -> summary

``cfg`` is the resolved config (``conf/<stage>.yaml`` or ``conf/pipeline.yaml``, absolute paths):
the NavEnv groups (``map``, ``crowd``, ...), the stage's own section ``cfg[NAME]`` and
``progress``. ``inputs`` maps each of ``INPUTS`` to that stage's output folder (or, for a user
on the command line, to the artifact file itself). ``summary`` is a JSON-able dict; the pipeline
stores it as the stage folder's ``done.json``.

    collect -> vae -> mdnrnn -> ddqn -> evaluate     appld -> evaluate     baselines -> ddqn, evaluate
                           mdnrnn -> applr -> evaluate   (the continuous baseline; off unless applr.enabled)
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

STAGES = ("collect", "vae", "mdnrnn", "appld", "baselines", "ddqn", "applr", "evaluate")
# NavEnv groups that shape the collected data (everything but the reward).
WORLD_GROUPS = ("map", "crowd", "robot", "lidar", "costmap", "dwa", "safety", "params", "env")
NAV_GROUPS = (*WORLD_GROUPS, "reward", "tuner")


def stage_module(name: str) -> ModuleType:
    """The module of stage ``name`` (``ptdrl.stages.<name>``)."""
    if name not in STAGES:
        raise ValueError(f"unknown stage {name!r} (stages: {', '.join(STAGES)})")
    return importlib.import_module(f"ptdrl.stages.{name}")


def nav_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The NavEnv groups of a resolved config (``conf/nav.yaml``'s shape)."""
    return {g: cfg[g] for g in NAV_GROUPS}


def artifact(inputs: Mapping[str, str | Path], stage: str, filename: str) -> Path:
    """The file ``filename`` that stage ``stage`` wrote: ``inputs[stage]`` is its output folder
    (or the file itself). A missing input or file is an error naming both."""
    if not inputs.get(stage):
        raise ValueError(f"input '{stage}' is missing: give inputs.{stage}=<its run folder>")
    path = Path(inputs[stage])
    if path.is_dir():
        path = path / filename
    if not path.exists():
        raise FileNotFoundError(f"input '{stage}': {path} does not exist (expected {filename})")
    return path
