"""Paper A's table for leg sweeps, part of ``python -m hydraulic_hop.report`` (analysis/report.py).

Leg runs are grouped by task, target and reward (the seeds of one cell); per cell, from each
seed's result evaluation: its final one (the last row of its metrics.csv), or with
``algo.eval.result=best`` the one with the highest return (then the reward column says "best
evaluation"):

  successes          seeds whose final evaluation hit the target (apex, and landing on
                     leg_distance, within ``task.leg.success_tolerance``)
  last 8 evaluations successes among each seed's last ``LATE_EVALUATIONS`` evaluations,
                     summed over seeds: how reliably a cell holds its target, since the
                     evaluations of one seed flicker across the tolerance
  apex / landing error   final apex - h and landing x - d, mean and Student-t interval, and the
                     largest miss; on leg_jump, which has no d, the landing's offset from the
                     take-off point instead (a jump in place lands at 0)
  first success      the training episode of each seed's first successful evaluation (paper A:
                     the return converges after about 250 of 400 episodes)
  oil, energy, peak pressure   supply volume, hydraulic energy and the highest chamber
                     pressure of the final evaluation episode: per jump on leg_jump and
                     leg_distance (one jump an episode); on the course, all its hops together

Figures: ``leg_curves.png`` (return against episodes) and ``leg_foot_paths.png`` (each seed's
final foot path, read from its episode recording, against the target and the obstacles).

The reward column says which reward trained the cell: ``goal-directed`` (closed shaping, the
goal term at -10 per m, no overshoot reset; ``goal-directed, goal_weight=-30`` with another
weight), ``paper A as printed``
(``task.leg.close_shaping=false task.leg.goal_weight=0 task.leg.overshoot_penalty=0
task.leg.fall_penalty=0 task.leg.overshoot_reset=true``), or the switches' values where they
are neither.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

# Paper A: "the reward converges after about 250 episodes" (of 400).
PAPER_A_EPISODES = 250
# A TD3 policy's evaluations flicker across the 5 cm line, so one final evaluation a seed is a
# noisy score: the table also counts the successes among each seed's last this many.
LATE_EVALUATIONS = 8
# The reward switches of task.leg: (name, goal-directed value, paper A's value as printed);
# None: any value (the fall penalty is leg_jump's alone, the collision penalty the course's).
REWARD_SWITCHES = (("close_shaping", True, False), ("goal_weight", -10.0, 0.0),
                   ("overshoot_penalty", -2.0, 0.0), ("overshoot_reset", False, True),
                   ("fall_penalty", None, 0.0), ("collision_penalty", None, 0.0))
GOAL_WEIGHT = dict((name, ours) for name, ours, _ in REWARD_SWITCHES)["goal_weight"]
# Final-evaluation columns averaged per cell: (metrics.csv column, key in the row).
PER_JUMP = (("eval_supply_volume_l", "oil_l"), ("eval_hydraulic_energy_j", "energy_j"),
            ("eval_peak_pressure_mpa", "peak_pressure_mpa"))
Cell = tuple  # (task, target, reward label): the seeds of one row
# The course's hops, read from the final evaluation's foot path (1 ms samples): the foot is in
# the air above the run's task.leg.takeoff_height; a rise that stays below HOP_MIN_APEX is the
# foot settling after a landing, not a hop.
HOP_MIN_APEX = 0.02  # m


def reward_label(config: Mapping[str, Any]) -> str:
    """Which reward a leg run trained on, from its ``task.leg`` switches."""
    leg = (config.get("task") or {}).get("leg") or {}
    values = [(name, leg.get(name, paper if ours is None else ours))
              for name, ours, paper in REWARD_SWITCHES]
    ours_but_weight = all(ours is None or v == ours or name == "goal_weight"
                          for (name, v), (_, ours, _) in zip(values, REWARD_SWITCHES))
    weight = dict(values)["goal_weight"]
    # a jump priced for landing in place is another reward, never pooled with the plain one
    landing = leg.get("landing_weight", 0.0)
    in_place = f", landing_weight={landing:g}" if landing else ""
    if ours_but_weight and weight < 0:  # the goal-directed reward; say its weight if not ours
        return ("goal-directed" + ("" if weight == GOAL_WEIGHT else f", goal_weight={weight:g}")
                + in_place)
    if all(v == paper for (_, v), (_, _, paper) in zip(values, REWARD_SWITCHES)):
        return "paper A as printed"
    penalties = {name for name, ours, _ in REWARD_SWITCHES if ours is None}
    changed = [(name, v) for (name, v), (_, _, paper) in zip(values, REWARD_SWITCHES)
               if v != paper]
    if all(name in penalties for name, _ in changed):  # paper A's reward plus penalties only
        return "paper A + " + ", ".join(f"{name}={value:g}" for name, value in changed)
    return ", ".join(f"{name}={value}" for name, value in values)


def _target(run: Any) -> tuple[float, ...]:
    """The run's target: its ``task.preset``'s (the saved config keeps the preset's name beside
    the yaml's default target; the schema resolves it only at run time), else ``task.target``."""
    task = run.config.get("task") or {}
    preset = task.get("preset")
    target = (task.get("presets") or {}).get(preset) if preset else task.get("target")
    return tuple(round(float(t), 4) for t in target or [])


def _first_success_episode(run: Any) -> float:
    success = run.metrics.get("eval_success", np.array([]))
    episodes = run.metrics.get("episodes", np.array([]))
    hits = np.flatnonzero(success == 1)
    if not hits.size or episodes.size <= hits[0]:
        return math.nan
    return float(episodes[hits[0]])


def _cells(runs: Sequence[Any]) -> dict[Cell, list[Any]]:
    """The finished leg runs by task x target x reward, in that order."""
    cells: dict[Cell, list[Any]] = {}
    for run in runs:  # leg_goal has no one target: its grid has a section of its own
        if run.ok and run.metrics is not None and run.task != "leg_goal":
            reward = reward_label(run.config)
            if run.result == "best":
                reward += "; best evaluation"
            cells.setdefault((run.task, _target(run), reward), []).append(run)
    return dict(sorted(cells.items()))


def _cell_title(cell: Cell) -> str:
    """"leg_distance 0.5, 1 m (goal-directed)"; the course has no target to name."""
    task, target, reward = cell
    where = f" {', '.join(f'{t:g}' for t in target)} m" if target else ""
    return f"{task}{where} ({reward})"


def _panels(plt, count: int, height: float):
    """A figure of ``count`` panels, three a row, and its axes in reading order (the spare
    ones hidden)."""
    columns = min(3, max(1, count))
    rows = max(1, math.ceil(count / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, height * rows),
                             squeeze=False, constrained_layout=True)
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:count])


def paper_a_rows(runs: Sequence[Any], interval) -> list[dict[str, Any]]:
    """One row per task x target x reward over the finished leg runs (``interval``: the
    report's Student-t ``t_interval``)."""
    rows = []
    for (task, target, reward), members in _cells(runs).items():
        apex_error = [r.final("eval_apex") - target[0] for r in members] if target else []
        landing = [r.final("eval_landing_x") for r in members]
        # leg_distance: the miss of d; leg_jump: how far from its take-off the jump came down
        landing_error = [x - target[1] for x in landing] if len(target) > 1 else []
        landing_offset = landing if len(target) == 1 else []
        first = [_first_success_episode(r) for r in members]
        late = [r.metrics.get("eval_success", np.array([]))[-LATE_EVALUATIONS:] for r in members]
        row = {"task": task, "target": list(target), "reward": reward, "seeds": len(members),
               "seed_list": [r.seed for r in members],
               "successes": sum(r.final("eval_success") == 1 for r in members),
               "late_successes": int(sum(np.sum(s == 1) for s in late)),
               "late_evaluations": int(sum(s.size for s in late)),
               "apex_error_m": interval(apex_error).as_dict(apex_error),
               "largest_apex_miss_m": max((abs(e) for e in apex_error), default=math.nan),
               "landing_error_m": interval(landing_error).as_dict(landing_error),
               "largest_landing_miss_m": max((abs(e) for e in landing_error), default=math.nan),
               "landing_offset_m": interval(landing_offset).as_dict(landing_offset),
               "largest_landing_offset_m": max((abs(e) for e in landing_offset),
                                               default=math.nan),
               "first_success_episode": first,
               "episodes": [r.final("episodes") for r in members]}
        for column, key in PER_JUMP:
            values = [r.final(column) for r in members if column in r.metrics]
            row[key] = interval(values).as_dict(values)
        rows.append(row)
    return rows


def _cm(iv: Mapping[str, Any]) -> str:
    if iv["n"] == 0:
        return ""
    mean = f"{100 * iv['mean']:+.1f}"
    if iv["n"] < 2 or not math.isfinite(iv["low"]):
        return mean
    return f"{mean} [{100 * iv['low']:+.1f}, {100 * iv['high']:+.1f}]"


def _plain(iv: Mapping[str, Any], digits: int) -> str:
    if iv["n"] == 0 or not math.isfinite(iv["mean"]):
        return "n/a"
    return f"{iv['mean']:.{digits}f}"


def paper_a_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The table's markdown lines (empty without leg cells)."""
    if not rows:
        return []
    lines = ["## Paper A's table (leg)", "",
             "Per task x target x reward, over the seeds' final deterministic evaluations (the "
             "best ones where the reward column says so): "
             "successes (apex, and landing on leg_distance, within 5 cm), the successes "
             f"among each seed's last {LATE_EVALUATIONS} evaluations, the misses in cm "
             "(mean [95% Student-t interval]; largest; on leg_jump the landing's offset from "
             "the take-off point, 0 for a jump in place), the episode of each seed's first "
             f"successful evaluation (paper A: about {PAPER_A_EPISODES}), and per jump the oil "
             "drawn from the supply, the hydraulic energy and the peak chamber pressure (means).",
             "",
             f"| task | target [m] | reward | successes | last {LATE_EVALUATIONS} evaluations | "
             "apex miss [cm] | landing miss or offset [cm] | first success (episode) | oil [L] | "
             "energy [J] | peak pressure [MPa] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        target = ", ".join(f"{t:g}" for t in r["target"]) or "none"
        apex = _cm(r["apex_error_m"])
        if apex and math.isfinite(r["largest_apex_miss_m"]):
            apex += f"; {100 * r['largest_apex_miss_m']:.1f}"
        landing = _cm(r["landing_error_m"])
        if landing and math.isfinite(r["largest_landing_miss_m"]):
            landing += f"; {100 * r['largest_landing_miss_m']:.1f}"
        elif offset := _cm(r["landing_offset_m"]):
            landing = f"offset {offset}; {100 * r['largest_landing_offset_m']:.1f}"
        first = ", ".join("never" if not math.isfinite(e) else f"{e:.0f}"
                          for e in r["first_success_episode"])
        lines.append(f"| {r['task']} | {target} | {r['reward']} | {r['successes']} of "
                     f"{r['seeds']} | {r['late_successes']} of {r['late_evaluations']} | "
                     f"{apex or 'n/a'} | {landing or 'n/a'} | {first} | "
                     f"{_plain(r['oil_l'], 3)} | {_plain(r['energy_j'], 0)} | "
                     f"{_plain(r['peak_pressure_mpa'], 1)} |")
    lines.append("")
    return lines


def leg_curves_figure(runs: Sequence[Any], path: Path) -> Path:
    """Evaluation return against training episodes, one panel per task x target x reward:
    each seed (its successful evaluations marked), with paper A's 250-episode mark."""
    from hydraulic_hop.analysis.plotting import DPI, pyplot

    plt = pyplot()
    cells = _cells(runs)
    fig, axes = _panels(plt, len(cells), 3.6)
    for ax, (cell, members) in zip(axes, cells.items()):
        for run in members:
            if "episodes" not in run.metrics:
                continue
            episodes, returns = run.metrics["episodes"], run.metrics["eval_return"]
            (line,) = ax.plot(episodes, returns, lw=0.9, alpha=0.7, label=f"seed {run.seed}")
            hit = run.metrics.get("eval_success", np.zeros_like(returns)) == 1
            ax.plot(episodes[hit], returns[hit], "o", ms=3.5, color=line.get_color())
        ax.axvline(PAPER_A_EPISODES, color="tab:red", ls="--", lw=1,
                   label=f"paper A: {PAPER_A_EPISODES} episodes")
        ax.set_title(_cell_title(cell), fontsize=9)
        ax.set_xlabel("training episodes")
        ax.set_ylabel("evaluation return (dots: success)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="lower right", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _foot_path(run: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """The foot's (x from its start, height) [m] in the run's result evaluation, from the
    episode recording ``<task>.rrd`` (recorded every 1 ms); None if the file has no path, or
    holds another evaluation than the one the report scores (its ``result=``)."""
    from hydraulic_hop.recording.reader import read_recording

    path = run.path / f"{run.task}.rrd"
    if not path.is_file() or run.result != run.own_result:
        return None
    entities = ["eval/signals/foot/x", "eval/signals/foot/height"]
    try:
        series = read_recording(path, entities)["series"]
        x, z = series[entities[0]][1], series[entities[1]][1]
    except (KeyError, ValueError, OSError, RuntimeError):
        return None
    n = min(len(x), len(z))
    return np.asarray(x[:n], dtype=float), np.asarray(z[:n], dtype=float)


def foot_paths_figure(runs: Sequence[Any], path: Path) -> Path:
    """The final evaluation's foot path (x-z) of every seed, one panel per task x target x
    reward, against the target (apex height, landing distance) and the obstacles."""
    from matplotlib.patches import Rectangle

    from hydraulic_hop.analysis.plotting import DPI, pyplot

    plt = pyplot()
    cells = _cells(runs)
    fig, axes = _panels(plt, len(cells), 3.4)
    for ax, (cell, members) in zip(axes, cells.items()):
        task, target, _ = cell
        missing = 0
        for run in members:
            foot = _foot_path(run)
            if foot is None:
                missing += 1
                continue
            hit = run.final("eval_success") == 1
            ax.plot(*foot, lw=1.1 if hit else 0.8, alpha=0.9 if hit else 0.5,
                    label=f"seed {run.seed}" + (" (success)" if hit else ""))
        if target:
            ax.axhline(target[0], color="tab:red", ls="--", lw=1,
                       label=f"apex target {target[0]:g} m")
        if len(target) > 1:
            ax.plot([target[1]], [0.0], "v", color="tab:red", ms=8,
                    label=f"landing target {target[1]:g} m")
        obstacles = ((members[0].config.get("task") or {}).get("leg") or {}).get("obstacles")
        for box in obstacles or []:
            x, height, width = (float(v) for v in box)
            ax.add_patch(Rectangle((x - width / 2, 0.0), width, height, color="0.6", alpha=0.6))
        title = _cell_title(cell)
        if missing:
            title += f", {missing} without a recording of this evaluation"
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("foot x from its start [m]")
        ax.set_ylabel("foot height [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # a run without target or recording has none
            ax.legend(fontsize=6, loc="upper left", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def course_hops(x: np.ndarray, z: np.ndarray, obstacles: Sequence[Sequence[float]],
                takeoff_height: float) -> dict[str, list]:
    """The course as the foot flew it: its clearance over each box (lowest foot height above the
    box's top while over it; None where the foot never got over it) and each hop's apex."""
    clearances = []
    for bx, height, width in obstacles:
        over = (x >= bx - width / 2) & (x <= bx + width / 2)
        clearances.append(float(z[over].min() - height) if over.any() else None)
    airborne = np.concatenate([[False], z > takeoff_height, [False]])
    edges = np.flatnonzero(np.diff(airborne.astype(int)))
    apexes = [float(z[a:b].max()) for a, b in zip(edges[::2], edges[1::2])]
    return {"clearance_m": clearances, "hop_apex_m": [a for a in apexes if a >= HOP_MIN_APEX]}


def course_rows(runs: Sequence[Any]) -> list[dict[str, Any]]:
    """One row per finished leg_obstacles seed: success, clearance over each box, apex of each
    hop, and oil and energy per hop of its final evaluation."""
    from hydraulic_hop.config import LegTaskConfig

    rows = []
    for (task, _, reward), members in _cells(runs).items():
        if task != "leg_obstacles":
            continue
        for run in members:
            leg = (run.config.get("task") or {}).get("leg") or {}
            obstacles = leg.get("obstacles") or []
            takeoff = leg.get("takeoff_height", LegTaskConfig.takeoff_height)
            foot = _foot_path(run)
            hops = (course_hops(*foot, obstacles, takeoff) if foot is not None
                    else {"clearance_m": [None] * len(obstacles), "hop_apex_m": []})
            count = len(hops["hop_apex_m"])
            rows.append({"seed": run.seed, "reward": reward,
                         "success": run.final("eval_success") == 1,
                         "collided": run.final("eval_collided") == 1,
                         "box_heights_m": [float(b[1]) for b in obstacles], **hops,
                         "oil_per_hop_l": run.final("eval_supply_volume_l") / count
                         if count else math.nan,
                         "energy_per_hop_j": run.final("eval_hydraulic_energy_j") / count
                         if count else math.nan,
                         "recorded": foot is not None})
    return rows


def course_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The course's per-seed lines (empty without leg_obstacles runs)."""
    if not rows:
        return []
    heights = ", ".join(f"{h:g}" for h in rows[0]["box_heights_m"])
    lines = ["## The obstacle course, per seed", "",
             f"Each seed's result evaluation (its last, or its best where the reward says so): "
             f"clearance over each box ({heights} m tall; the "
             "foot's lowest height above the box's top while over it, cm; '-' where it never "
             "got over), the apex of each hop, and oil and energy per hop.", "",
             "| seed | reward | cleared the course | clearances [cm] | hop apexes [m] | "
             "oil per hop [L] | energy per hop [J] |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        clear = ", ".join("-" if c is None else f"{100 * c:+.1f}" for c in r["clearance_m"])
        if not r["recorded"]:
            clear = "no recording"
        apexes = ", ".join(f"{a:.2f}" for a in r["hop_apex_m"]) or "-"
        done = "yes" if r["success"] else ("no (collision)" if r["collided"] else "no")
        lines.append(f"| {r['seed']} | {r['reward']} | {done} | {clear} | {apexes} | "
                     f"{r['oil_per_hop_l']:.3f} | {r['energy_per_hop_j']:.0f} |")
    lines.append("")
    return lines
