"""report.md: the report dict's tables and notes as markdown, one builder per section."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.analysis import (
    courses,
    design_report,
    goal_report,
    leg_report,
    robustness_table,
    sizing,
)
from hydraulic_hop.analysis.replay import REPLAY_RTOL, REPLAY_SEED
from hydraulic_hop.analysis.rows import TARGET_PCT_OF_OPTIMUM
from hydraulic_hop.analysis.runs import POGO_METRICS


def _fmt(value: float, digits: int) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _fmt_interval(iv: Mapping[str, Any], digits: int) -> str:
    if iv["n"] == 0:
        return "n/a"
    if iv["n"] < 2:
        return f"{_fmt(iv['mean'], digits)} (n = 1)"
    return f"{_fmt(iv['mean'], digits)} [{_fmt(iv['low'], digits)}, {_fmt(iv['high'], digits)}]"


def _digits(values: Sequence[float]) -> int:
    """Enough decimals for three significant digits of the largest magnitude."""
    finite = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    if not finite:
        return 2
    return int(min(4, max(0, 2 - math.floor(math.log10(max(finite))))))


def _pct(value: float | None) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{100 * value:+.1f}%"


def report_markdown(report: Mapping[str, Any], roots: Sequence[Path]) -> str:
    """report.md from the report dict: its sections in order."""
    lines = (_header(report, roots) + _pogo_section(report) + _gain_section(report)
             + _optima_section(report) + design_report.design_markdown(report["designs"])
             + design_report.learned_markdown(report.get("learned_designs", []))
             + _figures_section(report) + _failed_section(report)
             + leg_report.paper_a_markdown(report["paper_a"])
             + leg_report.course_markdown(report["course"])
             + courses.report_markdown(report.get("course_sets", []))
             + goal_report.goal_markdown(report["leg_goal"], leg_report._cm)
             + sizing.report_markdown(report.get("sizing", []))
             + robustness_table.report_markdown(report.get("robustness"))
             + _leg_runs_section(report))
    return "\n".join(lines)


def _header(report: Mapping[str, Any], roots: Sequence[Path]) -> list[str]:
    c = report["counts"]
    return ["# Sweep report", "",
            "Sweeps: " + ", ".join(f"`{r}`" for r in roots) + ".",
            f"Runs found: {c['runs']} ({c['pogo']} pogo, {c['leg']} leg, {c['other']} "
            f"unreadable); left out as failed or unfinished: {c['failed']}.", ""]


def _pogo_section(report: Mapping[str, Any]) -> list[str]:
    """The pogo table, the optima it is set against, how to read it, and each seed's values."""
    lines = ["## Pogo: final deterministic evaluation", ""]
    scored = sorted({r for g in report["pogo"] for r in g.get("results", [])})
    if report["result"] is not None:
        lines += [f"Every run scored at its {report['result']} evaluation (`result="
                  f"{report['result']}`), whatever its own `algo.eval.result`.", ""]
    elif scored:
        lines += ["Each run scored at its own result evaluation (`algo.eval.result`: "
                  + " and ".join(scored) + ").", ""]
    groups = report["pogo"]
    if groups:
        has_opt = any("optimum_apex" in g for g in groups)
        lines += _pogo_table(groups, has_opt)
        if has_opt:
            lines += _optima_used(groups)
        lines += _pogo_notes(groups, report["confidence"]) + _pogo_per_seed(groups)
    else:
        lines.append("No finished pogo runs.")
    guided = report.get("pogo_guided") or []
    if guided:
        lines += ["", "### Guided runs (the optimizer's command as a prior)", "",
                  "Not comparable with the unguided rows above: these policies start from the "
                  "command the optimum is measured by ("
                  + ", ".join(sorted({g["guide"] for g in guided})) + ").", ""]
        lines += _pogo_table(guided, any("optimum_apex" in g for g in guided), label="guide",
                             extra=GUIDED_COLUMNS)
    methods = report.get("pogo_methods") or []
    if methods:
        lines += ["", "### Learners side by side", "",
                  "Each learner's runs in a row of their own (`algo.name`; td3: the table "
                  "above), unguided; with a return optimum, the seeds at "
                  f">= {TARGET_PCT_OF_OPTIMUM:.0f}% of it at the last evaluation and each "
                  "seed's wall time to its first evaluation there.", ""]
        lines += _pogo_table(methods, any("optimum_apex" in g for g in methods),
                             label="method", extra=LEARNER_COLUMNS)
    lines.append("")
    return lines


def _wall_times(times: Sequence[float | None] | None) -> str:
    if times is None:
        return "-"
    reached = sorted(t for t in times if t is not None)
    if not reached:
        return f"none of {len(times)}"
    return f"{len(reached)} of {len(times)}, median {float(np.median(reached)):.0f}"


# The learners' table's own columns: (header, cell of a learner_row)
LEARNER_COLUMNS = (
    (f"seeds at >= {TARGET_PCT_OF_OPTIMUM:.0f}% at the last evaluation",
     lambda g: f"{g['last_seeds_at_target']} of {g['n']}" if "last_seeds_at_target" in g
     else "-"),
    (f"wall time to {TARGET_PCT_OF_OPTIMUM:.0f}% [s]",
     lambda g: _wall_times(g.get("wall_time_to_target_s"))),
)


# The guided table's: a learner's, and how many delivered the untrained policy (frame 0)
GUIDED_COLUMNS = LEARNER_COLUMNS + (
    ("delivered the untrained policy (a residual's: the command)",
     lambda g: f"{g['untrained_delivered']} of {g['n']}"),
)


def _pogo_table(groups: Sequence[Mapping[str, Any]], has_opt: bool,
                label: str | None = None, extra: Sequence[tuple[str, Any]] = ()) -> list[str]:
    """One row per task x reward (and ``label``, a key of each group, in a first column):
    each measure's mean [interval], and with optima the % of them and the seeds at the target
    share; then the ``extra`` columns, (header, cell of a group) each."""
    head = ([label] if label else []) + ["task", "reward", "n"] + [
        h for _, _, h, _ in POGO_METRICS]
    if has_opt:
        head += ["return [% of optimum]", "apex [% of optimum]",
                 f"seeds at >= {TARGET_PCT_OF_OPTIMUM:.0f}% (return, apex)"]
    head += [h for h, _ in extra]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in groups:
        cells = ([str(g[label])] if label else []) + [g["task"], g["reward"], str(g["n"])]
        for key, _, _, _ in POGO_METRICS:
            iv = g["metrics"][key]
            cells.append(_fmt_interval(iv, _digits(iv["values"])))
        if has_opt:
            for key in ("return_pct_of_optimum", "apex_pct_of_optimum"):
                iv = g["metrics"].get(key)
                cells.append(_fmt_interval(iv, 1) if iv else "no optimum given")
            cells.append(" / ".join(f"{g[k]} of {g['n']}" if k in g else "-"
                                    for k in ("return_seeds_at_target",
                                              "apex_seeds_at_target")))
        cells += [cell(g) for _, cell in extra]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _optima_used(groups: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = ["", "Optima used (% of optimum):"]
    for g in groups:
        ret = g.get("optimum_return")
        parts = [f"return {_fmt(ret['value'], 3)} (`{ret['file']}`)" if ret
                 else "no return optimum for this reward"]
        if "optimum_apex" in g:
            parts.append(f"apex {_fmt(1e3 * g['optimum_apex']['value'], 1)} mm "
                         f"(`{g['optimum_apex']['file']}`)")
        lines.append(f"- {g['task']} / {g['reward']}: " + "; ".join(parts))
    return lines


def _pogo_notes(groups: Sequence[Mapping[str, Any]], confidence: float) -> list[str]:
    """How the interval is made (with the t quantile of each group size), and the groups whose
    runs differ in more than the seed."""
    from scipy import stats

    t_values = ", ".join(
        f"t = {stats.t.ppf(0.5 + confidence / 2, n - 1):.2f} for n = {n}"
        for n in sorted({g["n"] for g in groups}) if n >= 2)
    lines = ["", f"Mean [{confidence:.0%} confidence interval] over seeds, the interval Student t "
             "with n - 1 degrees of freedom (mean +- t * s / sqrt(n), s the sample standard "
             f"deviation; {t_values or 'no group has two seeds'}). Each run's result "
             "evaluation (one deterministic episode; which one: above the table). sum p "
             "is the actuator power p_t = |m_a xa'' xa'| summed over the episode's steps "
             "(metrics.csv eval_cumulative_power, paper B's denominator)."]
    for g in groups:
        if g["config_differences"]:
            lines.append(f"\n**Note:** the {g['task']} / {g['reward']} runs differ in more "
                         f"than the seed: {', '.join(g['config_differences'][:8])}.")
    return lines


def _pogo_per_seed(groups: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = ["", "Per seed:", "",
             "| task | reward | seed | " + " | ".join(h for _, _, h, _ in POGO_METRICS)
             + " | run |", "|" + "---|" * (4 + len(POGO_METRICS))]
    for g in groups:
        for k, (seed, run) in enumerate(zip(g["seeds"], g["runs"])):
            cells = [g["task"], g["reward"], str(seed)]
            for key, _, _, _ in POGO_METRICS:
                values = g["metrics"][key]["values"]
                cells.append(_fmt(values[k], _digits(values)))
            lines.append("| " + " | ".join(cells) + f" | `{run}` |")
    return lines


def _gain_section(report: Mapping[str, Any]) -> list[str]:
    lines = ["## Efficiency gain: efficiency reward over height reward", ""]
    gains = report["efficiency_gain"]
    if not gains:
        return lines + ["Needs finished runs of both rewards on a task.", ""]
    lines += ["| task | n (efficiency / height) | apex / sum p, height [mm/W] | "
              f"apex / sum p, efficiency [mm/W] | gain | {report['confidence']:.0%} CI "
              "(bootstrap) | Welch p | paper B |", "|---|---|---|---|---|---|---|---|"]
    for e in gains:
        paper = e["paper_b"]
        lines.append(
            f"| {e['task']} | {e['n_efficiency']} / {e['n_height']} | "
            f"{_fmt(e['height_mean'], 2)} | {_fmt(e['efficiency_mean'], 2)} | "
            f"{_pct(e['gain'])} | [{_pct(e['low'])}, {_pct(e['high'])}] | "
            f"{_fmt(e['p_value'], 3)} | {_pct(paper) if paper is not None else 'n/a'} |")
    b = report["bootstrap"]
    # A group of n seeds has C(2n - 1, n) distinct resamples (multisets): few for small n.
    sizes = sorted({n for e in gains for n in (e["n_efficiency"], e["n_height"])})
    distinct = ", ".join(f"{math.comb(2 * n - 1, n)} for n = {n}" for n in sizes)
    lines += ["", "gain = mean(apex / sum p, efficiency) / mean(apex / sum p, height) - 1. "
              f"CI: percentile bootstrap, each reward's seeds resampled with replacement on "
              f"their own, {b['resamples']} resamples, RNG seed {b['seed']} (so the report "
              "is reproducible; a group of n seeds has only C(2n - 1, n) distinct resamples, "
              f"{distinct}, so with few seeds the interval is coarse). p: Welch's two-sided "
              "t-test of the two means "
              "(scipy.stats.ttest_ind, equal_var=False). Paper B: its efficiency agents' "
              "apex per power over its height agents'.", ""]
    return lines


def _optima_section(report: Mapping[str, Any]) -> list[str]:
    """The optimizer's results and their replay here (empty without optimum=)."""
    if not report["optima"]:
        return []
    lines = ["## Optimal open-loop command (hydraulic_hop.tools.optimize)", "",
             "| task | reward | objective | return | apex [mm] | sum p [W] | "
             "apex / sum p [mm/W] | replayed here: return, apex [mm] | file |",
             "|---|---|---|---|---|---|---|---|---|"]
    for o in report["optima"]:
        r = o["replay"]
        if "error" in r:
            replay = f"failed: {r['error']}"
        else:
            replay = (f"{_fmt(r['return'], 3)}, {_fmt(1e3 * r['apex'], 1)}"
                      + ("" if r["agrees"] else " **differs from the file**"))
        app = o.get("apex_per_power")
        lines.append(f"| {o['task']} | {o['reward_kind']} | {o['objective'] or ''} | "
                     f"{_fmt(o['return'], 3)} | {_fmt(1e3 * o['apex'], 1)} | "
                     f"{_fmt(o['sum_p'], 1)} | "
                     f"{_fmt(1e3 * app, 2) if isinstance(app, (int, float)) else 'n/a'} | "
                     f"{replay} | `{o['file']}` |")
    lines += ["", "Return [% of optimum]: of the highest return among these results for "
              "the task and reward. Apex [% of optimum]: of the highest apex among the "
              "task's results of either reward (the apex does not depend on the reward, and "
              "a return-optimal command need not jump highest; an objective=apex result "
              "gives the true optimum). The replay steps the "
              "command through the runs' own task config (make_env, seed "
              f"{REPLAY_SEED}); a difference over {REPLAY_RTOL:.0%} means the runs' config "
              "is not the optimizer's.", ""]
    return lines


def _figures_section(report: Mapping[str, Any]) -> list[str]:
    """Each figure with its caption, then where each traces column came from."""
    lines = ["## Figures", ""]
    for name, caption in report["figures"].items():
        lines += [f"**{caption}**", "", f"![{caption}]({name})", ""]
    for t in report["traces"]:
        for col in t["columns"]:
            lines.append(f"- {t['task']} / {col['reward']}: agent traces from "
                         f"{col['agent_source']}; optimal command: {col['optimum_source']}")
    if report["traces"]:
        lines.append("")
    return lines


def _failed_section(report: Mapping[str, Any]) -> list[str]:
    lines = ["## Failed or unfinished runs (left out of the tables)", ""]
    if report["failed"]:
        lines += ["| run | task | reward | seed | reason |", "|---|---|---|---|---|"]
        for f in report["failed"]:
            lines.append(f"| `{f['run']}` | {f['task']} | {f['reward'] or ''} | "
                         f"{'' if f['seed'] is None else f['seed']} | "
                         f"{'; '.join(f['reasons'])} |")
    else:
        lines.append("None.")
    lines.append("")
    return lines


def _leg_runs_section(report: Mapping[str, Any]) -> list[str]:
    """A row per leg run (empty without leg runs); a leg_goal run's success is its grid's."""
    if not report["leg"]:
        return []
    lines = ["## Leg runs", "", "Each run's final deterministic evaluation (metrics.csv).", "",
             "| run | task | seed | frames | return | apex [m] | landing x [m] | success | "
             "successes (all evaluations) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in report["leg"]:
        failed = "" if r["ok"] else " (failed: see above)"
        seed = "" if r["seed"] is None else r["seed"]
        success = "yes" if r["success"] == 1 else "no"
        successes = f"{r['successes']} / {r['evaluations']}"
        if r["task"] == goal_report.GOAL_TASK:  # a mean over the grid's episodes
            success = f"{_fmt(100 * r['success'], 0)}% of the grid"
            successes += " hit the whole grid"
        lines.append(f"| `{r['run']}`{failed} | {r['task']} | {seed}"
                     f" | {_fmt(r['frames'], 0)} | {_fmt(r['return'], 3)} | "
                     f"{_fmt(r['apex'], 3)} | {_fmt(r['landing_x'], 3)} | {success} | "
                     f"{successes} |")
    lines.append("")
    return lines
