"""CPU kernel of the DWA's wavefront (:func:`ptdrl.envs.navstack.wavefront.wavefront`), compiled with
numba: the same rounds of row and column min-plus sweeps, so the same distances to the cell.

Why a kernel of our own: on CPU the torch version is a few hundred whole-tensor passes (doubling
shifts) and was the largest single cost of an env step; a sequential sweep per grid line does
the same in one pass, vectorised across the lines, and numba runs the grids in parallel. No
library offers a batched, obstacle-aware grid distance transform (scipy's ignore obstacles, and
scikit-image's MCP is one grid per call). CUDA tensors keep the torch version.
"""

from __future__ import annotations

import numba
import numpy as np
import torch
from numba import njit, prange


@njit(cache=True, boundscheck=False)
def _sweep_lines(d: np.ndarray, pen_down: np.ndarray, pen_up: np.ndarray) -> None:
    """Exact 1D min-plus transform of ``d [S, S]`` along its first axis, in place: a forward then
    a backward sweep, each vectorised across the second axis. ``pen_down[y, x]`` is 1 if the step
    from ``y - 1`` to ``y`` stays on free cells (else ``blocked_step``), ``pen_up[y, x]`` the same
    from ``y + 1``."""
    s = d.shape[0]
    for y in range(1, s):
        for x in range(s):
            d[y, x] = min(d[y, x], d[y - 1, x] + pen_down[y, x])
    for y in range(s - 2, -1, -1):
        for x in range(s):
            d[y, x] = min(d[y, x], d[y + 1, x] + pen_up[y, x])


@njit(cache=True, boundscheck=False)
def _step_penalties(
    free: np.ndarray, pen_down: np.ndarray, pen_up: np.ndarray, blocked_step: int
) -> None:
    """The penalties of :func:`_sweep_lines` along the first axis of ``free [S, S]``: 1 for a
    step between free cells, ``blocked_step`` otherwise."""
    s = free.shape[0]
    for x in range(s):
        pen_down[0, x] = blocked_step
        pen_up[s - 1, x] = blocked_step
    for y in range(1, s):
        for x in range(s):
            step = 1 if free[y, x] and free[y - 1, x] else blocked_step
            pen_down[y, x] = step
            pen_up[y - 1, x] = step


@njit(cache=True, boundscheck=False)
def _transpose(src: np.ndarray, dst: np.ndarray) -> None:
    """``dst[:] = src.T`` for square grids (explicit loops: numba copies strided views slowly)."""
    s = src.shape[0]
    for y in range(s):
        for x in range(s):
            dst[x, y] = src[y, x]


@njit(cache=True, parallel=True, boundscheck=False)
def _wavefront_kernel(
    dist: np.ndarray, free: np.ndarray, max_rounds: int, blocked_step: int
) -> None:
    """``dist [F, B, S, S]`` int16 (0 at seeds, UNREACHABLE elsewhere) to wavefront distances in
    place; ``free [B, S, S]`` bool. The grids' step penalties, then one task per field and grid:
    its rounds (row sweeps on the transposed grid, then column sweeps), stopping early like the
    torch version (after a middle round that changed nothing)."""
    f, b, s = dist.shape[0], dist.shape[1], dist.shape[2]
    pens = np.empty((b, 4, s, s), dtype=np.int16)
    for j in prange(b):
        free_t = np.empty((s, s), dtype=np.bool_)
        _transpose(free[j], free_t)
        _step_penalties(free[j], pens[j, 0], pens[j, 1], blocked_step)  # columns
        _step_penalties(
            free_t, pens[j, 2], pens[j, 3], blocked_step
        )  # rows, on the transposed grid
    for g in prange(f * b):
        d, pen = dist[g // b, g % b], pens[g % b]
        grid_t = np.empty((s, s), dtype=np.int16)
        for r in range(max_rounds):
            check = 0 < r < max_rounds - 1
            before = d.copy() if check else np.empty((0, 0), dtype=np.int16)
            _transpose(d, grid_t)
            _sweep_lines(grid_t, pen[2], pen[3])
            _transpose(grid_t, d)
            _sweep_lines(d, pen[0], pen[1])
            if check and np.array_equal(d, before):
                break


def wavefront_cpu(
    dist: torch.Tensor, traversable: torch.Tensor, max_rounds: int, blocked_step: int
) -> torch.Tensor:
    """Run the kernel on ``dist [F, B, S, S]`` (int16, contiguous, CPU; changed in place) with
    ``traversable [B, S, S]`` bool, on torch's number of intra-op threads; ``blocked_step``: the
    penalty of a step into or out of a blocked cell (the torch version's ``BLOCKED_STEP``).
    Returns ``dist``."""
    torch_threads = torch.get_num_threads()
    threads = min(torch_threads, numba.config.NUMBA_NUM_THREADS)
    if numba.get_num_threads() != threads:
        numba.set_num_threads(threads)
    _wavefront_kernel(dist.numpy(), traversable.contiguous().numpy(), max_rounds, blocked_step)
    # Numba's first parallel call starts its OpenMP pool, which sets the process's OpenMP thread
    # count (torch's intra-op threads) to all cores: a stage's num_threads would be lost.
    if torch.get_num_threads() != torch_threads:
        torch.set_num_threads(torch_threads)
    return dist
