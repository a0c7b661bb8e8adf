"""One ``torch.compile`` wrapper per simulator function and process (``env.compile``).

Module-level functions of the lidar and the DWA are compiled here rather than per call or per
object: the wrappers are made once, and inductor's compiled code (cached per code object) is
shared by every env of the process.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import torch


@functools.cache
def compile_once(fn: Callable[..., Any], dynamic: bool) -> Callable[..., Any]:
    """``fn`` under ``torch.compile(dynamic=dynamic)``, made once per process. A fixed-shape
    (``dynamic=False``) function recompiles for every new input shape, so callers use it for the
    full batch only."""
    return torch.compile(fn, dynamic=dynamic)
