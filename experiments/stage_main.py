"""The one shape of every stage's entry point: ``experiments/<stage>.py`` is this Hydra main over
``conf/<stage>.yaml``, calling ``ptdrl.stages.<stage>.run(cfg, run folder, inputs)``.

Paths given on the command line (``inputs.*``, ``map.path``, ``map.routes``, ``params.file``, the
``evaluate.ptdrl`` checkpoints, the pipeline's ``stages_dir``) are relative to the launch directory; they are made absolute
here, because the stages run inside Hydra's run folder.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue

from ptdrl.stages import stage_module

CONF = Path(__file__).resolve().parents[1] / "conf"

log = logging.getLogger(__name__)


def absolute_paths(cfg: dict) -> dict:
    """``cfg`` with its launch-relative paths made absolute (in place)."""
    path = (cfg.get("map") or {}).get("path")
    if path and not str(path).startswith("pkg://"):  # pkg://: a map shipped in ptdrl/maps/
        cfg["map"]["path"] = to_absolute_path(path)
    routes = (cfg.get("map") or {}).get("routes")  # a routes file (not null, auto or pkg://)
    if routes and routes != "auto" and not str(routes).startswith("pkg://"):
        cfg["map"]["routes"] = to_absolute_path(routes)
    if (cfg.get("params") or {}).get("file"):
        cfg["params"]["file"] = to_absolute_path(cfg["params"]["file"])
    if "stages_dir" in cfg:
        cfg["stages_dir"] = to_absolute_path(cfg["stages_dir"])
    cfg["inputs"] = {k: to_absolute_path(str(v)) for k, v in (cfg.get("inputs") or {}).items() if v}
    for entry in (cfg.get("evaluate") or {}).get("ptdrl") or []:
        for key in ("ddqn", "vae", "mdnrnn"):
            if entry.get(key):
                entry[key] = to_absolute_path(entry[key])
        if isinstance(entry.get("params"), dict) and entry["params"].get("file"):
            entry["params"]["file"] = to_absolute_path(entry["params"]["file"])
    return cfg


def resolved(cfg: DictConfig) -> dict:
    """The resolved config as a dict; a mandatory value left unset (``???``, e.g. ``inputs.vae`` or
    ``params.file``) is an error that names the key and how to give it."""
    try:
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    except MissingMandatoryValue as err:
        key = err.full_key
        raise SystemExit(
            f"config '{key}' is not set: give {key}=<value> on the command line (see "
            f"conf/ for what it expects)"
        ) from None


def stage_main(name: str) -> Callable[[], None]:
    """The Hydra main of stage ``name``."""

    # An absolute path: Hydra reads a relative one against the calling module ('stage_main',
    # not __main__), as a Python package 'conf'.
    @hydra.main(version_base=None, config_path=str(CONF), config_name=name)
    def main(cfg: DictConfig) -> None:
        c = absolute_paths(resolved(cfg))
        out = HydraConfig.get().runtime.output_dir
        summary = stage_module(name).run(c, out, c["inputs"])
        log.info("%s: %s", name, json.dumps(summary, indent=1, default=str))
        log.info("wrote %s", out)

    return main
