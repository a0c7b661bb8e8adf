"""The repository's Hydra configs (``conf/``) as plain dicts, for code outside a Hydra main
(notebooks, tests, benchmarks, the Gymnasium adapter), and :func:`bind`: the one way a config
section becomes a typed dataclass (YAML holds the defaults; the dataclass the types)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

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


T = TypeVar("T")


def bind(cls: type[T], values: Mapping[str, Any], section: str) -> T:
    """The dataclass ``cls`` from the config mapping ``values`` (YAML is the one source of
    defaults: every field must be given). Unknown keys, missing keys and values of the wrong type
    are errors that name the section and the key. Ints are accepted where floats are expected,
    integral floats (``1e5``) where ints are; lists become tuples for tuple fields; nested
    dataclass fields are bound from nested mappings (section ``section.key``). A ``ValueError``
    of the dataclass's own checks that does not begin with ``config '`` is prefixed with the
    section's name."""
    if not isinstance(values, Mapping):
        raise TypeError(f"config '{section}': expected a mapping, got {type(values).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(fields))
    missing = sorted(set(fields) - set(values))
    if unknown or missing:
        raise ValueError(f"config '{section}': unknown keys {unknown}, missing keys {missing}")
    hints = typing.get_type_hints(cls)
    kwargs = {
        name: _coerce(hints.get(name, Any), value, f"{section}.{name}")
        for name, value in values.items()
    }
    try:
        return cls(**kwargs)
    except ValueError as err:  # a check of the dataclass's own that names no section: this one
        if str(err).startswith("config '"):
            raise
        raise ValueError(f"config '{section}': {err}") from err


def _coerce(hint: Any, value: Any, key: str) -> Any:
    """``value`` checked against the type ``hint`` (converted where lossless)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return _coerce(option, value, key)
            except (TypeError, ValueError) as err:
                errors.append(str(err))
        raise TypeError(
            errors[0] if len(errors) == 1 else f"config '{key}': {value!r} fits no type"
        )
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return value if isinstance(value, hint) else bind(hint, value, key)
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"config '{key}': expected true/false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise TypeError(f"config '{key}': expected an integer, got {value!r}")
        return value
    if hint is float:
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise TypeError(f"config '{key}': expected a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"config '{key}': expected a string, got {value!r}")
        return value
    if origin is tuple:
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise TypeError(f"config '{key}': expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{key}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise TypeError(f"config '{key}': expected {len(args)} values, got {value!r}")
        return tuple(
            _coerce(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    return value  # mappings, lists of mappings, Literal...: checked by the dataclass itself


def require(section: str, obj: Any, checks: Mapping[str, tuple[bool, str]]) -> None:
    """Raise ``ValueError`` naming ``section.field``, its value and what is allowed for the first
    field of ``obj`` whose check fails; ``checks`` maps a field to ``(ok, allowed)``. Write the
    checks as comparisons that hold for good values: NaN fails every comparison."""
    for name, (ok, allowed) in checks.items():
        if not ok:
            raise ValueError(f"{section}.{name} must be {allowed}, got {getattr(obj, name)}")


def config_key(payload: Mapping[str, Any]) -> str:
    """12 hex digits of the SHA-1 of ``payload`` as canonical JSON, in which a whole float is
    its integer: ``reward.w=1`` on the command line (an int) keys as the config's ``w: 1.0``
    (the stages bind both to the same value). Since 2026-12-25; folders keyed before are
    recomputed once."""
    text = json.dumps(_whole_floats_as_ints(payload), sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _whole_floats_as_ints(value: Any) -> Any:
    """``value`` with every float that is a whole number replaced by that int, recursively
    through mappings and lists."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, Mapping):
        return {k: _whole_floats_as_ints(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_whole_floats_as_ints(v) for v in value]
    return value
