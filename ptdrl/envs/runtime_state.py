"""The runtime state of a batched simulation, as plain tensors: what a checkpoint keeps so that
a killed run continues its episodes in flight bit for bit (issue 20, item 5).

TorchRL keeps an env's transforms in ``state_dict`` but says that "runtime environment state is
not generally serializable": the robots, crowds, plans and random generator of :class:`NavEnv`
are not. Each stateful class names its mutable attributes in a ``RUNTIME_STATE`` tuple;
:func:`capture` copies them (tensors cloned, dataclasses of tensors as dicts, generators as their
state) and :func:`restore` puts copies back into an object of the same construction (the batch
sizes must match; other sizes may differ, e.g. the padded length of the global plans). The
static parts (map, goal fields, configs, compiled kernels) are rebuilt from the config, not
saved.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

GENERATOR = "__generator__"


class RuntimeStateError(ValueError):
    """A saved runtime state that does not fit the object it is restored into."""


def _copy_out(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        return value.detach().clone()
    if isinstance(value, torch.Generator):
        return {GENERATOR: value.get_state()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _copy_out(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"runtime state of type {type(value).__name__} is not supported")


def _copy_in(current: Any, saved: Any, where: str) -> Any:
    """``saved`` as a value of ``current``'s kind (the live object's type and device)."""
    if isinstance(current, torch.Tensor):
        # Batch-first tensors: the batch must match; other sizes may differ (padded plans).
        fits = (
            isinstance(saved, torch.Tensor)
            and saved.ndim == current.ndim
            and saved.shape[:1] == current.shape[:1]
        )
        if not fits:
            got = tuple(saved.shape) if isinstance(saved, torch.Tensor) else type(saved).__name__
            raise RuntimeStateError(f"{where}: saved {got}, this env has {tuple(current.shape)}")
        return saved.to(device=current.device, dtype=current.dtype).clone()
    if isinstance(current, torch.Generator):
        if not isinstance(saved, dict) or GENERATOR not in saved:
            raise RuntimeStateError(f"{where}: no saved generator state")
        current.set_state(saved[GENERATOR])
        return current
    if dataclasses.is_dataclass(current) and not isinstance(current, type):
        if not isinstance(saved, dict):
            raise RuntimeStateError(f"{where}: saved {type(saved).__name__}, expected a mapping")
        fields = {}
        for f in dataclasses.fields(current):
            if f.name not in saved:
                raise RuntimeStateError(f"{where}.{f.name}: missing from the saved state")
            fields[f.name] = _copy_in(getattr(current, f.name), saved[f.name], f"{where}.{f.name}")
        return type(current)(**fields)  # a new object: no cached property of the old one
    if type(current) is not type(saved):
        raise RuntimeStateError(f"{where}: saved {saved!r}, this env has {current!r}")
    return saved


def capture(obj: Any) -> dict[str, Any]:
    """The attributes ``obj.RUNTIME_STATE`` names, copied (and those of ``obj.RUNTIME_CHILDREN``,
    nested)."""
    state = {name: _copy_out(getattr(obj, name)) for name in obj.RUNTIME_STATE}
    for name in getattr(obj, "RUNTIME_CHILDREN", ()):
        state[name] = capture(getattr(obj, name))
    return state


def restore(obj: Any, state: dict[str, Any], where: str = "env") -> None:
    """Put :func:`capture`'s ``state`` back into ``obj`` (built from the same config; shapes are
    checked, errors name the attribute)."""
    expected = set(obj.RUNTIME_STATE) | set(getattr(obj, "RUNTIME_CHILDREN", ()))
    if set(state) != expected:
        raise RuntimeStateError(
            f"{where}: saved attributes {sorted(state)}, this env has {sorted(expected)}"
        )
    for name in obj.RUNTIME_STATE:
        setattr(obj, name, _copy_in(getattr(obj, name), state[name], f"{where}.{name}"))
    for name in getattr(obj, "RUNTIME_CHILDREN", ()):
        restore(getattr(obj, name), state[name], f"{where}.{name}")
