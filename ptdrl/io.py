"""Atomic file writes: a file is either its old self or complete, never partial.

Every writer here writes a temporary file beside the target (same folder, so the same file
system) and moves it onto the target with ``os.replace``, which is atomic on POSIX and Windows.
The temporary file lies in a folder named with the process id and a random token, so two
processes (or two threads) writing the same file never share one; the last ``os.replace``
wins. If the write fails (an exception in the serializer, a full disk, a
``KeyboardInterrupt``), the temporary file is removed and the target is left as it was.

A killed process leaves the target intact, at worst with a stray ``*.tmp`` folder beside it.
The files are not fsynced: after a power loss the newest version may be lost (the file
system's usual guarantee), not half-written.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import secrets
import shutil
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = [
    "atomic_open",
    "atomic_path",
    "atomic_torch_save",
    "atomic_write_bytes",
    "atomic_write_csv",
    "atomic_write_json",
    "atomic_write_text",
]


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path to write to; on a clean exit it replaces ``path`` (``os.replace``), on
    an exception it is removed and ``path`` is untouched. For writers that want a file name
    (``torch.save``); :func:`atomic_open` gives a file object.

    The temporary file is ``<name>.tmp`` inside a folder ``<name>.<pid>-<random>.tmp`` beside
    ``path``: private to this call, and named as a plain ``<name>.tmp`` would be, because
    ``torch.save`` names the archive inside the file after the file (the bytes are the same
    whichever process writes them)."""
    path = Path(path)
    folder = path.with_name(f"{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    folder.mkdir()
    try:
        tmp = folder / f"{path.name}.tmp"
        yield tmp
        os.replace(tmp, path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@contextlib.contextmanager
def atomic_open(
    path: str | Path,
    mode: str = "w",
    encoding: str | None = None,
    newline: str | None = None,
) -> Iterator[IO[Any]]:
    """``open(path, mode)`` for writing, atomically: the file object writes a temporary file
    that replaces ``path`` once the block exits cleanly (see :func:`atomic_path`). ``mode``:
    ``"w"`` or ``"wb"``."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp, open(tmp, mode, encoding=encoding, newline=newline) as f:
        yield f


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data)


def atomic_write_text(path: str | Path, text: str, encoding: str | None = None) -> None:
    """Write ``text`` to ``path`` atomically (as ``Path.write_text`` would, but never partial)."""
    with atomic_open(path, "w", encoding=encoding) as f:
        f.write(text)


def atomic_write_json(path: str | Path, obj: Any, **dumps_kwargs: Any) -> None:
    """``json.dumps(obj, **dumps_kwargs)`` written to ``path`` atomically. The object is
    serialized before anything is opened: an unserializable ``obj`` leaves ``path`` as it was."""
    atomic_write_text(path, json.dumps(obj, **dumps_kwargs))


def atomic_write_csv(
    path: str | Path,
    rows: Iterable[Mapping[str, Any]],
    fields: Sequence[str],
    extrasaction: str = "raise",
) -> None:
    """A CSV table (a header of ``fields``, then one line per row; missing fields empty),
    written atomically. ``extrasaction``: as :class:`csv.DictWriter` (``"ignore"`` drops keys
    outside ``fields``)."""
    with atomic_open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields), extrasaction=extrasaction)
        writer.writeheader()
        writer.writerows(rows)


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """``torch.save(obj, path)``, atomically."""
    import torch  # here: the config layer imports this module without needing torch

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
