"""Table lookups used in every simulator step (maps, lidar, cost-map, DWA), and a batch's rows.

On CPU, ``table.reshape(-1)[index]`` (advanced indexing) costs several times more than
``index_select`` for the same gather: about 130 us against 25 us for 32k lookups into a 500k-cell
map on this project's 2-core machine (``benchmarks/world_step.py`` spends much of its time there).
Both give identical results, on CPU and CUDA. Under ``torch.compile`` it is the other way round:
inductor fuses an indexed load into the surrounding loop but calls ``index_select`` as a kernel
of its own, so compiled code indexes.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

import torch

T = TypeVar("T")


def take(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table.reshape(-1)[index]``: the flat entries at integer ``index`` (any shape, int64 or
    int32), shaped like ``index``."""
    if torch.compiler.is_compiling():
        return table.reshape(-1)[index]
    return table.reshape(-1).index_select(0, index.reshape(-1)).view(index.shape)


def take_rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]`` for a 2D ``table [N, C]`` and integer ``index [...]``: ``[..., C]``."""
    return table.index_select(0, index.reshape(-1)).view(*index.shape, table.shape[1])


def select_rows(batch: T, rows: torch.Tensor) -> T:
    """A copy of the dataclass ``batch`` (e.g. a ``LocalCostmap`` or ``GlobalPlan``) holding the
    envs ``rows [K]`` only: every tensor field, and every tensor a ``cached_property`` already
    holds, indexed along its first (env) dim; other fields are shared."""
    names = {f.name for f in dataclasses.fields(batch)}
    sub = dataclasses.replace(
        batch,
        **{
            f.name: getattr(batch, f.name).index_select(0, rows)
            for f in dataclasses.fields(batch)
            if isinstance(getattr(batch, f.name), torch.Tensor)
        },
    )
    for key, value in vars(batch).items():
        if key not in names and isinstance(value, torch.Tensor):
            vars(sub)[key] = value.index_select(0, rows)
    return sub
