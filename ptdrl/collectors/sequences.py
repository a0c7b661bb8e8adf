"""Fixed-length windows of consecutive steps that never cross an episode boundary.

A dataset row is one control step of some episode (``episode``: global id, ``step``: index in
the episode); rows may be interleaved across envs. :func:`sort_by_episode` orders them by
``(episode, step)``; a *segment* is then a run of rows of one episode with consecutive steps
(a gap in ``step``, e.g. a dropped row, starts a new segment). A window of ``length = T + 1``
rows inside one segment gives ``T`` transitions ``(z_t, a_t) -> z_{t+1}``.

Training batches come from TorchRL's ``SliceSampler`` (``traj_key`` = the segment id,
``strict_length=True``) over a storage of the sorted rows: it draws a segment uniformly among
those at least ``length`` long, then a start uniformly inside it. Evaluation uses
:func:`episode_chunks`, which covers every transition exactly once.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SliceSampler

SEGMENT_KEY = "segment"
VALID_KEY = "valid"


def sort_by_episode(data: TensorDictBase) -> TensorDictBase:
    """The rows of ``data`` ``[N]`` (with ``episode``, ``step``) ordered by ``(episode, step)``."""
    episode, step = data.get("episode").reshape(-1), data.get("step").reshape(-1)
    order = torch.argsort(step, stable=True)
    order = order[torch.argsort(episode[order], stable=True)]
    return data[order]


def segment_ids(episode: torch.Tensor, step: torch.Tensor) -> torch.Tensor:
    """Run ids ``[N]`` (0, 1, ...) of rows sorted by ``(episode, step)``: a new run starts where
    the episode changes or ``step`` does not advance by exactly 1. Raises on unsorted rows or a
    repeated ``(episode, step)``."""
    episode, step = episode.reshape(-1).long(), step.reshape(-1).long()
    if episode.numel() == 0:
        return torch.zeros(0, dtype=torch.long)
    same = episode[1:] == episode[:-1]
    dstep = step[1:] - step[:-1]
    if bool((episode[1:] < episode[:-1]).any()) or bool((same & (dstep < 0)).any()):
        raise ValueError("rows are not sorted by (episode, step): use sort_by_episode first")
    if bool((same & (dstep == 0)).any()):
        i = int(torch.nonzero(same & (dstep == 0))[0, 0])
        raise ValueError(f"repeated row: episode {int(episode[i])} step {int(step[i])} twice")
    new = torch.cat([torch.ones(1, dtype=torch.bool), ~same | (dstep != 1)])
    return torch.cumsum(new.long(), 0) - 1


def window_starts(episode: torch.Tensor, step: torch.Tensor, length: int = 33) -> torch.Tensor:
    """Indices ``i`` (into rows sorted by ``(episode, step)``) such that rows ``i .. i+length-1``
    belong to one episode with consecutive steps: the valid window starts, ascending."""
    if length < 1:
        raise ValueError(f"window length must be >= 1, got {length}")
    seg = segment_ids(episode, step)
    n = seg.numel()
    if n < length:
        return torch.zeros(0, dtype=torch.long)
    return torch.nonzero(seg[length - 1 :] == seg[: n - length + 1]).reshape(-1)


class WindowSampler:
    """Seeded batches of windows ``[batch_size, seq_len + 1]`` of the rows of ``data``.

    Args:
        data: rows ``[N]`` in any order with ``episode`` and ``step`` (and whatever else the
            windows should carry, e.g. ``z`` and ``action_feat``); sorted here.
        seq_len: ``T``, transitions per window (the window holds ``T + 1`` rows).
        batch_size: windows per batch.
        seed: seeds the sampler's own ``torch.Generator`` (the global RNG is untouched).
        device: where the storage (and so the batches) live.

    ``sample()`` returns a TensorDict ``[batch_size, T + 1]`` of the data's keys plus the
    segment id; steps increase by 1 along each window and the episode is constant.
    """

    def __init__(
        self,
        data: TensorDictBase,
        seq_len: int = 32,
        batch_size: int = 32,
        seed: int = 0,
        device: torch.device | str | None = None,
    ) -> None:
        self.seq_len, self.batch_size = seq_len, batch_size
        rows = sort_by_episode(data).to_tensordict()
        rows.set(SEGMENT_KEY, segment_ids(rows.get("episode"), rows.get("step")))
        self.starts = window_starts(rows.get("episode"), rows.get("step"), seq_len + 1)
        if self.starts.numel() == 0:
            raise ValueError(
                f"no episode has {seq_len + 1} consecutive steps: nothing to sample "
                f"(rows: {rows.shape[0]})"
            )
        self.rows = rows
        generator = torch.Generator().manual_seed(int(seed))
        self.generator = generator  # (the buffer's sampler draws from it: its state resumes it)
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(rows.shape[0], device=device or "cpu"),
            sampler=SliceSampler(
                slice_len=seq_len + 1,
                traj_key=SEGMENT_KEY,
                strict_length=True,
                cache_values=True,
                output_layout="batch_time",
            ),
            batch_size=batch_size * (seq_len + 1),
            generator=generator,
        )
        self.buffer.extend(rows)

    def __len__(self) -> int:
        """Number of distinct valid windows."""
        return int(self.starts.numel())

    def sample(self) -> TensorDict:
        """A batch of windows ``[batch_size, seq_len + 1]`` (only the data's keys and the
        segment id; the replay buffer's bookkeeping entries are dropped)."""
        batch = self.buffer.sample()
        return batch.select(*self.rows.keys())


def episode_chunks(data: TensorDictBase, seq_len: int = 32) -> TensorDict:
    """Every transition of ``data`` exactly once, as windows ``[M, seq_len + 1]`` with ``valid``
    ``[M, seq_len + 1]`` (bool, the real rows): each segment (see module docstring) is cut into
    consecutive windows overlapping by one row; the last one of a segment is padded (repeating
    its last row, ``valid`` False there). Transition ``t -> t+1`` of a window is real iff row
    ``t + 1`` is (:func:`split_windows` turns this into the loss's ``mask``). Segments of a
    single row (no transition) are dropped."""
    rows = sort_by_episode(data).to_tensordict()
    seg = segment_ids(rows.get("episode"), rows.get("step"))
    n = seg.numel()
    first = torch.nonzero(torch.cat([torch.ones(1, dtype=torch.bool), seg[1:] != seg[:-1]]))[:, 0]
    last = torch.cat([first[1:], torch.tensor([n])]) - 1
    transitions = last - first  # per segment
    per_seg = (transitions + seq_len - 1) // seq_len  # windows per segment (0 if no transition)
    seg_of_win = torch.repeat_interleave(torch.arange(first.numel()), per_seg)
    k = torch.arange(seg_of_win.numel()) - torch.repeat_interleave(
        torch.cumsum(per_seg, 0) - per_seg, per_seg
    )
    start = first[seg_of_win] + k * seq_len
    offset = torch.arange(seq_len + 1)
    index = start[:, None] + offset  # [M, T+1]
    end = last[seg_of_win][:, None]
    windows = rows[index.clamp(max=end)]
    windows.set(VALID_KEY, index <= end)
    windows.set(SEGMENT_KEY, seg[index.clamp(max=end)])
    return windows


def split_windows(
    windows: TensorDictBase, z_key: str = "z", action_key: str = "action_feat"
) -> TensorDict:
    """Windows ``[B, T + 1]`` -> the MDN-RNN's inputs ``[B, T]``: ``z`` (rows ``0..T-1``),
    ``action_feat`` (rows ``0..T-1``), ``z_next`` (rows ``1..T``) and, for windows with
    ``valid`` rows (:func:`episode_chunks`), ``mask`` ``[B, T]`` = ``valid`` of rows ``1..T``."""
    z = windows.get(z_key)
    out = {"z": z[:, :-1], "action_feat": windows.get(action_key)[:, :-1], "z_next": z[:, 1:]}
    if VALID_KEY in windows.keys():
        out["mask"] = windows.get(VALID_KEY)[:, 1:]
    return TensorDict(out, batch_size=[z.shape[0], z.shape[1] - 1], device=z.device)
