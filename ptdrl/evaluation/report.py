"""The DDQN stage's closing report: the greedy tuner against a fixed baseline set on paired routes
(the full evaluation with APPLD and confidence tables is ``experiments/evaluate.py``)."""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.evaluation.protocol import build_env_and_policy
from ptdrl.evaluation.rollout import check_paired, nav_env_of, rollout_episodes
from ptdrl.evaluation.tables import outcome_table
from ptdrl.io import atomic_write_json, atomic_write_text
from ptdrl.modules.world_model import WorldModelTransform
from ptdrl.params import ParameterSets, ParamRanges
from ptdrl.policies.fixed import FixedSetPolicy
from ptdrl.tuner.decision import HoldAction
from ptdrl.tuner.env import make_tuner_env


def greedy_report(
    cfg: Mapping[str, Any],
    world_model: WorldModelTransform,
    actor: torch.nn.Module,
    baseline: ParameterSets,
    out_dir: str | Path,
    episodes: int,
    seed: int,
    occ_map: OccupancyMap | None = None,
    fields: GoalFields | None = None,
    w_values: Sequence[float] = (1.0, 2.0),
    progress: bool = True,
) -> str:
    """Roll out the greedy ``actor`` and each set of ``baseline`` on the same ``episodes`` routes
    (seed ``seed``); write ``report.md`` / ``report.json`` to ``out_dir``; return the table.

    The baseline envs get the tuner env's ``v_max``, so every reward is on the same scale."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tuner = make_tuner_env(cfg, world_model, episodes, seed, occ_map, fields)
    nav = nav_env_of(tuner)
    policy = HoldAction(actor, int(cfg["tuner"]["decision_period"]))
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        records, start = rollout_episodes(tuner, policy, "ptdrl", w_values, progress)
    base_cfg = copy.deepcopy(dict(cfg))
    base_cfg["reward"] = {**base_cfg["reward"], "v_max": nav.v_max}
    methods = ["ptdrl"]
    for i, name in enumerate(baseline.names):
        env = make_nav_env(
            base_cfg,
            batch_size=episodes,
            seed=seed,
            occ_map=nav.world.map,
            fields=nav.world.fields,
            param_sets=baseline,
        )
        recs, base_start = rollout_episodes(env, FixedSetPolicy(i), name, w_values, progress)
        for key, value in start.items():
            if not torch.equal(value, base_start[key]):
                raise AssertionError(f"baseline {name}: episodes are not paired ({key} differs)")
        records += recs
        methods.append(name)
    table = outcome_table(records, methods, w_values)
    usage = np.mean([r["set_usage"] for r in records if r["method"] == "ptdrl"], axis=0)
    usage_line = ", ".join(
        f"{n}: {u:.2f}" for n, u in zip(nav.param_sets.names, usage, strict=True)
    )
    text = f"{table}\n\nPTDRL set usage (fraction of steps): {usage_line}\n"
    atomic_write_text(out / "report.md", text)
    atomic_write_json(out / "report.json", records, indent=1)
    return text


class GreedyCurve:
    """The learning curve's probe: the greedy tuner on ``episodes`` fixed held-out routes (seed
    ``seed``), and once, on the same routes, each baseline of ``baselines`` (name ->
    :class:`~ptdrl.evaluation.protocol.MethodSpec` over the sets of ``baseline_params``) for the
    curve's horizontal lines. Scores are the paper's total reward for the run's ``reward.w``
    (mean over routes) and the success and collision rates; the baselines' envs get the tuner
    env's ``v_max``, so every reward is on the same scale."""

    def __init__(
        self,
        cfg: Mapping[str, Any],
        world_model: WorldModelTransform,
        episodes: int,
        seed: int,
        occ_map: OccupancyMap,
        fields: GoalFields,
        baselines: Mapping[str, Any],
        baseline_params: Mapping[str, Any],
        param_ranges: ParamRanges | None = None,
    ) -> None:
        """``param_ranges``: the tuner sets continuous parameters (the APPLR-style baseline)."""
        self.cfg, self.world_model = cfg, world_model
        self.param_ranges = param_ranges
        self.episodes, self.seed, self.occ, self.fields = episodes, seed, occ_map, fields
        self.w = float(cfg["reward"]["w"])
        self.baselines, self.baseline_params = dict(baselines), baseline_params
        self._start: dict[str, torch.Tensor] | None = None
        self._v_max: float | None = None

    def __call__(self, actor: torch.nn.Module) -> dict[str, float]:
        """The greedy ``actor``'s scores on the curve's routes."""
        env = make_tuner_env(
            self.cfg,
            self.world_model,
            self.episodes,
            self.seed,
            self.occ,
            self.fields,
            param_ranges=self.param_ranges,
        )
        policy = HoldAction(actor, int(self.cfg["tuner"]["decision_period"]))
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            records, start = rollout_episodes(env, policy, "greedy", (self.w,), progress=False)
        self._start = check_paired(self._start, start, "learning curve: greedy")
        self._v_max = float(nav_env_of(env).v_max)
        env.close()
        return self._scores(records)

    def lines(self) -> dict[str, dict[str, float]]:
        """Each baseline's scores on the curve's routes (rolled out when called)."""
        if self._v_max is None:
            probe = make_tuner_env(self.cfg, self.world_model, 1, self.seed, self.occ, self.fields)
            self._v_max = float(nav_env_of(probe).v_max)
            probe.close()
        cfg = copy.deepcopy(dict(self.cfg))
        cfg["params"] = self.baseline_params
        cfg["reward"] = {**cfg["reward"], "v_max": self._v_max}
        out = {}
        for name, spec in self.baselines.items():
            env, policy = build_env_and_policy(
                cfg, spec, self.episodes, self.seed, self.occ, self.fields
            )
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                records, start = rollout_episodes(env, policy, name, (self.w,), progress=False)
            self._start = check_paired(self._start, start, f"learning curve: {name}")
            env.close()
            out[name] = self._scores(records)
        return out

    def _scores(self, records: list[dict]) -> dict[str, float]:
        n = len(records)
        return {
            "reward": float(np.mean([r[f"reward_w{self.w:g}"] for r in records])),
            "success": sum(r["outcome"] == "success" for r in records) / n,
            "collision": sum(r["outcome"] == "collision" for r in records) / n,
        }
