"""Sweep report: the tables and figures of one or more training sweeps.

    python -m hydraulic_hop.report SWEEP_DIR [SWEEP_DIR ...] [optimum=DIR_OR_JSON ...] [out=DIR]
        [design=DIR_OR_JSON ...] [sizing=DIR_OR_JSON ...] [courses=DIR_OR_JSON ...]
        [robustness=DIR_OR_JSON ...] [result=last|best]

Reads the runs of one or more training sweeps (Hydra multirun dirs, single run dirs, or any dir
above them: every dir below that holds ``.hydra/config.yaml`` is a run) and writes into ``out``
(default: the first SWEEP_DIR)

  report.md             the tables below, the figures, the runs left out and why
  report.json           the same numbers (and each seed's values), NaN written as null
  learning_curves.png   evaluation return against frames, mean and CI band over seeds, one panel
                        per task x reward
  pareto.png            (with optimum=) every agent's final evaluation on the optimizer's apex
                        vs sum-p front
  traces_<task>.png     the best agent's height, actuator position and power beside the optimal
                        command's, one column per reward
  leg_curves.png        (leg runs) evaluation return against training episodes per target,
                        successes marked, paper A's 250-episode mark
  leg_foot_paths.png    (leg runs) each seed's final foot path (x-z, from its <task>.rrd)
                        against the target and the obstacles, one panel per target
  leg_goal_grid.png     (leg_goal runs) the one policy's miss at every target of its grid
  design_front_<task>.png
                        (with design=) the co-design sweep's apex-energy front over designs,
                        each design's optimum and the agents of its task on it; report.md's
                        design table scores each agent against its own design's optimum and
                        the best design's (analysis/design_report.py)
  (with sizing=)        report.md's leg sizing table: per target the smallest supply pressure
                        at which its runs still hit it, and the oil per jump there
                        (python -m hydraulic_hop.sizing; analysis/sizing.py)
  (with courses=)       report.md's table of leg_obstacles policies on courses they never
                        trained on (python -m hydraulic_hop.courses; analysis/courses.py)
  (with robustness=)    report.md's robustness table: per robustness run (a task or target) and
                        controller the successes on the nominal model, on every perturbed model
                        and one step late, then each controller pooled over the runs
                        (python -m hydraulic_hop.robustness; analysis/robustness_table.py)

Pogo table, per task x reward, over the seeds' result evaluations (one deterministic episode
each: the last row of each metrics.csv, or with ``algo.eval.result=best`` the best; see below):
return, apex, sum p (``eval_cumulative_power``, paper B's denominator) and apex per power as mean
and Student-t confidence interval, and, given the optimizer's JSON for that task and reward
(``hydraulic_hop.tools.optimize``), return and apex as % of the optimal command's.

Efficiency gain, per task: mean apex-per-power of the efficiency-rewarded agents over the
height-rewarded ones, minus 1, with a bootstrap interval over seeds (fixed RNG seed: the same
runs give the same report) and Welch's t-test p-value, beside paper B's figure.

A run is left out of the statistics, and listed with the reason, when it has no (or an empty)
metrics.csv, stopped short of its config's ``algo.collector.total_frames``, has a NaN evaluation
return, lacks a needed column, or its job log (``*.log`` in the run dir) shows an error; scripted
runs (``algo=scripted``, nothing trained) are listed the same way. Runs pooled as seeds of one
task x reward that differ in other config values are flagged under the table. Leg runs get
paper A's table per task x target x reward (analysis/leg_report.py: successes, misses, first
success, oil, energy and peak pressure per jump), ``leg_curves.png`` (return against episodes)
and a row per run (final return, apex, landing, success). leg_goal runs (one policy for every
target) get their own section (analysis/goal_report.py): grid targets hit per seed, and the misses
at paper A's targets beside the per-target policies'.

Each run is scored at its result evaluation (``algo.eval.result``: its last, or its best).
``result=last|best`` scores every run at that one instead: training does not depend on
``algo.eval.result`` (it only picks the evaluation a run delivers, and every run saves both
policies), so the same sweep gives both tables. Figures drawn from a run's recording, which holds
its own result's episode, then replay the matching checkpoint (pogo traces) or leave the run out
(leg foot paths).

A missing dir, a dir without runs, a malformed optimizer JSON or a bad argument stops with a
one-line message naming it and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.analysis import courses as courses_report
from hydraulic_hop.analysis import design_report, goal_report, leg_report, robustness_table
from hydraulic_hop.analysis import sizing as sizing_report
from hydraulic_hop.analysis.markdown import report_markdown
from hydraulic_hop.analysis.optima import Optimum, best_optimum, load_optima
from hydraulic_hop.analysis.pogo_figures import (
    learning_curves_figure,
    method_curves_figure,
    pareto_figure,
    traces_figure,
)
from hydraulic_hop.analysis.rows import (
    gain_rows,
    guided_row,
    learner_row,
    leg_row,
    optimum_entry,
    pogo_group,
    trace_columns,
)
from hydraulic_hop.analysis.runs import ReportError, Run, find_runs, load_run, reward_rank
from hydraulic_hop.analysis.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE, t_interval
from hydraulic_hop.config import RESULTS
from hydraulic_hop.validation import OneLineArgumentParser, UserError, unknown_name

USAGE = ("python -m hydraulic_hop.report SWEEP_DIR [SWEEP_DIR ...] [optimum=DIR_OR_JSON ...] "
         "[design=DIR_OR_JSON ...] [sizing=DIR_OR_JSON ...] [courses=DIR_OR_JSON ...] "
         "[robustness=DIR_OR_JSON ...] [out=DIR] [result=last|best]")
# The key=value items of the command line (each a keyword of write_report) and their --help.
CLI_KEYS = {
    "optimum": ("optimum=DIR_OR_JSON", "the optimizer's results: optimize.json files, or dirs "
                "searched for them (tools.optimize's run dirs); may be repeated"),
    "design": ("design=DIR_OR_JSON", "co-design sweeps: design_sweep.json files, or dirs "
               "searched for them (python -m hydraulic_hop.optimize design.<parameter>=...); "
               "may be repeated"),
    "sizing": ("sizing=DIR_OR_JSON", "leg sizings: sizing.json files, or dirs searched for "
               "them (python -m hydraulic_hop.sizing); may be repeated"),
    "courses": ("courses=DIR_OR_JSON", "leg_obstacles policies on courses they never trained "
                "on: courses.json files, or dirs searched for them (python -m "
                "hydraulic_hop.courses); may be repeated"),
    "robustness": ("robustness=DIR_OR_JSON", "controllers on perturbed models: robustness.json "
                   "files, or dirs searched for them (python -m hydraulic_hop.robustness); may "
                   "be repeated"),
    "out": ("out=DIR", "where report.md, report.json and the figures go (default: the first "
            "SWEEP_DIR)"),
    "result": ("result=last|best", "score every run at that evaluation instead of its own "
               "algo.eval.result"),
}


def _json_safe(value: Any) -> Any:
    """A value report.json can hold: NaN and infinities as null, numpy scalars and paths as
    plain values."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, Path):
        return str(value)
    return value


def write_report(sweeps: Sequence[str | Path], optimum: Sequence[str | Path] = (),
                 out: str | Path | None = None, result: str | None = None,
                 design: Sequence[str | Path] = (),
                 sizing: Sequence[str | Path] = (),
                 courses: Sequence[str | Path] = (),
                 robustness: Sequence[str | Path] = ()) -> dict[str, Any]:
    """Read the sweeps, write report.md, report.json and the figures into ``out``; returns the
    report dict (``report["files"]``: what was written). ``result`` ("last" or "best") scores
    every run at that evaluation instead of its own ``algo.eval.result``."""
    if not sweeps:
        raise ReportError(f"no SWEEP_DIR given; usage: {USAGE}")
    if result is not None and result not in RESULTS:
        raise ReportError(f"result={result!r}: expected one of {list(RESULTS)}")
    roots, run_dirs = find_runs(sweeps)
    optima = load_optima(optimum)
    design_sweeps = design_report.load_design_sweeps(design)
    sizings = sizing_report.load_sizings(sizing)
    course_sets = courses_report.load_course_sets(courses)
    robustness_results = robustness_table.load_results(robustness)
    out_dir = Path(out) if out is not None else Path(sweeps[0])
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReportError(f"out={str(out_dir)!r}: cannot create it ({err.strerror})") from None

    runs = [load_run(d) for d in run_dirs]
    for run in runs:
        run.result_override = result
    runs.sort(key=lambda r: (r.system, r.task, reward_rank(r.reward), str(r.reward),
                             -1 if r.seed is None else r.seed, str(r.path)))
    names = {r.path: r.name(roots) for r in runs}
    groups: dict[tuple[str, str], list[Run]] = {}
    guided: dict[tuple[str, str, str], list[Run]] = {}  # their own table, never pooled
    learned: dict[tuple[str, str], list[Run]] = {}  # runs that learned their design: apart too
    methods: dict[tuple[str, str, str], list[Run]] = {}  # other learners than TD3: a row each
    for r in runs:
        if r.system == "pogo" and r.ok and design_report.learned(r):
            learned.setdefault((r.task, str(r.reward)), []).append(r)
        elif r.system == "pogo" and r.ok and r.guide is not None:
            guided.setdefault((r.task, str(r.reward), r.guide), []).append(r)
        elif r.system == "pogo" and r.ok and r.method != "td3":
            methods.setdefault((r.task, str(r.reward), r.method), []).append(r)
        elif r.system == "pogo" and r.ok:
            groups.setdefault((r.task, str(r.reward)), []).append(r)
    # the design section scores fixed and learned designs alike, each row apart
    with_learned = {k: groups.get(k, []) + learned.get(k, []) for k in {*groups, *learned}}

    report = _report_rows(roots, result, runs, groups, optima, names)
    report["pogo_guided"] = [guided_row(t, w, g, rs, optima, names)
                             for (t, w, g), rs in guided.items()]
    report["pogo_methods"] = [learner_row(t, w, m, rs, optima, names)
                              for (t, w), learners in _learner_cells(groups, methods).items()
                              for m, rs in sorted(learners.items())]
    report["designs"] = design_report.design_rows(design_sweeps, with_learned)
    report["learned_designs"] = design_report.learned_rows(learned, names)
    report["sizing"] = [{"file": str(file), "command_line": data.get("command_line", ""),
                         "config": data["config"], "targets": data["targets"]}
                        for file, data in sizings]
    report["course_sets"] = [{"file": str(file), "command_line": data.get("command_line", ""),
                              "config": data["config"], "count": len(data["courses"]),
                              "summary": data["summary"]}
                             for file, data in course_sets]
    report["robustness"] = robustness_table.robustness_rows(robustness_results)
    optimum_traces = _replay_optima(report, optima, groups)
    files = (_pogo_figures(report, runs, groups, optima, optimum_traces, names, out_dir)
             + _method_figures(report, groups, methods, optima, out_dir)
             + _design_figures(report, design_sweeps, with_learned, learned, out_dir)
             + _leg_figures(report, runs, out_dir)
             + _course_figures(report, course_sets, out_dir))
    md = out_dir / "report.md"
    md.write_text(report_markdown(report, roots))
    js = out_dir / "report.json"
    report["files"] = [str(p) for p in (md, js, *files)]
    js.write_text(json.dumps(_json_safe(report), indent=2))
    return report


def _report_rows(roots: Sequence[Path], result: str | None, runs: Sequence[Run],
                 groups: Mapping[tuple[str, str], Sequence[Run]],
                 optima: Mapping[tuple[str, str], Sequence[Optimum]],
                 names: Mapping[Path, str]) -> dict[str, Any]:
    """The report dict's numbers: counts, the pogo groups, the efficiency gain, the failed runs
    and the leg tables (``optima``, ``figures`` and ``traces`` are filled in after)."""
    leg = [r for r in runs if r.system == "leg"]
    report: dict[str, Any] = {
        "sweeps": [str(r) for r in roots], "result": result, "confidence": CONFIDENCE,
        "interval": "Student t over seeds (n - 1 degrees of freedom)",
        "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED,
                      "method": "percentile, groups resampled independently"},
        "counts": {"runs": len(runs), "pogo": sum(r.system == "pogo" for r in runs),
                   "leg": len(leg), "other": sum(r.system not in ("pogo", "leg") for r in runs),
                   "failed": sum(not r.ok for r in runs)},
        "pogo": [pogo_group(t, w, rs, optima, names) for (t, w), rs in groups.items()],
        "efficiency_gain": gain_rows(groups), "optima": [], "figures": {}, "traces": [],
        "failed": [{"run": names[r.path], "path": str(r.path), "task": r.task,
                    "reward": r.reward, "seed": r.seed, "reasons": r.problems}
                   for r in runs if not r.ok],
        "leg": [leg_row(r, names[r.path]) for r in leg if r.metrics is not None],
        "paper_a": leg_report.paper_a_rows(leg, t_interval),
    }
    report["leg_goal"] = goal_report.goal_rows(leg, t_interval, report["paper_a"])
    report["course"] = leg_report.course_rows(leg)
    return report


def _replay_optima(report: dict[str, Any], optima: Mapping[tuple[str, str], Sequence[Optimum]],
                   groups: Mapping[tuple[str, str], Sequence[Run]]
                   ) -> dict[tuple[str, str], tuple[Optimum, dict[str, np.ndarray] | None]]:
    """Each optimizer result replayed into ``report["optima"]``; returns, per task and reward,
    the result of the best return with its traces (the one the traces figure shows)."""
    optimum_traces: dict[tuple[str, str], tuple[Optimum, dict[str, np.ndarray] | None]] = {}
    for key in sorted(optima, key=lambda k: (k[0], reward_rank(k[1]), k[1])):
        best = best_optimum(optima[key], "return")
        for opt in optima[key]:
            entry, arrays = optimum_entry(opt, groups.get(key, []))
            report["optima"].append(entry)
            if opt is best:
                optimum_traces[key] = (opt, arrays)
    return optimum_traces


def _pogo_figures(report: dict[str, Any], runs: Sequence[Run],
                  groups: Mapping[tuple[str, str], Sequence[Run]],
                  optima: Mapping[tuple[str, str], Sequence[Optimum]],
                  optimum_traces: Mapping[tuple[str, str], tuple[Optimum, dict | None]],
                  names: Mapping[Path, str], out_dir: Path) -> list[Path]:
    """Learning curves, the Pareto figure and the traces per task, each with its caption in
    ``report["figures"]``; the traces' sources in ``report["traces"]``."""
    files = []
    if groups:
        files.append(learning_curves_figure(groups, optima, out_dir / "learning_curves.png"))
        report["figures"]["learning_curves.png"] = (
            f"Evaluation return vs frames: seeds, mean, {CONFIDENCE:.0%} Student-t band")
    if optima:
        pogo = [r for r in runs if r.system == "pogo" and r.ok]
        files.append(pareto_figure(pogo, optima, out_dir / "pareto.png"))
        report["figures"]["pareto.png"] = ("Agents' result evaluations on the optimal apex vs "
                                           "sum p front")
    for task in sorted({t for t, _ in groups} | {t for t, _ in optima}):
        columns = trace_columns(task, groups, optima, optimum_traces, names)
        if any(c["agent"] is not None or c["optimum"] is not None for c in columns):
            name = f"traces_{task}.png"
            files.append(traces_figure(task, columns, out_dir / name))
            has_opt = any(c["optimum"] is not None for c in columns)
            report["figures"][name] = (f"{task}: the best agent's result evaluation (highest "
                                       "return)" + (" and the optimal command" if has_opt
                                                    else ""))
        report["traces"].append({"task": task, "columns": [
            {k: c[k] for k in ("reward", "agent_source", "optimum_source")} for c in columns]})
    return files


def _learner_cells(groups: Mapping[tuple[str, str], Sequence[Run]],
                   methods: Mapping[tuple[str, str, str], Sequence[Run]]
                   ) -> dict[tuple[str, str], dict[str, Sequence[Run]]]:
    """With runs of a learner other than TD3: each cell's runs by learner, TD3's included;
    without any, nothing (TD3's rows are the main table)."""
    if not methods:
        return {}
    cells: dict[tuple[str, str], dict[str, Sequence[Run]]] = {}
    for (task, reward), runs in groups.items():
        cells.setdefault((task, reward), {})["td3"] = runs
    for (task, reward, method), runs in methods.items():
        cells.setdefault((task, reward), {})[method] = runs
    return dict(sorted(cells.items(), key=lambda kv: (kv[0][0], reward_rank(kv[0][1]))))


def _method_figures(report: dict[str, Any], groups: Mapping[tuple[str, str], Sequence[Run]],
                    methods: Mapping[tuple[str, str, str], Sequence[Run]],
                    optima: Mapping[tuple[str, str], Sequence[Optimum]],
                    out_dir: Path) -> list[Path]:
    """With runs of a learner other than TD3: every learner's mean learning curve per cell."""
    if not methods:
        return []
    cells = _learner_cells(groups, methods)
    name = "learning_curves_methods.png"
    report["figures"][name] = (f"Evaluation return vs frames per learner: mean, "
                               f"{CONFIDENCE:.0%} Student-t band")
    return [method_curves_figure(cells, optima, out_dir / name)]


def _design_figures(report: dict[str, Any], sweeps: Sequence[tuple[Path, dict[str, Any]]],
                    groups: Mapping[tuple[str, str], Sequence[Run]],
                    learned: Mapping[tuple[str, str], Sequence[Run]],
                    out_dir: Path) -> list[Path]:
    """Per design sweep, its front with the agents of its task on it; the learned designs'
    distributions over training."""
    files = []
    if learned:
        files.append(design_report.learned_designs_figure(learned,
                                                          out_dir / "learned_designs.png"))
        report["figures"]["learned_designs.png"] = (
            "Learned designs: each run's design distribution (mean +- std) over training")
    tasks = [sweep["task"] for _, sweep in sweeps]
    for k, (_, sweep) in enumerate(sweeps):
        shared = tasks.count(sweep["task"]) > 1  # several sweeps of one task: numbered
        name = f"design_front_{sweep['task']}" + (f"_{k}" if shared else "") + ".png"
        runs = [r for (task, _), rs in groups.items() if task == sweep["task"] for r in rs]
        files.append(design_report.design_front_figure(sweep, runs, out_dir / name))
        report["figures"][name] = (f"{sweep['task']}: the agents' result evaluations on the "
                                   "apex-energy front over designs, each design's optimum")
    return files


def _course_figures(report: dict[str, Any], course_sets: Sequence[tuple[Path, dict[str, Any]]],
                    out_dir: Path) -> list[Path]:
    """Each course set's foot paths over its first courses (those the courses command drew), with
    its caption in ``report["figures"]``; a set saved without paths draws none."""
    files = []
    for k, (file, data) in enumerate(course_sets, start=1):
        name = f"course_paths_{k}.png"
        figure = courses_report.paths_figure(data, out_dir / name)
        if figure is not None:
            files.append(figure)
            report["figures"][name] = (
                f"Leg: each run's foot path over the first {courses_report.paths_count(data)} "
                f"courses of `{file}` (the courses table's set), end line dashed")
    return files


def _leg_figures(report: dict[str, Any], runs: Sequence[Run], out_dir: Path) -> list[Path]:
    """The leg curves and foot paths (with paper A's table) and the leg_goal grid, each with its
    caption in ``report["figures"]``."""
    leg = [r for r in runs if r.system == "leg"]
    files = []
    if report["paper_a"]:
        files.append(leg_report.leg_curves_figure(leg, out_dir / "leg_curves.png"))
        report["figures"]["leg_curves.png"] = (
            "Leg: evaluation return vs training episodes per target, successes marked, "
            f"paper A's {leg_report.PAPER_A_EPISODES}-episode mark")
        files.append(leg_report.foot_paths_figure(leg, out_dir / "leg_foot_paths.png"))
        report["figures"]["leg_foot_paths.png"] = (
            "Leg: each seed's final foot path (x-z) against its target and the obstacles")
    if report["leg_goal"]:
        files.append(goal_report.goal_grid_figure(leg, out_dir / "leg_goal_grid.png"))
        report["figures"]["leg_goal_grid.png"] = (
            "leg_goal: one policy's larger miss at every target of the grid, seeds hitting it")
    return files


# ----------------------------------------------------------------------------------------------
# Command line


def _epilog() -> str:
    lines = ["key=value items:"]
    for item, text in CLI_KEYS.values():
        first, *rest = textwrap.wrap(text, 68)
        lines += [f"  {item:<23}{first}"] + [" " * 25 + line for line in rest]
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = OneLineArgumentParser(prog="python -m hydraulic_hop.report", usage=USAGE,
                     description=__doc__.split("\n\n")[0],
                     epilog=_epilog(),
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("items", nargs="*", metavar="SWEEP_DIR | key=value",
                        help="sweep or run dirs (every dir below one holding .hydra/config.yaml "
                             "is a run), and the key=value items below")
    return parser


def parse_cli(argv: Sequence[str]) -> dict[str, Any]:
    """The command line -> keyword arguments of write_report: each ``key=value`` item is the
    keyword ``key``, every other one a SWEEP_DIR."""
    kwargs: dict[str, Any] = {"sweeps": [], "optimum": [], "design": [], "sizing": [],
                              "courses": [], "robustness": [], "out": None, "result": None}
    for item in _parser().parse_args(argv).items:
        key, sep, value = item.partition("=")
        if not sep:
            kwargs["sweeps"].append(item)
        elif key not in CLI_KEYS:
            raise ReportError(f"{item!r}: {unknown_name('key', key, CLI_KEYS)}")
        elif not value:
            raise ReportError(f"{item!r}: {key}= needs a value")
        elif key in ("optimum", "design", "sizing", "courses", "robustness"):
            kwargs[key].append(value)
        elif kwargs[key] is not None:
            raise ReportError(f"{key}= given twice ({kwargs[key]!r} and {value!r})")
        else:
            kwargs[key] = value  # result= is checked by write_report
    if not kwargs["sweeps"]:
        raise ReportError(f"no SWEEP_DIR given; usage: {USAGE}")
    return kwargs


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        report = write_report(**parse_cli(argv))
    except UserError as err:  # ReportError, and the parser's
        print(f"error: {err}", file=sys.stderr)
        return 2
    c = report["counts"]
    print(f"{c['runs']} runs ({c['failed']} failed or unfinished); wrote:")
    for path in report["files"]:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
