"""stage.json / pipeline.json record the code's git commit and whether it was dirty."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from ptdrl.pipeline import StageStore
from ptdrl.provenance import REPO, git_state


@pytest.mark.skipif(
    shutil.which("git") is None or not (REPO / ".git").exists(), reason="not a git checkout"
)
def test_stage_json_records_the_checkout_commit_and_dirty_flag(tmp_path):
    head = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    # git diff --quiet HEAD exits 1 when tracked files differ from the commit.
    dirty = subprocess.run(["git", "-C", str(REPO), "diff", "--quiet", "HEAD"]).returncode == 1
    folder = StageStore(tmp_path).folder("collect", {"x": 1})
    stage = json.loads((folder / "stage.json").read_text())
    assert stage == {"config": {"x": 1}, "git": {"commit": head, "dirty": dirty}}
    assert git_state() == {"commit": head, "dirty": dirty}
    assert StageStore.git(folder) == {"commit": head, "dirty": dirty}
