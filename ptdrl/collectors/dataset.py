"""Collect NavEnv transitions with a TorchRL ``Collector`` into a memory-mapped TensorDict.

One row per control step ``t`` of some env: the observation before acting (``costmap`` as
NavEnv gives it, uint8 on ROS's 0-100 scale, ``velocity``, ``context``), the action (parameter-set index), what
the step produced (``cmd_vel`` executed, ``inflation_radius`` of the chosen set,
``done`` / ``terminated`` / ``truncated``; no reward: see ``NEXT_KEYS``), and ``episode`` (a global id) with ``step`` (index in
the episode). Rows are in collection order; sort by ``(episode, step)`` for sequences.

The dataset is resumable: rows are written in place into a file preallocated for the total,
and ``meta.json`` (written atomically after each batch) records how many rows are valid. Before
it, ``rollout-<rows>.pt`` saves the rollout in flight (:mod:`ptdrl.collectors.resume`: the envs, the
collector's carrier, the policy's state), so a killed collection continues its episodes and
writes the same rows as an uninterrupted one, bit for bit. Where that file is missing, unreadable
or of another batch, the collection restarts from the valid rows with fresh episodes (new
episode ids, a new seed), and says so.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from tqdm import tqdm

from ptdrl import threads
from ptdrl.collectors.resume import restore_rollout, rollout_state
from ptdrl.envs.runtime_state import RuntimeStateError
from ptdrl.io import atomic_torch_save, atomic_write_json

META = "meta.json"
DATA = "data"
ROLLOUT = "rollout-{rows}.pt"  # the rollout in flight after the first ``rows`` rows


def rollout_file(path: Path, rows: int) -> Path:
    """The saved rollout in flight after the first ``rows`` rows of the dataset at ``path``."""
    return Path(path) / ROLLOUT.format(rows=rows)


def _drop_rollouts(path: Path, keep: int | None = None) -> None:
    """Delete the saved rollouts at ``path`` except the one after ``keep`` rows."""
    for file in Path(path).glob(ROLLOUT.format(rows="*")):
        if keep is None or file != rollout_file(path, keep):
            file.unlink(missing_ok=True)


log = logging.getLogger(__name__)

# Root keys copied from the observation at t, and keys taken from the step's "next" entry. No
# reward: the collect stage's key leaves the reward out (its data does not depend on it), so
# jobs that differ only in reward.w share one dataset, and a stored reward would be the w of
# whichever job collected first. The world model never reads it.
OBS_KEYS = ("velocity", "context")
NEXT_KEYS = ("cmd_vel", "inflation_radius", "done", "terminated", "truncated")


def read_meta(path: str | Path) -> dict:
    """The dataset's ``meta.json`` (raises ``FileNotFoundError`` naming it)."""
    meta = Path(path) / META
    if not meta.is_file():
        raise FileNotFoundError(f"{meta}: not a collected dataset (no {META})")
    return json.loads(meta.read_text())


def load_dataset(path: str | Path) -> TensorDictBase:
    """The valid rows of a collected dataset, memory-mapped ``[N]``."""
    meta = read_meta(path)
    data = TensorDict.load_memmap(Path(path) / DATA)
    return data[: meta["rows"]]


def rows_from_batch(batch: TensorDictBase, episode_offset: int) -> TensorDict:
    """Flatten a collector batch ``[B, T]`` into dataset rows ``[B*T]``."""
    flat = batch.reshape(-1)
    nxt = flat.get("next")
    rows = {
        "costmap": flat.get("costmap"),  # uint8 0-100, as NavEnv observes it
        "action": flat.get("action").long(),
        "episode": flat.get(("collector", "traj_ids")).long() + episode_offset,
        "step": flat.get("episode_step")[..., 0].long(),
    }
    rows.update({k: flat.get(k) for k in OBS_KEYS})
    rows.update({k: nxt.get(k) for k in NEXT_KEYS})
    return TensorDict(rows, batch_size=flat.batch_size).cpu()


def make_collector(env: EnvBase, policy: Callable, frames_per_batch: int) -> Collector:
    """An endless TorchRL ``Collector`` of ``env`` under ``policy`` (envs auto-reset; batches
    ``[B, T]`` not split by trajectory), ``frames_per_batch`` rounded down to a multiple of
    the env batch ``B`` (at least one step of every env)."""
    b = env.batch_size[0] if env.batch_size else 1
    return Collector(
        env,
        policy,
        frames_per_batch=max(b, (frames_per_batch // b) * b),
        total_frames=-1,
        split_trajs=False,
        auto_register_policy_transforms=False,
    )


def collect_dataset(
    make_env: Callable[[int], EnvBase],
    make_policy: Callable[[EnvBase, int], Callable],
    path: str | Path,
    total_frames: int,
    frames_per_batch: int,
    seed: int = 0,
    progress: bool = True,
    identity: str | None = None,
) -> TensorDictBase:
    """Collect ``total_frames`` rows into ``path`` (resuming if part of them exist).

    ``make_env(seed)`` builds the (batched) NavEnv and ``make_policy(env, seed)`` the policy.
    A resume continues the saved rollout (the same rows as an uninterrupted run) or, without a
    usable saved rollout, gets a seed that changes with each resume, so its episodes are new.
    ``identity``: a key of what the rows depend on (the collect stage's key: its config, the
    world's, the seed), kept in ``meta.json``; a folder that holds another one's rows, finished
    or not, is an error rather than extended or returned (a folder written without one is not
    checked).
    """
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    meta = read_meta(path) if (path / META).is_file() else None
    if meta is not None and meta["total_frames"] != total_frames:
        raise ValueError(
            f"{path}: holds a collection of {meta['total_frames']} frames, asked for {total_frames}; "
            "use another output folder"
        )
    held = None if meta is None else meta.get("identity")
    if held is not None and identity is not None and held != identity:
        raise ValueError(
            f"{path}: holds a collection of another config (key {held}; this run's is "
            f"{identity}: another seed, world or collect section); use another output folder"
        )
    done_rows = meta["rows"] if meta else 0
    episode_offset = meta["next_episode"] if meta else 0
    if done_rows >= total_frames:
        return load_dataset(path)
    run_seed = seed + 7919 * (meta["resumes"] + 1 if meta else 0)
    env = make_env(run_seed)
    policy = make_policy(env, run_seed)
    remaining = total_frames - done_rows
    collector = make_collector(env, policy, frames_per_batch)
    saved = _saved_rollout(path, done_rows) if meta else None
    if saved is not None:
        try:
            restore_rollout(collector, saved["rollout"], policy)
            episode_offset = saved["episode_offset"]
            log.info("%s: continuing the saved rollout after row %d", path, done_rows)
        except RuntimeStateError as err:  # e.g. another batch size; the valid rows stand
            log.warning(
                "%s: %s; continuing with fresh episodes", rollout_file(path, done_rows), err
            )
            collector.shutdown()  # (partly restored: built again)
            env = make_env(run_seed)
            policy = make_policy(env, run_seed)
            collector = make_collector(env, policy, frames_per_batch)
    storage = None
    bar = tqdm(
        total=total_frames, initial=done_rows, desc="collecting", unit="step", disable=not progress
    )
    try:
        for batch in collector:
            threads.tick()
            rows = rows_from_batch(batch, episode_offset)
            if storage is None:
                storage = _open_storage(path, rows, total_frames)
            n = min(rows.shape[0], total_frames - done_rows)
            storage[done_rows : done_rows + n] = rows[:n]
            done_rows += n
            next_episode = max(episode_offset, int(rows["episode"].max()) + 1)
            if done_rows < total_frames:  # (a file per row count: until meta.json names the
                # new count, the rollout of the old one stays, so a kill in between resumes it)
                rollout = rollout_state(collector, policy)
                if rollout is not None:
                    state = {"rows": done_rows, "episode_offset": episode_offset}
                    atomic_torch_save({**state, "rollout": rollout}, rollout_file(path, done_rows))
            atomic_write_json(
                path / META,
                {
                    "rows": done_rows,
                    "total_frames": total_frames,
                    "next_episode": next_episode,
                    "resumes": (meta["resumes"] + 1) if meta else 0,
                    "identity": identity if identity is not None else held,
                },
                indent=1,
            )
            _drop_rollouts(path, keep=done_rows)
            bar.update(n)
            if done_rows >= total_frames or n >= remaining:
                break
    finally:
        bar.close()
        collector.shutdown()
    _drop_rollouts(path)
    return load_dataset(path)


def _saved_rollout(path: Path, rows: int) -> dict[str, Any] | None:
    """The saved rollout after the ``rows`` valid rows, if it is there and readable, else None
    (said)."""
    file = rollout_file(path, rows)
    if not file.is_file():
        log.info("%s: no saved rollout; continuing with fresh episodes", path)
        return None
    try:
        saved = torch.load(file, map_location="cpu", weights_only=True)
    except Exception as err:  # (a truncated or corrupt file: any unpickling error)
        log.warning("%s is unreadable (%s); continuing with fresh episodes", file, err)
        return None
    if not isinstance(saved, dict) or saved.get("rows") != rows:
        log.warning(
            "%s is not the rollout after row %d; continuing with fresh episodes", file, rows
        )
        return None
    return saved


def _open_storage(path: Path, rows: TensorDict, total: int) -> TensorDictBase:
    """The preallocated memmap of ``total`` rows (created on first use)."""
    data = path / DATA
    if (data / "meta.json").is_file():
        return TensorDict.load_memmap(data)
    return rows[:1].expand(total).memmap_like(data)
