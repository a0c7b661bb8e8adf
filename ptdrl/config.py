"""The repository's Hydra configs (``conf/``) as plain dicts, for code outside a Hydra main:
notebooks, tests, benchmarks, the Gymnasium adapter."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import ptdrl

CONF_DIR = Path(ptdrl.__file__).resolve().parents[1] / "conf"


def compose_config(name: str = "nav", overrides: Sequence[str] | None = None) -> dict:
    """The resolved ``conf/<name>.yaml`` with Hydra ``overrides`` (``hydra.compose``). Works
    inside a running Hydra app too (its global state is restored afterwards)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.initialize import get_gh_backup, restore_gh_from_backup
    from omegaconf import OmegaConf

    backup = get_gh_backup()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            cfg = compose(config_name=name, overrides=list(overrides or []))
    finally:
        restore_gh_from_backup(backup)
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
