"""The staged pipeline: stage keys (what a sweep shares), reuse, and the smoke preset end to end
as a Hydra multirun over the reward (a real subprocess, as a user runs it)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from conftest import compose_config

from ptdrl.pipeline import StageStore, config_key, stage_configs

REPO = Path(__file__).resolve().parents[1]


def _keys(*overrides: str) -> dict[str, str]:
    cfg = compose_config("pipeline", ["preset=smoke", *overrides])
    return {name: config_key(p) for name, p in stage_configs(cfg).items()}


def test_reward_sweeps_share_the_world_model_and_world_changes_do_not():
    base = _keys()
    reward = _keys("reward.w=2", "reward.d=0.5")
    assert {k: reward[k] == base[k] for k in base} == {
        "collect": True,
        "vae": True,
        "mdnrnn": True,
        "ddqn": False,
        "appld": True,
        "evaluate": False,
    }
    crowd = _keys("crowd.num_humans=7")
    assert all(crowd[k] != base[k] for k in base)  # new data -> every stage again
    vae = _keys("vae.lr=0.01")
    assert [vae[k] == base[k] for k in base] == [True, False, False, False, True, False]
    ddqn = _keys("ddqn.lr=0.01")
    assert [ddqn[k] == base[k] for k in base] == [True, True, True, False, True, False]
    evaluate = _keys("evaluate.episodes=5")
    assert [evaluate[k] == base[k] for k in base] == [True] * 5 + [False]


def test_config_key_is_canonical():
    assert config_key({"a": 1, "b": {"c": 2}}) == config_key({"b": {"c": 2}, "a": 1})
    assert config_key({"a": 1}) != config_key({"a": 2})


def test_stage_store_counts_only_finished_stages(tmp_path):
    store = StageStore(tmp_path)
    folder = store.folder("vae", {"x": 1})
    assert folder.name == f"vae-{config_key({'x': 1})}"
    assert store.summary(folder) is None  # started, not finished
    store.finish(folder, {"val": 0.5})
    assert store.summary(store.folder("vae", {"x": 1})) == {"val": 0.5}
    assert json.loads((folder / "stage.json").read_text()) == {"x": 1}


def test_smoke_pipeline_multirun_over_reward(tmp_path):
    stages = tmp_path / "stages"
    sweep = tmp_path / "multirun"
    cmd = [
        sys.executable,
        str(REPO / "experiments" / "pipeline.py"),
        "-m",
        "preset=smoke",
        "reward.w=1,2",
        f"stages_dir={stages}",
        "progress=false",
        "num_threads=1",
        f"hydra.sweep.dir={sweep}",
    ]
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-4000:]
    jobs = [json.loads((sweep / str(i) / "pipeline.json").read_text()) for i in (0, 1)]
    for name in ("collect", "vae", "mdnrnn", "appld"):
        assert jobs[0][name]["folder"] == jobs[1][name]["folder"]
        assert not jobs[0][name]["reused"] and jobs[1][name]["reused"]
    assert jobs[0]["ddqn"]["folder"] != jobs[1]["ddqn"]["folder"]
    for job in jobs:
        ddqn = Path(job["ddqn"]["folder"])
        for name in ("checkpoint.pt", "learning_curve.png", "report.md", "metrics.csv"):
            assert (ddqn / name).is_file(), name
        assert job["ddqn"]["summary"]["frames"] == 1600
        assert "| ptdrl |" in job["ddqn"]["summary"]["report"]
        evaluation = Path(job["evaluate"]["folder"])
        for name in ("results.md", "records.csv", "value_function_w1.png", "episode.gif"):
            assert (evaluation / name).is_file(), name
        assert "| Total |" in (evaluation / "results.md").read_text()
    assert sorted(p.name.split("-")[0] for p in stages.iterdir()) == [
        "appld",
        "collect",
        "ddqn",
        "ddqn",
        "evaluate",
        "evaluate",
        "mdnrnn",
        "vae",
    ]
    # The same job again: every stage is reused.
    again = subprocess.run(
        [
            sys.executable,
            str(REPO / "experiments" / "pipeline.py"),
            "preset=smoke",
            "reward.w=2",
            f"stages_dir={stages}",
            "progress=false",
            f"hydra.run.dir={tmp_path / 'again'}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert again.returncode == 0, again.stderr[-4000:]
    result = json.loads((tmp_path / "again" / "pipeline.json").read_text())
    assert all(stage["reused"] for stage in result.values())
    assert result["evaluate"]["folder"] == jobs[1]["evaluate"]["folder"]
