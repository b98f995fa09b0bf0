"""Sizing the leg's pump: the smallest supply pressure at which a trained policy still hits its
target, and the oil it draws there.

Each run is evaluated (one deterministic episode) on the supply pressures of a grid from
``lowest_pressure_mpa`` up to its own supply in steps of ``step_mpa``, through the robustness
command's machinery (analysis/robustness.py: the supply_pressure axis, a policy that observes
its level told it). A run's smallest pressure is the lowest of the grid on which it lands within
the task's success tolerance; ``holds_above`` says whether it also does on every pressure above
it, which a pump sized there relies on.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from hydraulic_hop.analysis.controllers import Controller, RobustnessError
from hydraulic_hop.analysis.plotting import DPI, pyplot
from hydraulic_hop.config import TaskConfig
from hydraulic_hop.config.perturb import AXES
from hydraulic_hop.config.robustness import RobustnessConfig
from hydraulic_hop.config.sizing import SizingConfig
from hydraulic_hop.files import atomic_write_text

AXIS = "supply_pressure"
SIZING_JSON = "sizing.json"
# a grid's pressure is nominal (1 + level); levels a rounding apart are one pressure
_LEVEL_DIGITS = 9
# what each pressure's row keeps of an episode (analysis/robustness.py's episode_figures)
FIGURES = ("success", "miss", "apex", "landing_x", "supply_volume_l", "hydraulic_energy_j")


def nominal_pressure(task: TaskConfig) -> float:
    return float(task.leg.hydraulics.supply_pressure)


def pressure_levels(task: TaskConfig, cfg: SizingConfig) -> list[float]:
    """The supply_pressure levels of the grid, lowest first: the nominal supply and every
    ``step_mpa`` below it down to ``lowest_pressure_mpa``."""
    nominal = nominal_pressure(task) / 1e6
    lowest_allowed = nominal * (1.0 + AXES[AXIS].low)
    if not lowest_allowed <= cfg.lowest_pressure_mpa < nominal:
        raise RobustnessError(
            f"lowest_pressure_mpa={cfg.lowest_pressure_mpa:g} must lie in "
            f"[{lowest_allowed:g}, {nominal:g}) MPa: below the task's {nominal:g} MPa supply and "
            f"no lower than the supply_pressure axis takes ({AXES[AXIS].low:g})")
    steps = int(math.floor((nominal - cfg.lowest_pressure_mpa) / cfg.step_mpa + 1e-9))
    return [round((nominal - k * cfg.step_mpa) / nominal - 1.0, _LEVEL_DIGITS)
            for k in range(steps, -1, -1)]


def trained_pressures_mpa(task: TaskConfig) -> list[float] | None:
    """The supply pressures a run trained on, [low, high] MPa, when task.randomize drew them."""
    levels = task.randomize.supply_pressure
    if not levels:
        return None
    nominal = nominal_pressure(task) / 1e6
    return [nominal * (1.0 + float(levels[0])), nominal * (1.0 + float(levels[1]))]


def run_sizing(rows: Sequence[Mapping[str, Any]], nominal_pa: float) -> dict[str, Any]:
    """One run's grid (``rows``: its episodes, one per level) and its smallest pressure."""
    grid = sorted(rows, key=lambda r: r["level"])
    pressures = [nominal_pa * (1.0 + r["level"]) / 1e6 for r in grid]
    hits = [bool(r["success"]) for r in grid]
    smallest = next((k for k, hit in enumerate(hits) if hit), None)
    # the lowest pressure from which every pressure up to the nominal supply hits: the pump
    # that a sizing can rely on (None when the nominal supply itself misses)
    holds = len(hits)
    while holds > 0 and hits[holds - 1]:
        holds -= 1
    at = (lambda k: {name: grid[k][name] for name in FIGURES if name in grid[k]})
    return {
        "pressures_mpa": pressures,
        **{name: [r.get(name) for r in grid] for name in FIGURES},
        "smallest_mpa": None if smallest is None else pressures[smallest],
        # it hit on the grid's lowest pressure: the smallest is at most that
        "at_grid_floor": smallest == 0,
        "holds_above": smallest is not None and all(hits[smallest:]),
        "holds_from_mpa": pressures[holds] if holds < len(hits) else None,
        "at_smallest": None if smallest is None else at(smallest),
        "at_nominal": at(len(grid) - 1),
    }


def _median(values: Sequence[float]) -> float | None:
    return statistics.median(values) if values else None


def target_summary(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Over a target's runs (training seeds): how many hit it at all, the median and the largest
    of their smallest pressures (the pump that serves every seed that hits), and the median oil
    per jump there and at the nominal supply."""
    sized = [r for r in runs if r["smallest_mpa"] is not None]
    return {
        "runs": len(runs),
        "runs_hitting": len(sized),
        "runs_holding_above": sum(r["holds_above"] for r in sized),
        "hits_at_nominal": sum(bool(r["at_nominal"]["success"]) for r in runs),
        "smallest_mpa_median": _median([r["smallest_mpa"] for r in sized]),
        "smallest_mpa_max": max((r["smallest_mpa"] for r in sized), default=None),
        "runs_at_grid_floor": sum(r["at_grid_floor"] for r in sized),
        "holds_from_mpa_median": _median([r["holds_from_mpa"] for r in runs
                                          if r["holds_from_mpa"] is not None]),
        "supply_volume_l_at_smallest": _median([r["at_smallest"]["supply_volume_l"]
                                                for r in sized]),
        "supply_volume_l_at_nominal": _median([r["at_nominal"]["supply_volume_l"]
                                               for r in runs]),
        "hydraulic_energy_j_at_smallest": _median([r["at_smallest"]["hydraulic_energy_j"]
                                                   for r in sized]),
        "hydraulic_energy_j_at_nominal": _median([r["at_nominal"]["hydraulic_energy_j"]
                                                  for r in runs]),
    }


def size_target(task: TaskConfig, controllers: Sequence[Controller], cfg: SizingConfig,
                log: IO[str] | None = None) -> dict[str, Any]:
    """Every run of one target on the pressure grid, with its sizing and the target's
    summary."""
    from hydraulic_hop.analysis.robustness import measure, sweep

    robustness = RobustnessConfig(perturb=[AXIS], levels={AXIS: pressure_levels(task, cfg)},
                                  seeds=1, progress=cfg.progress)
    rows = measure(controllers, sweep(task, robustness), robustness, log=log)
    nominal = nominal_pressure(task)
    runs = []
    for controller in controllers:
        member = controller.members[0]
        sizing = run_sizing([r for r in rows if r["controller"] == controller.label], nominal)
        runs.append({"run": controller.label, "source": member.source,
                     "trained_pressures_mpa": trained_pressures_mpa(member.task), **sizing})
    return {"task": task.name, "target": list(task.target), "nominal_mpa": nominal / 1e6,
            "tolerance_m": task.leg.success_tolerance, "runs": runs,
            "summary": target_summary(runs)}


# ----------------------------------------------------------------------------------------------
# Outputs


def _target_name(entry: Mapping[str, Any]) -> str:
    return f"{entry['task']} " + ", ".join(f"{v:g}" for v in entry["target"]) + " m"


def _mpa(value: float | None, floor: bool = False) -> str:
    """A pressure; ``floor``: it is the grid's lowest, an upper bound ("<= 6.0")."""
    if value is None:
        return "-"
    return f"<= {value:.1f}" if floor else f"{value:.1f}"


def _num(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


_SUMMARY_HEADER = ["| target | runs hitting | holds | at nominal | smallest p, median (max) [MPa] "
                   "| every p from, median [MPa] | oil per jump there [L] | at nominal [L] | "
                   "energy there / at nominal [J] |", "|---|---|---|---|---|---|---|---|---|"]


def summary_lines(targets: Sequence[Mapping[str, Any]]) -> list[str]:
    """The sizing table: a row per target (sizing.md's and the report's)."""
    lines = list(_SUMMARY_HEADER)
    for entry in targets:
        s = entry["summary"]
        lines.append(
            f"| {_target_name(entry)} | {s['runs_hitting']}/{s['runs']} | "
            f"{s['runs_holding_above']}/{s['runs']} | {s['hits_at_nominal']}/{s['runs']} | "
            f"{_mpa(s['smallest_mpa_median'], s['runs_at_grid_floor'] * 2 > s['runs_hitting'])}"
            f" ({_mpa(s['smallest_mpa_max'], s['runs_at_grid_floor'] == s['runs_hitting'])}) | "
            f"{_mpa(s['holds_from_mpa_median'])} | "
            f"{_num(s['supply_volume_l_at_smallest'], 3)} | "
            f"{_num(s['supply_volume_l_at_nominal'], 3)} | "
            f"{_num(s['hydraulic_energy_j_at_smallest'], 0)} / "
            f"{_num(s['hydraulic_energy_j_at_nominal'], 0)} |")
    return lines


def grid_sentence(config: Mapping[str, Any]) -> str:
    return (f"Each run meets supply pressures from {config['lowest_pressure_mpa']:g} MPa up to "
            f"its nominal supply in steps of {config['step_mpa']:g} MPa (one deterministic "
            "episode each; a policy that observes its supply pressure is told it). A run's "
            "smallest pressure is the lowest on which it lands within the tolerance ('<=': "
            "the grid's lowest, so at most that); 'holds' counts the runs that also hit on "
            "every pressure above theirs; 'every p from': the lowest pressure from which every "
            "pressure up to the nominal supply hits, the pump a design can rely on.")


def markdown(result: Mapping[str, Any]) -> str:
    lines = ["# Leg sizing: the smallest supply pressure per target", "",
             f"`{result['command_line']}`", "", grid_sentence(result["config"]), "",
             *summary_lines(result["targets"])]
    lines += ["", "## Per run", "",
              "| target | run | trained on [MPa] | smallest p [MPa] | holds | every p from [MPa] | "
              "miss there [cm] | miss at nominal [cm] | oil there / at nominal [L] |",
              "|---|---|---|---|---|---|---|---|---|"]
    for entry in result["targets"]:
        for run in entry["runs"]:
            trained = run["trained_pressures_mpa"]
            there, nominal = run["at_smallest"] or {}, run["at_nominal"]
            miss_there = there.get("miss")
            lines.append(
                f"| {_target_name(entry)} | {run['run']} | "
                f"{'nominal only' if trained is None else f'{trained[0]:.1f}-{trained[1]:.1f}'}"
                f" | {_mpa(run['smallest_mpa'], run['at_grid_floor'])} | "
                f"{'yes' if run['holds_above'] else 'no'} | {_mpa(run['holds_from_mpa'])} | "
                f"{_num(None if miss_there is None else 100 * miss_there, 1)} | "
                f"{_num(100 * nominal['miss'], 1)} | "
                f"{_num(there.get('supply_volume_l'), 3)} / "
                f"{_num(nominal['supply_volume_l'], 3)} |")
    lines += ["", "Figure: `sizing_miss.png` (target miss against supply pressure, a line per "
              "run, the tolerance dashed).", ""]
    return "\n".join(lines)


def figure(result: Mapping[str, Any], path: Path) -> Path:
    plt = pyplot()
    targets = result["targets"]
    cols = min(3, len(targets))
    rows = math.ceil(len(targets) / cols)
    fig, grid = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False,
                             constrained_layout=True)
    for k, entry in enumerate(targets):
        ax = grid[k // cols, k % cols]
        for run in entry["runs"]:
            ax.plot(run["pressures_mpa"], [100 * m for m in run["miss"]], marker="o", ms=2.5,
                    lw=1, label=run["run"])
        ax.axhline(100 * entry["tolerance_m"], color="k", ls="--", lw=0.8)
        ax.set_title(_target_name(entry), fontsize=9)
        ax.set_xlabel("supply pressure [MPa]", fontsize=8)
        ax.set_ylabel("target miss [cm]", fontsize=8)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        if len(entry["runs"]) <= 6:
            ax.legend(fontsize=6)
    for k in range(len(targets), rows * cols):
        grid[k // cols, k % cols].set_visible(False)
    fig.suptitle("Smallest supply pressure: target miss per run (tolerance dashed)")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def write(result: dict[str, Any], out: Path) -> dict[str, Any]:
    """sizing_miss.png, sizing.md and SIZING_JSON (last: a run stopped early leaves no JSON that
    claims more than was written)."""
    out.mkdir(parents=True, exist_ok=True)
    result["figures"] = [str(figure(result, out / "sizing_miss.png"))]
    atomic_write_text(out / "sizing.md", markdown(result))
    result["files"] = [*result["figures"], str(out / "sizing.md"), str(out / SIZING_JSON)]
    atomic_write_text(out / SIZING_JSON, json.dumps(result, indent=1))
    return result


def load_sizings(specs: Sequence[str | Path]) -> list[tuple[Path, dict[str, Any]]]:
    """The sizings named (the report's ``sizing=``): sizing.json files, or dirs searched for
    them; a missing or malformed one is a one-line ReportError naming it."""
    from hydraulic_hop.analysis.runs import ReportError, read_named_json

    found = read_named_json(specs, "sizing", SIZING_JSON)
    for file, data in found:
        targets = data.get("targets") if isinstance(data, dict) else None
        if (not isinstance(targets, list) or "config" not in data or not all(
                isinstance(t, dict) and {"task", "target", "summary"} <= t.keys()
                for t in targets)):
            raise ReportError(f"sizing {str(file)!r} lacks its config or its targets' "
                              f"summaries: not a {SIZING_JSON} of python -m "
                              "hydraulic_hop.sizing")
    return found


def report_markdown(sizings: Sequence[Mapping[str, Any]]) -> list[str]:
    """The report's sizing section: each sizing's table, with its command."""
    if not sizings:
        return []
    lines = ["## Leg sizing: the smallest supply pressure per target", ""]
    for entry in sizings:
        lines += [f"From `{entry['file']}` (`{entry['command_line']}`). "
                  + grid_sentence(entry["config"]), "", *summary_lines(entry["targets"]), ""]
    return lines
