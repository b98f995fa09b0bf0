"""The report's design section (``report design=DIR_OR_JSON``): each co-design sweep
(tools/design_sweep.py) beside the trained agents of its task.

An agent is scored twice against the physics: against the optimum of its own design (the sweep's
row at the design the run trained on: how well it drives the pogo it has) and against the best
design's optimum (what choosing the design as well would give). The figure puts every agent's
result evaluation on the sweep's apex-energy Pareto front over designs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from hydraulic_hop.analysis.runs import ReportError, Run, read_named_json, reward_sort
from hydraulic_hop.analysis.stats import t_interval
from hydraulic_hop.files import DESIGN_SWEEP_JSON
from hydraulic_hop.learn.design_search import SWEPT_COLUMNS
from hydraulic_hop.physics.pogo_kernel import actuator_energy

SWEEP_KEYS = ("task", "objective", "parameterization", "swept", "nominal", "designs", "best")
# A run trained on a sweep's design when each swept value agrees this closely (the grid's
# values are sums of floats, a run's are typed on its command line).
DESIGN_RTOL = 1e-6


def load_design_sweeps(specs: Iterable[str | Path]) -> list[tuple[Path, dict[str, Any]]]:
    """The design sweeps named: design_sweep.json files, or dirs searched for them."""
    sweeps = read_named_json(specs, "design", DESIGN_SWEEP_JSON)
    for file, data in sweeps:
        missing = [k for k in SWEEP_KEYS if not isinstance(data, dict) or k not in data]
        if missing:
            raise ReportError(f"design sweep {str(file)!r} lacks {missing}: not a "
                              f"{DESIGN_SWEEP_JSON}")
        rows = [data["nominal"], *data["designs"]]
        if not all(isinstance(r, dict) and {"design", "apex", "energy"} <= r.keys()
                   for r in rows):
            raise ReportError(f"design sweep {str(file)!r}: every design's row needs its "
                              "design, apex and energy")
    return sweeps


def learned(run: Run) -> bool:
    """Whether the run learned its design (algo.design.learn, learn/design_search.py)."""
    return bool(((run.config.get("algo") or {}).get("design") or {}).get("learn"))


def run_design(run: Run, swept: Sequence[str]) -> dict[str, float] | None:
    """The run's values of the swept design parameters, None if it has none: its task.pogo's,
    or a learned design's at its result evaluation (the metrics row's design columns)."""
    if learned(run):
        values = {name: run.final(SWEPT_COLUMNS[name]) for name in swept}
        return values if all(math.isfinite(v) for v in values.values()) else None
    pogo = run.config.get("task", {}).get("pogo", {})
    try:
        return {name: float(pogo[name]) for name in swept}
    except (KeyError, TypeError, ValueError):
        return None


def _row_at(sweep: Mapping[str, Any], design: Mapping[str, float]) -> dict[str, Any] | None:
    for row in [sweep["nominal"]] + list(sweep["designs"]):
        if all(math.isclose(row["design"][n], design[n], rel_tol=DESIGN_RTOL)
               for n in sweep["swept"]):
            return row
    return None


def design_rows(sweeps: Sequence[tuple[Path, dict[str, Any]]],
                groups: Mapping[tuple[str, str], Sequence[Run]]) -> list[dict[str, Any]]:
    """Per sweep: its best and its task's own design's optimum, the front's size, and per
    reward of its task the agents' apex as % of their own design's optimum (where the sweep
    holds that design) and of the best design's, mean and interval over seeds; the runs that
    learned their design apart from those trained on a fixed one."""
    out = []
    for file, sweep in sweeps:
        if not sweep["best"]["apex"] > 0:
            raise ReportError(f"design sweep {str(file)!r}: its best design does not jump "
                              f"(apex {sweep['best']['apex']})")
        agents = []
        for (task, reward), group in sorted(groups.items()):
            if task != sweep["task"]:
                continue
            for kind in (False, True):
                runs = [r for r in group if learned(r) == kind]
                if runs:
                    agents.append(_agents(sweep, reward, runs, kind))
        front = sweep.get("front") or {}
        out.append({"file": str(file), "task": sweep["task"], "objective": sweep["objective"],
                    "parameterization": sweep["parameterization"],
                    "swept": list(sweep["swept"]), "nominal": sweep["nominal"],
                    "best": sweep["best"], "designs": len(sweep["designs"]),
                    "front_points": len(front.get("front", [])),
                    "front_library": front.get("library"),
                    "end_stop": {"travel": sweep.get("spring_travel"),
                                 "restitution": sweep.get("end_stop_restitution")},
                    "agents": agents})
    return out


def _agents(sweep: Mapping[str, Any], reward: str, runs: Sequence[Run],
            learned_design: bool) -> dict[str, Any]:
    """One reward's agents of the sweep's task (all trained on fixed designs, or all having
    learned theirs), scored against the sweep's optima."""
    own, of_best, designs, stops = [], [], set(), set()
    for run in runs:
        design = run_design(run, sweep["swept"])
        apex = run.final("eval_apex")
        if design is None or not math.isfinite(apex):
            continue
        designs.add(tuple(sorted(design.items())))
        stops.add(run.config["task"]["pogo"].get("spring_travel"))
        row = _row_at(sweep, design)
        if row is not None and row["apex"] > 0:  # the sweep holds the run's design
            own.append(100 * apex / row["apex"])
        of_best.append(100 * apex / sweep["best"]["apex"])
    return {"reward": reward, "learned_design": learned_design, "n": len(of_best),
            "n_own_design": len(own), "designs": [dict(d) for d in sorted(designs)],
            # trained with another end stop than the sweep's: the same physics only while
            # neither compresses the spring to its travel
            "other_end_stop": sorted(_travel(t) for t in stops - {sweep.get("spring_travel")}),
            "apex_pct_of_own_design": t_interval(own).as_dict(own),
            "apex_pct_of_best_design": t_interval(of_best).as_dict(of_best)}


def learned_rows(groups: Mapping[tuple[str, str], Sequence[Run]],
                 names: Mapping[Path, str]) -> list[dict[str, Any]]:
    """Each run that learned its design: the design its result evaluation ran on (every
    design_* column of that row but the candidates'), its apex and return there."""
    out = []
    for (task, reward), runs in sorted(groups.items()):
        for run in runs:
            columns = sorted(c for c in (run.metrics or {}) if c.startswith("design_")
                             and not c.endswith("candidate_return"))
            out.append({"run": names[run.path], "task": task, "reward": reward,
                        "seed": run.seed, "frames": run.final("frames"),
                        "apex": run.final("eval_apex"), "return": run.final("eval_return"),
                        "design": {c.removeprefix("design_"): run.final(c) for c in columns}})
    return out


# What the learned-designs table shows of a design (its design_* columns, the physical ones)
LEARNED_LABELS = {"natural_frequency_hz": "spring [Hz]", "stiffness_n_per_m": "k [N/m]",
                  "damping_ratio": "damping ratio", "actuator_mass_kg": "actuator [kg]",
                  "stroke_m": "stroke [m]", "supply_pressure_mpa": "supply pressure [MPa]"}


def learned_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    if not rows:
        return []
    lines = ["## Learned designs", "",
             "Runs with algo.design.learn: the design each delivered (the mean of its design "
             "distribution at its result evaluation) and its policy's jump on it; "
             "learned_designs.png shows the distributions over training. Their rows stay out "
             "of the tables above, whose optima are the fixed design's.", "",
             "| run | task | reward | seed | design | apex [mm] | return | at frames |",
             "|" + "---|" * 8]
    for row in rows:
        what = ", ".join(f"{label} {row['design'][k]:.4g}" for k, label in LEARNED_LABELS.items()
                         if k in row["design"])
        lines.append(f"| {row['run']} | {row['task']} | {row['reward']} | {row['seed']} | "
                     f"{what} | {1e3 * row['apex']:.1f} | {row['return']:.3f} | "
                     f"{row['frames']:.0f} |")
    return lines + [""]


def learned_designs_figure(groups: Mapping[tuple[str, str], Sequence[Run]],
                           path: Path) -> Path:
    """Each learned-design run's distribution over training: per design axis its mean level
    and +- std band against frames, one panel an axis, a line a run."""
    from hydraulic_hop.analysis.plotting import DPI, pyplot

    runs = [r for rs in groups.values() for r in rs]
    axes = sorted({c.removeprefix("design_").removesuffix("_std") for r in runs
                   for c in (r.metrics or {}) if c.startswith("design_") and c.endswith("_std")})
    if not axes:
        raise ReportError("learned-design runs without design_<axis>_std columns in their "
                          "metrics.csv: " + ", ".join(str(r.path) for r in runs))
    plt = pyplot()
    fig, panels = plt.subplots(len(axes), 1, figsize=(6.6, 2.6 * len(axes) + 0.6),
                               squeeze=False, constrained_layout=True)
    for panel, axis in zip(panels[:, 0], axes, strict=True):
        for run in runs:
            if f"design_{axis}" not in (run.metrics or {}):
                continue
            frames = run.metrics["frames"]
            mean, std = run.metrics[f"design_{axis}"], run.metrics[f"design_{axis}_std"]
            line, = panel.plot(frames, mean, lw=1.2, label=run.path.name)
            panel.fill_between(frames, mean - std, mean + std, color=line.get_color(),
                               alpha=0.15)
        panel.set_ylabel(f"{axis} level")
        panel.grid(alpha=0.3)
        panel.legend(fontsize=7, loc="best")
    panels[-1, 0].set_xlabel("environment frames")
    panels[0, 0].set_title("learned designs: the distribution's mean +- std over training")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def design_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    if not rows:
        return []
    lines = ["## Designs: the agents against the optimum of every design", "",
             "From the co-design sweeps given with design= (python -m hydraulic_hop.optimize "
             "design.<parameter>=[low,high]): each design's optimum is the optimizer's best "
             "jump with it. An agent's apex as % of its own design's optimum says how well it "
             "drives the pogo it has; as % of the best design's, what choosing the design too "
             "would give.", "",
             "| task | swept | task's own design: optimal apex [mm] | best design | its optimal "
             "apex [mm] | reward | n | agents' apex, % of own design's optimum | % of the best "
             "design's |", "|" + "---|" * 9]
    for row in rows:
        swept = ", ".join(row["swept"])
        best = ", ".join(f"{n}={v:.4g}" for n, v in row["best"]["design"].items())
        head = (f"| {row['task']} | {swept} | {1e3 * row['nominal']['apex']:.1f} | {best} | "
                f"{1e3 * row['best']['apex']:.1f}")
        agents = row["agents"] or [None]
        for agent in agents:
            if agent is None:
                lines.append(head + " | (no runs of this task) | | | |")
                continue
            own = _interval(agent["apex_pct_of_own_design"])
            if agent["n_own_design"] < agent["n"]:
                own += f" ({agent['n_own_design']} of {agent['n']} on a swept design)"
            reward = agent["reward"]
            if agent.get("learned_design"):
                name = row["swept"][0]
                values = ", ".join(f"{d[name]:.3g}" for d in agent["designs"])
                reward += f", learned design ({name} {values})"
            lines.append(head + f" | {reward} | {agent['n']} | {own} | "
                         f"{_interval(agent['apex_pct_of_best_design'])} |")
    others = sorted({(r["task"], _travel(r["end_stop"]["travel"]),
                      ", ".join(a["other_end_stop"]))
                     for r in rows for a in r["agents"] if a["other_end_stop"]})
    lines += [""] if others else []
    lines += [f"- {task}: agents trained with spring_travel {theirs} against a sweep with "
              f"{ours}: the same physics only while neither reaches the travel."
              for task, ours, theirs in others]
    lines += ["", "Sweeps: " + "; ".join(
        f"{r['file']} ({r['designs']} designs, objective {r['objective']}, "
        f"{r['parameterization']} commands"
        + (f", a front of {r['front_points']} jumps by {r['front_library']}"
           if r["front_points"] else "") + ")" for r in rows), ""]
    return lines


def _interval(iv: Mapping[str, Any]) -> str:
    if iv["n"] == 0 or not math.isfinite(iv["mean"]):
        return "n/a"
    if iv["n"] < 2:
        return f"{iv['mean']:.1f} (n = 1)"
    return f"{iv['mean']:.1f} [{iv['low']:.1f}, {iv['high']:.1f}]"


def design_front_figure(sweep: Mapping[str, Any], runs: Sequence[Run], path: Path) -> Path:
    """A design sweep's (design_sweep.json's content) front, coloured by its first swept
    parameter, each design's optimum and the task's own design's, in apex against energy;
    with every agent of its task in ``runs`` at its result evaluation (colour: reward). The
    sweep draws it without agents (design_front.png), the report with them."""
    from hydraulic_hop.analysis.plotting import DPI, pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.6, 4.4), constrained_layout=True)
    front = (sweep.get("front") or {}).get("front", [])
    if front:
        energy, apex = [p["energy"] for p in front], [1e3 * p["apex"] for p in front]
        ax.plot(energy, apex, "-", color="grey", lw=0.8, zorder=1)
        name = sweep["swept"][0]
        shade = ax.scatter(energy, apex, c=[p["design"][name] for p in front], cmap="viridis",
                           s=14, zorder=2, label="Pareto front over designs (NSGA-II)")
        fig.colorbar(shade, ax=ax, label=name)
    ax.scatter([r["energy"] for r in sweep["designs"]],
               [1e3 * r["apex"] for r in sweep["designs"]], marker="x", color="tab:red", s=24,
               zorder=3, label="each swept design's optimum")
    ax.plot([sweep["nominal"]["energy"]], [1e3 * sweep["nominal"]["apex"]], "*", ms=12,
            mec="k", color="gold", zorder=4, label="the task's own design's optimum")
    colours = {"height": "tab:blue", "efficiency": "tab:green"}
    mine = [r for r in runs if r.task == sweep["task"]]
    for reward in reward_sort(r.reward for r in mine):
        for kind, marker, what in ((False, "o", ""), (True, "D", ", learned design")):
            these = [r for r in mine if r.reward == reward and learned(r) == kind]
            if not these:
                continue
            ax.scatter([actuator_energy(r.final("eval_cumulative_power"), _run_timestep(r))
                        for r in these],
                       [1e3 * r.final("eval_apex") for r in these], s=28, alpha=0.8, zorder=5,
                       marker=marker, color=colours.get(reward, "tab:purple"),
                       label=f"agents, {reward} reward{what} (n = {len(these)})")
    ax.set_xlabel("actuator energy over the episode [J]")
    ax.set_ylabel("apex [mm]")
    ax.set_title(f"{sweep['task']}: " + ("agents on the designs' front" if mine else
                                         "apex against energy over designs"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _run_timestep(run: Run) -> float:
    """The run's control time step, s (its config's task.pogo)."""
    return float(run.config["task"]["pogo"]["control_timestep"])


def _travel(travel: float | None) -> str:
    return "none (no end stop)" if travel is None else f"{travel:g} m"
