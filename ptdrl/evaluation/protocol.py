"""The evaluation protocol: every method on the same seeded routes and crowds (paired episodes).

All methods act in NavEnvs built from one config whose parameter sets hold every set a method
may use (``evaluate.env_params``: 0..7 and default, plus a PTDRL method's own sets), with the same
seed and batch size, so env ``i`` of every method starts from the same route and crowd (checked).
A PTDRL policy chooses among the sets it was trained on; its indices are mapped onto the
evaluation env's sets by name.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from ptdrl.envs.factory import make_nav_env, nav_sets_and_v_max
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.evaluation.batched import CopiesPolicy, per_copy, split_copies
from ptdrl.evaluation.episode_gif import EpisodeGif, GifRecorder, record_episode_gif
from ptdrl.evaluation.rollout import START_KEYS, Policy, check_paired, rollout_episodes
from ptdrl.evaluation.workers import RolloutPool, RolloutSetup
from ptdrl.io import atomic_torch_save
from ptdrl.modules.world_model import WorldModelTransform
from ptdrl.params import ParameterSets
from ptdrl.policies.context import APPLD_SETS, ContextSetPolicy, context_set_table
from ptdrl.policies.continuous import load_param_actor
from ptdrl.policies.fixed import FixedSetPolicy
from ptdrl.policies.learned import (
    FallbackQPolicy,
    load_q_ensemble,
    policy_decision_period,
    policy_state_kind,
)
from ptdrl.policies.random_switch import RandomSwitchPolicy
from ptdrl.stage_lock import StageLock
from ptdrl.tuner.decision import HoldAction
from ptdrl.tuner.env import load_env_world_model, make_tuner_env

log = logging.getLogger(__name__)

KINDS = ("fixed", "appld", "appld_oracle", "random", "ptdrl", "applr")
TRAINED = ("ptdrl", "applr")  # kinds whose checkpoint is what is evaluated (never cached)
# Kinds whose envs share one batch (run_evaluation's ``batched``): all whose action is a set
# index (APPLR's env takes continuous parameters).
BATCHABLE = ("fixed", "appld", "appld_oracle", "random", "ptdrl")


@dataclass(frozen=True)
class MethodSpec:
    """One evaluated method. ``fixed``: ``set_name``; ``random``: switches among ``sets`` (names,
    held ``U{min_hold..max_hold}`` steps); ``appld`` / ``appld_oracle``: ``context_sets``
    (``{context: set name}``); ``ptdrl``: ``ddqn`` / ``vae`` / ``mdnrnn`` checkpoints and
    ``sets``, the set names it was trained on, in its action order, and optionally a
    ``fallback_set`` (one of ``sets``) kept unless the Q-argmax beats it by more than
    ``fallback_margin`` (:class:`~ptdrl.policies.learned.FallbackQPolicy`), and ``ensemble``,
    more DDQN checkpoints of the same world model whose Q-values are averaged with ``ddqn``'s
    (:class:`~ptdrl.policies.learned.EnsembleQPolicy`); ``applr``: the
    continuous tuner's ``td3`` checkpoint (its parameter ranges inside) with its ``vae`` /
    ``mdnrnn``."""

    name: str
    kind: str
    set_name: str | None = None
    sets: tuple[str, ...] = ()
    context_sets: Mapping[str, str] | None = None
    ddqn: str | None = None
    vae: str | None = None
    mdnrnn: str | None = None
    td3: str | None = None
    min_hold: int = 1
    max_hold: int = 20
    fallback_set: str | None = None
    fallback_margin: float = 0.0
    ensemble: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(
                f"method {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}"
            )
        if self.kind == "fixed" and self.set_name is None:
            raise ValueError(f"method {self.name!r}: a fixed method needs 'set_name'")
        if self.kind == "ptdrl" and not (self.ddqn and self.vae and self.mdnrnn and self.sets):
            raise ValueError(f"method {self.name!r}: ptdrl needs 'ddqn', 'vae', 'mdnrnn', 'sets'")
        if self.fallback_set is not None and (
            self.kind != "ptdrl" or self.fallback_set not in self.sets
        ):
            raise ValueError(
                f"method {self.name!r}: fallback set {self.fallback_set!r} must be one of the "
                f"PTDRL policy's sets {list(self.sets)}"
            )
        if self.ensemble and self.kind != "ptdrl":
            raise ValueError(f"method {self.name!r}: only a ptdrl method takes an 'ensemble'")
        if not self.fallback_margin >= 0:
            raise ValueError(f"method {self.name!r}: fallback margin must be >= 0")
        if self.kind == "applr" and not (self.td3 and self.vae and self.mdnrnn):
            raise ValueError(f"method {self.name!r}: applr needs 'td3', 'vae', 'mdnrnn'")


@dataclass
class EvaluationResult:
    """Per-episode ``records``, each method's step ``traces`` (``trace_*`` ``[T, episodes, ...]``),
    the evaluation env's parameter sets, ``v_max`` (m/s), map and route fields (for re-runs)."""

    records: list[dict]
    traces: dict[str, dict[str, torch.Tensor]]
    param_sets: ParameterSets
    v_max: float
    occ_map: OccupancyMap
    fields: GoalFields


class MappedActionPolicy(TensorDictModuleBase):
    """Runs ``policy`` and maps its ``action`` (an index into its own sets) through ``table``."""

    def __init__(self, policy: Callable[[TensorDictBase], TensorDictBase], table: torch.Tensor):
        super().__init__()
        self.policy, self.table = policy, table.long()
        self.in_keys, self.out_keys = [], ["action"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        td = self.policy(tensordict)
        action = td.get("action").long()
        return td.set("action", self.table.to(action.device)[action])


def set_indices(names: Sequence[str], env_sets: ParameterSets, method: str) -> torch.Tensor:
    """Indices of ``names`` among the evaluation env's sets (an unknown name is an error)."""
    have = list(env_sets.names)
    missing = [n for n in names if n not in have]
    if missing:
        raise ValueError(f"method {method!r}: sets {missing} are not among the env's sets {have}")
    return torch.tensor([have.index(n) for n in names], dtype=torch.long)


class RolloutCache:
    """Rollouts of the methods that are not trained (Default, APPLD, the tuned baselines, ...),
    kept in ``folder`` and reused by every evaluation that would roll them out again: the jobs of
    a sweep over training seeds or over ``reward.w`` run the same baselines on the same routes.

    An entry's key is everything its records depend on: ``base`` (the env's config, with
    ``reward.w`` left out because the records give the reward for each of ``w_values``; the
    routes' seed and number; ``w_values``; the code's commit; the classifier file's SHA-1, since it
    attributes every method's steps to contexts) and the method's spec. A trained method (PTDRL,
    APPLR) is never cached (its checkpoint is the thing being evaluated). Entries are written atomically; two jobs
    computing one entry at once both write the same thing. Nothing of the kind exists in TorchRL or
    Hydra, hence this class."""

    def __init__(self, folder: str | Path, base: Mapping[str, Any]) -> None:
        self.folder, self.base = Path(folder), dict(base)

    @classmethod
    def for_evaluation(
        cls,
        folder: str | Path,
        cfg: Mapping[str, Any],
        episodes: int,
        seed: int,
        w_values: Sequence[float],
        commit: str,
        classifier_file: str | Path | None,
    ) -> RolloutCache:
        env_cfg = {k: v for k, v in cfg.items() if k in ENV_KEYS}
        env_cfg["reward"] = {k: v for k, v in cfg["reward"].items() if k != "w"}
        digest = None
        if classifier_file is not None:
            digest = hashlib.sha1(Path(classifier_file).read_bytes()).hexdigest()
        base = {
            "version": 1,
            "env": env_cfg,
            "episodes": int(episodes),
            "seed": int(seed),
            "w_values": [float(w) for w in w_values],
            "commit": commit,
            "classifier": digest,
        }
        return cls(folder, base)

    def path(self, spec: MethodSpec) -> Path:
        """The entry's file (in its own folder, which also holds the lock of whoever computes it)."""
        payload = {**self.base, "method": dataclasses.asdict(spec)}
        text = json.dumps(payload, sort_keys=True, default=str)
        key = hashlib.sha1(text.encode()).hexdigest()[:16]
        return self.folder / f"{spec.kind}-{key}" / "rollout.pt"

    def cacheable(self, spec: MethodSpec) -> bool:
        return spec.kind not in TRAINED

    def load(self, spec: MethodSpec) -> tuple[list[dict], dict[str, torch.Tensor]] | None:
        """The cached ``(records, extra)`` of ``spec``, or ``None``."""
        path = self.path(spec)
        if not self.cacheable(spec) or not path.is_file():
            return None
        entry = torch.load(path, weights_only=False)
        return entry["records"], entry["extra"]

    def lock(self, spec: MethodSpec) -> StageLock:
        """The lock of the job that rolls ``spec`` out (the others do other methods meanwhile)."""
        self.path(spec).parent.mkdir(parents=True, exist_ok=True)
        return StageLock(self.path(spec).parent)

    def store(self, spec: MethodSpec, records: list[dict], extra: dict[str, torch.Tensor]) -> None:
        keep = {k: v.cpu() for k, v in extra.items() if k in START_KEYS or k.startswith("trace_")}
        atomic_torch_save({"records": records, "extra": keep}, self.path(spec))


# The config groups a NavEnv is built from (reward.w is dropped from the key: see RolloutCache).
ENV_KEYS = ("map", "crowd", "robot", "lidar", "costmap", "dwa", "safety", "params", "env", "reward")


def run_evaluation(
    cfg: Mapping[str, Any],
    methods: Sequence[MethodSpec],
    episodes: int,
    seed: int,
    w_values: Sequence[float] = (1.0, 2.0),
    classifier: Callable[[torch.Tensor], torch.Tensor] | None = None,
    progress: bool = True,
    cache: RolloutCache | None = None,
    pool: RolloutPool | None = None,
    gif: EpisodeGif | None = None,
    batched: bool = False,
) -> EvaluationResult:
    """Roll out every method's first episode in ``episodes`` paired envs (seed ``seed``); the
    records' ``method`` is the method's name (fields: ``rollout_episodes``).
    ``classifier`` (scan -> context) attributes each step to a context for every method and is
    APPLD's context source; without it APPLD cannot run. With a ``cache``, the methods that are
    not trained are read from it when an evaluation with the same key rolled them out. With a
    ``pool`` (:class:`~ptdrl.evaluation.workers.RolloutPool` of :func:`evaluation_setup` for
    these arguments) the rollouts run in its workers, several methods at once; without one,
    here, one after the other. ``batched``: every method of :data:`BATCHABLE` kind (all but
    APPLR) that is not read from the cache is rolled out in one batch of ``episodes`` envs per
    method (:mod:`ptdrl.evaluation.batched`), one pool task. The records are the same in every
    case. ``gif``: a GIF of one env of one method, rendered while that method is rolled out (a
    method from the cache: by a rollout of its own, in the pool)."""
    if episodes < 1 or not methods:
        raise ValueError("evaluation needs episodes >= 1 and at least one method")
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise ValueError(f"evaluation method names must be unique, got {names}")
    if gif is not None and gif.method not in names:
        raise ValueError(f"config 'plots.gif_method': {gif.method!r} is not one of {names}")
    if gif is not None and not (0 <= gif.index < episodes and gif.max_frames >= 1):
        raise ValueError(
            f"config 'plots': gif_episode must be in [0, {episodes}) and gif_max_frames >= 1, "
            f"got {gif.index} and {gif.max_frames}"
        )
    if pool is None:  # (one process: an inline pool, which holds nothing to close)
        pool = RolloutPool(evaluation_setup(cfg, episodes, seed, classifier))
    setup = pool.setup
    if (setup.episodes, setup.seed) != (episodes, seed):
        raise ValueError("run_evaluation: the pool's setup is for other routes")
    inline = pool.workers == 1  # per-step bars only then (a worker's would garble the others')
    done: dict[str, tuple[list[dict], dict[str, torch.Tensor]]] = {}
    # In the pool, by task: its methods, their future (a list of results for a batched task),
    # the cache locks this job holds for them, and when they were queued.
    rolled: dict[str, tuple[list[MethodSpec], Future, list[StageLock | None], float]] = {}
    pending = list(methods)
    if not inline:  # the trained methods' rollouts take longest (a world model): first
        pending.sort(key=lambda m: m.kind not in TRAINED)
    gif_rollout: Future | None = None  # the GIF's own rollout, if its method was not rolled out
    busy = object()  # claim(): another job rolls the method out

    def claim(spec: MethodSpec) -> StageLock | object | None:
        """Before ``spec``'s rollout: its records from the cache (then it is done, ``None``), the
        cache lock this job then holds for it (a ``StageLock``; ``None`` without a cache), or
        ``busy``."""
        nonlocal gif_rollout
        start = time.perf_counter()
        if cache is None or not cache.cacheable(spec):
            return None
        lock = None
        if (hit := cache.load(spec)) is None:
            lock = cache.lock(spec)
            if not lock.try_acquire():
                return busy
            if (hit := cache.load(spec)) is not None:  # (stored meanwhile)
                lock.release()
        if hit is None:
            return lock
        done[spec.name] = hit
        pending.remove(spec)
        if gif is not None and gif.method == spec.name:
            gif_rollout = pool.submit(roll_out_gif, spec, gif)
        _log_rollout(spec, hit[0], f"reused {cache.path(spec)}", start)
        bar.update(1)
        return None

    def submit(specs: list[MethodSpec], locks: list[StageLock | None]) -> None:
        start = time.perf_counter()
        mine = [s.name for s in specs]
        with_gif = gif if gif is not None and gif.method in mine else None
        args = (tuple(w_values), progress and inline, with_gif)
        if len(specs) > 1:
            future = pool.submit(roll_out_methods, tuple(specs), *args)
        else:
            future = pool.submit(roll_out_method, specs[0], *args)
        key = " + ".join(mine)
        rolled[key] = (specs, future, locks, start)
        for spec in specs:
            pending.remove(spec)
        if future.done():  # (inline: stored before the next method runs)
            finish(key)

    def finish(key: str) -> None:  # a rollout that ended: into the cache (if it has the lock)
        specs, future, locks, start = rolled.pop(key)
        try:
            results = future.result()
            results = results if len(specs) > 1 else [results]
            for spec, lock, result in zip(specs, locks, results, strict=True):
                done[spec.name] = result
                if lock is not None:
                    cache.store(spec, *result)
        finally:
            for lock in locks:
                if lock is not None:
                    lock.release()
        if len(specs) > 1:
            how = f"rolled out in one batch with {len(specs) - 1} other methods"
        else:
            how = "rolled out" if inline else "rolled out by a worker (time since it was queued)"
        for spec in specs:
            _log_rollout(spec, done[spec.name][0], how, start)
            bar.update(1)

    bar = tqdm(total=len(methods), desc="evaluate", unit="method", disable=not progress or inline)
    try:
        if batched:
            together, locks = [], []
            for spec in [m for m in pending if m.kind in BATCHABLE]:
                if (got := claim(spec)) is not busy and spec.name not in done:
                    together.append(spec)
                    locks.append(got)
            if together:
                submit(together, locks)
        while pending or rolled:  # with a cache, a method another job rolls out waits for it
            for spec in list(pending):
                if (got := claim(spec)) is not busy and spec.name not in done:
                    submit([spec], [got])
            running = [future for _, future, _, _ in rolled.values()]
            if running:
                wait(running, timeout=1.0 if pending else None, return_when=FIRST_COMPLETED)
            elif pending:
                time.sleep(1.0)  # only methods that other jobs hold: poll their locks
            for key in [k for k, (_, f, _, _) in rolled.items() if f.done()]:
                finish(key)
        if gif_rollout is not None:
            gif_rollout.result()
    finally:
        bar.close()
        for _, _, locks, _ in rolled.values():  # (after an error: free what this job held)
            for lock in locks:
                if lock is not None:
                    lock.release()
    # the evaluation env's sets and v_max (every method's env has them: the same cfg)
    env_sets, v_max = nav_sets_and_v_max(cfg)
    records: list[dict] = []
    traces: dict[str, dict[str, torch.Tensor]] = {}
    reference: dict[str, torch.Tensor] | None = None
    for spec in methods:  # in the methods' order, every one paired with the first
        recs, extra = done[spec.name]
        reference = check_paired(reference, extra, f"method {spec.name}")
        records += recs
        traces[spec.name] = {k: v.cpu() for k, v in extra.items() if k.startswith("trace_")}
    return EvaluationResult(records, traces, env_sets, v_max, setup.occ, setup.fields)


def evaluation_setup(
    cfg: Mapping[str, Any],
    episodes: int,
    seed: int,
    classifier: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> RolloutSetup:
    """The map and goal fields of ``cfg`` with the routes (``episodes``, ``seed``) and the
    classifier: what every rollout of the evaluation shares."""
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    return RolloutSetup(dict(cfg), int(episodes), int(seed), occ, fields, classifier)


def roll_out_method(
    setup: RolloutSetup,
    spec: MethodSpec,
    w_values: Sequence[float],
    progress: bool = False,
    gif: EpisodeGif | None = None,
) -> tuple[list[dict], dict[str, torch.Tensor]]:
    """``spec``'s records and start state with traces on the setup's routes (a pool task);
    with ``gif``, also its GIF, rendered on the way."""
    env, policy = build_env_and_policy(
        setup.cfg, spec, setup.episodes, setup.seed, setup.occ, setup.fields, setup.classifier
    )
    recorder = GifRecorder(gif, spec.name) if gif is not None else None
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = rollout_episodes(
            env,
            policy,
            spec.name,
            w_values,
            progress,
            classifier=setup.classifier,
            trace=True,
            on_step=recorder,
        )
    env.close()
    if recorder is not None:
        recorder.save()
    return out


def roll_out_methods(
    setup: RolloutSetup,
    specs: Sequence[MethodSpec],
    w_values: Sequence[float],
    progress: bool = False,
    gif: EpisodeGif | None = None,
) -> list[tuple[list[dict], dict[str, torch.Tensor]]]:
    """Each of ``specs``' records and start state with traces, as :func:`roll_out_method` gives
    them, from one rollout of a NavEnv with a copy of the setup's routes per method
    (:mod:`ptdrl.evaluation.batched`; a pool task). With ``gif`` (of one of ``specs``), also
    its GIF."""
    if any(spec.kind not in BATCHABLE for spec in specs):
        raise ValueError(f"roll_out_methods: only methods of kinds {BATCHABLE} share a batch")
    cfg, e, names = setup.cfg, setup.episodes, [spec.name for spec in specs]
    env = make_nav_env(
        cfg,
        batch_size=e * len(specs),
        seed=setup.seed,
        occ_map=setup.occ,
        fields=setup.fields,
        replicas=len(specs),
    )
    policies, world_models = [], []
    for spec in specs:
        trained = spec.kind == "ptdrl"
        world_models.append(ptdrl_world_model(cfg, spec) if trained else None)
        policies.append(
            ptdrl_policy(cfg, spec, env.param_sets)
            if trained
            else baseline_policy(spec, env.param_sets, e, setup.seed, setup.classifier)
        )
    classifier = None if setup.classifier is None else per_copy(setup.classifier, e)
    recorder = None
    if gif is not None:  # (the GIF's env, in its method's copy)
        copy_gif = dataclasses.replace(gif, index=names.index(gif.method) * e + gif.index)
        recorder = GifRecorder(copy_gif, gif.method)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        records, extra = rollout_episodes(
            env,
            CopiesPolicy(policies, world_models, e),
            f"{len(specs)} methods",
            w_values,
            progress,
            classifier=classifier,
            trace=True,
            on_step=recorder,
        )
    env.close()
    if recorder is not None:
        recorder.save()
    return split_copies(records, extra, names, e)


def roll_out_gif(setup: RolloutSetup, spec: MethodSpec, gif: EpisodeGif) -> Path:
    """``gif`` by a rollout of ``spec`` of its own on the setup's routes (a pool task)."""
    env, policy = build_env_and_policy(
        setup.cfg, spec, setup.episodes, setup.seed, setup.occ, setup.fields, setup.classifier
    )
    path = record_episode_gif(env, policy, gif, spec.name)
    env.close()
    return path


def _log_rollout(spec: MethodSpec, records: list[dict], how: str, start: float) -> None:
    arrived = sum(r["outcome"] == "success" for r in records)
    log.info(
        f"[evaluate] {spec.name}: {len(records)} episodes, {arrived} arrived, {how}, "
        f"{time.perf_counter() - start:.0f} s"
    )


def build_env_and_policy(
    cfg: Mapping[str, Any],
    spec: MethodSpec,
    episodes: int,
    seed: int,
    occ: OccupancyMap,
    fields: GoalFields,
    classifier: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> tuple[EnvBase, Callable[[TensorDictBase], TensorDictBase]]:
    """The env (``episodes`` envs, seed ``seed``) and the policy of one method."""
    if spec.kind == "ptdrl":
        wm = ptdrl_world_model(cfg, spec)
        env = make_tuner_env(cfg, wm, episodes, seed, occ, fields)
        return env, ptdrl_policy(cfg, spec, env.base_env.param_sets)
    if spec.kind == "applr":
        p = load_param_actor(spec.td3, cfg["env"]["device"])
        wm = load_env_world_model(cfg, spec.vae, spec.mdnrnn, state=p.state)
        env = make_tuner_env(cfg, wm, episodes, seed, occ, fields, param_ranges=p.ranges)
        return env, HoldAction(p.actor, p.decision_period)
    env = make_nav_env(cfg, batch_size=episodes, seed=seed, occ_map=occ, fields=fields)
    return env, baseline_policy(spec, env.param_sets, episodes, seed, classifier)


def ptdrl_world_model(cfg: Mapping[str, Any], spec: MethodSpec) -> WorldModelTransform:
    """The frozen world model of a PTDRL method, computing the state its policy was trained on
    (whatever this config's ``tuner.state`` says)."""
    return load_env_world_model(cfg, spec.vae, spec.mdnrnn, state=policy_state_kind(spec.ddqn))


def ptdrl_policy(cfg: Mapping[str, Any], spec: MethodSpec, sets: ParameterSets) -> Policy:
    """A PTDRL method's greedy policy on the world model's ``state``, its actions mapped onto
    the env's ``sets`` and held for its decision period."""
    actor = load_q_ensemble([spec.ddqn, *spec.ensemble], cfg["env"]["device"])
    if spec.fallback_set is not None:
        fallback = spec.sets.index(spec.fallback_set)
        actor = FallbackQPolicy(actor, fallback, spec.fallback_margin)
    policy = MappedActionPolicy(actor, set_indices(spec.sets, sets, spec.name))
    return HoldAction(policy, policy_decision_period(spec.ddqn))


def baseline_policy(
    spec: MethodSpec,
    sets: ParameterSets,
    episodes: int,
    seed: int,
    classifier: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> Policy:
    """The policy of a method that is not trained (fixed, random, APPLD, APPLD-oracle) on
    ``episodes`` envs of the routes' ``seed`` whose parameter sets are ``sets``."""
    if spec.kind == "fixed":
        return FixedSetPolicy(int(set_indices([str(spec.set_name)], sets, spec.name)[0]))
    if spec.kind == "random":
        table = set_indices(spec.sets, sets, spec.name)
        inner = RandomSwitchPolicy(len(table), episodes, spec.min_hold, spec.max_hold, seed)
        return MappedActionPolicy(inner, table)
    if spec.kind in TRAINED:
        raise ValueError(f"method {spec.name!r}: {spec.kind} is a trained method")
    table = context_set_table(spec.context_sets or APPLD_SETS, sets.names)
    if spec.kind == "appld":
        if classifier is None:
            raise ValueError(f"method {spec.name!r}: APPLD needs a context classifier")
        return ContextSetPolicy(table, classifier)
    return ContextSetPolicy(table, None)
