"""The report's rows as numbers (what report.json holds): each pogo group's statistics over
its seeds, the efficiency gain, the optimizer's results replayed, the leg runs, and the traces
figure's columns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.analysis.optima import Optimum, best_optimum, optimum_label
from hydraulic_hop.analysis.replay import (
    REPLAY_RTOL,
    agent_traces,
    pogo_task_config,
    replay_command,
)
from hydraulic_hop.analysis.runs import (
    POGO_METRICS,
    ReportError,
    Run,
    config_differences,
    first_line,
    reward_sort,
)
from hydraulic_hop.analysis.stats import efficiency_gain, t_interval

# Paper B's gain in apex per power of its efficiency reward over its height reward, the number
# our gain is set beside.
PAPER_B_GAIN = {"pogo_single": 0.154, "pogo_stutter": 0.236}
# The bar for a learned jump: this share of the optimal return (and apex), per seed.
TARGET_PCT_OF_OPTIMUM = 95.0


def pogo_group(task: str, reward: str, runs: Sequence[Run],
               optima: Mapping[tuple[str, str], Sequence[Optimum]],
               names: Mapping[Path, str]) -> dict[str, Any]:
    """The table row: each measure's mean and interval over the seeds and, given optimizer
    results, return as % of the best return of this task and reward's results, apex as % of
    the best apex of the task's results of either reward (the apex does not depend on the
    reward; a return-optimal command need not jump highest)."""
    group: dict[str, Any] = {"task": task, "reward": reward, "n": len(runs),
                             "seeds": [r.seed for r in runs],
                             "runs": [names[r.path] for r in runs], "metrics": {},
                             "results": sorted({r.result for r in runs}),
                             "config_differences": config_differences(runs)}
    for key, column, _, factor in POGO_METRICS:
        values = [factor * r.final(column) for r in runs]
        group["metrics"][key] = t_interval(values).as_dict(values)
    same_task = [o for (t, _), opts in optima.items() if t == task for o in opts]
    for key, column, pool in (("return", "eval_return", optima.get((task, reward), [])),
                              ("apex", "eval_apex", same_task)):
        if not pool:
            continue
        best = best_optimum(pool, key).data[key]
        group[f"optimum_{key}"] = {"value": best, "file": str(best_optimum(pool, key).path)}
        values = [100 * r.final(column) / best if best else math.nan for r in runs]
        group["metrics"][f"{key}_pct_of_optimum"] = t_interval(values).as_dict(values)
        group[f"{key}_seeds_at_target"] = sum(v >= TARGET_PCT_OF_OPTIMUM for v in values)
    return group


def learner_row(task: str, reward: str, method: str, runs: Sequence[Run],
                optima: Mapping[tuple[str, str], Sequence[Optimum]],
                names: Mapping[Path, str]) -> dict[str, Any]:
    """A learner's row of a cell, beside the other learners': pogo_group's, and with a return
    optimum the seeds at the target share at the last evaluation too, and each
    seed's wall time to its first evaluation at the target share (None: never)."""
    row = {**pogo_group(task, reward, runs, optima, names), "method": method}
    pool = optima.get((task, reward), [])
    if not pool:
        return row
    best = best_optimum(pool, "return").data["return"]
    target = TARGET_PCT_OF_OPTIMUM / 100 * best
    row["last_seeds_at_target"] = sum(
        float(r.metrics["eval_return"][-1]) >= target for r in runs)
    times = []
    for r in runs:
        reached = np.flatnonzero(r.metrics["eval_return"] >= target)
        wall = r.metrics.get("wall_time_s")
        times.append(None if not reached.size or wall is None else float(wall[reached[0]]))
    row["wall_time_to_target_s"] = times
    return row


def guided_row(task: str, reward: str, guide: str, runs: Sequence[Run],
               optima: Mapping[tuple[str, str], Sequence[Optimum]],
               names: Mapping[Path, str]) -> dict[str, Any]:
    """A guided cell's row (config/guide.py), with a learner's columns, and the seeds whose
    delivered evaluation is the untrained policy's: a residual's is the command itself."""
    row = learner_row(task, reward, runs[0].method, runs, optima, names)
    row["guide"] = guide
    row["untrained_delivered"] = sum(r.final("frames") == 0 for r in runs)
    return row


def optimum_entry(opt: Optimum, runs: Sequence[Run]) -> tuple[dict[str, Any], dict | None]:
    """The optimizer's figures, and the command replayed on the runs' task config (a check that
    the two agree, and the traces for the figure)."""
    from hydraulic_hop.config import ConfigError

    task, reward = opt.key
    d = opt.data
    entry = {"task": task, "reward_kind": reward, "file": str(opt.path),
             "objective": d.get("objective"), "parameterization": d.get("parameterization"),
             "return": d["return"], "apex": d["apex"], "sum_p": d["sum_p"],
             "apex_per_power": d.get("apex_per_power"), "steps": d.get("steps"),
             "pareto_points": len(d.get("pareto") or [])}
    try:
        task_cfg, source = pogo_task_config(task, reward, runs)
        arrays, metrics = replay_command(task_cfg, d["command"])
    except (ConfigError, ReportError, ValueError, RuntimeError) as err:
        entry["replay"] = {"error": first_line(err)}
        return entry, None
    agrees = all(math.isclose(metrics[k], d[k], rel_tol=REPLAY_RTOL, abs_tol=1e-9)
                 for k in ("return", "apex"))
    entry["replay"] = {"config": source, "return": metrics["return"], "apex": metrics["apex"],
                       "sum_p": metrics["cumulative_power"], "steps": metrics["steps"],
                       "agrees": agrees}
    return entry, arrays


def gain_rows(groups: Mapping[tuple[str, str], Sequence[Run]]) -> list[dict[str, Any]]:
    """The efficiency gain (apex per power, mm/W) for each task with runs of both rewards."""
    rows = []
    for task in sorted({t for t, _ in groups}):
        eff, hei = groups.get((task, "efficiency"), []), groups.get((task, "height"), [])
        if eff and hei:
            a = [1e3 * r.final("eval_apex_per_power") for r in eff]
            b = [1e3 * r.final("eval_apex_per_power") for r in hei]
            rows.append({"task": task, **efficiency_gain(a, b),
                         "efficiency_mean": float(np.mean(a)), "height_mean": float(np.mean(b)),
                         "paper_b": PAPER_B_GAIN.get(task)})
    return rows


def leg_row(run: Run, name: str) -> dict[str, Any]:
    """A leg run's last evaluation and how many evaluations succeeded."""
    success = run.metrics.get("eval_success", np.array([]))
    return {"run": name, "task": run.task, "seed": run.seed, "frames": run.final("frames"),
            "return": run.final("eval_return"), "apex": run.final("eval_apex"),
            "landing_x": run.final("eval_landing_x"), "success": run.final("eval_success"),
            "successes": int(np.count_nonzero(success == 1)), "evaluations": int(success.size),
            "ok": run.ok}


def trace_columns(task: str, groups: Mapping[tuple[str, str], Sequence[Run]],
                  optima: Mapping[tuple[str, str], Sequence[Optimum]],
                  optimum_traces: Mapping[tuple[str, str], tuple[Optimum, dict | None]],
                  names: Mapping[Path, str]) -> list[dict[str, Any]]:
    """One traces-figure column per reward of ``task``: the best agent (highest final return)
    and the optimal command, each with where its traces came from."""
    columns = []
    for reward in reward_sort({w for t, w in groups if t == task}
                              | {w for t, w in optima if t == task}):
        key = (task, reward)
        opt, arrays = optimum_traces.get(key, (None, None))
        col = {"reward": reward, "agent": None, "agent_label": "", "agent_source": "no runs",
               "optimum": arrays,
               "optimum_label": (f"optimal command ({optimum_label(opt)}, return "
                                 f"{opt.data['return']:.3g})" if opt else ""),
               "optimum_source": ("no optimum given" if opt is None
                                  else f"`{opt.path}` replayed" if arrays is not None
                                  else f"`{opt.path}`: replay failed")}
        if groups.get(key):
            best = max(groups[key], key=lambda r: r.final("eval_return"))
            col["agent"], source = agent_traces(best)
            col["agent_source"] = f"`{names[best.path]}` ({source})"
            col["agent_label"] = (f"best agent: seed {best.seed}, return "
                                  f"{best.final('eval_return'):.3g}")
        columns.append(col)
    return columns
