"""Evaluation: confidence intervals against scipy and hand values, paired differences, the Table II
builder on a fixed fake result, pairing of methods' episodes, the APPLD policies."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import torch
from conftest import SMALL_HOUSE, compose_config
from scipy import stats
from tensordict import TensorDict

from ptdrl.evaluation.protocol import MappedActionPolicy, MethodSpec, run_evaluation
from ptdrl.evaluation.rollout import _running_quantile
from ptdrl.evaluation.stats import fmt, mean_ci, rate_ci
from ptdrl.evaluation.tables import (
    context_reward_table,
    outcome_table,
    paired_difference,
    speed_safety_table,
    table_ii,
    usage_table,
)
from ptdrl.policies.context import APPLD_SETS, ContextSetPolicy, context_set_table
from ptdrl.policies.fixed import FixedSetPolicy


def test_mean_ci_matches_scipy_and_a_hand_value():
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    mean, half = mean_ci(x)
    # hand: s = sqrt(2.5), t_{0.975, 4} = 2.776445, half = t s / sqrt(5)
    assert mean == 3.0
    assert half == pytest.approx(2.776445 * math.sqrt(2.5) / math.sqrt(5), rel=1e-6)
    rng = np.random.default_rng(0)
    y = rng.normal(3.0, 2.0, size=23)
    lo, hi = stats.t.interval(0.95, len(y) - 1, loc=y.mean(), scale=stats.sem(y))
    m, h = mean_ci(y)
    assert (m - h, m + h) == pytest.approx((lo, hi), rel=1e-9)
    assert math.isnan(mean_ci([4.0])[1]) and math.isnan(mean_ci([])[0])
    assert fmt(*mean_ci(x)) == "3.0 ± 2.0"


def _record(method, episode, outcome, time_s, reward, ctx_reward, usage=None):
    return {
        "method": method,
        "episode": episode,
        "outcome": outcome,
        "steps": int(time_s * 10),
        "time_s": time_s,
        "reward_w1": reward,
        "reward_w1_cls": ctx_reward,
        "reward_w1_gt": ctx_reward,
        "min_human_dist": 1.0,
        "near_frac": 0.1,
        "mean_speed": 0.5,
        "usage_gt": usage or [[1, 0], [0, 1], [0, 0], [2, 2]],
    }


FAKE = [
    _record("A", 0, "success", 50.0, -100.0, [-40.0, -30.0, -20.0, -10.0]),
    _record("A", 1, "success", 70.0, -140.0, [-60.0, -40.0, -20.0, -20.0]),
    _record("A", 2, "timeout", 200.0, -300.0, [-100.0, -100.0, -50.0, -50.0]),
    _record("B", 0, "success", 60.0, -120.0, [-50.0, -30.0, -30.0, -10.0]),
    _record("B", 1, "collision", 10.0, -20.0, [-20.0, 0.0, 0.0, 0.0]),
    _record("B", 2, "success", 90.0, -180.0, [-80.0, -50.0, -30.0, -20.0]),
]


def _cell(values):
    return fmt(*mean_ci(values))


def test_table_ii_on_a_fixed_result():
    got = table_ii(FAKE, ["A", "B"], 1.0, "cls")
    expected = "\n".join(
        [
            "|  | A | B |",
            "|---|---|---|",
            f"| Time (s) | {_cell([50, 70])} | {_cell([60, 90])} |",
            f"| Open | {_cell([-40, -60, -100])} | {_cell([-50, -20, -80])} |",
            f"| Corridor | {_cell([-30, -40, -100])} | {_cell([-30, 0, -50])} |",
            f"| Curve | {_cell([-20, -20, -50])} | {_cell([-30, 0, -30])} |",
            f"| Obstacles | {_cell([-10, -20, -50])} | {_cell([-10, 0, -20])} |",
            f"| Total | {_cell([-100, -140, -300])} | {_cell([-120, -20, -180])} |",
        ]
    )
    assert got == expected
    # hand check of one cell: Time of A = 60 ± t(0.975,1) * 14.142 / sqrt(2) = 60 ± 127.1
    assert "60.0 ± 127.1" in got


def test_paired_difference_matches_scipy_ttest_rel():
    d = paired_difference(FAKE, "A", "B", 1.0)
    a, b = [-100.0, -140.0, -300.0], [-120.0, -20.0, -180.0]
    assert d["n"] == 3 and d["n_time"] == 1  # only episode 0: both succeeded
    assert d["reward_diff"] == pytest.approx(np.mean(np.subtract(a, b)))
    assert d["reward_p"] == pytest.approx(stats.ttest_rel(a, b).pvalue)
    half = stats.t.ppf(0.975, 2) * np.std(np.subtract(a, b), ddof=1) / math.sqrt(3)
    assert d["reward_ci"] == pytest.approx(half)
    assert d["time_diff"] == pytest.approx(-10.0) and math.isnan(d["time_ci"])
    with pytest.raises(ValueError, match="same episodes"):
        paired_difference([*FAKE, _record("A", 3, "success", 1, -1, [0, 0, 0, 0])], "A", "B", 1.0)


def test_usage_table_normalises_per_context():
    text = usage_table(FAKE[:3], ["A"], ["x", "y"])
    assert "| A | open | 3 | 1.00 | 0.00 |" in text
    assert "| A | curve | 0 | — | — |" in text
    assert "| A | obstacles | 12 | 0.50 | 0.50 |" in text


def test_context_set_table_and_policies():
    names = ("0", "1", "2", "3", "default")
    table = context_set_table(APPLD_SETS, names)  # CONTEXTS order: open, corridor, curve, obstacles
    assert table.tolist() == [0, 3, 1, 2]
    with pytest.raises(ValueError, match="missing \\['curve'\\]"):
        context_set_table({"open": 0, "corridor": 3, "obstacles": 2}, names)
    with pytest.raises(ValueError, match="'9'"):
        context_set_table({**APPLD_SETS, "open": 9}, names)
    td = TensorDict(context=torch.tensor([0, 1, 2, 3]), batch_size=[4])
    assert ContextSetPolicy(table)(td)["action"].tolist() == [0, 3, 1, 2]
    scan = torch.rand(4, 10)
    by_classifier = ContextSetPolicy(table, classifier=lambda s: torch.tensor([3, 3, 0, 0]))
    assert by_classifier(TensorDict(scan=scan, batch_size=[4]))["action"].tolist() == [2, 2, 0, 0]
    mapped = MappedActionPolicy(FixedSetPolicy(1), torch.tensor([4, 2]))
    assert mapped(TensorDict({}, batch_size=[3]))["action"].tolist() == [2, 2, 2]


def test_methods_run_on_the_same_routes_and_the_oracle_follows_its_table():
    cfg = compose_config(
        "evaluate", [*SMALL_HOUSE, "params=all", "crowd.num_humans=3", "env.episode.max_steps=40"]
    )
    methods = [
        MethodSpec("Default", "fixed", set_name="default"),
        MethodSpec(
            "oracle", "appld_oracle", context_sets={k: str(v) for k, v in APPLD_SETS.items()}
        ),
        MethodSpec("Random", "random", sets=("0", "7"), min_hold=1, max_hold=1),
    ]
    res = run_evaluation(cfg, methods, episodes=3, seed=11, w_values=(1.0,), progress=False)
    # run_evaluation compares every method's start state with the first's; check its records too
    assert sorted((r["method"], r["episode"]) for r in res.records) == sorted(
        (m, e) for m in ("Default", "oracle", "Random") for e in range(3)
    )
    names = list(res.param_sets.names)
    tr = res.traces["oracle"]
    active = tr["trace_active"]
    table = context_set_table(APPLD_SETS, names)
    assert torch.equal(tr["trace_action"][active], table[tr["trace_context_gt"][active]])
    assert set(
        res.traces["Default"]["trace_action"][res.traces["Default"]["trace_active"]].tolist()
    ) == {names.index("default")}
    rnd = res.traces["Random"]["trace_action"][res.traces["Random"]["trace_active"]]
    assert set(rnd.tolist()) <= {names.index("0"), names.index("7")}
    # the per-context rewards add up to the total for every record, the metres per context to
    # the length of the traced path: the positions after every step it ran, and the first step's
    # leg from the start (not traced: at most v_max * dt)
    for r in res.records:
        assert sum(r["reward_w1_gt"]) == pytest.approx(r["reward_w1"], abs=1e-6)
        assert sum(r["steps_gt"]) == r["steps"]
        tr = res.traces[r["method"]]
        path = tr["trace_pos"][: r["steps"], r["episode"]]
        later = float((path[1:] - path[:-1]).norm(dim=-1).sum())
        assert later > 0.1  # (the robot moved: the check is not 0 == 0)
        assert later - 1e-4 <= sum(r["metres_gt"]) <= later + res.v_max * 0.1 + 1e-4


@pytest.mark.parametrize(("k", "n"), [(0, 70), (1, 70), (7, 70), (70, 70), (3, 10)])
def test_rate_ci_is_the_wilson_interval(k, n):
    """Against the Wilson score interval written out by hand."""
    z = stats.norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    rate, low, high = rate_ci(k, n)
    assert rate == p
    assert low == pytest.approx(max(0.0, centre - half), abs=1e-12)
    assert high == pytest.approx(min(1.0, centre + half), abs=1e-12)


def test_tables_split_the_collisions_by_who_moved():
    """Hand-made records: 4 episodes of one set, 1 wall hit and 2 robot->person contacts."""
    kinds = ["wall", "robot_into_person", "robot_into_person", "none"]
    records = [
        {
            "method": "s",
            "outcome": "collision" if kind != "none" else "success",
            "collision_kind": kind,
            "time_s": 10.0,
            "reward_w1": -1.0,
            "min_human_dist": gap,
            "near_frac": 0.0,
            "mean_speed": 0.5,
        }
        for kind, gap in zip(kinds, [1.0, 0.0, 0.0, 3.0], strict=True)
    ]
    row = outcome_table(records, ["s"], [1.0]).splitlines()[2].split(" | ")
    # set, success, collision, timeout, robot→wall, robot→person, person→standing, →moving, ...
    assert row[1:8] == ["0.25", "0.75", "0.00", "0.25", "0.50", "0.00", "0.00"]
    assert row[10] == "0.50"  # the median gap of 1, 0, 0, 3 m
    nobody = [r | {"min_human_dist": math.inf} for r in records]  # (no people: BARN)
    assert outcome_table(nobody, ["s"], [1.0]).splitlines()[2].split(" | ")[10] == "—"
    row = speed_safety_table(records, ["s"]).splitlines()[2].split(" | ")
    assert row[2] == fmt(*mean_ci([1.0, 0.0, 0.0, 3.0]), digits=2)
    assert row[3] == "—"  # records without gap_p05 (older runs)
    _, low, high = rate_ci(2, 4)
    assert row[5] == f"0.500 [{low:.3f}, {high:.3f}]"


def test_gap_percentile_of_the_running_steps_matches_numpy():
    """``gap_p05``: numpy's 'lower' quantile of each episode's own steps; the steps after its end
    (inf) do not count, and an episode without people gives inf."""
    rng = np.random.default_rng(3)
    counts = torch.tensor([1, 7, 40, 40, 0])
    values = torch.full((40, 5), math.inf, dtype=torch.float64)
    for b, n in enumerate(counts.tolist()):
        values[:n, b] = torch.from_numpy(rng.uniform(0.0, 3.0, n))
    values[:5, 3] = math.inf  # env 3 saw nobody in its first 5 steps
    got = _running_quantile(values, counts, 0.05)
    for b, n in enumerate(counts.tolist()[:4]):
        want = np.quantile(values[:n, b].numpy(), 0.05, method="lower")
        assert float(got[b]) == want
    assert math.isinf(float(got[4]))


def test_context_reward_table_is_reward_per_step_by_hand():
    """Two sets, two episodes each: per context, the summed reward over the summed steps."""

    def rec(method, reward, steps):
        return {"method": method, "reward_w1_gt": reward, "steps_gt": steps}

    records = [
        rec("a", [-10.0, 0.0, -4.0, 0.0], [10, 0, 2, 0]),
        rec("a", [-20.0, 0.0, -2.0, 0.0], [10, 0, 4, 0]),
        rec("b", [-9.0, -3.0, -12.0, 0.0], [20, 3, 6, 0]),
        rec("b", [-1.0, 0.0, 0.0, 0.0], [5, 0, 0, 0]),
    ]
    lines = context_reward_table(records, ["a", "b"], 1.0, label="set").splitlines()
    # open: a -30/20 = -1.5, b -10/25 = -0.4 (best); corridor: a never there, b -1.0;
    # curve: a -6/6 = -1.0 (best), b -12/6 = -2.0; obstacles: neither
    assert lines[2] == "| a | -1.500 | — | **-1.000** | — |"
    assert lines[3] == "| b | **-0.400** | **-1.000** | -2.000 | — |"


CACHE_OVERRIDES = [*SMALL_HOUSE, "params=all", "crowd.num_humans=3", "env.episode.max_steps=30"]
CACHE_METHODS = [
    MethodSpec("Default", "fixed", set_name="default"),
    MethodSpec("Random", "random", sets=("0", "7"), min_hold=1, max_hold=3),
]


def _cached_evaluation(folder, overrides, cache=True):
    """The two methods on 2 routes (seed 5), with a rollout cache in ``folder`` (or none)."""
    from ptdrl.evaluation.protocol import RolloutCache

    cfg = compose_config("evaluate", CACHE_OVERRIDES + overrides)
    rc = RolloutCache.for_evaluation(folder, cfg, 2, 5, (1.0,), "abc", None)
    res = run_evaluation(
        cfg, CACHE_METHODS, 2, 5, (1.0,), progress=False, cache=rc if cache else None
    )
    return res, rc


def _same_result(res, ref):
    assert res.records == ref.records
    for name in ("Default", "Random"):
        for key, value in ref.traces[name].items():
            assert torch.equal(res.traces[name][key], value), (name, key)


def test_rollout_cache_returns_what_a_fresh_rollout_gives_and_keys_on_the_env(
    tmp_path, monkeypatch
):
    """A sweep's jobs share the baselines' rollouts: a second evaluation with the same env (only
    reward.w differs) reads them from the cache, identical to rolling out; another crowd does
    not hit the cache; a trained policy is never cached."""
    from ptdrl.evaluation import protocol

    fresh, _ = _cached_evaluation(tmp_path, ["reward.w=1"], cache=False)
    first, rc = _cached_evaluation(tmp_path, ["reward.w=1"])  # rolls out and stores
    assert all(rc.path(m).is_file() for m in CACHE_METHODS)
    monkeypatch.setattr(protocol, "rollout_episodes", _must_not_roll_out)
    again, _ = _cached_evaluation(tmp_path, ["reward.w=2"])  # every method from the cache
    _same_result(first, fresh)
    _same_result(again, fresh)
    with pytest.raises(AssertionError, match="rolled out"):  # another crowd: another key
        _cached_evaluation(tmp_path, ["reward.w=1", "crowd.num_humans=4"])
    ptdrl = MethodSpec("p", "ptdrl", sets=("0",), ddqn="d", vae="v", mdnrnn="m")
    assert not rc.cacheable(ptdrl) and rc.load(ptdrl) is None


def test_a_method_another_job_rolls_out_is_waited_for_not_repeated(tmp_path, monkeypatch):
    """Parallel jobs: while another job holds the lock of Default's entry, this one rolls out
    Random, then waits for Default's entry and reads it (no second rollout of Default)."""
    import shutil
    import threading
    import time

    from ptdrl.evaluation import protocol

    fresh, rc_a = _cached_evaluation(tmp_path / "a", [])  # fills cache a
    rc_b = protocol.RolloutCache(tmp_path / "b", rc_a.base)
    held = rc_b.lock(CACHE_METHODS[0])  # "another job" computing Default
    assert held.try_acquire() and not rc_b.lock(CACHE_METHODS[0]).try_acquire()
    real, calls, out = protocol.rollout_episodes, [], []

    def counted(env, policy, name, *args, **kwargs):
        calls.append(name)
        return real(env, policy, name, *args, **kwargs)

    monkeypatch.setattr(protocol, "rollout_episodes", counted)
    job = threading.Thread(target=lambda: out.append(_cached_evaluation(tmp_path / "b", [])))
    job.start()
    while not rc_b.path(CACHE_METHODS[1]).is_file():  # Random first (no deadline: slow is fine)
        assert job.is_alive()
        time.sleep(0.2)
    shutil.copy(rc_a.path(CACHE_METHODS[0]), rc_b.path(CACHE_METHODS[0]))  # "the other job"
    held.release()
    job.join()
    assert calls == ["Random"]
    _same_result(out[0][0], fresh)


def _must_not_roll_out(*args, **kwargs):
    raise AssertionError("rolled out although cached")


def _policy_checkpoints(tmp_path, state_dim: int = 26, num_actions: int = 8, vae_latent: int = 8):
    """A tiny VAE (latent ``vae_latent``), MDN-RNN (latent 8, hidden 16: state [z, h, v] of 26)
    and DDQN checkpoint (the fields read_ddqn_checkpoint reads, untrained Q-network of
    ``state_dim`` -> ``num_actions``), as the stages write them."""
    from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
    from ptdrl.modules.qnet import make_q_actor
    from ptdrl.modules.vae import ConvVAE, save_vae
    from ptdrl.policies.learned import CHECKPOINT_VERSION

    vae, rnn, ddqn = tmp_path / "vae.pt", tmp_path / "mdnrnn.pt", tmp_path / "checkpoint.pt"
    save_vae(ConvVAE(latent_dim=vae_latent, channels=(8, 16, 32, 64)), vae)
    save_mdnrnn(MDNRNN(latent_dim=8, hidden=16, gaussians=2), rnn)
    config = {"qnet_hidden": [16], "qnet_activation": "relu", "dueling": False}
    state = {
        "version": CHECKPOINT_VERSION,
        "config": config,
        "shape": {"state_dim": state_dim, "num_actions": num_actions},
        "tuner": {"state": "zhv"},
        "actor": make_q_actor(state_dim, num_actions, (16,)).state_dict(),
        **{k: {} for k in ("counters", "loss_module", "optimizer", "buffer", "rng")},
        **{k: [] for k in ("episodes", "history")},
    }
    torch.save(state, ddqn)
    return {"ddqn": ddqn, "vae": vae, "mdnrnn": rnn}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({}, None),  # the legal files pass
        ({"truncate": "ddqn"}, r"checkpoint\.pt: not a readable DDQN checkpoint"),
        ({"truncate": "vae"}, r"vae\.pt: not a readable VAE checkpoint"),
        ({"state_dim": 100}, r"'shape\.state_dim' is 100, but the world model's state here has 26"),
        ({"num_actions": 4}, r"'shape\.num_actions' is 4, but the policy is to choose among 8 "),
        ({"vae_latent": 16}, r"MDN-RNN latent_dim 8 does not match the VAE's 16"),
        ({"entry": True, "num_actions": 4}, r"'shape\.num_actions' is 4, but the policy is to"),
    ],
)
def test_bad_policy_checkpoints_are_refused_at_launch(tmp_path, change, message):
    """evaluate's launch check reads every PTDRL policy's checkpoints (inputs.ddqn/vae/mdnrnn or
    an evaluate.ptdrl entry, params ptdrl8: 8 sets): before any rollout, not after the baselines'."""
    from ptdrl.policies.learned import CheckpointError
    from ptdrl.stages.evaluate import check

    change = dict(change)
    truncate, entry = change.pop("truncate", None), change.pop("entry", False)
    files = _policy_checkpoints(tmp_path, **change)
    if truncate:
        files[truncate].write_bytes(files[truncate].read_bytes()[:1000])
    cfg = compose_config("evaluate")
    inputs = {} if entry else files
    if entry:
        cfg["evaluate"]["ptdrl"] = [{"name": "mine", "params": "ptdrl8", **files}]
    if message is None:
        check(cfg, inputs)
        return
    with pytest.raises((CheckpointError, ValueError), match=message):
        check(cfg, inputs)


def test_ddqn_weights_choose_the_file_of_the_ddqn_run_folder(tmp_path):
    """evaluate.ddqn_weights=best_curve reads best_curve.pt of the ddqn input's folder (a policy
    file: no buffer, episodes or RNG); a folder without it and an unknown choice are refused at
    launch, naming the file and the key."""
    from ptdrl.policies.learned import BEST_CURVE
    from ptdrl.stages.evaluate import check

    files = _policy_checkpoints(tmp_path)
    inputs = {"ddqn": tmp_path, "vae": files["vae"], "mdnrnn": files["mdnrnn"]}
    cfg = compose_config("evaluate", ["evaluate.ddqn_weights=best_curve"])
    with pytest.raises(FileNotFoundError, match=r"best_curve\.pt does not exist"):
        check(cfg, inputs)
    full = torch.load(files["ddqn"], weights_only=False)
    policy = {k: full[k] for k in ("version", "config", "shape", "tuner", "actor")}
    torch.save(policy, tmp_path / BEST_CURVE)
    check(cfg, inputs)
    check(compose_config("evaluate"), inputs)  # (null: checkpoint.pt)
    with pytest.raises(ValueError, match=r"evaluate\.ddqn_weights"):
        check(compose_config("evaluate", ["evaluate.ddqn_weights=first"]), inputs)


@pytest.mark.long  # (~7 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_rollout_workers_start_inside_a_joblib_job():
    """Inside a loky worker (a job of hydra/launcher=joblib) the global start method is 'loky',
    which a spawned child cannot resolve: the pool's workers must start there all the same."""
    import os

    from joblib import Parallel, delayed
    from joblib_job import pool_in_a_job

    # (n_jobs=2: the job runs in a loky worker, as under the launcher; n_jobs=1 runs it here)
    [(job, (worker, seed))] = Parallel(n_jobs=2, backend="loky")([delayed(pool_in_a_job)()])
    assert seed == 7 and len({os.getpid(), job, worker}) == 3


@pytest.mark.long  # (~13 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_rollouts_in_worker_processes_give_the_records_of_the_serial_evaluation():
    """run_evaluation with a pool of 2 spawned workers (one torch thread each) returns exactly
    the records and traces of the serial run on one thread, for every kind of baseline (APPLD's
    classifier is sent to the workers), in the methods' order; a method that fails in a worker
    raises its error here."""
    from ptdrl.evaluation.protocol import evaluation_setup
    from ptdrl.evaluation.workers import RolloutPool
    from ptdrl.modules.context_classifier import ContextClassifier

    cfg = compose_config(
        "evaluate", [*SMALL_HOUSE, "params=all", "crowd.num_humans=3", "env.episode.max_steps=15"]
    )
    torch.manual_seed(0)
    model = ContextClassifier(num_beams=cfg["lidar"]["num_beams"], hidden=(8,), max_range=3.5)
    ctx = {k: str(v) for k, v in APPLD_SETS.items()}
    methods = [
        MethodSpec("Default", "fixed", set_name="default"),
        MethodSpec("APPLD", "appld", context_sets=ctx),
        MethodSpec("oracle", "appld_oracle", context_sets=ctx),
        MethodSpec("Random", "random", sets=("0", "7"), min_hold=1, max_hold=3),
    ]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        serial = run_evaluation(cfg, methods, 3, 11, (1.0,), model.predict, progress=False)
    finally:
        torch.set_num_threads(threads)
    setup = evaluation_setup(cfg, 3, 11, model.predict)
    with RolloutPool(setup, workers=2, threads=1) as pool:
        parallel = run_evaluation(cfg, methods, 3, 11, (1.0,), model.predict, False, None, pool)
        bad = [MethodSpec("Bad", "fixed", set_name="no such set")]
        with pytest.raises(ValueError, match="no such set"):
            run_evaluation(cfg, bad, 3, 11, (1.0,), model.predict, False, None, pool)
    assert [r["method"] for r in parallel.records] == [r["method"] for r in serial.records]
    assert parallel.records == serial.records
    for name in serial.traces:
        for key, value in serial.traces[name].items():
            assert torch.equal(parallel.traces[name][key], value), (name, key)


@pytest.mark.long  # (~6 s: after the suite, .ci/run)
def test_the_gif_rendered_during_the_rollout_is_the_gif_of_a_rollout_of_its_own(
    tmp_path, monkeypatch
):
    """The episode GIF drawn while its method is rolled out has the frames of a separate
    rollout (reset, every k-th step with k = ceil(max_steps / max_frames), the episode's last),
    and drawing it leaves the records as they are."""
    from ptdrl.evaluation import episode_gif
    from ptdrl.evaluation.episode_gif import EpisodeGif, record_episode_gif
    from ptdrl.evaluation.protocol import build_env_and_policy, evaluation_setup

    saved = {}
    monkeypatch.setattr(
        episode_gif, "save_episode", lambda frames, path, fps: saved.setdefault(path, frames)
    )
    cfg = compose_config(
        "evaluate", [*SMALL_HOUSE, "params=all", "crowd.num_humans=3", "env.episode.max_steps=40"]
    )
    methods = [MethodSpec("Random", "random", sets=("0", "4"), min_hold=1, max_hold=3)]
    plain = run_evaluation(cfg, methods, 3, 11, (1.0,), progress=False)
    during = EpisodeGif("Random", tmp_path / "during.gif", index=1, max_frames=5)
    res = run_evaluation(cfg, methods, 3, 11, (1.0,), progress=False, gif=during)
    assert res.records == plain.records
    setup = evaluation_setup(cfg, 3, 11)
    env, policy = build_env_and_policy(cfg, methods[0], 3, 11, setup.occ, setup.fields)
    alone = EpisodeGif("Random", tmp_path / "alone.gif", index=1, max_frames=5)
    record_episode_gif(env, policy, alone, "Random")
    steps = res.records[1]["steps"]
    every = math.ceil(40 / 5)
    want = 1 + steps // every + (steps % every != 0)
    frames, ref = saved[during.path], saved[alone.path]
    assert len(frames) == len(ref) == want
    assert all(np.array_equal(a, b) for a, b in zip(frames, ref, strict=True))
    with pytest.raises(ValueError, match="gif_episode"):
        run_evaluation(
            cfg,
            methods,
            3,
            11,
            (1.0,),
            progress=False,
            gif=EpisodeGif("Random", tmp_path / "x.gif", 3, 5),
        )


def _stage_evaluation(out, *overrides: str) -> list[dict]:
    """The evaluate stage's ``evaluate`` (Default and random switching, 2 routes, no figures)
    on the small house; its records as written to ``results.json``."""
    import json

    from ptdrl.stages import nav_config
    from ptdrl.stages.evaluate import check, evaluate

    cfg = compose_config(
        "evaluate",
        [
            *CACHE_OVERRIDES,
            "env.episode.max_steps=10",
            "evaluate.episodes=2",
            "evaluate.workers=1",
            "evaluate.w_values=[1.0]",
            "evaluate.baselines=[default,random]",
            "evaluate.plots.gif_method=''",
            "evaluate.plots.trajectory_episodes=[]",
            *overrides,
        ],
    )
    check(cfg)
    evaluate(nav_config(cfg) | dict(cfg["evaluate"]) | {"progress": False}, out)
    return json.loads((out / "results.json").read_text())


def test_an_evaluation_on_several_maps_is_each_map_evaluated_alone_numbered_across(tmp_path):
    """evaluate.maps: the records are those of one evaluation per map, with the map's name and
    the episodes numbered on across the maps (so that the methods stay paired), and a table per
    map; bad lists are refused at launch."""
    from ptdrl.envs.world.maps import MapError

    both = _stage_evaluation(tmp_path / "both", "evaluate.maps={maps: [{seed: 1}, {seed: 2}]}")
    alone = [_stage_evaluation(tmp_path / f"s{s}", f"map.seed={s}") for s in (1, 2)]
    want = []
    for k, records in enumerate(alone):  # (one file twice: labelled by its stem and seed)
        for r in records:
            want.append(r | {"map": f"map seed {k + 1}", "episode": r["episode"] + 2 * k})
    assert both == want
    assert alone[0] != alone[1]  # (two sets of routes: the test can tell the maps apart)
    text = (tmp_path / "both" / "results.md").read_text()
    assert "## Per map" in text
    assert "\n| map seed 1 |" in text and "\n| map seed 2 |" in text
    with pytest.raises(MapError, match=r"evaluate\.maps"):
        _stage_evaluation(tmp_path / "bad", "evaluate.maps={maps: [{sede: 1}]}")


def test_fallback_policy_keeps_the_fallback_unless_the_argmax_beats_it_by_the_margin():
    """FallbackQPolicy against the rule written out per env: argmax where max Q − Q[fallback] >
    margin, else the fallback; margin 0 is the greedy policy, inf the fallback everywhere."""
    from ptdrl.policies.learned import FallbackQPolicy

    torch.manual_seed(0)
    q = torch.randn(50, 5) * 10

    def actor(td):
        return td.set("action_value", q).set("action", q.argmax(-1))

    for margin in (0.0, 3.0, 10.0, math.inf):
        policy = FallbackQPolicy(actor, fallback=2, margin=margin)
        got = policy(TensorDict({"state": torch.zeros(50, 3)}, [50]))["action"].tolist()
        want = [int(row.argmax()) if float(row.max() - row[2]) > margin else 2 for row in q]
        assert got == want
    assert FallbackQPolicy(actor, 2, 0.0)(TensorDict({}, [50]))["action"].equal(q.argmax(-1))
    assert set(FallbackQPolicy(actor, 2, math.inf)(TensorDict({}, [50]))["action"].tolist()) == {2}
    with pytest.raises(ValueError, match="margin must be >= 0"):
        FallbackQPolicy(actor, 2, -1.0)


def test_an_ensemble_acts_on_the_mean_of_its_members_q_values():
    """EnsembleQPolicy against numpy: action_value is the mean of the members' Q-values (each
    member run alone), the action its argmax; FallbackQPolicy wraps it as it wraps one network."""
    from ptdrl.modules.qnet import make_q_actor
    from ptdrl.policies.learned import EnsembleQPolicy, FallbackQPolicy

    torch.manual_seed(0)
    members = [make_q_actor(3, 6, (8,)) for _ in range(3)]
    states = TensorDict({"state": torch.randn(40, 3)}, [40])
    with torch.no_grad():
        qs = [m(states.clone())["action_value"].numpy() for m in members]
        td = EnsembleQPolicy(members)(states.clone())
        mean = np.mean(qs, axis=0)
        np.testing.assert_allclose(td["action_value"].numpy(), mean, rtol=1e-6, atol=1e-7)
        assert td["action"].tolist() == mean.argmax(-1).tolist()
        assert len(set(td["action"].tolist())) > 1  # (not one action everywhere)
        np.testing.assert_allclose(td["chosen_action_value"][:, 0].numpy(), mean.max(-1), rtol=1e-6)
        alone = EnsembleQPolicy(members[1:2])(states.clone())["action"]
        assert alone.tolist() == qs[1].argmax(-1).tolist()
        kept = FallbackQPolicy(EnsembleQPolicy(members), 2, math.inf)(states.clone())
        assert set(kept["action"].tolist()) == {2}
    with pytest.raises(ValueError, match="at least one"):
        EnsembleQPolicy([])


def test_ensemble_members_must_read_the_same_state_and_choose_among_the_same_sets(tmp_path):
    """load_q_ensemble: one file is that network; the same file twice acts as it does; a member
    with other sets or another decision period is refused, naming its file; so is a missing
    member of an evaluate.ptdrl entry, at launch."""
    from ptdrl.policies.learned import (
        CheckpointError,
        EnsembleQPolicy,
        load_q_actor,
        load_q_ensemble,
    )
    from ptdrl.stages.evaluate import check

    for name in ("a", "b"):
        (tmp_path / name).mkdir()
    files = _policy_checkpoints(tmp_path / "a")
    other = _policy_checkpoints(tmp_path / "b", num_actions=4)["ddqn"]
    slow = tmp_path / "slow.pt"
    state = torch.load(files["ddqn"], weights_only=False)
    state["tuner"] = {"state": "zhv", "decision_period": 10}
    torch.save(state, slow)
    single = load_q_actor(files["ddqn"])
    assert not isinstance(load_q_ensemble([files["ddqn"]]), EnsembleQPolicy)
    pair = load_q_ensemble([files["ddqn"], files["ddqn"]])
    states = TensorDict({"state": torch.randn(50, 26)}, [50])
    assert pair(states.clone())["action"].equal(single(states.clone())["action"])
    with pytest.raises(CheckpointError, match=r"b/checkpoint\.pt: field 'shape\.num_actions' is 4"):
        load_q_ensemble([files["ddqn"], other])
    with pytest.raises(CheckpointError, match=r"slow\.pt: decision period 10 .* has 1"):
        load_q_ensemble([files["ddqn"], slow])
    cfg = compose_config("evaluate")
    entry = {"name": "ens", "params": "ptdrl8", **{k: str(v) for k, v in files.items()}}
    cfg["evaluate"]["ptdrl"] = [entry | {"ensemble": [str(tmp_path / "none.pt")]}]
    with pytest.raises(FileNotFoundError, match=r"evaluate\.ptdrl\[0\]\.ensemble\[0\]"):
        check(cfg, {})
    cfg["evaluate"]["ptdrl"] = [entry | {"ensemble": [str(other)]}]
    with pytest.raises(CheckpointError, match=r"'shape\.num_actions' is 4"):
        check(cfg, {})


def test_a_fallback_entry_names_one_of_the_policys_sets_or_the_best_fixed_set(tmp_path):
    from ptdrl.stages.evaluate import build_methods

    cfg = compose_config("evaluate")["evaluate"] | {"baselines": []}
    files = {"ddqn": "d.pt", "vae": "v.pt", "mdnrnn": "m.pt"}
    entry = {"name": "fb", "params": "ptdrl8", **files, "fallback": {"set": "1", "margin": 20}}
    (spec,) = build_methods(cfg | {"ptdrl": [entry]})
    assert (spec.fallback_set, spec.fallback_margin) == ("1", 20.0)
    tuned = {"tuned": {"best_fixed": {"set": "5"}}}
    best = entry | {"fallback": {"set": "best_fixed", "margin": 0}}
    assert build_methods(cfg | tuned | {"ptdrl": [best]})[0].fallback_set == "5"
    with pytest.raises(ValueError, match=r"best_fixed needs inputs\.baselines"):
        build_methods(cfg | {"ptdrl": [best]})
    with pytest.raises(ValueError, match=r"fallback set 'default' must be one of"):
        build_methods(cfg | {"ptdrl": [entry | {"fallback": {"set": "default", "margin": 1}}]})
    with pytest.raises(ValueError, match=r"needs exactly 'set' and 'margin'"):
        build_methods(cfg | {"ptdrl": [entry | {"fallback": {"set": "1"}}]})


@pytest.mark.long  # (~5 s: after the suite, .ci/run)
def test_a_fallback_policy_rolls_out_the_fixed_set_at_margin_inf_and_the_greedy_at_0(tmp_path):
    """On the same routes: PTDRL with fallback set 1 and margin inf ends every route as the
    fixed set 1 does (outcome, steps, reward), with margin 0 as the plain greedy PTDRL does."""
    files = {k: str(v) for k, v in _policy_checkpoints(tmp_path).items()}
    cfg = compose_config(
        "evaluate", [*SMALL_HOUSE, "params=all", "crowd.num_humans=3", "env.episode.max_steps=40"]
    )
    sets = tuple(str(i) for i in range(8))

    def ptdrl(name, **fallback):
        return MethodSpec(name, "ptdrl", sets=sets, **files, **fallback)

    methods = [
        MethodSpec("set 1", "fixed", set_name="1"),
        ptdrl("inf", fallback_set="1", fallback_margin=math.inf),
        ptdrl("greedy"),
        ptdrl("zero", fallback_set="1", fallback_margin=0.0),
        ptdrl("pair", ensemble=(files["ddqn"],)),  # one network twice: its mean is itself
    ]
    res = run_evaluation(cfg, methods, episodes=3, seed=5, w_values=(1.0,), progress=False)

    def outcomes(name):
        rs = sorted((r for r in res.records if r["method"] == name), key=lambda r: r["episode"])
        return [(r["outcome"], r["steps"], round(r["reward_w1"], 6)) for r in rs]

    assert outcomes("inf") == outcomes("set 1")
    assert outcomes("zero") == outcomes("greedy")
    assert outcomes("pair") == outcomes("greedy")
    names = list(res.param_sets.names)
    inf = res.traces["inf"]
    assert set(inf["trace_action"][inf["trace_active"]].tolist()) == {names.index("1")}


@pytest.mark.long  # (spawns 2 workers: .ci/run runs it after the suite)
def test_several_maps_in_one_pool_of_workers_give_the_serial_records(tmp_path):
    """evaluate.maps with 2 worker processes kept for all the maps (each task carries its map's
    setup, RolloutPool.on) gives the records of the serial evaluation, map by map."""
    maps = "evaluate.maps={maps: [{seed: 1}, {seed: 2}, {seed: 3}]}"
    serial = _stage_evaluation(tmp_path / "serial", maps)
    pooled = _stage_evaluation(tmp_path / "pooled", maps, "evaluate.workers=2")
    assert pooled == serial
    assert {r["map"] for r in pooled} == {"map seed 1", "map seed 2", "map seed 3"}


@pytest.mark.long  # (spawns 2 workers: .ci/run runs it after the suite)
def test_workers_started_before_their_setup_give_the_serial_records(tmp_path):
    """One map with 2 workers: the stage starts them before it builds the setup and provides it
    later (RolloutPool deferred); the records are the serial evaluation's. A deferred pool
    closed before it got a setup lets its workers end."""
    from ptdrl.evaluation.workers import RolloutPool

    serial = _stage_evaluation(tmp_path / "serial")
    pooled = _stage_evaluation(tmp_path / "pooled", "evaluate.workers=2")
    assert pooled == serial
    pool = RolloutPool(None, workers=2, threads=1, deferred=True)
    with pytest.raises(RuntimeError, match="provide"):
        pool.submit(print)
    processes = list(pool._executor._processes.values())
    assert len(processes) == 2
    pool.close()
    # (A generous bound on a hang, not a speed test. The executor's own thread joins its
    # workers too: is_alive() may read True for a moment after join() returned, while that
    # thread has reaped the process but not yet recorded its exit code.)
    deadline = time.monotonic() + 300
    for process in processes:
        process.join(timeout=300)
        while process.is_alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not process.is_alive()


# (compiled and two goals: ~14-17 s each, after the suite in .ci/run: pytest -m long)
@pytest.mark.parametrize(
    ("compiled", "goals"),
    [
        (False, 1),
        pytest.param(True, 1, marks=pytest.mark.long),
        pytest.param(False, 2, marks=pytest.mark.long),
    ],
)
def test_skipping_finished_envs_gives_the_records_of_stepping_them(compiled, goals):
    """rollout_episodes leaves an env whose episode ended out of the planner and the cost-map
    (NavEnv.skip_envs): every record is the one of the rollout that steps all envs to the end,
    under random switching among all sets (the episodes end at many different steps), also
    with two goals per episode (the envs still running draw their next goals)."""
    from ptdrl.envs.factory import make_nav_env
    from ptdrl.evaluation.rollout import rollout_episodes
    from ptdrl.policies.random_switch import RandomSwitchPolicy

    cfg = compose_config(
        "nav",
        [
            *SMALL_HOUSE,
            "params=all",
            "crowd.num_humans=6",
            f"env.episode.max_steps={400 * goals}",
            f"env.episode.goals_per_episode={goals}",
            f"env.compile={str(compiled).lower()}",
        ],
    )
    runs = {}
    for skip in (False, True):
        env = make_nav_env(cfg, batch_size=12, seed=5)
        policy = RandomSwitchPolicy(len(env.param_sets), 12, min_hold=1, max_hold=3, seed=2)
        records, _ = rollout_episodes(env, policy, "r", progress=False, skip_finished=skip)
        runs[skip] = records
        assert env.skipped is None  # (the env steps every env again afterwards)
    steps = sorted(r["steps"] for r in runs[False])
    assert steps[-1] - steps[0] >= 50, steps  # (some envs skipped for many steps)
    assert runs[True] == runs[False]
