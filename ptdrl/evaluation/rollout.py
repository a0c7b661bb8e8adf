"""Roll out the first episode of every env of a batched NavEnv under a policy: one record each.

Envs built with the same seed and batch size start from the same routes and crowds, so the
records of two policies are paired episode by episode (``start_state`` lets callers check it).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from tqdm import tqdm

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.nav_env import NavEnv
from ptdrl.envs.reward import step_reward
from ptdrl.envs.world.world import COLLISION_KINDS
from ptdrl.params import PARAM_NAMES

OUTCOMES = ("success", "collision", "timeout")
TRACE_KEYS = (
    "trace_pos",
    "trace_action",
    "trace_speed",
    "trace_min_dist",
    "trace_context_gt",
    "trace_context_cls",
    "trace_active",
)
Policy = Callable[[TensorDictBase], TensorDictBase]


def nav_env_of(env: EnvBase) -> NavEnv:
    """The NavEnv inside ``env`` (itself, or the base env of a ``TransformedEnv``)."""
    base = getattr(env, "base_env", env)
    if not isinstance(base, NavEnv):
        raise TypeError(
            f"expected a NavEnv (or a TransformedEnv of one), got {type(base).__name__}"
        )
    return base


def start_state(nav: NavEnv) -> dict[str, torch.Tensor]:
    """Robot start, goal and human positions right after reset (for pairing checks)."""
    w = nav.world
    return {"robot_pos": w.robot.pos.clone(), "goal": w.goal.clone(), "humans": w.crowd.pos.clone()}


@torch.no_grad()
def rollout_episodes(
    env: EnvBase,
    policy: Policy,
    name: str,
    w_values: Sequence[float] = (1.0, 2.0),
    progress: bool = True,
    classifier: Callable[[torch.Tensor], torch.Tensor] | None = None,
    trace: bool = False,
    on_step: Callable[[NavEnv, TensorDictBase | None, int], None] | None = None,
    skip_finished: bool = True,
) -> tuple[list[dict], dict[str, torch.Tensor]]:
    """Every env's first episode under ``policy``; returns one record per env and the start state
    (with ``trace``, also ``trace_*`` tensors ``[T, B, ...]`` of every step, see below).

    Per record: ``outcome`` (success / collision / timeout), ``collision_kind`` (who moved at the
    contact, :data:`~ptdrl.envs.world.world.COLLISION_KINDS`; ``none`` without one), ``steps``,
    ``time_s``, the paper's
    cumulative reward ``sum_t |v_t| (-w if min_dist_t < d else 1) - v_max``
    (:func:`~ptdrl.envs.reward.step_reward`) for each ``w`` of
    ``w_values`` (``reward_w1`` ...; collisions are not in it), ``min_human_dist`` (smallest
    body-to-body gap, m), ``gap_p05`` (the gap the robot was closer than in 5 % of its steps,
    m: unlike the minimum, it does not shrink with the episode's length), ``near_frac`` (steps
    with ``min_dist < d``), ``mean_speed`` (m/s),
    ``planner_fail_frac``, ``set_usage`` (fraction of steps each parameter set was in force;
    continuous parameters that are no set count for none) and ``mean_params`` (the mean over the
    steps of each of the 8 parameters in force, ``PARAM_NAMES`` order).
    With fixed routes (``map.routes``) also ``route`` (the env's route index), ``time_limit_s``,
    ``optimal_time_s`` and ``barn_score`` (:func:`barn_score` of the outcome and ``time_s``).
    Per context (``CONTEXTS`` order; a step counts in the context of the state it acted in):
    ``reward_w1_gt`` [4] (ground-truth labels), ``steps_gt`` [4], ``metres_gt`` [4] (distance
    the robot drove, m), ``usage_gt`` [4][N] (steps per set), and with a ``classifier``
    (``scan [B, beams] -> context [B]``, the paper's attribution) ``reward_w1_cls``,
    ``steps_cls``. The env's own ``step_reward`` is checked against the
    recomputation for its configured ``w``. ``trace`` adds, per step, ``trace_pos`` (robot x, y
    after the step), ``trace_action``, ``trace_speed``, ``trace_min_dist``, ``trace_context_gt``,
    ``trace_context_cls`` and ``trace_active`` (the episode was still running) to the second
    return value. ``on_step(nav, next, t)`` is called after the reset (``next`` None, ``t`` 0)
    and after every step ``t`` (e.g. to render frames; it must not change the envs).
    ``skip_finished``: an env whose episode has ended no longer plans or rebuilds its cost-map
    (:meth:`NavEnv.skip_envs`; the records are the same, at about the cost of the envs still
    running); its robot stands from then on, which ``trace`` shows after ``trace_active``
    turns False. On return every env steps again.
    """
    nav = nav_env_of(env)
    b, dev = nav.batch_size[0], nav.device
    rcfg, dt, num_sets = nav.reward_cfg, nav.episode_cfg.dt, len(nav.param_sets.names)
    check_w = float(rcfg.w)
    ws = sorted({float(x) for x in w_values} | {check_w})
    w_column = torch.tensor(ws, device=dev)[:, None]  # [len(ws), 1]: step_reward broadcasts
    td = env.reset()
    start = start_state(nav)
    if on_step is not None:
        on_step(nav, None, 0)
    active = torch.ones(b, dtype=torch.bool, device=dev)
    steps = torch.zeros(b, dtype=torch.long, device=dev)
    near = torch.zeros(b, dtype=torch.long, device=dev)
    failed = torch.zeros(b, dtype=torch.long, device=dev)
    usage = torch.zeros(b, num_sets, dtype=torch.long, device=dev)
    params_sum = torch.zeros(b, len(PARAM_NAMES), dtype=torch.float64, device=dev)
    speed_sum = torch.zeros(b, dtype=torch.float64, device=dev)
    step_reward_sum = torch.zeros(b, dtype=torch.float64, device=dev)
    reward_sum = {x: torch.zeros(b, dtype=torch.float64, device=dev) for x in ws}
    min_gap = torch.full((b,), math.inf, device=dev)
    step_gaps: list[torch.Tensor] = []  # [B] per step (inf once an episode has ended)
    nc = len(CONTEXTS)
    ctx_reward = {
        (kind, x): torch.zeros(b, nc, dtype=torch.float64, device=dev)
        for kind in ("gt", "cls")
        for x in w_values
    }
    ctx_steps = {kind: torch.zeros(b, nc, dtype=torch.long, device=dev) for kind in ("gt", "cls")}
    ctx_metres = torch.zeros(b, nc, dtype=torch.float64, device=dev)  # distance driven (m)
    pos = nav.world.robot.pos.clone()  # [B, 2] m: the robot before the step
    usage_ctx = torch.zeros(b, nc, num_sets, dtype=torch.long, device=dev)
    rows = torch.arange(b, device=dev)
    traces: dict[str, list[torch.Tensor]] = {k: [] for k in TRACE_KEYS} if trace else {}
    outcome = torch.full((b,), -1, dtype=torch.long, device=dev)  # index into OUTCOMES
    collision_kind = torch.zeros(b, dtype=torch.long, device=dev)  # index into COLLISION_KINDS
    max_steps = int(nav.episode_max_steps.max())  # (per env with fixed routes)
    with (
        _steps_all_envs_after(nav),
        tqdm(
            total=max_steps, desc=f"{name:>9}", unit="step", leave=False, disable=not progress
        ) as bar,
    ):
        while bool(active.any()):
            td = policy(td)
            context = {"gt": td.get("context").reshape(b).long()}
            if classifier is not None:
                context["cls"] = classifier(td.get("scan")).reshape(b).long()
            td = env.step(td)
            nxt = td.get("next")
            a = active
            # the set in force (the action, mapped onto the env's sets; -1: continuous values
            # that are no set)
            action = nxt["param_set"].reshape(b).long()
            is_set = a & (action >= 0)
            in_set = action.clamp_min(0)
            params_sum += torch.where(a[:, None], nxt["params"].double(), 0.0)
            speed, min_dist = nxt["velocity"][:, 0].abs(), nxt["min_dist"][:, 0]
            close = min_dist < rcfg.d
            # The paper's per-step reward for every w at once [len(ws), B], as NavEnv computes it.
            r_all = step_reward(speed, min_dist, w_column, rcfg.d, nav.v_max)
            r_of = dict(zip(ws, r_all.unbind(0), strict=True))
            for x in ws:
                reward_sum[x] += torch.where(a, r_of[x].double(), 0.0)
            step_reward_sum += torch.where(a, nxt["step_reward"][:, 0].double(), 0.0)
            speed_sum += torch.where(a, speed.double(), 0.0)
            steps += a.long()
            near += (a & close).long()
            failed += (a & nxt["planner_failed"][:, 0]).long()
            usage[rows, in_set] += is_set.long()
            usage_ctx[rows, context["gt"], in_set] += is_set.long()
            moved = torch.linalg.vector_norm(nav.world.robot.pos - pos, dim=-1).double()
            pos = nav.world.robot.pos.clone()
            ctx_metres[rows, context["gt"]] += torch.where(a, moved, 0.0)
            for kind, ctx in context.items():
                ctx_steps[kind][rows, ctx] += a.long()
                for x in w_values:
                    ctx_reward[kind, x][rows, ctx] += torch.where(a, r_of[float(x)].double(), 0.0)
            gap = nav.world.nearest_human_distance()
            min_gap = torch.where(a, torch.minimum(min_gap, gap), min_gap)
            step_gaps.append(torch.where(a, gap, math.inf))
            done = nxt["done"][:, 0]
            kind = torch.where(nxt["collision"][:, 0], 1, torch.where(nxt["success"][:, 0], 0, 2))
            outcome = torch.where(a & done, kind, outcome)
            collision_kind = torch.where(a & done, nxt["collision_kind"].reshape(b), collision_kind)
            if trace:
                step = {
                    "trace_pos": nav.world.robot.pos.clone(),
                    "trace_action": action,
                    "trace_speed": speed,
                    "trace_min_dist": nxt["min_dist"][:, 0],
                    "trace_context_gt": context["gt"],
                    "trace_context_cls": context.get("cls", torch.full_like(action, -1)),
                    "trace_active": a.clone(),
                }
                for key, value in step.items():
                    traces[key].append(value)
            active = a & ~done
            if skip_finished:
                nav.skip_envs(~active)
            if on_step is not None:  # (step t of every env still running is its t-th)
                on_step(nav, nxt, int(steps.max()))
            td = nxt  # no auto-reset: finished envs keep stepping but no longer count
            bar.update(1)
            bar.set_postfix(running=int(active.sum()), refresh=False)
            if int(steps.max()) > max_steps:
                raise AssertionError(f"{name}: episodes ran past max_steps {max_steps}")
    if not torch.allclose(reward_sum[check_w], step_reward_sum, rtol=1e-9, atol=1e-6):
        raise AssertionError(
            f"{name}: recomputed reward (w={check_w}) differs from the sum of step_reward"
        )
    gap_p05 = _running_quantile(torch.stack(step_gaps), steps, 0.05)
    route = _route_fields(nav)
    records = []
    for i in range(b):
        n = int(steps[i])
        records.append(
            {
                "method": name,
                "episode": i,
                "outcome": OUTCOMES[int(outcome[i])],
                "collision_kind": COLLISION_KINDS[int(collision_kind[i])],
                "steps": n,
                "time_s": n * dt,
                **{f"reward_w{x:g}": float(reward_sum[x][i]) for x in w_values},
                "min_human_dist": float(min_gap[i]),
                "gap_p05": float(gap_p05[i]),
                "near_frac": int(near[i]) / n,
                "mean_speed": float(speed_sum[i]) / n,
                "planner_fail_frac": int(failed[i]) / n,
                "set_usage": (usage[i].double() / n).tolist(),
                "mean_params": (params_sum[i] / n).tolist(),
                "steps_gt": ctx_steps["gt"][i].tolist(),
                "metres_gt": ctx_metres[i].tolist(),
                "usage_gt": usage_ctx[i].tolist(),
                **{f"reward_w{x:g}_gt": ctx_reward["gt", x][i].tolist() for x in w_values},
            }
        )
        if route:
            t_opt = route["optimal_time_s"][i]
            records[-1] |= {k: v[i] for k, v in route.items()}
            success = OUTCOMES[int(outcome[i])] == "success"
            records[-1]["barn_score"] = barn_score(success, n * dt, t_opt)
        if classifier is not None:
            records[-1]["steps_cls"] = ctx_steps["cls"][i].tolist()
            for x in w_values:
                records[-1][f"reward_w{x:g}_cls"] = ctx_reward["cls", x][i].tolist()
    if trace:
        start = start | {k: torch.stack(v) for k, v in traces.items()}
    return records, start


@contextmanager
def _steps_all_envs_after(nav: NavEnv) -> Iterator[None]:
    """Ends every :meth:`NavEnv.skip_envs` of the block when it is left, also on an error (the
    env may go on stepping, e.g. in training)."""
    try:
        yield
    finally:
        nav.skip_envs(None)


def barn_score(success: bool, time_s: float, optimal_time_s: float) -> float:
    """The BARN challenge's score of one run (``../shared/barn/README.md``, the challenge's
    ``run.py``): ``success * T_opt / clip(T, 2 T_opt, 8 T_opt)``, in [1/8, 1/2] on success, 0
    otherwise (``success``: within the goal tolerance, no collision, before the time limit);
    ``time_s`` = T and ``optimal_time_s`` = T_opt (s; NaN, e.g. a route without one: NaN)."""
    if math.isnan(optimal_time_s):
        return math.nan
    if not success:
        return 0.0
    return optimal_time_s / min(max(time_s, 2.0 * optimal_time_s), 8.0 * optimal_time_s)


def _route_fields(nav: NavEnv) -> dict[str, list]:
    """Per env, its fixed route (``route``: index in the routes file, ``time_limit_s``,
    ``optimal_time_s``, NaN if the file has none); ``{}`` when routes are sampled."""
    w = nav.world
    if w.routes is None:
        return {}
    which = w.route_index
    return {
        "route": which.tolist(),
        "time_limit_s": w.routes.time_limit_s[which].tolist(),
        "optimal_time_s": w.routes.optimal_time_s[which].tolist(),
    }


START_KEYS = ("robot_pos", "goal", "humans")  # what makes two episodes paired (start_state)


def check_paired(
    reference: dict[str, torch.Tensor] | None, start: dict[str, torch.Tensor], name: str
) -> dict[str, torch.Tensor]:
    """The pairing reference: ``start``'s routes and crowds (:data:`START_KEYS`) when there is
    none yet, else ``reference`` after checking that ``start`` has the same (an
    AssertionError naming ``name`` and the key otherwise)."""
    if reference is None:
        return {k: start[k] for k in START_KEYS}
    for k in START_KEYS:
        if not torch.equal(start[k], reference[k]):
            raise AssertionError(f"{name}: episodes are not paired ({k} differs)")
    return reference


def write_records_csv(records: list[dict], path: Path) -> None:
    """The scalar fields of ``records`` (those of the first) as a CSV file at ``path``."""
    scalar = [k for k, v in records[0].items() if not isinstance(v, list)]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=scalar, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(records)


def _running_quantile(values: torch.Tensor, counts: torch.Tensor, q: float) -> torch.Tensor:
    """Per env, the ``q`` quantile (lower, no interpolation) of its first ``counts [B]`` values
    of ``values [T, B]`` (later entries are +inf and sort last); inf if they are all inf (no
    person in the world)."""
    ordered = values.sort(0).values
    index = (q * (counts - 1).clamp_min(0)).floor().long()
    return ordered.gather(0, index[None]).squeeze(0)
