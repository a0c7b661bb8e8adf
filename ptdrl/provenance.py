"""Which code produced a result: the git commit of the ptdrl checkout and whether it had
uncommitted changes (recorded in every ``stage.json`` and ``pipeline.json``)."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@functools.cache
def git_state() -> dict[str, str | bool | None]:
    """``{"commit": 40 hex digits, "dirty": bool}`` of the checkout that holds this package;
    ``{"commit": None, "dirty": None}`` when it is not a git checkout (an installed wheel) or git
    is missing. ``dirty``: tracked files differ from the commit (untracked files do not count).
    Cached: the state at the first call of the process."""

    def git(*args: str) -> str:
        out = subprocess.run(
            ["git", "-C", str(REPO), *args], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}
