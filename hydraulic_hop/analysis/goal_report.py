"""The goal-conditioned leg (leg_goal) in ``python -m hydraulic_hop.report``: one policy for
every target, scored over its evaluation grid.

Each leg_goal run writes ``goal_grid.json`` (learn/train.py): its result evaluation's episode
at every target of the task's grid (the latest; with algo.eval.result=best the one picked by the
validation targets). From each seed's:

  grid hits      the grid targets hit within task.leg.success_tolerance (apex and landing), per
                 seed, and the hit rate's mean with a Student-t interval over seeds
  paper targets  the apex and landing misses at paper A's three (h, d), beside those of the
                 per-target policies (the leg_distance rows of paper A's table, same sweep)

Figure ``leg_goal_grid.png``: the larger of the apex and landing miss at every grid target
(mean over seeds) as a heatmap, each cell with how many seeds hit it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.files import GOAL_GRID_FILE

GOAL_TASK = "leg_goal"
PAPER_TARGETS = ((0.5, 1.0), (0.6, 1.2), (0.7, 1.4))
# The colour scale runs from 0 to twice the success tolerance, the tolerance at its middle
# (green below, red above); larger misses read as the reddest colour.
HEATMAP_SPAN = 2.0


def read_grid(run: Any) -> dict[str, Any] | None:
    """The run's goal_grid.json (None if it has none or it does not parse)."""
    path = run.path / GOAL_GRID_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _misses(episode: Mapping[str, Any]) -> tuple[float, float]:
    """(apex - h, landing x - d) [m] of one grid episode."""
    h, d = episode["target"]
    return episode["apex"] - h, episode["landing_x"] - d


def _goal_runs(runs: Sequence[Any]) -> list[tuple[Any, dict[str, Any]]]:
    """The finished leg_goal runs with their final grid, by seed."""
    found = [(run, read_grid(run)) for run in runs
             if run.task == GOAL_TASK and run.ok and run.metrics is not None]
    return sorted(((r, g) for r, g in found if g is not None),
                  key=lambda item: (item[0].seed is None, item[0].seed))


def goal_rows(runs: Sequence[Any], interval, paper_a: Sequence[Mapping[str, Any]]
              ) -> dict[str, Any] | None:
    """The leg_goal summary (None without leg_goal runs). ``interval``: the report's Student-t
    ``t_interval``; ``paper_a``: paper A's table rows, for the per-target policies' misses."""
    goal = _goal_runs(runs)
    if not goal:
        return None
    seeds = []
    for run, grid in goal:
        hits = [bool(ep["success"]) for ep in grid["episodes"]]
        last = run.metrics["eval_success"][-1]  # the grid's hit rate at the last evaluation
        seeds.append({"seed": run.seed, "frames": grid["frames"], "hits": int(sum(hits)),
                      "targets": len(hits), "hit_rate": float(np.mean(hits)),
                      "result": run.result, "last_hits": int(round(last * len(hits)))})
    rates = [s["hit_rate"] for s in seeds]
    per_target = {tuple(r["target"]): r for r in paper_a
                  if r["task"] == "leg_distance" and r["reward"].startswith("goal-directed")}
    paper = []
    for target in PAPER_TARGETS:
        apex, landing, hits = [], [], 0
        for _, grid in goal:
            episode = next((ep for ep in grid["episodes"]
                            if np.allclose(ep["target"], target)), None)
            if episode is None:
                continue
            a, b = _misses(episode)
            apex.append(a)
            landing.append(b)
            hits += bool(episode["success"])
        own = per_target.get(target)
        paper.append({"target": list(target), "seeds": len(apex), "hits": hits,
                      "apex_error_m": interval(apex).as_dict(apex),
                      "landing_error_m": interval(landing).as_dict(landing),
                      "per_target_policies": None if own is None else {
                          k: own[k] for k in ("seeds", "successes", "apex_error_m",
                                              "landing_error_m")}})
    first = goal[0][1]
    return {"target_range": first["target_range"], "targets": len(first["episodes"]),
            "success_tolerance": first["success_tolerance"], "seeds": seeds,
            "hit_rate": interval(rates).as_dict(rates), "paper_targets": paper}


def goal_markdown(summary: Mapping[str, Any] | None, cm) -> list[str]:
    """The section's markdown lines (empty without leg_goal runs); ``cm``: leg_report._cm."""
    if not summary:
        return []
    (h_low, h_high), (d_low, d_high) = summary["target_range"]
    rate = summary["hit_rate"]
    band = (f" [{100 * rate['low']:.0f}%, {100 * rate['high']:.0f}%]"
            if rate["n"] > 1 and math.isfinite(rate["low"]) else "")
    tol = 100 * summary["success_tolerance"]
    picked = any(s["result"] == "best" for s in summary["seeds"])
    which = ("result evaluation (the last, or with algo.eval.result=best the one with the highest "
             "return over the validation targets between the grid's points)" if picked
             else "final evaluation")
    lines = ["## One policy for every target (leg_goal)", "",
             f"Targets drawn per episode from h {h_low:g}-{h_high:g} m, d {d_low:g}-{d_high:g} m; "
             f"each seed's {which} at the {summary['targets']} targets of the grid "
             f"(hit: apex and landing within {tol:g} cm).", "",
             "| seed | frames | grid targets hit |"
             + (" at the last evaluation |" if picked else ""),
             "|---|---|---|" + ("---|" if picked else "")]
    for s in summary["seeds"]:
        last = f" {s['last_hits']} of {s['targets']} |" if picked else ""
        lines.append(f"| {s['seed']} | {s['frames']} | {s['hits']} of {s['targets']} "
                     f"({100 * s['hit_rate']:.0f}%) |{last}")
    lines += ["", f"Hit rate over seeds: {100 * rate['mean']:.0f}%{band}.", "",
              "Paper A's targets, the one policy beside the per-target policies (misses in cm: "
              "mean [95% interval]):", "",
              "| target [m] | leg_goal hits | apex miss | landing miss | per-target successes | "
              "apex miss | landing miss |", "|---|---|---|---|---|---|---|"]
    for p in summary["paper_targets"]:
        own = p["per_target_policies"]
        theirs = ("not in this sweep | | " if own is None else
                  f"{own['successes']} of {own['seeds']} | {cm(own['apex_error_m']) or 'n/a'} | "
                  f"{cm(own['landing_error_m']) or 'n/a'}")
        lines.append(f"| {p['target'][0]:g}, {p['target'][1]:g} | {p['hits']} of {p['seeds']} | "
                     f"{cm(p['apex_error_m']) or 'n/a'} | {cm(p['landing_error_m']) or 'n/a'} | "
                     f"{theirs} |")
    lines.append("")
    return lines


def goal_grid_figure(runs: Sequence[Any], path: Path) -> Path:
    """The heatmap: at each grid target, max(|apex miss|, |landing miss|) in cm, mean over the
    seeds, with the number of seeds that hit it."""
    from hydraulic_hop.analysis.plotting import DPI, pyplot

    plt = pyplot()
    goal = _goal_runs(runs)
    heights = sorted({ep["target"][0] for _, g in goal for ep in g["episodes"]})
    distances = sorted({ep["target"][1] for _, g in goal for ep in g["episodes"]})
    miss = np.zeros((len(heights), len(distances)))
    count = np.zeros_like(miss)
    hits = np.zeros_like(miss)
    for _, grid in goal:
        for ep in grid["episodes"]:
            i, j = heights.index(ep["target"][0]), distances.index(ep["target"][1])
            miss[i, j] += 100 * max(abs(m) for m in _misses(ep))
            count[i, j] += 1
            hits[i, j] += bool(ep["success"])
    miss = np.where(count > 0, miss / np.maximum(count, 1), np.nan)
    top = HEATMAP_SPAN * 100 * goal[0][1]["success_tolerance"]
    fig, ax = plt.subplots(figsize=(6.4, 5.0), constrained_layout=True)
    image = ax.imshow(miss, origin="lower", cmap="RdYlGn_r", vmin=0.0, vmax=top, aspect="auto")
    for i in range(len(heights)):
        for j in range(len(distances)):
            if count[i, j]:
                ax.text(j, i, f"{miss[i, j]:.1f}\n{hits[i, j]:.0f}/{count[i, j]:.0f}",
                        ha="center", va="center", fontsize=8,
                        color="white" if miss[i, j] > 0.85 * top else "black")
    ax.set_xticks(range(len(distances)), [f"{d:g}" for d in distances])
    ax.set_yticks(range(len(heights)), [f"{h:g}" for h in heights])
    ax.set_xlabel("target landing distance d [m]")
    ax.set_ylabel("target apex height h [m]")
    ax.set_title(f"leg_goal, {len(goal)} seed(s): max(|apex miss|, |landing miss|) [cm] and "
                 "the seeds that hit", fontsize=8)
    fig.colorbar(image, ax=ax, label="larger miss [cm], mean over seeds")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
