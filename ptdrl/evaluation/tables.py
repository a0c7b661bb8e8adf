"""Markdown tables of evaluation records."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.world.world import COLLISION_KINDS
from ptdrl.evaluation.rollout import OUTCOMES
from ptdrl.evaluation.stats import fmt, mean_ci, rate_ci
from ptdrl.params import PARAM_NAMES


def outcome_table(
    records: list[dict], methods: Sequence[str], w_values: Sequence[float], label: str = "method"
) -> str:
    """Markdown table, one row per method of :func:`~ptdrl.evaluation.rollout.rollout_episodes`
    records: outcome rates, the collision rate of each kind (:data:`COLLISION_KINDS`: robot into a
    wall, robot into a person, person into a standing / a moving robot), time of successes and
    cumulative reward (mean ± 95% CI), median minimum distance to humans, fraction of steps
    within ``d``, mean speed."""
    head = (
        [label, "success", "collision", "timeout"]
        + [f"{_KIND_LABELS[k]}" for k in COLLISION_KINDS[1:]]
        + ["time of successes (s)"]
        + [f"reward (w={x:g})" for x in w_values]
        + ["min human dist (m, median)", "steps < d", "mean speed (m/s)"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for name in methods:
        rs = [r for r in records if r["method"] == name]
        n = len(rs)
        rate = {o: sum(r["outcome"] == o for r in rs) / n for o in OUTCOMES}
        times = [r["time_s"] for r in rs if r["outcome"] == "success"]
        booked = all("collision_kind" in r for r in rs)  # (records of older runs lack it)
        kinds = [
            f"{sum(r['collision_kind'] == k for r in rs) / n:.2f}" if booked else "—"
            for k in COLLISION_KINDS[1:]
        ]
        row = [name] + [f"{rate[o]:.2f}" for o in OUTCOMES] + kinds
        row += [fmt(*mean_ci(times))]
        row += [fmt(*mean_ci([r[f"reward_w{x:g}"] for r in rs])) for x in w_values]
        gaps = [r["min_human_dist"] for r in rs if math.isfinite(r["min_human_dist"])]
        row += [
            fmt(float(np.median(gaps)), digits=2) if gaps else "—",  # (no people: inf)
            fmt(float(np.mean([r["near_frac"] for r in rs])), digits=2),
            fmt(float(np.mean([r["mean_speed"] for r in rs])), digits=2),
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


# Column heads of the collision kinds: who moved into whom.
_KIND_LABELS = {
    "wall": "robot→wall",
    "robot_into_person": "robot→person",
    "person_into_standing_robot": "person→standing robot",
    "person_into_moving_robot": "person→moving robot",
}


def table_ii(
    records: list[dict], methods: Sequence[str], w: float, attribution: str = "cls"
) -> str:
    """The paper's Table II layout: rows Time (s, successful episodes), the reward earned in each
    context (steps attributed by the APPLD classifier, ``attribution="cls"``, as the paper did,
    or by ground truth, ``"gt"``) and Total; one column per method; mean ± 95% CI over episodes
    (a context's reward is 0 in an episode that never met it)."""
    key = f"reward_w{w:g}"
    head = ["", *methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    by_method = {m: [r for r in records if r["method"] == m] for m in methods}
    times = [fmt(*mean_ci(_success_times(by_method[m]))) for m in methods]
    lines.append("| Time (s) | " + " | ".join(times) + " |")
    for c, ctx in enumerate(CONTEXTS):
        cells = []
        for m in methods:
            values = [
                r[f"{key}_{attribution}"][c] for r in by_method[m] if f"{key}_{attribution}" in r
            ]
            cells.append(fmt(*mean_ci(values)))
        lines.append(f"| {ctx.capitalize()} | " + " | ".join(cells) + " |")
    totals = [fmt(*mean_ci([r[key] for r in by_method[m]])) for m in methods]
    lines.append("| Total | " + " | ".join(totals) + " |")
    return "\n".join(lines)


def _success_times(records: list[dict]) -> list[float]:
    return [r["time_s"] for r in records if r["outcome"] == "success"]


def paired_difference(
    records: list[dict], method: str, baseline: str, w: float
) -> dict[str, float | int]:
    """``method - baseline`` on paired episodes: total reward (all episodes) and time (episodes
    both finished successfully), each mean, 95% CI half-width and a two-sided paired t-test p."""
    a = {r["episode"]: r for r in records if r["method"] == method}
    b = {r["episode"]: r for r in records if r["method"] == baseline}
    if set(a) != set(b):
        raise ValueError(f"{method} and {baseline} were not run on the same episodes")
    eps = sorted(a)
    key = f"reward_w{w:g}"
    dr = [a[e][key] - b[e][key] for e in eps]
    both = [e for e in eps if a[e]["outcome"] == "success" and b[e]["outcome"] == "success"]
    dt = [a[e]["time_s"] - b[e]["time_s"] for e in both]
    out: dict[str, float | int] = {"n": len(eps), "n_time": len(both)}
    for name, diff in (("reward", dr), ("time", dt)):
        mean, half = mean_ci(diff)
        out[f"{name}_diff"], out[f"{name}_ci"] = mean, half
        out[f"{name}_p"] = _paired_p(diff)
    return out


def _paired_p(diff: Sequence[float]) -> float:
    x = np.asarray(diff, dtype=float)
    if x.size < 2 or np.allclose(x, x[0]):
        return math.nan
    return float(stats.ttest_1samp(x, 0.0).pvalue)


def paired_table(
    records: list[dict], methods: Sequence[str], baselines: Sequence[str], w: float
) -> str:
    """Markdown rows ``method - baseline``: reward and time differences with CI and p."""
    head = [
        "comparison",
        "n",
        f"Δ total reward (w={w:g})",
        "p",
        "n (both succeeded)",
        "Δ time (s)",
        "p",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for m in methods:
        for base in baselines:
            if base == m:
                continue
            d = paired_difference(records, m, base, w)
            lines.append(
                f"| {m} − {base} | {d['n']} | {fmt(d['reward_diff'], d['reward_ci'])} | "
                f"{_fmt_p(d['reward_p'])} | {d['n_time']} | {fmt(d['time_diff'], d['time_ci'])} | "
                f"{_fmt_p(d['time_p'])} |"
            )
    return "\n".join(lines)


def _fmt_p(p: float) -> str:
    return "—" if math.isnan(p) else (f"{p:.3f}" if p >= 1e-3 else f"{p:.1e}")


def usage_table(records: list[dict], methods: Sequence[str], set_names: Sequence[str]) -> str:
    """Per method and ground-truth context: the fraction of steps each parameter set was used."""
    head = ["method", "context", "steps", *set_names]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for m in methods:
        counts = np.sum([r["usage_gt"] for r in records if r["method"] == m], axis=0)  # [4, N]
        for c, ctx in enumerate(CONTEXTS):
            total = counts[c].sum()
            fr = counts[c] / total if total else np.full(len(set_names), np.nan)
            cells = ["—" if np.isnan(f) else f"{f:.2f}" for f in fr]
            lines.append(f"| {m} | {ctx} | {int(total)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def mean_params_table(records: list[dict], methods: Sequence[str]) -> str:
    """Per method, each DWA parameter's value in force (records' ``mean_params``: the mean over
    an episode's steps): its mean ± 95 % CI over episodes, and the smallest and largest episode
    mean (what a continuous tuner chose)."""
    head = ["method", "parameter", "mean over episodes", "lowest", "highest"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for m in methods:
        values = np.array([r["mean_params"] for r in records if r["method"] == m], dtype=float)
        if values.size == 0:
            continue
        for j, name in enumerate(PARAM_NAMES):
            col = values[:, j]
            lines.append(
                f"| {m} | {name} | {fmt(*mean_ci(col), digits=3)} | {col.min():.3f} | "
                f"{col.max():.3f} |"
            )
    return "\n".join(lines)


def context_reward_table(
    records: list[dict], methods: Sequence[str], w: float, label: str = "method"
) -> str:
    """What the reward makes optimal, per ground-truth context: each method's reward per step
    there (the sum over its episodes of the context's reward for ``w`` over the steps spent in
    it; "—" where it never went), the best per context in bold. A context's best fixed set is
    what a perfect context switcher would drive there, if the time spent in a context did not
    depend on the set (it does: a slow set spends more steps, each of them less negative)."""
    key = f"reward_w{w:g}_gt"
    rate: dict[str, list[float]] = {}
    for m in methods:
        rs = [r for r in records if r["method"] == m]
        reward = np.sum([r[key] for r in rs], axis=0)
        steps = np.sum([r["steps_gt"] for r in rs], axis=0)
        rate[m] = [float(x / n) if n else math.nan for x, n in zip(reward, steps, strict=True)]
    best = [
        max((rate[m][c] for m in methods if not math.isnan(rate[m][c])), default=math.nan)
        for c in range(len(CONTEXTS))
    ]
    head = [label, *(f"{ctx} (w={w:g})" for ctx in CONTEXTS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for m in methods:
        cells = []
        for c, x in enumerate(rate[m]):
            text = "—" if math.isnan(x) else f"{x:.3f}"
            cells.append(f"**{text}**" if x == best[c] else text)
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _gap_p05(rs: list[dict]) -> str:
    """Mean ± CI of the episodes' ``gap_p05`` ("—" for records of runs that predate it)."""
    if not all("gap_p05" in r for r in rs):
        return "—"
    values = [r["gap_p05"] for r in rs if math.isfinite(r["gap_p05"])]
    return fmt(*mean_ci(values), digits=2)


def speed_safety_table(records: list[dict], methods: Sequence[str], label: str = "method") -> str:
    """Markdown table of how each method trades speed for room: mean speed (m/s), the smallest
    body-to-body gap to a person per episode (m, mean ± 95% CI) and its 5th percentile over the
    episode's steps (which does not shrink with the episode's length), the collision rate and the
    robot→person rate, each with its 95% Wilson interval, and the time of successes."""
    rows = []
    for name in methods:
        rs = [r for r in records if r["method"] == name]
        n = len(rs)
        gaps = [r["min_human_dist"] for r in rs if math.isfinite(r["min_human_dist"])]
        collisions = sum(r["outcome"] == "collision" for r in rs)
        into = "—"  # (records of older runs have no collision_kind)
        if all("collision_kind" in r for r in rs):
            k = sum(r["collision_kind"] == "robot_into_person" for r in rs)
            into = "{:.3f} [{:.3f}, {:.3f}]".format(*rate_ci(k, n))
        rows.append(
            {
                label: name,
                "mean speed (m/s)": fmt(*mean_ci([r["mean_speed"] for r in rs]), digits=2),
                "min human dist (m, mean ± CI)": fmt(*mean_ci(gaps), digits=2),
                "5 % gap (m, mean ± CI)": _gap_p05(rs),
                "collision [95% CI]": "{:.3f} [{:.3f}, {:.3f}]".format(*rate_ci(collisions, n)),
                "robot→person [95% CI]": into,
                "time of successes (s)": fmt(*mean_ci(_success_times(rs))),
            }
        )
    head = list(rows[0]) if rows else [label]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    return "\n".join(lines + ["| " + " | ".join(row.values()) + " |" for row in rows])


def barn_table(
    records: list[dict], methods: Sequence[str], label: str = "method", per_route: bool = True
) -> str:
    """Markdown table of the BARN score (``../shared/barn/README.md``: a run scores
    ``success * T_opt / clip(T, 2 T_opt, 8 T_opt)``, :func:`~ptdrl.evaluation.rollout.barn_score`)
    per method: the mean over its runs ± 95% CI (t), the success rate with its 95% Wilson
    interval, the collision and time-out rates, and the mean score per route (the index of the
    route in the routes file, ``route: score``). Records without a score (sampled routes, a route
    without ``barn_optimal_time_s``) are left out; "—" where a method has none."""
    head = [
        label,
        "runs",
        "BARN score (mean ± 95% CI)",
        "success [95% CI]",
        "collision",
        "timeout",
        "score per route",
    ][: 7 if per_route else 6]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for name in methods:
        rs = [
            r
            for r in records
            if r["method"] == name and not math.isnan(r.get("barn_score", math.nan))
        ]
        n = len(rs)
        if n == 0:
            lines.append("| " + " | ".join([name, "0", *["—"] * (len(head) - 2)]) + " |")
            continue
        rate = {o: sum(r["outcome"] == o for r in rs) for o in OUTCOMES}
        per_route = []
        for route in sorted({int(r["route"]) for r in rs}):
            scores = [r["barn_score"] for r in rs if int(r["route"]) == route]
            per_route.append(f"{route}: {float(np.mean(scores)):.3f}")
        row = [
            name,
            str(n),
            fmt(*mean_ci([r["barn_score"] for r in rs]), digits=3),
            "{:.2f} [{:.2f}, {:.2f}]".format(*rate_ci(rate["success"], n)),
            f"{rate['collision'] / n:.2f}",
            f"{rate['timeout'] / n:.2f}",
            ", ".join(per_route),
        ][: len(head)]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def per_map_table(records: list[dict], methods: Sequence[str], w: float) -> str:
    """Markdown table, one row per map (records' ``map``, in order of appearance) and per method
    its mean total reward at ``w`` and success rate on that map's routes (``reward / success``),
    and its mean BARN score where the records have one (``reward / success / score``)."""
    maps = list(dict.fromkeys(r["map"] for r in records))
    barn = any(not math.isnan(r.get("barn_score", math.nan)) for r in records)
    lines = [
        "| map | " + " | ".join(methods) + " |",
        "|---|" + "|".join("---" for _ in methods) + "|",
    ]
    for m in maps:
        cells = []
        for name in methods:
            rs = [r for r in records if r["map"] == m and r["method"] == name]
            if not rs:
                cells.append("—")
                continue
            reward = float(np.mean([r[f"reward_w{w:g}"] for r in rs]))
            cell = f"{reward:.0f} / {sum(r['outcome'] == 'success' for r in rs) / len(rs):.2f}"
            if barn:
                cell += f" / {float(np.nanmean([r.get('barn_score', math.nan) for r in rs])):.3f}"
            cells.append(cell)
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
