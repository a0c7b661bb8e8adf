"""The sweep summary: training seeds grouped out of a multirun folder, means and CIs across seeds
and per route against scipy, and the command on a hand-made multirun."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import run_experiment
from scipy import stats

from ptdrl.evaluation.sweep import (
    compare_configs,
    comparison_table,
    greedy_curve_table,
    load_sweep,
    load_sweeps,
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
    trained: dict[str, str] | None = None,
):
    """Job folder ``root/n`` as a pipeline multirun writes it, with its evaluate records and,
    given a ``curve`` ``{frames: reward}``, its ddqn stage's learning curve; ``trained``:
    ``{stage: folder name under root/stages}`` of its other stages (shared by the jobs that
    name the same folder)."""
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
    for stage, name in (trained or {}).items():
        stages[stage] = {"folder": str(root / "stages" / name)}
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
    # overrides of where a job writes and how it reports make no configuration of their own
    file = root / "0" / ".hydra" / "overrides.yaml"
    more = ["progress=false", "stages_dir=/elsewhere", "hydra.launcher.n_jobs=3"]
    file.write_text(yaml.safe_dump(yaml.safe_load(file.read_text()) + more))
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
    with pytest.raises(ValueError, match=r"3: its pipeline.json has no evaluate stage .*rerun"):
        load_sweep(root)
    skipped: list = []
    jobs = load_sweep(root, skipped)  # (skip_unfinished=true)
    assert skipped == [root / "3"] and root / "3" not in [job.folder for job in jobs]
    assert len(jobs) == len([p for p in root.iterdir() if (p / ".hydra").is_dir()]) - 1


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
    control = "ddqn.total_frames=400000, evaluate.baselines=[default,appld]"  # in every other
    assert short_labels([control, configs[0]])[control] == "(shared overrides only)"


def welch_half(a, b) -> float:
    """scipy's Welch interval of mean(b) − mean(a): the independent reference."""
    ci = stats.ttest_ind(b, a, equal_var=False).confidence_interval(0.95)
    return (ci.high - ci.low) / 2


def test_a_method_is_compared_across_configurations_over_seeds_and_routes(sweep):
    root, _, ptdrl = sweep
    rows = compare_configs(load_sweep(root), ["ddqn.seed"], "PTDRL-8", "reward.w=1")
    ref, other = rows
    assert ref["config"] == "reward.w=1" and "delta" not in ref
    w1 = [np.mean(ptdrl[1, k]) for k in range(3)]
    w2 = [np.mean(ptdrl[2, k]) for k in range(3)]
    assert ref["mean"] == pytest.approx(np.mean(w1))
    assert ref["seed_half"] == pytest.approx(t_half(w1))
    assert other["config"] == "reward.w=2" and other["seeds"] == 3
    assert other["delta"] == pytest.approx(np.mean(w2) - np.mean(w1))
    assert other["seed_ci"] == pytest.approx(welch_half(w1, w2))
    per_route = np.mean([ptdrl[2, k] for k in range(3)], 0) - np.mean(
        [ptdrl[1, k] for k in range(3)], 0
    )
    assert other["unpaired"] is None  # Default drove the same routes in both
    assert other["route_ci"] == pytest.approx(t_half(per_route))
    text = comparison_table(rows, "PTDRL-8")
    assert "PTDRL-8 across configurations (reference: reward.w=1)" in text
    assert (
        f"| reward.w=2 | 3 | {np.mean(w2):.1f} ± {t_half(w2):.1f} | {np.mean(w2) - np.mean(w1):+.1f}"
        in text
    )


def test_configurations_on_other_routes_get_no_per_route_ci(tmp_path):
    rng = np.random.default_rng(1)
    default = rng.uniform(-800, -500, ROUTES).tolist()
    moved = [*default[:3], default[3] - 5.0, default[4]]  # the anchor's time differs on route 3
    n = 0
    for name, anchor in (("a", default), ("b", moved)):
        for seed in range(2):
            p = (np.asarray(default) + rng.normal(0, 30, ROUTES)).tolist()
            records = {"Default": anchor, "PTDRL-8": p}
            fake_job(tmp_path, n, [f"tag={name}", f"ddqn.seed={seed}"], 1.0, records)
            n += 1
    # fake_job writes time_s = 10 + episode for every method: make route 3's time differ too
    rec = tmp_path / "stages" / "evaluate-2" / "records.csv"
    rows = list(csv.DictReader(rec.open()))
    for r in rows:
        if r["method"] == "Default" and r["episode"] == "3":
            r["time_s"] = "99.0"
    with rec.open("w", newline="") as f:
        writer = csv.DictWriter(f, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    rows = compare_configs(load_sweep(tmp_path), ["ddqn.seed"], "PTDRL-8")
    assert rows[0]["config"] == "tag=a"  # no reference given: the first configuration
    assert rows[1]["unpaired"] == "Default differs on episode 3"
    assert np.isnan(rows[1]["route_ci"]) and np.isfinite(rows[1]["seed_ci"])
    assert "tag=b: not paired with the reference (Default differs on episode 3)" in (
        comparison_table(rows, "PTDRL-8")
    )


def test_the_same_trainings_evaluated_otherwise_are_paired_by_seed(tmp_path):
    """A configuration that only changes the evaluation (same ddqn and world-model folders per
    seed) is compared seed by seed: a t interval of the per-seed differences, not Welch."""
    rng = np.random.default_rng(2)
    default = rng.uniform(-800, -500, ROUTES).tolist()
    last, best = [], []
    n = 0
    for seed in (2, 0, 1):  # job order is not seed order
        base = np.asarray(default) + 200.0 * seed + rng.normal(0, 10, ROUTES)  # seeds differ a lot
        p = base.tolist()
        q = (base + 20.0 + 5.0 * seed).tolist()  # ... the evaluation variant a little
        last.append((seed, np.mean(p)))
        best.append((seed, np.mean(q)))
        trained = {"ddqn": f"ddqn-s{seed}", "vae": "vae-0"}
        for tag, values in (("last", p), ("best_curve", q)):
            over = [f"evaluate.ddqn_weights={tag}", f"ddqn.seed={seed}"]
            records = {"Default": default, "PTDRL-8": values}
            fake_job(tmp_path / "a", n, over, 1.0, records, trained=trained)
            n += 1
    # a third configuration trained seed 1 anew: independent trainings again
    retrained_means = []
    for seed in (0, 1, 2):
        over = ["evaluate.ddqn_weights=retrained", f"ddqn.seed={seed}"]
        trained = {"ddqn": f"ddqn-s{seed}" if seed != 1 else "ddqn-other", "vae": "vae-0"}
        values = (np.asarray(default) + 150.0 * seed).tolist()
        retrained_means.append(np.mean(values))
        records = {"Default": default, "PTDRL-8": values}
        fake_job(tmp_path / "a", n, over, 1.0, records, trained=trained)
        n += 1
    jobs = load_sweep(tmp_path / "a")
    ref, other, retrained = compare_configs(
        jobs, ["ddqn.seed"], "PTDRL-8", "evaluate.ddqn_weights=last"
    )
    assert "delta" not in ref and other["same_trainings"] and not retrained["same_trainings"]
    diffs = [b - a for (_, a), (_, b) in zip(sorted(last), sorted(best), strict=True)]
    assert other["delta"] == pytest.approx(np.mean(diffs))
    assert other["seed_ci"] == pytest.approx(t_half(diffs))  # paired by seed
    ci = stats.ttest_rel([b for _, b in sorted(best)], [a for _, a in sorted(last)])
    ci = ci.confidence_interval(0.95)
    assert other["seed_ci"] == pytest.approx((ci.high - ci.low) / 2)  # scipy's paired t
    unpaired = welch_half([a for _, a in last], retrained_means)
    assert retrained["seed_ci"] == pytest.approx(unpaired)
    assert other["seed_ci"] < welch_half([a for _, a in last], [b for _, b in best]) / 10
    text = comparison_table([ref, other, retrained], "PTDRL-8")
    assert (
        "evaluate.ddqn_weights=best_curve: the reference's trainings, evaluated otherwise" in text
    )
    assert "retrained: the reference's trainings" not in text


def test_the_reference_configuration_is_named_by_its_overrides(sweep):
    root, _, _ = sweep
    jobs = load_sweep(root)
    rows = compare_configs(jobs, ["ddqn.seed"], "PTDRL-8", "reward.w=2")
    assert [r["config"] for r in rows if "delta" not in r] == ["reward.w=2"]
    with pytest.raises(ValueError, match=r"'reward.w=3' matches no configuration"):
        compare_configs(jobs, ["ddqn.seed"], "PTDRL-8", "reward.w=3")
    # without the seed key every job is its own configuration: "ddqn.seed=0" names two of them
    with pytest.raises(ValueError, match=r"'ddqn.seed=0' matches 2 configurations"):
        compare_configs(jobs, [], "PTDRL-8", "ddqn.seed=0")
    # scored at one w: the w = 2 jobs' records hold reward_w2 only
    with pytest.raises(ValueError, match=r"job .*/3: its records have no reward_w1 column"):
        compare_configs(jobs, ["ddqn.seed"], "PTDRL-8", w=1.0)
    with pytest.raises(ValueError, match=r"job .*: no records of method 'PTDRL-4'"):
        compare_configs(jobs, ["ddqn.seed"], "PTDRL-4")


def test_several_multirun_folders_are_one_sweep(sweep, tmp_path_factory):
    root, default, _ = sweep
    extra = tmp_path_factory.mktemp("ablation")
    rng = np.random.default_rng(2)
    for seed in range(3):
        p = (np.asarray(default) + rng.normal(100, 30, ROUTES)).tolist()
        over = ["reward.w=1", "tuner.decision_period=10", f"ddqn.seed={seed}"]
        fake_job(extra, seed, over, 1.0, {"Default": default, "PTDRL-8": p})
    jobs = load_sweeps([root, extra])
    assert len(jobs) == 9
    with pytest.raises(ValueError, match="no sweep folder given"):
        load_sweeps([])
    out = run_experiment(
        "sweep_summary.py",
        f"sweep=[{root},{extra}]",
        "compare.method=PTDRL-8",
        "compare.reference='reward.w=1'",  # (quoted: the value holds an =)
        f"output={tmp_path_factory.mktemp('out')}",
    )
    assert "PTDRL-8 across configurations (reference: reward.w=1)" in out
    assert "| reward.w=1, tuner.decision_period=10 | 3 |" in out


def barn_job(root: Path, n: int, overrides: list[str], scores: dict[str, np.ndarray]):
    """A job of a BARN evaluation: two worlds, two episodes each (episode numbers restart per
    world), ``scores[method]`` ``[4]`` the BARN score per route in (world_a 0, 1, world_b 0, 1)
    order; reward = −1000 × (1 − score)."""
    fake_job(root, n, overrides, 1.0, {})  # the folders; the records are written here
    routes = [("world_a", 0), ("world_a", 1), ("world_b", 0), ("world_b", 1)]
    with (root / f"stages/evaluate-{n}" / "records.csv").open("w", newline="") as f:
        cols = ["method", "episode", "outcome", "time_s", "reward_w1", "min_human_dist"]
        writer = csv.DictWriter(f, [*cols, "barn_score", "map"])
        writer.writeheader()
        for method, values in scores.items():
            for (world, e), v in zip(routes, values, strict=True):
                row = [method, e, "success", 20.0 + e, -1000 * (1 - v), "inf", v, world]
                writer.writerow(dict(zip([*cols, "barn_score", "map"], row, strict=True)))


def test_routes_are_told_apart_by_map_and_the_barn_score_is_summarised(tmp_path):
    """Episode 0 of world_a and of world_b are two routes; the BARN score's mean over seeds
    and its difference from Default (CI across seeds and per route) against scipy."""
    rng = np.random.default_rng(3)
    default = rng.uniform(0.2, 0.3, 4)
    tuner = [default + rng.uniform(0.05, 0.15, 4) for _ in range(3)]
    for seed in range(3):
        barn_job(
            tmp_path, seed, [f"ddqn.seed={seed}"], {"Default": default, "PTDRL-8": tuner[seed]}
        )
    jobs = load_sweep(tmp_path)
    s = summarize_method("base", jobs, "PTDRL-8")
    seed_means = [t.mean() for t in tuner]
    assert s.barn == pytest.approx((np.mean(seed_means), t_half(seed_means)))
    d = paired_over_seeds(jobs, "PTDRL-8", "Default", column="barn_score")
    per_seed = [np.mean(t - default) for t in tuner]
    per_route = np.mean([t - default for t in tuner], 0)  # 4 routes, not 2
    assert d["mean"] == pytest.approx(np.mean(per_seed))
    assert d["seed_ci"] == pytest.approx(t_half(per_seed))
    assert d["route_ci"] == pytest.approx(t_half(per_route))
    text, _ = summary_table(jobs, ["ddqn.seed"], reference="Default")
    assert "BARN score" in text
    assert (
        f"{np.mean(per_seed):+.3f} | ± {t_half(per_seed):.3f} | ± {t_half(per_route):.3f}" in text
    )
    r = paired_over_seeds(jobs, "PTDRL-8", "Default")  # the reward, also over the 4 routes
    assert r["route_ci"] == pytest.approx(t_half(1000 * per_route))


def test_a_method_pattern_compares_tuners_with_other_numbers_of_sets(sweep, tmp_path_factory):
    """``PTDRL-*`` names PTDRL-8 in the control's jobs and PTDRL-4 in the ablation's."""
    root, default, ptdrl = sweep
    extra = tmp_path_factory.mktemp("sets4")
    rng = np.random.default_rng(4)
    four = []
    for seed in range(3):
        four.append((np.asarray(default) + rng.normal(80, 30, ROUTES)).tolist())
        over = ["reward.w=1", "params=ptdrl4", f"ddqn.seed={seed}"]
        fake_job(extra, seed, over, 1.0, {"Default": default, "PTDRL-4": four[-1]})
    jobs = [j for j in load_sweeps([root, extra]) if j.overrides["reward.w"] == "1"]
    ref, other = compare_configs(jobs, ["ddqn.seed"], "PTDRL-*")
    w1 = [np.mean(ptdrl[1, k]) for k in range(3)]
    mean4 = [np.mean(x) for x in four]
    assert ref["mean"] == pytest.approx(np.mean(w1))
    assert other["delta"] == pytest.approx(np.mean(mean4) - np.mean(w1))
    assert other["seed_ci"] == pytest.approx(welch_half(w1, mean4))
    assert other["unpaired"] is None  # Default is the anchor, not a tuner
    with pytest.raises(ValueError, match=re.escape("'*' names 2 methods")):
        compare_configs(jobs, ["ddqn.seed"], "*")
