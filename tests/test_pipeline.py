"""The staged pipeline: stage keys (what a sweep shares), reuse, and the smoke preset end to end
as a Hydra multirun over the reward (a real subprocess, as a user runs it), with what its
world-model stages (collect -> vae -> mdnrnn) wrote checked against hand computations."""

from __future__ import annotations

import copy
import importlib.util
import json
import math
import random
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import torch
import yaml
from conftest import SMALL_HOUSE, compose_config, experiment_command, run_experiment

from ptdrl.collectors.dataset import load_dataset
from ptdrl.collectors.splits import split_episodes
from ptdrl.modules.mdnrnn import load_mdnrnn
from ptdrl.modules.vae import load_vae
from ptdrl.pipeline import DONE, StageStore, config_key, stage_configs
from ptdrl.stage_lock import LOCK
from ptdrl.stages.evaluate import ROLLOUT_CACHE
from ptdrl.training.mdnrnn import load_latents

REPO = Path(__file__).resolve().parents[1]


def _keys(*overrides: str) -> dict[str, str]:
    cfg = compose_config("pipeline", ["preset=smoke", *overrides])
    return {name: config_key(p) for name, p in stage_configs(cfg).items()}


def test_a_map_pool_keys_only_the_stages_that_drive_it():
    """map.pool null keys every stage as a config without the key (the stage folders computed
    before it existed are reused); a pool keys collect, the world model, the tuner and the
    evaluation (which reads the tuner), not the APPLD classifier or the baselines, which drive
    the map group's own map."""
    base = _keys()
    cfg = compose_config("pipeline", ["preset=smoke"])
    cfg = {**cfg, "map": {k: v for k, v in cfg["map"].items() if k != "pool"}}
    assert {name: config_key(p) for name, p in stage_configs(cfg).items()} == base
    pooled = _keys("map.pool={every: 100, maps: [{seed: 1}, {seed: 2}]}")
    assert {k: pooled[k] == base[k] for k in base} == {
        "collect": False,
        "vae": False,
        "mdnrnn": False,
        "ddqn": False,
        "applr": True,
        "appld": True,
        "baselines": True,
        "evaluate": False,
    }


def test_keys_added_later_key_no_stage_while_null():
    """env.episode.route_speed, map.places, baselines.maps, evaluate.maps and evaluate.ddqn_weights
    null: the stage keys of a config without them (the stage folders computed before they
    existed are reused); set, they key every stage that drives the world (route_speed: every
    stage that steps the NavEnv; the APPLR stage is off in the smoke preset, one empty folder
    for every config)."""
    base = _keys()
    cfg = compose_config("pipeline", ["preset=smoke"])
    episode = {k: v for k, v in cfg["env"]["episode"].items() if k != "route_speed"}
    cfg = {**cfg, "env": {**cfg["env"], "episode": episode}}
    cfg["map"] = {k: v for k, v in cfg["map"].items() if k != "places"}
    for stage, keys in (("baselines", ("maps",)), ("evaluate", ("maps", "ddqn_weights"))):
        assert all(cfg[stage][k] is None for k in keys)
        cfg[stage] = {k: v for k, v in cfg[stage].items() if k not in keys}
    assert {name: config_key(p) for name, p in stage_configs(cfg).items()} == base
    timed = _keys("env.episode.route_speed=0.25")
    assert {k for k in base if timed[k] == base[k]} == {"applr"}


@pytest.mark.long  # (~6 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_reward_sweeps_share_the_world_model_and_world_changes_do_not():
    base = _keys()
    reward = _keys("reward.w=2", "reward.d=0.5")
    assert {k: reward[k] == base[k] for k in base} == {
        "collect": True,
        "vae": True,
        "mdnrnn": True,
        "ddqn": False,
        "applr": True,  # off (applr.enabled=false): one empty stage for every job
        "appld": True,
        "baselines": False,  # tuned for the run's reward
        "evaluate": False,
    }
    crowd = _keys("crowd.num_humans=7")
    assert all(crowd[k] != base[k] for k in base if k != "applr")  # new data -> every stage again
    vae = _keys("vae.lr=0.01")
    assert [vae[k] == base[k] for k in base] == [True, False, False, False, True, True, True, False]
    ddqn = _keys("ddqn.lr=0.01")
    assert [ddqn[k] == base[k] for k in base] == [True, True, True, False, True, True, True, False]
    evaluate = _keys("evaluate.episodes=5")
    assert [evaluate[k] == base[k] for k in base] == [True] * 7 + [False]
    baselines = _keys("baselines.episodes=5")  # the ddqn stage's curve draws its lines
    assert [baselines[k] == base[k] for k in base] == [
        *[True, True, True, False, True, True, False, False]
    ]
    # on, the continuous baseline reads the world model and is evaluated: its key follows both
    applr = _keys("applr.enabled=true")
    applr_vae = _keys("applr.enabled=true", "vae.lr=0.01")
    applr_lr = _keys("applr.enabled=true", "applr.actor_lr=0.01")
    assert applr["applr"] != base["applr"] and applr["evaluate"] != base["evaluate"]
    assert applr_vae["applr"] != applr["applr"]
    assert [applr_lr[k] == applr[k] for k in base] == [True] * 4 + [False, True, True, False]
    threads = [f"{stage}.num_threads=1" for stage in base]  # speed, not results: reused
    assert _keys(*threads) == base


def test_the_wd_study_is_one_sweep_of_24_jobs_on_one_world_model():
    """``+study=wd`` (issue 18, item 6): Hydra's own sweeper expands it into w x d x seed (4 x 3
    x 2) jobs; every job keys the same world model and APPLD classifier, and one baselines stage
    per (w, d)."""
    from hydra import compose, initialize_config_dir
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    with initialize_config_dir(str(REPO / "conf"), version_base=None):
        params = compose("pipeline", ["+study=wd"], return_hydra_config=True).hydra.sweeper.params
    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    (jobs,) = BasicSweeper.split_arguments(parsed, None)
    want = {(w, d, s) for w in ("0.5", "1", "2", "4") for d in ("0.5", "0.75", "1.0") for s in "01"}
    got = [tuple(o.split("=")[1] for o in job) for job in jobs]
    assert len(got) == 24 and set(got) == want
    base = compose_config("pipeline", ["preset=smoke"])  # (one compose; each job's values set)
    keys = []
    for job in jobs:
        cfg = copy.deepcopy(base)
        for item in job:
            (group, key), value = item.split("=")[0].split("."), item.split("=")[1]
            cfg[group][key] = yaml.safe_load(value)
        keys.append({name: config_key(p) for name, p in stage_configs(cfg).items()})
    assert keys[0] == _keys(*jobs[0])  # (setting the values is what composing them gives)
    for stage in ("collect", "vae", "mdnrnn", "appld"):
        assert len({k[stage] for k in keys}) == 1
    assert len({k["baselines"] for k in keys}) == 12
    assert len({k["ddqn"] for k in keys}) == 24


def test_barn_training_uses_the_default_runs_learner():
    """preset=barn_train replaces preset=default in the pipeline's defaults: it must bring the
    default run's learner along (it ran conf/stage/ddqn.yaml's 300k frames before), and choose
    its baselines on training worlds (positions 1 mod 10 of the glob, all 1 mod 5); so must the
    README's `preset=[default,barn]` for one BARN world."""
    default = compose_config("pipeline", [])
    barn = compose_config("pipeline", ["preset=barn_train", "barn_dir=/data/barn"])
    assert barn["ddqn"] == default["ddqn"]
    one_world = compose_config("pipeline", ["preset=[default,barn]", "map.path=/data/w.yaml"])
    assert one_world["ddqn"] == default["ddqn"] and one_world["crowd"]["num_humans"] == 0
    assert barn["baselines"]["maps"]["split"] == {"modulo": 10, "keep": [1]}
    assert barn["map"]["pool"]["split"] == {"modulo": 5, "keep": [1, 2, 3, 4]}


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
    assert json.loads((folder / "stage.json").read_text())["config"] == {"x": 1}


# The smoke preset, smaller still: what the test checks is the stages' wiring, keys and reuse.
# The small house plans its goal fields in 0.1 s (the hospital's 50 take ~4 s, in 6 stage runs).
DDQN_FRAMES = 800
COLLECT_FRAMES = 240
SMALLER = [
    "preset=smoke",
    *SMALL_HOUSE,
    "crowd.num_humans=2",
    "env.episode.max_steps=60",
    f"collect.total_frames={COLLECT_FRAMES}",  # 30 steps of 8 envs
    "collect.batch_size=8",
    "collect.frames_per_batch=80",  # 3 batches: a kill between two resumes the saved rollout
    "appld.batch_size=8",  # 240 frames: 30 steps of 8 envs
    "vae.vae.latent_dim=8",
    "vae.vae.channels=[8,16,32,64]",
    "mdnrnn.mdnrnn.latent_dim=8",
    "mdnrnn.mdnrnn.hidden=32",
    f"ddqn.total_frames={DDQN_FRAMES}",
    "baselines.sets=[default]",  # the wiring, not the search (tests/test_baselines.py has it)
    "baselines.candidates_per_context=1",
    "evaluate.w_values=[1.0]",
    "evaluate.baselines=[best_fixed,tuned_oracle]",  # the tuned baselines' wiring; the
    # evaluation of the other families is tested in test_evaluation.py
    "evaluate.plots.gif_max_frames=4",
    # One torch thread per stage: on a busy 2-core machine a second one mostly waits.
    *(
        f"{stage}.num_threads=1"
        for stage in ("collect", "vae", "mdnrnn", "ddqn", "appld", "baselines")
    ),
    "evaluate.num_threads=1",
    # Rollouts in this process: worker processes would take the core of the suite's other lane
    # (test_evaluation.py and test_baselines.py check the workers against the serial path).
    "baselines.workers=1",
    "evaluate.workers=1",
    "progress=false",
]


# The parallel launcher (the `sweep` extra, installed by .ci/run): both jobs at once, sharing the
# world-model stages through the stage lock. Without it, Hydra's basic launcher runs them in turn.
JOBLIB = importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is not None


# The stages that the fault phase recomputes (their done.json removed), and in which it kills
# the pipeline; the other stages are reused. The ddqn stage's resume: test_ddqn_resume.py.
KILLED = ("collect", "vae", "mdnrnn", "appld", "baselines", "evaluate")
OUTPUTS = {
    "collect": "dataset",
    "vae": "vae.pt",
    "mdnrnn": "mdnrnn.pt",
    "appld": "context_classifier.pt",
    "baselines": "records.csv",
    "evaluate": "records.csv",
}
# Each kill comes a random delay (s) within this after its stage started: at most about the
# stage's length on a quiet 2-core machine. A kill that comes after its stage ended lands in a
# later stage (whose own kill is then skipped once it is done) or finds the run over: still a
# kill at a random point, never a failure.
KILL_WITHIN_S = {
    "collect": 0.3,
    "vae": 2.0,
    "mdnrnn": 0.5,
    "appld": 1.0,
    "baselines": 1.0,
    "evaluate": 4.0,
}
# collect's kill counts from its first written batch (of three), so that it usually lands
# between batches, where the resume continues the saved rollout
KILL_AFTER = {"collect": "dataset/meta.json"}


def _locked_by(folder: Path, pid: int) -> bool:
    """Whether process ``pid`` holds ``folder``'s stage lock (not an earlier kill's stale one)."""
    try:
        return json.loads((folder / LOCK).read_text()).get("pid") == pid
    except (OSError, json.JSONDecodeError):  # no lock, or one being written
        return False


def _kill_in(
    stage_folder: Path, cmd: list[str], log: Path, delay: float, ready: str | None = None
) -> str | None:
    """Start ``cmd``; once ``stage_folder`` is locked (its stage started), and holds ``ready``
    if given, wait ``delay`` s and SIGKILL it: the stage folders locked at the kill (None: the
    run ended first). No deadline."""
    with log.open("w") as f:
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=f, stderr=subprocess.STDOUT)
    while not _locked_by(stage_folder, proc.pid) and proc.poll() is None:
        time.sleep(0.02)
    while ready and not (stage_folder / ready).exists() and proc.poll() is None:
        time.sleep(0.005)
    time.sleep(delay)
    locked = sorted(p.parent.name for p in stage_folder.parent.glob(f"*/{LOCK}"))
    proc.kill()  # SIGKILL: no handler, no flush
    if proc.wait() != -9:
        assert proc.returncode == 0, log.read_text()[-4000:]
        return None
    return " ".join(locked)  # with an earlier kill's lock, if that stage has not run again


def _multirun_then_killed(tmp: Path) -> tuple[Path, Path, Path, dict]:
    """A multirun over reward.w = 1, 2 (2 parallel jobs under joblib); then job 0's collect, vae,
    mdnrnn, appld, baselines and evaluate stages recomputed (their done.json removed, their
    outputs kept aside; the dataset moved away, so that collect starts again) by single runs
    SIGKILLed at random points of each, and a last run to the end. The stages
    folder, the sweep folder, the last run's folder and the fault phase's record: the folders
    locked at each kill, and where the first outputs were kept."""
    stages, sweep, again = tmp / "stages", tmp / "multirun", tmp / "again"
    sweep_args = ["reward.w=1,2", f"stages_dir={stages}", f"hydra.sweep.dir={sweep}"]
    if JOBLIB:
        sweep_args += ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
    run_experiment("pipeline.py", "-m", *SMALLER, *sweep_args)  # -m before the overrides
    job = json.loads((sweep / "0" / "pipeline.json").read_text())
    kept = tmp / "first"
    kept.mkdir()
    for name in KILLED:
        folder = Path(job[name]["folder"])
        if name == "collect":  # a finished dataset would be reused as it is: collect it again
            shutil.move(folder / OUTPUTS[name], kept / f"{name}-{OUTPUTS[name]}")
        else:
            shutil.copy(folder / OUTPUTS[name], kept / f"{name}-{OUTPUTS[name]}")
        (folder / DONE).unlink()
    single = [*SMALLER, "reward.w=1", f"stages_dir={stages}"]
    rng = random.Random(0)
    kills = []
    for i, name in enumerate(KILLED):
        folder = Path(job[name]["folder"])
        if StageStore.summary(folder) is not None:  # an earlier kill came after it: done
            continue
        cmd = experiment_command("pipeline.py", *single, f"hydra.run.dir={tmp / f'killed{i}'}")
        delay = rng.uniform(0.0, KILL_WITHIN_S[name])
        kills.append(_kill_in(folder, cmd, tmp / f"killed{i}.log", delay, KILL_AFTER.get(name)))
    run_experiment("pipeline.py", *single, f"hydra.run.dir={again}")
    return stages, sweep, again, {"kills": kills, "kept": kept}


@pytest.mark.slow
@pytest.mark.long  # (one shared run of ~100-230 s: .ci/run runs it after the suite)
@pytest.mark.background(run=_multirun_then_killed)
def test_smoke_pipeline_multirun_over_reward(background):
    stages, sweep, _, _ = background
    jobs = [json.loads((sweep / str(i) / "pipeline.json").read_text()) for i in (0, 1)]
    for name in ("collect", "vae", "mdnrnn", "appld"):  # one job computed it, the other reused it
        assert jobs[0][name]["folder"] == jobs[1][name]["folder"]
        assert sorted(job[name]["reused"] for job in jobs) == [False, True], name
    assert jobs[0]["ddqn"]["folder"] != jobs[1]["ddqn"]["folder"]
    for i, job in enumerate(jobs):
        # every stage logs through `logging`: the job's own log (what a launcher keeps) has it
        log = (sweep / str(i) / "pipeline.log").read_text()
        assert "[pipeline] ddqn: running in" in log and "[ptdrl.stages.evaluate][INFO]" in log
        ddqn = Path(job["ddqn"]["folder"])
        for name in (
            "checkpoint.pt",
            "learning_curve.png",
            "report.md",
            "metrics.csv",
            "greedy.csv",
            "greedy_curve.png",
        ):
            assert (ddqn / name).is_file(), name
        assert job["ddqn"]["summary"]["frames"] == DDQN_FRAMES
        assert "| ptdrl |" in job["ddqn"]["summary"]["report"]
        evaluation = Path(job["evaluate"]["folder"])
        for name in ("results.md", "records.csv", "value_function_w1.png", "episode.gif"):
            assert (evaluation / name).is_file(), name
        results = (evaluation / "results.md").read_text()
        assert "| Total |" in results and "Tuned oracle" in results and "Best fixed (" in results
    folders = [p for p in stages.iterdir() if p.name != ROLLOUT_CACHE]  # (a clean checkout's)
    assert sorted(p.name.split("-")[0] for p in folders) == [
        "appld",
        "applr",
        "baselines",
        "baselines",
        "collect",
        "ddqn",
        "ddqn",
        "evaluate",
        "evaluate",
        "mdnrnn",
        "vae",
    ]


@pytest.mark.slow
@pytest.mark.long  # (one shared run of ~100-230 s: .ci/run runs it after the suite)
@pytest.mark.background(run=_multirun_then_killed)
def test_stages_killed_at_random_points_recompute_the_same_result(background):
    """SIGKILLed in collect, vae, mdnrnn, appld, baselines and evaluate (each at a random delay
    after it started) and run again: the same job's folders, the ddqn stage reused, and the
    recollected dataset, the recomputed VAE, MDN-RNN and context-classifier weights and the
    baselines' and the evaluation's records bit for bit those of the uninterrupted multirun job
    (a collection killed between batches continues its episodes)."""
    _, sweep, again, faults = background
    assert faults["kills"][0] is not None, faults[
        "kills"
    ]  # the first run dies (in collect or later)
    job = json.loads((sweep / "0" / "pipeline.json").read_text())
    result = json.loads((again / "pipeline.json").read_text())
    assert {name: stage["folder"] for name, stage in result.items()} == {
        name: stage["folder"] for name, stage in job.items()
    }
    assert result["ddqn"]["reused"]
    for name in KILLED:
        folder = Path(result[name]["folder"])
        assert StageStore.summary(folder) is not None and not (folder / LOCK).exists(), name
        first, again_ = faults["kept"] / f"{name}-{OUTPUTS[name]}", folder / OUTPUTS[name]
        if name in ("baselines", "evaluate"):  # the records of every rollout
            assert again_.read_text() == first.read_text(), name
            continue
        if name == "collect":
            a, b = load_dataset(first), load_dataset(again_)
            assert a.shape == b.shape and all(torch.equal(a[k], b[k]) for k in a.keys()), name
            continue
        a, b = (torch.load(p, weights_only=True)["state_dict"] for p in (first, again_))
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name


@pytest.mark.slow
@pytest.mark.long  # (one shared run of ~100-230 s: .ci/run runs it after the suite)
@pytest.mark.background(run=_multirun_then_killed)
def test_world_model_stages_of_the_smoke_run(background):
    """What collect, vae and mdnrnn wrote: the dataset's rows, the VAE's files, the MDN-RNN's
    held-out NLL, its cached latents (the VAE means of the cost-maps / 100) and the persistence
    baseline, computed here by hand from the rows."""
    stages = background[0]
    (collect_dir,), (vae_dir,), (rnn_dir,) = (
        list(stages.glob(f"{name}-*")) for name in ("collect", "vae", "mdnrnn")
    )
    rows = load_dataset(collect_dir / "dataset")
    assert rows.shape[0] == COLLECT_FRAMES and rows["costmap"].dtype == torch.uint8
    vae = load_vae(vae_dir / "vae.pt")
    assert (vae_dir / "reconstructions.png").is_file() and (vae_dir / "metrics.csv").is_file()
    results = json.loads((rnn_dir / "results.json").read_text())
    # The MDN-RNN's held-out NLL: finite numbers, one per latent dim, and their mean.
    per_dim = results["test_nll_mdnrnn_per_dim"]
    assert len(per_dim) == vae.latent_dim and all(math.isfinite(v) for v in per_dim)
    assert results["test_nll_mdnrnn"] == pytest.approx(sum(per_dim) / len(per_dim), rel=1e-5)
    latents = load_latents(rnn_dir / "latents.pt")
    with torch.no_grad():
        z = vae.encode(rows["costmap"].float() / 100)[0]
    torch.testing.assert_close(latents["z"], z, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(
        latents["action_feat"], torch.cat([rows["cmd_vel"], rows["inflation_radius"]], -1)
    )
    # The persistence baseline z_{t+1} ~ N(z_t, sigma^2), by hand from the rows: sigma^2 is the
    # mean squared step of the training episodes, the reported NLL that of the test episodes.
    mc = compose_config("pipeline", SMALLER)["mdnrnn"]
    tc = mc["train"]
    split = split_episodes(rows["episode"], tc["val_fraction"], tc["test_fraction"], mc["seed"])
    assert {k: len(v) for k, v in split.items()} == results["episodes"]

    def steps(episodes):
        deltas = []
        for e in episodes.tolist():
            i = torch.nonzero(rows["episode"] == e)[:, 0]
            i = i[torch.argsort(rows["step"][i])]
            consecutive = rows["step"][i[1:]] == rows["step"][i[:-1]] + 1
            deltas.append((z[i[1:]] - z[i[:-1]])[consecutive].double())
        return torch.cat(deltas)

    var = steps(split["train"]).square().mean(0).clamp_min(math.exp(-14))  # sigma >= e^-7
    test = steps(split["test"])
    assert test.shape[0] > 0 and results["test_transitions"] == test.shape[0]
    nll = (0.5 * test.square() / var + 0.5 * torch.log(2 * math.pi * var)).mean(0)
    torch.testing.assert_close(
        torch.tensor(results["persistence_var"]).double(), var, rtol=1e-3, atol=1e-8
    )
    torch.testing.assert_close(
        torch.tensor(results["test_nll_persistence_per_dim"]).double(), nll, rtol=1e-3, atol=1e-3
    )
    rnn = load_mdnrnn(rnn_dir / "mdnrnn.pt")
    z = vae.encode(rows["costmap"][:4].float() / 100)[0]
    out = rnn.step(z, torch.zeros(4, 3), None)
    assert out[3][0].shape == (4, rnn.hidden)
