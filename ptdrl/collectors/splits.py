"""Held-out splits of a dataset by episode: every episode lies entirely in one set.

Consecutive control steps at 10 Hz are near-duplicates, so a split by row would leak the
held-out set into the training set; the splits here draw whole episode ids. Both functions
shuffle the distinct ids (ascending) with ``torch.randperm`` on a ``torch.Generator`` seeded
with ``seed`` (the global RNG is untouched) and cut the held-out sets off the front of that
order, ``max(1, round(fraction * E))`` ids each, ``E`` being the number of episodes.
"""

from __future__ import annotations

import torch


def shuffled_episode_ids(episode: torch.Tensor, seed: int) -> torch.Tensor:
    """The distinct ids of ``episode`` in the seeded order the splits cut from."""
    ids = torch.unique(episode.reshape(-1).long())
    return ids[torch.randperm(ids.numel(), generator=torch.Generator().manual_seed(seed))]


def _held_out_count(fraction: float, n: int) -> int:
    return max(1, round(fraction * n))


def split_by_episode(
    episode: torch.Tensor, val_fraction: float, seed: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Row indices ``(train, val)`` (ascending) holding out ``round(val_fraction * E)`` of the
    ``E`` episode ids (at least one, at most ``E - 1``): the VAE's and the context classifier's
    split."""
    if not 0.0 < val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in (0, 1), got {val_fraction}")
    episode = episode.reshape(-1).long()
    ids = shuffled_episode_ids(episode, seed)
    if ids.numel() < 2:
        raise ValueError(f"need at least 2 episodes to hold some out, got {ids.numel()}")
    n_val = min(_held_out_count(val_fraction, ids.numel()), ids.numel() - 1)
    is_val = torch.isin(episode, ids[:n_val])
    return torch.nonzero(~is_val).squeeze(1), torch.nonzero(is_val).squeeze(1)


def split_episodes(
    episode: torch.Tensor, val_fraction: float, test_fraction: float, seed: int
) -> dict[str, torch.Tensor]:
    """Disjoint sets of episode ids ``{"test", "val", "train"}``: the test set first, then the
    validation set (at least one episode each), the rest for training: the MDN-RNN's split."""
    ids = shuffled_episode_ids(episode, seed)
    n = ids.numel()
    if n < 3:
        raise ValueError(f"need at least 3 episodes to split train/val/test, got {n}")
    n_test, n_val = _held_out_count(test_fraction, n), _held_out_count(val_fraction, n)
    if n_test + n_val >= n:
        raise ValueError(f"val_fraction + test_fraction leave no training episode ({n} in all)")
    return {
        "test": ids[:n_test],
        "val": ids[n_test : n_test + n_val],
        "train": ids[n_test + n_val :],
    }
