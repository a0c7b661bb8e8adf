"""The DWA's wavefront: batched 4-connected grid distances on the local cost-map (ROS
``MapGrid``), in torch (any device) or as a numba kernel on CPU
(:mod:`~ptdrl.envs.navstack.wavefront_cpu`)."""

from __future__ import annotations

import functools

import torch

UNREACHABLE = 10_000  # wavefront value of cells the wavefront does not reach (cells)


def wavefront(
    traversable: torch.Tensor, seeds: torch.Tensor, max_rounds: int = 4, backend: str = "auto"
) -> torch.Tensor:
    """4-connected BFS distance (cells, int16) from ``seeds`` through ``traversable`` cells;
    ``UNREACHABLE`` where not reached. ``traversable [B, S, S]`` bool, ``seeds [..., B, S, S]``
    bool (leading dims: several fields on the same grids, e.g. path and goal). Seeds on blocked
    cells are ignored (ROS ``MapGrid``).

    Instead of one BFS ring per iteration (tens of passes over the grid), each round runs exact
    1D min-plus transforms along rows, then along columns: ``d(x) = min over x' in x's free run
    of d(x') + |x - x'|``, so a round carries distances along whole straight runs and a path with
    ``k`` turns is exact after ``ceil((k + 1) / 2)`` rounds. Rounds stop when nothing changes or
    after ``max_rounds``; cells that would need more turns keep an upper bound (or
    ``UNREACHABLE``), which only makes the DWA more cautious.

    Each 1D transform is a forward and a backward doubling scan (shifts ``1, 2, 4, ... < S``):
    ``d(x) = min(d(x), d(x - k) + pen_k(x))``, where ``pen_k(x)`` is ``k`` when the cells from
    ``x - k`` to ``x`` are all free and in one row (or column), and a value too large to ever win
    otherwise. Grids are flattened row-major, so a column shift is a shift by ``k * S`` and no
    transposes are needed; int16 halves the memory traffic of int32. (Written here because no
    library offers a batched grid distance transform on torch.)

    ``backend``: ``"torch"`` (this), ``"numba"`` (:mod:`~ptdrl.envs.navstack.wavefront_cpu`: the
    same sweeps as a compiled CPU kernel, the same distances, ~2x faster) or ``"auto"``: numba on
    CPU, torch elsewhere.
    """
    b, s = traversable.shape[0], traversable.shape[-1]
    if UNREACHABLE + BLOCKED_STEP + s > torch.iinfo(torch.int16).max:
        raise ValueError(f"wavefront: rows of {s} cells overflow the int16 candidates")
    if backend not in ("auto", "torch", "numba"):
        raise ValueError(f"wavefront: backend must be auto, torch or numba, got {backend!r}")
    lead = seeds.shape[:-3]
    # (Arithmetic, not torch.where: where / masked_fill are several times slower on CPU.)
    dist = (~(seeds & traversable)).to(torch.int16).mul_(UNREACHABLE).reshape(*lead, b, s * s)
    if backend == "numba" or (backend == "auto" and dist.device.type == "cpu"):
        from ptdrl.envs.navstack.wavefront_cpu import wavefront_cpu  # (numba loads on first use)

        return wavefront_cpu(dist.view(-1, b, s, s), traversable, max_rounds, BLOCKED_STEP).view(
            *lead, b, s, s
        )
    blocked = (~traversable).reshape(b, s * s).to(torch.int16)
    axes = (_scan_penalties(blocked, s, 1), _scan_penalties(blocked, s, s))
    cand = torch.empty_like(dist)
    for r in range(max_rounds):
        # (Round 0 always changes the seeds' grid: only later rounds can end early.)
        before = dist.clone() if 0 < r < max_rounds - 1 else None
        for penalties in axes:
            for d, pen in penalties:  # forward: from x - k to x
                torch.add(dist[..., :-d], pen[:, d:], out=cand[..., d:])
                torch.minimum(dist[..., d:], cand[..., d:], out=dist[..., d:])
            for d, pen in penalties:  # backward: from x + k to x, the span that pen[x + k] checks
                torch.add(dist[..., d:], pen[:, d:], out=cand[..., :-d])
                torch.minimum(dist[..., :-d], cand[..., :-d], out=dist[..., :-d])
        if before is not None and torch.equal(dist, before):
            break
    # Blocked cells stay UNREACHABLE (their penalties block every shift into them).
    return dist.view(*lead, b, s, s)


# Penalty of a step across a blocked cell or a row end (both wavefront backends): a candidate
# d + BLOCKED_STEP exceeds every distance (<= UNREACHABLE), so it never wins; UNREACHABLE +
# BLOCKED_STEP + S fits int16.
BLOCKED_STEP = 1 << 14


def _scan_penalties(blocked: torch.Tensor, s: int, stride: int) -> list[tuple[int, torch.Tensor]]:
    """Shifts and penalties of the doubling scans along rows (``stride`` 1) or columns
    (``stride`` S) of ``blocked [B, S * S]`` (int16 0/1, grids flattened row-major): for each
    ``k = 1, 2, 4, ... < S`` the pair ``(k * stride, pen [B, S * S] int16)`` with ``pen[x] = k``
    if the ``k + 1`` cells ``x - k * stride, ..., x`` are all free and on one line, else at least
    ``BLOCKED_STEP``. Entries ``x < k * stride`` are unset (no scan reads them). Built by doubling
    too: ``pen_2k[x] = max(pen_k[x], pen_k[x - k]) + k``."""
    pen = torch.empty_like(blocked)
    span = blocked[:, stride:] | blocked[:, :-stride]
    if stride == 1:  # a row's first cell does not continue the row before it
        span |= _row_starts(blocked.shape[-1], s, blocked.device)[1:]
    torch.mul(span, BLOCKED_STEP, out=pen[:, stride:]).add_(1)
    out = [(stride, pen)]
    k = 1
    while 2 * k < s:
        d = k * stride
        nxt = torch.empty_like(blocked)
        torch.maximum(pen[:, 2 * d :], pen[:, d:-d], out=nxt[:, 2 * d :]).add_(k)
        k, pen = 2 * k, nxt
        out.append((k * stride, pen))
    return out


@functools.cache
def _row_starts(n: int, s: int, device: torch.device) -> torch.Tensor:
    """int16 flags ``[n]`` of the first cell of each row of grids flattened row-major with rows
    of ``s`` cells (a constant, built once per shape)."""
    return (torch.arange(n, device=device) % s == 0).to(torch.int16)
