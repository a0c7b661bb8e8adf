"""APPLD's context classifier: model, checkpoints, confusion matrix, data collection, training."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from conftest import (
    SMALL_HOUSE,
    assert_rejects_checkpoint_config,
    assert_unreadable_checkpoints_fail,
    compose_config,
    run_experiment,
)
from tensordict import TensorDict

from ptdrl.collectors.contexts import collect_context_data
from ptdrl.envs.contexts import CONTEXTS, CORRIDOR, CURVE, OBSTACLES, OPEN
from ptdrl.modules.context_classifier import (
    ContextClassifier,
    load_context_classifier,
    read_context_classifier_checkpoint,
    save_context_classifier,
)
from ptdrl.training.context_classifier import train_context_classifier
from ptdrl.training.metrics import confusion_matrix

torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]
BEAMS, MAX_RANGE = 360, 3.5


# ----------------------------------------------------------------------------- synthetic scans


def sector(center_deg: float, half_width_deg: float) -> torch.Tensor:
    """Beam mask ``[BEAMS]`` (beam i at i degrees from the heading) within +-half_width."""
    deg = torch.arange(BEAMS, dtype=torch.float32)
    diff = torch.remainder(deg - center_deg + 180.0, 360.0) - 180.0
    return diff.abs() <= half_width_deg


def rule_label(scan: torch.Tensor) -> torch.Tensor:
    """The known rule, first match wins: obstacles if the front 90 deg has a range < 1.0 m;
    corridor if left and right (+-10 deg) both < 1.2 m; curve if straight ahead (+-10 deg)
    < 2.0 m; else open."""
    big = torch.full_like(scan, torch.inf)
    front = torch.where(sector(0, 45), scan, big).amin(1)
    left = torch.where(sector(90, 10), scan, big).amin(1)
    right = torch.where(sector(270, 10), scan, big).amin(1)
    ahead = torch.where(sector(0, 10), scan, big).amin(1)
    label = torch.full((scan.shape[0],), OPEN, dtype=torch.long)
    label = torch.where(ahead < 2.0, CURVE, label)
    label = torch.where((left < 1.2) & (right < 1.2), CORRIDOR, label)
    return torch.where(front < 1.0, OBSTACLES, label)


def synthetic_scans(n: int, seed: int) -> TensorDict:
    """``n`` scans: far background (2.4-3.5 m) with, at random, side walls (0.5-1.0 m), a wall
    ahead (1.3-1.8 m) and a nearby blob in the front 90 deg (0.3-0.8 m); labelled by
    :func:`rule_label`; 20 scans per episode id."""
    g = torch.Generator().manual_seed(seed)

    def u(lo: float, hi: float, *shape: int) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(*shape, generator=g)

    scan = u(2.4, MAX_RANGE, n, BEAMS)
    walls = torch.rand(n, generator=g) < 0.35
    side = sector(90, 35) | sector(270, 35)
    scan = torch.where(walls[:, None] & side, u(0.5, 1.0, n, 1) + u(0, 0.1, n, BEAMS), scan)
    ahead = torch.rand(n, generator=g) < 0.35
    scan = torch.where(ahead[:, None] & sector(0, 20), u(1.3, 1.8, n, 1), scan)
    blob = torch.rand(n, generator=g) < 0.3
    centre = u(-40, 40, n, 1)
    deg = torch.arange(BEAMS)[None].float()
    near = (torch.remainder(deg - centre + 180, 360) - 180).abs() <= u(3, 12, n, 1)
    scan = torch.where(blob[:, None] & near, u(0.3, 0.8, n, 1), scan)
    episode = torch.arange(n) // 20
    return TensorDict(
        {"scan": scan, "context": rule_label(scan), "episode": episode}, batch_size=[n]
    )


def train_cfg(**train) -> dict:
    base = {
        "epochs": 25,
        "batch_size": 128,
        "lr": 3.0e-3,
        "val_fraction": 0.25,
        "class_weighted": True,
        "seed": 0,
    }
    return {"model": {"hidden": [64, 32], "max_range": MAX_RANGE}, "train": base | train}


# ----------------------------------------------------------------------------- tests


def test_confusion_matrix_matches_a_double_loop():
    g = torch.Generator().manual_seed(0)
    c = 4
    true = torch.randint(c, (500,), generator=g)
    pred = torch.where(
        torch.rand(500, generator=g) < 0.6, true, torch.randint(c, (500,), generator=g)
    )
    reference = torch.zeros(c, c, dtype=torch.long)
    for i in range(c):
        for j in range(c):
            reference[i, j] = int(((true == i) & (pred == j)).sum())
    conf = confusion_matrix(true, pred, c)
    assert conf.dtype == torch.long and torch.equal(conf, reference)
    assert int(conf.sum()) == 500
    # Rows are the true class: a classifier always answering 2 fills column 2.
    assert torch.equal(
        confusion_matrix(true, torch.full_like(true, 2), c)[:, 2], torch.bincount(true, minlength=c)
    )
    with pytest.raises(ValueError, match="outside"):
        confusion_matrix(true, pred + 1, c)


def test_classifier_shapes_normalisation_and_predict():
    model = ContextClassifier(num_beams=BEAMS, max_range=MAX_RANGE)
    assert [m.out_features for m in model.net if isinstance(m, torch.nn.Linear)] == [128, 32, 4]
    scan = torch.rand(2, 3, BEAMS) * MAX_RANGE
    logits = model(scan)
    assert logits.shape == (2, 3, 4)
    assert model.predict(scan).shape == (2, 3) and model.predict(scan).dtype == torch.long
    # Ranges beyond max_range (no hit, inf) read as max_range; negative ones as 0.
    far = scan.clone()
    far[..., :10] = torch.inf
    clipped = scan.clone()
    clipped[..., :10] = MAX_RANGE
    torch.testing.assert_close(model(far), model(clipped))
    with pytest.raises(ValueError, match=r"\[\.\.\., 360\]"):
        model(torch.rand(2, 720))


def test_learns_a_synthetic_rule_far_above_the_majority_baseline(tmp_path):
    data = synthetic_scans(4000, seed=1)
    counts = torch.bincount(data["context"], minlength=4)
    assert (counts > 200).all(), counts  # every class is represented
    result = train_context_classifier(train_cfg(), data, tmp_path)
    assert result["val_accuracy"] > 0.9, result
    assert result["val_accuracy"] > result["majority_baseline_accuracy"] + 0.3
    # The confusion matrix is consistent with the accuracy and the held-out size.
    conf = torch.tensor(result["confusion_matrix"])
    assert conf.shape == (4, 4) and int(conf.sum()) == result["n_val"]
    assert abs(float(conf.diagonal().sum()) / result["n_val"] - result["val_accuracy"]) < 1e-9
    assert result["n_train"] + result["n_val"] == 4000
    # The split is by episode: 50 of 200 episodes held out.
    assert result["n_val_episodes"] == 50 and result["n_val"] == 50 * 20
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["confusion_matrix"] == result["confusion_matrix"]
    assert set(saved["per_class_recall"]) == set(CONTEXTS)
    assert (tmp_path / "confusion.png").stat().st_size > 0
    lines = (tmp_path / "metrics.csv").read_text().strip().splitlines()
    assert len(lines) == 1 + 1 + 25  # header, untrained, epochs
    # The checkpoint is the best epoch: it reproduces the reported held-out accuracy.
    path = tmp_path / "context_classifier.pt"
    model = load_context_classifier(path)
    val_episodes = read_context_classifier_checkpoint(path)["val_episodes"]
    val = torch.isin(data["episode"], torch.tensor(val_episodes))
    acc = float((model.predict(data["scan"][val]) == data["context"][val]).float().mean())
    assert acc == pytest.approx(result["val_accuracy"])


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    model = ContextClassifier(num_beams=90, hidden=(16, 8), max_range=6.0)
    path = tmp_path / "cc.pt"
    save_context_classifier(model, path, extra={"epoch": 2})
    loaded = load_context_classifier(path)
    scan = torch.rand(5, 90) * 6.0
    assert torch.equal(loaded(scan), model(scan))
    assert loaded.config() == model.config() and not loaded.training
    assert not (tmp_path / "cc.pt.tmp").exists()

    assert_unreadable_checkpoints_fail(load_context_classifier, path, tmp_path, keep_bytes=1000)
    assert_rejects_checkpoint_config(load_context_classifier, path, tmp_path, "num_beams", 360)


def test_training_rejects_bad_data(tmp_path):
    data = synthetic_scans(100, seed=0)
    bad = data.clone()
    bad["context"] = bad["context"] + 4
    with pytest.raises(ValueError, match=r"'context'.*0\.\.3"):
        train_context_classifier(train_cfg(epochs=1), bad, tmp_path)
    with pytest.raises(ValueError, match="'episode'"):
        train_context_classifier(train_cfg(epochs=1), data.exclude("episode"), tmp_path)


def test_collect_context_data_from_nav_env():
    cfg = compose_config("nav", ["crowd.num_humans=3", "env.episode.max_steps=40"])
    data = collect_context_data(cfg, 120, 2, seed=0, min_hold=1, max_hold=5, progress=False)
    n, beams = 120, cfg["lidar"]["num_beams"]
    assert data.batch_size == torch.Size([n])
    assert data["scan"].shape == (n, beams) and data["scan"].dtype == torch.float32
    for key in ("context", "episode", "step"):
        assert data[key].shape == (n,) and data[key].dtype == torch.int64
    assert int(data["context"].min()) >= 0 and int(data["context"].max()) <= 3
    max_range = cfg["lidar"]["max_range"]
    assert float(data["scan"].min()) >= 0.0 and float(data["scan"].max()) <= max_range
    # 60 steps per env, episodes of at most 40 steps: every env starts a second episode.
    episode, step = data["episode"], data["step"]
    assert episode.unique().numel() >= 4
    for e in episode.unique():
        s = step[episode == e]
        # Each id is one episode: its steps count 0, 1, 2, ... in order, and it ends by 40.
        assert torch.equal(s, torch.arange(s.numel())), (int(e), s)
        assert s.numel() <= 40
    assert (torch.bincount(episode) == 40).any()  # at least one ran into the 40-step time-out


def _appld_main(tmp: Path) -> tuple[Path, str]:
    """``experiments/appld.py`` on a small collection: (its run folder, its stdout)."""
    run = tmp / "run"
    stdout = run_experiment(
        "appld.py",
        "appld.total_frames=200",
        "appld.batch_size=8",  # 25 steps of 8 envs: a short collection loop
        *SMALL_HOUSE,  # a map whose goal fields are planned in 0.1 s
        "crowd.num_humans=3",
        "env.episode.max_steps=50",
        "env.compile=false",  # compiling the simulator would outlast this tiny collection
        "appld.train.epochs=2",
        "appld.num_threads=1",
        "progress=false",
        f"hydra.run.dir={run}",
    )
    return run, stdout


@pytest.mark.slow
@pytest.mark.background(run=_appld_main)
def test_train_appld_main_writes_its_outputs(background):
    run, stdout = background
    assert "held-out accuracy" in stdout and "obstacles" in stdout
    # the stage logs through `logging`: Hydra's job log (what a launcher keeps) has it as well
    job_log = (run / "appld.log").read_text()
    assert "held-out accuracy" in job_log and "[ptdrl.stages.appld][INFO]" in job_log
    for name in ("context_classifier.pt", "results.json", "confusion.png", "metrics.csv"):
        assert (run / name).is_file(), name
    result = json.loads((run / "results.json").read_text())
    assert result["n_train"] + result["n_val"] == 200
    data = TensorDict.load_memmap(run / "context_data")
    assert data["scan"].shape == (200, 360)
