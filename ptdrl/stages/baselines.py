"""Stage baselines: the strongest simple baselines, tuned on training routes (never the test
routes) for the run's reward.

* **Best fixed set**: every candidate set held for whole episodes on ``episodes`` paired training
  routes (seed ``seed``) of the map group's map, or of each map of ``maps`` (training maps listed
  as ``evaluate.maps`` lists maps, e.g. BARN training worlds); the one with the highest mean
  objective over all routes wins.
* **Tuned oracle**: the best mapping from the ground-truth context to a set, found by coordinate
  ascent over mappings on the same routes. It starts from the best fixed set in every context;
  a pass tries, for each context in turn, each of that context's candidate sets with the other
  contexts held, and keeps a change that raises the mean objective; it stops after a pass
  without a change or after ``max_passes``. A context's candidates are the
  ``candidates_per_context`` sets that earned the most reward per metre driven in that context
  while held fixed (all candidate sets: an exhaustive coordinate ascent). Per metre, not per
  step: the reward is paid per second, so a set that crawls through a context pays less per
  step there but for many more steps (``candidate_rank: step`` ranks per step, as before
  2026-12-24; it put BARN's crawling sets first in "corridor"). Every mapping tried is
  rolled out on the same routes, so the scores are paired and exact for these routes.

The objective of an episode is what the tuner is trained for, undiscounted: the paper's reward
for the run's ``reward.w`` and ``reward.d``, minus the collision penalty on a crash (else a set
that crashes early would score well: each step's reward is <= 0). Writes ``baselines.json``
(the choices, every mapping tried with its score, the value of switching: tuned oracle minus
best fixed, paired over the training routes) and ``records.csv`` (every rollout). The
evaluation's ``best_fixed`` and ``tuned_oracle`` families read ``baselines.json``.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from ptdrl.config import bind
from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.factory import check_nav_config
from ptdrl.envs.reward import RewardConfig
from ptdrl.envs.world.build import check_map_configs
from ptdrl.envs.world.pool import evaluation_map_configs, map_labels
from ptdrl.evaluation.protocol import MethodSpec, build_env_and_policy, evaluation_setup
from ptdrl.evaluation.rollout import (
    check_paired,
    nav_env_of,
    rollout_episodes,
    write_records_csv,
)
from ptdrl.evaluation.stats import mean_ci
from ptdrl.evaluation.workers import RolloutPool, RolloutSetup, resolve_workers
from ptdrl.io import atomic_write_json
from ptdrl.params import inline_parameter_config

log = logging.getLogger(__name__)

NAME = "baselines"
INPUTS: tuple[str, ...] = ()
RESULT = "baselines.json"
# baselines.candidate_rank: the tuned oracle's candidates by reward per metre or per step
RANKS = ("metre", "step")


@dataclass(frozen=True)
class BaselinesConfig:
    """The ``baselines`` section (``conf/stage/baselines.yaml``)."""

    episodes: int  # paired training routes per candidate
    seed: int  # their routes and crowds: not the evaluation's seed
    env_params: Any  # a params option: the sets of the rollout envs (as evaluate.env_params)
    sets: tuple[str, ...]  # candidate sets (names among env_params' sets)
    candidates_per_context: int  # sets tried per context by the tuned oracle's search
    max_passes: int  # coordinate-ascent passes at most
    num_threads: int
    workers: int | str  # rollout processes: "auto" (one per core) or a count
    maps: dict | None = None  # training maps (as evaluate.maps), None: the map group's map
    candidate_rank: str = "metre"  # the candidates' ranking: reward per "metre" or per "step"

    def __post_init__(self) -> None:
        bad = [
            k
            for k in ("episodes", "candidates_per_context", "max_passes", "num_threads")
            if getattr(self, k) < 1
        ]
        if bad:
            raise ValueError(f"config 'baselines': {bad} must be >= 1 in {self}")
        resolve_workers(self.workers, 1, "baselines.workers")
        if self.candidate_rank not in RANKS:
            raise ValueError(
                f"config 'baselines.candidate_rank': one of {RANKS}, got {self.candidate_rank!r}"
            )
        if not self.sets or len(set(self.sets)) != len(self.sets):
            raise ValueError(f"config 'baselines.sets': needs distinct set names, got {self.sets}")


def check(cfg: Mapping[str, Any]) -> BaselinesConfig:
    """The bound ``baselines`` section, its candidate sets among the env's sets (errors name
    the key), before anything runs."""
    check_nav_config(cfg)
    c = bind(BaselinesConfig, cfg[NAME], NAME)
    maps = evaluation_map_configs(cfg["map"], c.maps, key="baselines.maps")
    check_map_configs(maps, "config 'baselines.maps'")
    names = [s["name"] for s in inline_parameter_config([str(c.env_params)])["sets"]]
    unknown = [s for s in c.sets if s not in names]
    if unknown:
        raise ValueError(f"config 'baselines.sets': {unknown} are not among {list(names)}")
    return c


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Tune both baselines (see the module) into ``out_dir``; returns ``baselines.json``'s
    summary (the choices and scores)."""
    c = check(cfg)
    torch.set_num_threads(c.num_threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ecfg = dict(cfg) | {"params": inline_parameter_config([str(c.env_params)])}
    maps = evaluation_map_configs(cfg["map"], c.maps, key="baselines.maps") or [cfg["map"]]
    setups = tuple(evaluation_setup(ecfg | {"map": m}, c.episodes, c.seed) for m in maps)
    if len(maps) > 1:
        log.info(f"[baselines] {len(maps)} training maps, {c.episodes} routes each")
    with RolloutPool.for_stage(setups, c.workers, c.num_threads, len(c.sets), NAME) as pool:
        search = MappingSearch(ecfg, c, pool, progress=bool(cfg["progress"]))
        result = search.run()
    atomic_write_json(out / RESULT, result, indent=1)
    write_records_csv(search.records, out / "records.csv")
    value = result["switching_value"]
    ci = "(no CI)" if value["ci"] is None else f"± {value['ci']:.1f}"  # (one route: none)
    log.info(
        f"[baselines] w = {result['w']:g}: best fixed set {result['best_fixed']['set']!r} "
        f"({result['best_fixed']['score']:.1f}); tuned oracle {result['tuned_oracle']['sets']} "
        f"({result['tuned_oracle']['score']:.1f}, {len(result['tried'])} mappings tried); "
        f"switching is worth {value['mean']:+.1f} {ci} on {result['episodes']} training routes"
    )
    return {k: result[k] for k in ("w", "best_fixed", "tuned_oracle", "switching_value")}


class MappingSearch:
    """Rollouts of context -> set mappings on one batch of paired training routes, memoised.
    With a pool of several workers, the mappings that the search may try next are rolled out
    beside the one it needs (:meth:`prefetch`); a mapping counts as tried, with its records,
    only when the search asks for its score, so the result is the serial search's."""

    def __init__(
        self, cfg: Mapping[str, Any], c: BaselinesConfig, pool: RolloutPool, progress: bool
    ) -> None:
        self.c, self.pool, self.progress = c, pool, progress
        reward = bind(RewardConfig, cfg["reward"], "reward")
        self.w = float(reward.w)
        self.scores: dict[tuple[str, ...], list[float]] = {}  # mapping -> per-route objective
        self.records: list[dict] = []
        self.reference: dict[str, torch.Tensor] | None = None
        self.penalty: float | None = None
        self.reward = reward
        self._rolling: dict[tuple[str, ...], Future] = {}  # submitted, not yet scored

    def prefetch(self, mappings: Sequence[tuple[str, ...]]) -> None:
        """Start the rollouts of the first of ``mappings`` not yet scored or started, while
        fewer than the pool's workers are running (never when the pool runs them here)."""
        if self.pool.workers == 1:
            return
        for mapping in mappings:
            running = sum(not f.done() for f in self._rolling.values())
            if running >= self.pool.workers:
                return
            if mapping not in self.scores and mapping not in self._rolling:
                self._rolling[mapping] = self._submit(mapping)

    def _submit(self, mapping: tuple[str, ...]) -> Future:
        name = "/".join(mapping)
        spec = MethodSpec(
            name, "appld_oracle", context_sets=dict(zip(CONTEXTS, mapping, strict=True))
        )
        if len(set(mapping)) == 1:
            spec = MethodSpec(name, "fixed", set_name=mapping[0])
        return self.pool.submit(roll_out_mapping, spec, self.w)

    def episode_scores(self, mapping: tuple[str, ...]) -> list[float]:
        """Per training route, the objective of ``mapping`` (a set name per context, CONTEXTS
        order), rolled out once."""
        if mapping not in self.scores:
            name = "/".join(mapping)
            future = self._rolling.pop(mapping, None) or self._submit(mapping)
            recs, start, v_max = future.result()
            if self.penalty is None:
                self.penalty = self.reward.resolve_collision_penalty(v_max)
            self.reference = check_paired(self.reference, start, f"baselines: mapping {name}")
            key = f"reward_w{self.w:g}"
            self.scores[mapping] = [
                r[key] - (self.penalty if r["outcome"] == "collision" else 0.0) for r in recs
            ]
            self.records += recs
            # (a line per rollout: the search takes half an hour, and tqdm is off in a sweep)
            log.info(
                f"[baselines] mapping {len(self.scores)}: {name}: "
                f"{sum(self.scores[mapping]) / len(recs):.1f} per route"
            )
        return self.scores[mapping]

    def score(self, mapping: tuple[str, ...]) -> float:
        values = self.episode_scores(mapping)
        return sum(values) / len(values)

    def run(self) -> dict[str, Any]:
        c = self.c
        with tqdm(desc="baselines", unit="mapping", disable=not self.progress) as bar:
            fixed = {}
            every_fixed = [(s,) * len(CONTEXTS) for s in c.sets]
            for i, s in enumerate(c.sets):
                self.prefetch(every_fixed[i:])
                fixed[s] = self.score((s,) * len(CONTEXTS))
                bar.update(1)
            best = max(c.sets, key=lambda s: fixed[s])  # first in c.sets on ties
            candidates = self._candidates()
            current, score, passes = coordinate_ascent(
                self._counted(bar), (best,) * len(CONTEXTS), candidates, c.max_passes, self.prefetch
            )
        gain = [
            a - b
            for a, b in zip(
                self.episode_scores(current),
                self.episode_scores((best,) * len(CONTEXTS)),
                strict=True,
            )
        ]
        mean, half = mean_ci(gain)
        return {
            "w": self.w,
            "d": float(self.reward.d),
            "episodes": len(gain),  # training routes over all maps
            "seed": c.seed,
            "collision_penalty": self.penalty,
            "best_fixed": {"set": best, "score": fixed[best], "fixed_scores": fixed},
            "tuned_oracle": {
                "sets": dict(zip(CONTEXTS, current, strict=True)),
                "score": score,
                "passes": passes,
                "candidates": {ctx: list(cs) for ctx, cs in zip(CONTEXTS, candidates, strict=True)},
            },
            "switching_value": {"mean": mean, "ci": None if math.isnan(half) else half},
            "tried": [
                {"sets": dict(zip(CONTEXTS, m, strict=True)), "score": sum(v) / len(v)}
                for m, v in self.scores.items()
            ],
        }

    def _counted(self, bar: tqdm) -> Callable[[tuple[str, ...]], float]:
        """:meth:`score` that advances ``bar`` once per new rollout."""

        def score(mapping: tuple[str, ...]) -> float:
            bar.update(int(mapping not in self.scores))
            return self.score(mapping)

        return score

    def _candidates(self) -> list[tuple[str, ...]]:
        """Per context, the ``candidates_per_context`` sets with the highest reward per metre
        (or per step, ``candidate_rank``) in that context while held fixed (ground-truth
        contexts; a set that never drove in it ranks last)."""
        c = self.c
        return rank_candidates(
            self.records, c.sets, self.w, c.candidate_rank, c.candidates_per_context
        )


def rank_candidates(
    records: Sequence[Mapping[str, Any]], sets: Sequence[str], w: float, rank: str, k: int
) -> list[tuple[str, ...]]:
    """Per context (``CONTEXTS`` order), the ``k`` sets of ``sets`` whose fixed-set rollouts
    (``records`` of the methods ``"s/s/s/s"``) earned the most reward (``reward_w<w>_gt``) per
    metre driven (``rank="metre"``) or per step (``"step"``) in that context; a set that never
    drove there ranks last, ties keep ``sets``' order."""
    key, per = f"reward_w{w:g}_gt", "metres_gt" if rank == "metre" else "steps_gt"
    out = []
    for i in range(len(CONTEXTS)):
        rate = {}
        for s in sets:
            name = "/".join((s,) * len(CONTEXTS))
            recs = [r for r in records if r["method"] == name]
            amount = sum(r[per][i] for r in recs)
            rate[s] = sum(r[key][i] for r in recs) / amount if amount > 0 else float("-inf")
        ranked = sorted(sets, key=lambda s: -rate[s])  # (stable)
        out.append(tuple(ranked[:k]))
    return out


def coordinate_ascent(
    score: Callable[[tuple[str, ...]], float],
    start: tuple[str, ...],
    candidates: Sequence[Sequence[str]],
    max_passes: int,
    prefetch: Callable[[list[tuple[str, ...]]], None] | None = None,
) -> tuple[tuple[str, ...], float, int]:
    """Maximise ``score`` over mappings (one set per slot) by coordinate ascent from ``start``:
    each pass tries, slot by slot, every one of ``candidates[slot]`` with the other slots held,
    and keeps a strict improvement at once. Returns the mapping, its score and the passes run
    (it stops after a pass without a change, or after ``max_passes``). ``prefetch``, if given,
    is told before each trial the trials that follow it in this pass if nothing changes (it
    may start them; it must not change what ``score`` returns)."""
    current, best = tuple(start), score(tuple(start))
    for passes in range(1, max_passes + 1):
        changed = False
        for i, options in enumerate(candidates):
            for s in options:
                trial = (*current[:i], s, *current[i + 1 :])
                if trial == current:
                    continue
                if prefetch is not None:
                    prefetch(_trials_from(current, candidates, i, s))
                value = score(trial)
                if value > best:
                    current, best, changed = trial, value, True
        if not changed:
            return current, best, passes
    return current, best, max_passes


def _trials_from(
    current: tuple[str, ...], candidates: Sequence[Sequence[str]], slot: int, option: str
) -> list[tuple[str, ...]]:
    """The trials of a coordinate-ascent pass from ``(slot, option)`` on, all from ``current``."""
    out = []
    for i in range(slot, len(candidates)):
        opts = candidates[i]
        for s in opts[opts.index(option) :] if i == slot else opts:
            trial = (*current[:i], s, *current[i + 1 :])
            if trial != current:
                out.append(trial)
    return out


def roll_out_mapping(
    setups: tuple[RolloutSetup, ...], spec: MethodSpec, w: float
) -> tuple[list[dict], dict[str, torch.Tensor], float]:
    """``spec``'s records (reward for ``w``) and start state on the training routes of every
    map's setup, and the env's ``v_max`` (m/s): a pool task. With several maps the records
    name their map and are numbered across the maps (as the evaluation's), and the start states
    are concatenated in the maps' order."""
    labels = map_labels([s.cfg["map"] for s in setups])
    records, starts, v_max = [], [], 0.0
    for k, setup in enumerate(setups):
        env, policy = build_env_and_policy(
            setup.cfg, spec, setup.episodes, setup.seed, setup.occ, setup.fields
        )
        recs, start = rollout_episodes(env, policy, spec.name, (w,), progress=False)
        v_max = float(nav_env_of(env).v_max)
        env.close()
        if len(setups) > 1:
            for r in recs:
                r["map"], r["episode"] = labels[k], r["episode"] + k * setup.episodes
        records += recs
        starts.append(start)
    start = {key: torch.cat([s[key] for s in starts]) for key in starts[0]}
    return records, start, v_max


def load_baselines(path: str | Path, w: float) -> dict[str, Any]:
    """``baselines.json`` of a finished stage, checked to be tuned for ``w``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"input 'baselines': {path} does not exist (expected {RESULT})")
    result = json.loads(path.read_text())
    if not isinstance(result, dict) or "best_fixed" not in result or "tuned_oracle" not in result:
        raise ValueError(f"{path}: not a {RESULT} of the baselines stage")
    if abs(float(result["w"]) - w) > 1e-9:
        raise ValueError(
            f"{path}: tuned for reward.w = {result['w']:g}, but this run's reward.w is {w:g}"
        )
    return result
