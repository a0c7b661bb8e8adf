"""The baselines stage: the coordinate ascent against brute force over every mapping, and a real
run whose choices and scores are recomputed from its own rollout records."""

from __future__ import annotations

import csv
import itertools
import json
import random
from pathlib import Path

import pytest
from conftest import SMALL_HOUSE, run_experiment

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.stages.baselines import (
    BaselinesConfig,
    coordinate_ascent,
    load_baselines,
    rank_candidates,
)

SETS = ("a", "b", "c", "d")


def test_coordinate_ascent_finds_the_optimum_of_a_separable_score():
    """A score that adds one term per slot: one pass over every candidate reaches the optimum,
    which brute force over all 4^4 mappings confirms; the second pass changes nothing."""
    rng = random.Random(0)
    table = [{s: rng.uniform(-10, 10) for s in SETS} for _ in CONTEXTS]

    def score(m):
        return sum(table[i][s] for i, s in enumerate(m))

    brute = max(itertools.product(SETS, repeat=len(CONTEXTS)), key=score)
    found, value, passes = coordinate_ascent(score, ("a",) * 4, [SETS] * 4, max_passes=5)
    assert found == brute and value == pytest.approx(score(brute)) and passes == 2


@pytest.mark.parametrize("seed", range(5))
def test_coordinate_ascent_ends_where_no_single_change_helps(seed):
    """Any score: the result is no worse than the start and, unless the pass budget ran out,
    no change of one slot to one of its candidates beats it (checked by brute force)."""
    rng = random.Random(seed)
    values = {m: rng.uniform(0, 1) for m in itertools.product(SETS, repeat=len(CONTEXTS))}
    calls = []

    def score(m):
        calls.append(m)
        return values[m]

    candidates = [SETS[:3], SETS, SETS[1:], SETS]
    start = ("b",) * 4
    found, value, passes = coordinate_ascent(score, start, candidates, max_passes=20)
    assert value == values[found] >= values[start] and passes < 20
    for i, options in enumerate(candidates):
        for s in options:
            assert values[(*found[:i], s, *found[i + 1 :])] <= value
    assert all(m[i] in candidates[i] or m[i] == start[i] for m in calls for i in range(4))


def test_prefetch_is_told_the_rest_of_the_pass_and_changes_nothing():
    """coordinate_ascent with a prefetch: the same result and trials as without one, and before
    each trial, prefetch gets that trial first. From the optimum (no change in the pass) it is
    told, before trial k, exactly the pass's trials k, k+1, ... that are then scored."""
    rng = random.Random(3)
    values = {m: rng.uniform(0, 1) for m in itertools.product(SETS, repeat=len(CONTEXTS))}
    candidates = [SETS[:3], SETS, SETS[1:], SETS]
    for start in (("b",) * 4, max(values, key=values.get)):
        plain, scored, told = [], [], []

        def score_plain(m, calls=plain):
            calls.append(m)
            return values[m]

        def score(m, calls=scored):
            calls.append(m)
            return values[m]

        ref = coordinate_ascent(score_plain, start, candidates, 20)
        got = coordinate_ascent(score, start, candidates, 20, prefetch=told.append)
        assert got == ref and scored == plain
        trials = scored[1:]  # (the first call scores the start)
        assert [t[0] for t in told] == trials
    assert got[2] == 1 and told == [trials[k:] for k in range(len(trials))]
    assert len(trials) == sum(len(o) - (start[i] in o) for i, o in enumerate(candidates))


def _fixed_record(s: str, reward: list[float], steps: list[int], metres: list[float]) -> dict:
    return {
        "method": "/".join([s] * 4),
        "reward_w1_gt": reward,
        "steps_gt": steps,
        "metres_gt": metres,
    }


def test_candidates_rank_per_metre_so_a_crawling_set_ranks_last():
    """Hand case: in context 1 a fast set drives 50 m in 100 steps for -150 (-1.5 a step, -3 a
    metre), a crawling set the same 50 m in 1,000 steps for -1,000 (-1 a step, -20 a metre), a
    third set never moves there (-inf either way). Per metre the fast set ranks first, per step
    (the ranking before 2026-12-24) the crawling one; in context 0, driven by no set, the sets
    keep their order."""
    records = [
        _fixed_record("fast", [0, -150, -10, 0], [0, 100, 10, 0], [0, 50.0, 5.0, 0]),
        _fixed_record("crawl", [0, -1000, -30, 0], [0, 1000, 20, 0], [0, 50.0, 1.0, 0]),
        _fixed_record("still", [0, -500, -10, 0], [0, 500, 10, 0], [0, 0.0, 0.0, 0]),
        _fixed_record(
            "crawl", [0, -1000, -30, 0], [0, 1000, 20, 0], [0, 50.0, 1.0, 0]
        ),  # 2nd route
    ]
    sets = ("still", "crawl", "fast")
    per_metre = rank_candidates(records, sets, 1.0, "metre", 3)
    assert per_metre[1] == ("fast", "crawl", "still")
    assert per_metre[2] == ("fast", "crawl", "still")  # -2 against -30 a metre
    assert per_metre[0] == sets
    per_step = rank_candidates(records, sets, 1.0, "step", 2)
    assert per_step[1] == ("still", "crawl")  # -1 a step each (ties keep the order), fast -1.5
    assert per_step[2] == ("still", "fast")  # -1 against -1 and -1.5


def test_an_unknown_candidate_rank_is_refused_naming_the_key():
    good = dict(episodes=1, seed=1, env_params="all", sets=("0",), candidates_per_context=1)
    good |= dict(max_passes=1, num_threads=1, workers=1)
    BaselinesConfig(**good, candidate_rank="step")
    with pytest.raises(ValueError, match=r"baselines\.candidate_rank"):
        BaselinesConfig(**good, candidate_rank="second")


@pytest.mark.slow
@pytest.mark.long  # (~17-34 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_the_search_with_workers_gives_the_serial_result(tmp_path):
    """The baselines' search with a pool of 2 workers (the next mappings rolled out beside the
    one it needs) gives the serial search's result and records, in the same order."""
    from conftest import compose_config

    from ptdrl.config import bind
    from ptdrl.evaluation.protocol import evaluation_setup
    from ptdrl.evaluation.workers import RolloutPool
    from ptdrl.params import inline_parameter_config
    from ptdrl.stages.baselines import BaselinesConfig, MappingSearch

    cfg = compose_config(
        "baselines",
        [
            *SMALL_HOUSE,
            "crowd.num_humans=2",
            "env.episode.max_steps=25",
            "baselines.episodes=3",
            "baselines.sets=[default,'0','4']",
            "baselines.candidates_per_context=2",
            "baselines.max_passes=1",
        ],
    )
    c = bind(BaselinesConfig, cfg["baselines"], "baselines")
    cfg = dict(cfg) | {"params": inline_parameter_config([str(c.env_params)])}
    setup = evaluation_setup(cfg, c.episodes, c.seed)
    out = {}
    for workers in (1, 2):
        with RolloutPool((setup,), workers, threads=1) as pool:
            search = MappingSearch(cfg, c, pool, progress=False)
            out[workers] = (search.run(), search.records)
    assert out[2] == out[1]
    assert len(out[1][0]["tried"]) > len(c.sets)  # (the search went past the fixed sets)


@pytest.mark.long  # (~6 s: after the suite, .ci/run)
def test_several_training_maps_score_each_mapping_over_all_their_routes():
    """``baselines.maps`` with two maps: every mapping tried scores, route by route, what the
    one-map searches on each map score (map A's routes, then B's), its mean over both is the
    score, and the best fixed set is the best of those means; the records name their map and
    are numbered across the maps."""
    from conftest import compose_config

    from ptdrl.envs.world.pool import evaluation_map_configs
    from ptdrl.evaluation.protocol import evaluation_setup
    from ptdrl.evaluation.workers import RolloutPool
    from ptdrl.params import inline_parameter_config
    from ptdrl.stages.baselines import MappingSearch, check

    maps = "{maps: [{seed: 1}, {seed: 2}]}"  # the small house, goal places drawn twice
    cfg = compose_config(
        "baselines",
        [
            *SMALL_HOUSE,
            "crowd.num_humans=2",
            "env.episode.max_steps=12",
            "baselines.episodes=2",
            "baselines.sets=[default,'4']",
            "baselines.max_passes=1",
            f"baselines.maps={maps}",
        ],
    )
    c = check(cfg)
    cfg = dict(cfg) | {"params": inline_parameter_config([str(c.env_params)])}
    groups = evaluation_map_configs(cfg["map"], c.maps, key="baselines.maps")
    setups = [evaluation_setup(cfg | {"map": m}, c.episodes, c.seed) for m in groups]

    def search(chosen, mappings=None):
        with RolloutPool(tuple(chosen), 1) as pool:
            s = MappingSearch(cfg, c, pool, progress=False)
            if mappings is None:
                return s.run(), s
            return {m: s.episode_scores(m) for m in mappings}, s

    both, both_search = search(setups)
    tried = list(both_search.scores)
    each = [search([setup], tried)[0] for setup in setups]
    for m in tried:
        assert both_search.scores[m] == each[0][m] + each[1][m]
    fixed = {s: sum(both_search.scores[(s,) * 4]) / 4 for s in c.sets}
    assert both["best_fixed"]["set"] == max(fixed, key=fixed.get)
    assert both["episodes"] == 4
    recs = [r for r in both_search.records if r["method"] == "default/default/default/default"]
    assert [(r["map"], r["episode"]) for r in recs] == [
        ("map seed 1", 0),
        ("map seed 1", 1),
        ("map seed 2", 2),
        ("map seed 2", 3),
    ]
    bad = compose_config("baselines", [*SMALL_HOUSE, "baselines.maps={glob: /nowhere/*.yaml}"])
    with pytest.raises(Exception, match=r"config 'baselines.maps'.*matches no file"):
        check(bad)


def test_load_baselines_refuses_another_w_and_other_files(tmp_path):
    path = tmp_path / "baselines.json"
    path.write_text(json.dumps({"w": 2.0, "best_fixed": {}, "tuned_oracle": {}}))
    assert load_baselines(path, 2.0)["w"] == 2.0
    with pytest.raises(ValueError, match=r"tuned for reward.w = 2, but this run's reward.w is 1"):
        load_baselines(path, 1.0)
    path.write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"not a baselines\.json"):
        load_baselines(path, 2.0)
    with pytest.raises(FileNotFoundError, match=r"nope\.json"):
        load_baselines(tmp_path / "nope.json", 2.0)


def _run_stage(tmp: Path) -> Path:
    out = tmp / "run"
    run_experiment(
        "baselines.py",
        *SMALL_HOUSE,
        "crowd.num_humans=2",
        "env.episode.max_steps=80",
        "env.compile=false",
        "baselines.episodes=3",
        "baselines.sets=[default,'0']",
        "baselines.candidates_per_context=2",
        "baselines.max_passes=2",
        "baselines.num_threads=1",
        "baselines.workers=1",  # (the background lane's one core; workers: the test below)
        "progress=false",
        f"hydra.run.dir={out}",
    )
    return out


@pytest.mark.background(run=_run_stage)
def test_stage_choices_follow_its_own_rollouts(background):
    """From records.csv alone: each mapping's score is the mean over its 3 routes of the reward
    for w = 1 minus the collision penalty on a crash; the best fixed set has the highest fixed
    score; the tuned oracle is the best mapping tried and no worse than the best fixed set."""
    result = json.loads((background / "baselines.json").read_text())
    with (background / "records.csv").open() as f:
        rows = list(csv.DictReader(f))
    penalty = result["collision_penalty"]
    by_mapping: dict[str, list[float]] = {}
    for r in rows:
        crash = penalty if r["outcome"] == "collision" else 0.0
        by_mapping.setdefault(r["method"], []).append(float(r["reward_w1"]) - crash)
    assert all(len(v) == 3 for v in by_mapping.values())
    score = {k: sum(v) / 3 for k, v in by_mapping.items()}
    fixed = {s: score["/".join([s] * 4)] for s in ("default", "0")}
    assert result["best_fixed"]["set"] == max(fixed, key=fixed.get)
    for s, value in result["best_fixed"]["fixed_scores"].items():
        assert value == pytest.approx(fixed[s])
    tried = {"/".join(t["sets"][c] for c in CONTEXTS): t["score"] for t in result["tried"]}
    assert tried.keys() == score.keys()
    for name, value in tried.items():
        assert value == pytest.approx(score[name])
    oracle = "/".join(result["tuned_oracle"]["sets"][c] for c in CONTEXTS)
    assert score[oracle] == pytest.approx(max(score.values()))
    assert score[oracle] >= max(fixed.values()) - 1e-9
    assert result["w"] == 1.0
