"""The sweep summary: training seeds grouped out of a multirun folder, means and CIs across seeds
and per route against scipy, and the command on a hand-made multirun."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import run_experiment
from scipy import stats

from ptdrl.evaluation.sweep import (
    greedy_curve_table,
    load_sweep,
    paired_over_seeds,
    short_labels,
    summarize_method,
    summary_table,
)

ROUTES = 5
LINES = {"Default": -700.0, "Tuned oracle": -600.0}  # the learning curve's baselines


def curve_of(seed: int) -> dict[int, float]:
    """Seed ``seed``'s learning curve: every 100k frames; seed 2 stopped before 300k."""
    return {
        f: -900.0 + 40 * seed + f / 2000
        for f in range(0, 300_001 if seed < 2 else 200_001, 100_000)
    }


def t_half(x) -> float:
    x = np.asarray(x, dtype=float)
    lo, hi = stats.t.interval(0.95, x.size - 1, loc=x.mean(), scale=stats.sem(x))
    return (hi - lo) / 2


def fake_job(
    root: Path,
    n: int,
    overrides: list[str],
    w: float,
    rewards: dict[str, list[float]],
    curve: dict[int, float] | None = None,
):
    """Job folder ``root/n`` as a pipeline multirun writes it, with its evaluate records and,
    given a ``curve`` ``{frames: reward}``, its ddqn stage's learning curve."""
    job, evaluation = root / str(n), root / f"stages/evaluate-{n}"
    (job / ".hydra").mkdir(parents=True)
    evaluation.mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump({"reward": {"w": w}}))
    stages = {"evaluate": {"folder": str(evaluation)}}
    if curve is not None:
        ddqn = root / f"stages/ddqn-{n}"
        ddqn.mkdir(parents=True)
        rows = ["frames,reward,success,collision,eval_s"]
        rows += [f"{f},{r},0.5,0.1,1.0" for f, r in curve.items()]
        (ddqn / "greedy.csv").write_text("\n".join(rows) + "\n")
        lines = {
            name: {"reward": value, "success": 1.0, "collision": 0.0}
            for name, value in LINES.items()
        }
        (ddqn / "greedy_lines.json").write_text(json.dumps(lines))
        stages["ddqn"] = {"folder": str(ddqn)}
    (job / "pipeline.json").write_text(json.dumps(stages))
    with (evaluation / "records.csv").open("w", newline="") as f:
        writer = csv.DictWriter(
            f, ["method", "episode", "outcome", "time_s", f"reward_w{w:g}", "min_human_dist"]
        )
        writer.writeheader()
        for method, values in rewards.items():
            for e, r in enumerate(values):
                outcome = "collision" if r < -900 else "success"
                writer.writerow(
                    {
                        "method": method,
                        "episode": e,
                        "outcome": outcome,
                        "time_s": 10.0 + e,
                        f"reward_w{w:g}": r,
                        "min_human_dist": 0.5,
                    }
                )


@pytest.fixture
def sweep(tmp_path):
    """3 seeds of w = 1 and 3 of w = 2; Default identical in every job, PTDRL seed-dependent."""
    rng = np.random.default_rng(0)
    default = rng.uniform(-800, -500, ROUTES).tolist()
    ptdrl = {}
    n = 0
    for w in (1, 2):
        for seed in range(3):
            p = (np.asarray(default) + rng.normal(50 * seed, 30, ROUTES)).tolist()
            p[0] = -1000.0 if seed == 2 else p[0]  # one crash
            ptdrl[w, seed] = p
            over = [f"reward.w={w}", f"ddqn.seed={seed}"]
            curve = curve_of(seed) if w == 1 else None  # w = 2: no learning curves
            fake_job(tmp_path, n, over, float(w), {"Default": default, "PTDRL-8": p}, curve)
            n += 1
    return tmp_path, default, ptdrl


def test_seeds_are_grouped_and_aggregated_across_seeds(sweep):
    root, default, ptdrl = sweep
    jobs = load_sweep(root)
    assert len(jobs) == 6
    text, rows = summary_table(jobs, ["ddqn.seed"], reference="Default")
    assert {(r.config, r.method) for r in rows} == {
        (c, m) for c in ("reward.w=1", "reward.w=2") for m in ("Default", "PTDRL-8")
    }
    assert "### reward.w=1" in text and "### reward.w=2" in text
    w1 = [j for j in jobs if j.overrides["reward.w"] == "1"]
    s = summarize_method("w1", w1, "PTDRL-8")
    seed_means = [np.mean(ptdrl[1, k]) for k in range(3)]
    assert s.seeds == 3
    assert s.reward == pytest.approx((np.mean(seed_means), t_half(seed_means)))
    success = [1.0, 1.0, 0.8]  # seed 2 crashed on one route of 5
    assert s.success == pytest.approx((np.mean(success), t_half(success)))
    assert s.collision[0] == pytest.approx(0.2 / 3)
    d = summarize_method("w1", w1, "Default")
    assert d.reward == pytest.approx((np.mean(default), 0.0))  # identical in every seed
    diff = paired_over_seeds(w1, "PTDRL-8", "Default")
    per_seed = [np.mean(np.subtract(ptdrl[1, k], default)) for k in range(3)]
    per_route = np.mean([np.subtract(ptdrl[1, k], default) for k in range(3)], axis=0)
    assert diff["mean"] == pytest.approx(np.mean(per_seed))
    assert diff["seed_ci"] == pytest.approx(t_half(per_seed))
    assert diff["route_ci"] == pytest.approx(t_half(per_route))


def test_learning_curves_are_aggregated_over_the_points_every_seed_reached(sweep):
    root, _, _ = sweep
    text, data = greedy_curve_table(load_sweep(root), ["ddqn.seed"])
    assert list(data) == ["reward.w=1"]  # the w = 2 jobs drew no curve
    d = data["reward.w=1"]
    assert d["frames"] == [0, 100_000, 200_000]  # seed 2 has no 300k point
    assert d["lines"] == LINES
    for t, f in enumerate(d["frames"]):
        per_seed = [curve_of(k)[f] for k in range(3)]
        assert d["seeds"][:, t].tolist() == per_seed
        mean, half = np.mean(per_seed), t_half(per_seed)
        assert f"| {f} | " + " | ".join(f"{x:.1f}" for x in per_seed) in text
        assert f"{mean:.1f} ± {half:.1f}" in text
    assert "Default -700.0; Tuned oracle -600.0" in text


def test_a_job_without_evaluation_is_an_error(sweep):
    root, _, _ = sweep
    (root / "3" / "pipeline.json").write_text(json.dumps({"ddqn": {}}))
    with pytest.raises(ValueError, match=r"3: its pipeline.json has no evaluate stage"):
        load_sweep(root)


def test_the_command_writes_the_summary_and_figure(sweep):
    root, _, _ = sweep
    out = run_experiment("sweep_summary.py", f"sweep={root}", "reference=Default")
    assert "PTDRL-8 − Default" in out
    assert (root / "summary" / "summary.md").is_file()
    assert (root / "summary" / "time_vs_distance.png").stat().st_size > 0
    assert (root / "summary" / "greedy_curves.png").stat().st_size > 0
    assert "the greedy tuner on the learning curve's routes" in out


def test_figure_labels_keep_only_the_overrides_that_tell_configurations_apart():
    configs = [
        "ddqn.total_frames=400000, evaluate.baselines=[default,appld], tuner.state=oracle",
        "ddqn.total_frames=400000, evaluate.baselines=[default,appld], tuner.state=zv",
        "ddqn.total_frames=800000, evaluate.baselines=[default,appld], tuner.state=zv",
    ]
    assert short_labels(configs) == {
        configs[0]: "ddqn.total_frames=400000, tuner.state=oracle",
        configs[1]: "ddqn.total_frames=400000, tuner.state=zv",
        configs[2]: "ddqn.total_frames=800000, tuner.state=zv",
    }
    assert short_labels(configs[:1]) == {configs[0]: configs[0]}
