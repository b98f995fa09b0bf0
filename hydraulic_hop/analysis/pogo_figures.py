"""The pogo figures of the report: learning curves, the agents on the optimal apex vs sum-p
front, and the best agent's traces beside the optimal command's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.analysis.optima import Optimum, best_optimum, optimum_label
from hydraulic_hop.analysis.plotting import DPI, pyplot
from hydraulic_hop.analysis.replay import TRACES
from hydraulic_hop.analysis.runs import Run, reward_sort
from hydraulic_hop.analysis.stats import CONFIDENCE, t_interval

# Learning-curve panels label each seed's line up to this many seeds; beyond, one "seeds" entry
# (a legend of dozens of seeds would squeeze the axes away).
MAX_SEED_LABELS = 10


def _common_curve(runs: Sequence[Run], column: str) -> tuple[np.ndarray, np.ndarray]:
    """``(frames, values[run, frame])`` on the evaluation frames all runs share or, when their
    schedules differ, on all their frames within the span every run covers (interpolated).
    Empty when the runs do not overlap in two or more frames."""
    frames = [r.metrics["frames"] for r in runs]
    common = frames[0]
    for f in frames[1:]:
        common = np.intersect1d(common, f)
    if common.size < 2:
        lo, hi = max(f[0] for f in frames), min(f[-1] for f in frames)
        union = np.unique(np.concatenate(frames))
        common = union[(union >= lo) & (union <= hi)]
    if common.size < 2:
        return np.array([]), np.empty((len(runs), 0))
    values = np.array([np.interp(common, r.metrics["frames"], r.metrics[column]) for r in runs])
    return common, values


def _cell_panels(plt, cells: Mapping[tuple[str, str], Any]):
    """A figure with a return-vs-frames panel per task (rows) x reward (columns) of ``cells``:
    ``(fig, [((task, reward), ax), ...])``."""
    tasks = sorted({t for t, _ in cells})
    rewards = reward_sort(r for _, r in cells)
    fig, axes = plt.subplots(len(tasks), len(rewards), figsize=(5.5 * len(rewards),
                                                                3.8 * len(tasks)),
                             squeeze=False, constrained_layout=True)
    panels = []
    for i, task in enumerate(tasks):
        for j, reward in enumerate(rewards):
            ax = axes[i, j]
            ax.set_xlabel("environment frames")
            ax.set_ylabel("evaluation return (sum of rewards)")
            ax.grid(alpha=0.3)
            panels.append(((task, reward), ax))
    return fig, panels


def _t_band(ax, frames: np.ndarray, values: np.ndarray, color, label: str | None = None) -> None:
    """The Student-t band of the mean of ``values[run, frame]`` at each frame."""
    bands = [t_interval(values[:, k]) for k in range(frames.size)]
    ax.fill_between(frames, [b.low for b in bands], [b.high for b in bands], color=color,
                    alpha=0.15, lw=0, label=label)


def _optimum_line(ax, optima: Sequence[Optimum] | None) -> None:
    """The best optimal command's return, when the cell has optimizer results."""
    if optima:
        ax.axhline(best_optimum(optima, "return").data["return"], color="tab:red", ls="--",
                   lw=1.2, label="optimal command")


def learning_curves_figure(groups: Mapping[tuple[str, str], Sequence[Run]],
                           optima: Mapping[tuple[str, str], Sequence[Optimum]],
                           path: Path) -> Path:
    """Evaluation return vs frames: each seed thin, the mean bold with its t band."""
    plt = pyplot()
    fig, panels = _cell_panels(plt, groups)
    for (task, reward), ax in panels:
        runs = groups.get((task, reward), [])
        ax.set_title(f"{task}, {reward} reward (n = {len(runs)})")
        if not runs:
            ax.text(0.5, 0.5, "no finished runs", ha="center", va="center",
                    transform=ax.transAxes)
            continue
        for k, run in enumerate(runs):  # each seed on its own evaluation schedule
            label = (f"seed {run.seed}" if len(runs) <= MAX_SEED_LABELS
                     else f"{len(runs)} seeds" if k == 0 else None)
            ax.plot(run.metrics["frames"], run.metrics["eval_return"], lw=0.8, alpha=0.45,
                    label=label, color=None if len(runs) <= MAX_SEED_LABELS else "tab:blue")
        frames, values = _common_curve(runs, "eval_return")
        if frames.size:
            ax.plot(frames, values.mean(axis=0), color="k", lw=2, label="mean")
        if len(runs) >= 2 and frames.size:
            _t_band(ax, frames, values, "k", label=f"{CONFIDENCE:.0%} CI (Student t)")
        _optimum_line(ax, optima.get((task, reward)))
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def method_curves_figure(cells: Mapping[tuple[str, str], Mapping[str, Sequence[Run]]],
                         optima: Mapping[tuple[str, str], Sequence[Optimum]],
                         path: Path) -> Path:
    """One panel per task x reward: each learner's mean evaluation return vs frames with its t
    band, and the optimal command's return."""
    plt = pyplot()
    fig, panels = _cell_panels(plt, cells)
    for (task, reward), ax in panels:
        learners = cells.get((task, reward), {})
        ax.set_title(f"{task}, {reward} reward")
        for method, runs in sorted(learners.items()):
            frames, values = _common_curve(runs, "eval_return")
            if not frames.size:
                continue
            line, = ax.plot(frames, values.mean(axis=0), lw=2,
                            label=f"{method} (n = {len(runs)})")
            if len(runs) >= 2:
                _t_band(ax, frames, values, line.get_color())
        _optimum_line(ax, optima.get((task, reward)))
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def pareto_figure(runs: Sequence[Run], optima: Mapping[tuple[str, str], Sequence[Optimum]],
                  path: Path) -> Path:
    """Per task: the optimizer's apex vs sum-p front(s), its optima, every agent's final
    evaluation (colour: reward)."""
    plt = pyplot()
    tasks = sorted({t for t, _ in optima} | {r.task for r in runs})
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.5 * len(tasks), 4.2), squeeze=False,
                             constrained_layout=True)
    colours = {"height": "tab:blue", "efficiency": "tab:green"}
    markers = {"height": "o", "efficiency": "^"}
    for ax, task in zip(axes[0], tasks):
        here = [(reward, opt) for reward in reward_sort(r for t, r in optima if t == task)
                for opt in optima[(task, reward)]]
        fronts: list[np.ndarray] = []
        # Stars shrink one after the other, so that optima at the same point all show.
        for k, (reward, opt) in enumerate(here):
            pareto = opt.data.get("pareto") or []
            if pareto:
                pts = np.array([[p["sum_p"], 1e3 * p["apex"]] for p in pareto], dtype=float)
                pts = pts[np.argsort(pts[:, 0])]
                if not any(f.shape == pts.shape and np.allclose(f, pts) for f in fronts):
                    fronts.append(pts)
                    ax.plot(pts[:, 0], pts[:, 1], "-" if len(fronts) == 1 else "--",
                            color=colours.get(reward, "tab:red"), alpha=0.7, lw=1.2,
                            marker=".", ms=4,
                            label=f"optimal front ({reward} reward, {optimum_label(opt)})")
            ax.plot(opt.data["sum_p"], 1e3 * opt.data["apex"], "*", ms=max(6, 16 - 4 * k),
                    mec="k", color=colours.get(reward, "tab:red"),
                    label=f"optimum: {reward} reward, {optimum_label(opt)}")
        for reward in reward_sort(r.reward for r in runs if r.task == task):
            mine = [r for r in runs if r.task == task and r.reward == reward]
            ax.scatter([r.final("eval_cumulative_power") for r in mine],
                       [1e3 * r.final("eval_apex") for r in mine], s=30, alpha=0.8,
                       color=colours.get(reward), marker=markers.get(reward, "s"),
                       label=f"agents, {reward} reward (n = {len(mine)})")
        ax.set_title(task if here else f"{task} (no optimum given)")
        ax.set_xlabel("sum p over the episode [W]")
        ax.set_ylabel("apex [mm]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def traces_figure(task: str, columns: Sequence[dict[str, Any]], path: Path) -> Path:
    """Rows: height, actuator position, power over time; one column per reward, each with the
    best agent's final evaluation and the optimal command's replay."""
    plt = pyplot()
    fig, axes = plt.subplots(len(TRACES), len(columns), figsize=(5.5 * len(columns), 7.5),
                             squeeze=False, sharex="col", constrained_layout=True)
    for j, col in enumerate(columns):
        for i, (key, label, factor) in enumerate(TRACES):
            ax = axes[i, j]
            for arrays, style, name in ((col["agent"], "-", col["agent_label"]),
                                        (col["optimum"], "--", col["optimum_label"])):
                if arrays is not None:
                    ax.plot(arrays["time"], factor * arrays[key], style, lw=1.3, label=name)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"{task}, {col['reward']} reward")
                if col["agent"] is None and col["optimum"] is None:
                    ax.text(0.5, 0.5, "no traces", ha="center", va="center",
                            transform=ax.transAxes)
                else:
                    ax.legend(fontsize=7, loc="best", framealpha=0.8)
        axes[-1, j].set_xlabel("time [s]")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
