"""The robustness command's outputs: robustness.json, robustness.md and one PNG per figure
(``robustness_<figure>.png``: a panel per axis, a line per controller, its mean and 95% interval
against the level; analysis/robustness.py's ``summarize`` says over what)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hydraulic_hop.analysis.plotting import DPI, pyplot
from hydraulic_hop.config.perturb import AXES
from hydraulic_hop.files import atomic_write_text

# figure -> (heading, factor from SI to the shown unit); which appear depends on the system
FIGURES = {
    "return": ("return (sum of rewards)", 1.0),
    "apex": ("apex [mm]", 1e3),
    "miss": ("target miss [cm] (larger of apex and landing error)", 1e2),
    "success": ("success rate", 1.0),
}
SYSTEM_FIGURES = {"pogo": ("return", "apex", "success"),
                  "leg": ("return", "apex", "miss", "success")}
# the table's cells, per system: (figure, digits)
TABLE_CELLS = {"pogo": (("apex", 1), ("success", 2)), "leg": (("miss", 1), ("success", 2))}


def _entries(summary: Sequence[Mapping[str, Any]], axis: str, controller: str) -> list:
    return sorted((e for e in summary if e["axis"] == axis and e["controller"] == controller),
                  key=lambda e: e["level"])


def figure(summary: Sequence[Mapping[str, Any]], controllers: Sequence[str],
           axes: Sequence[str], name: str, path: Path) -> Path:
    plt = pyplot()
    heading, factor = FIGURES[name]
    cols = min(4, len(axes))
    rows = math.ceil(len(axes) / cols)
    fig, grid = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False,
                             constrained_layout=True)
    for k, axis_name in enumerate(axes):
        ax = grid[k // cols, k % cols]
        for controller in controllers:
            entries = [e for e in _entries(summary, axis_name, controller) if name in e]
            if not entries:
                continue
            x = [e["level"] for e in entries]
            mean = [e[name]["mean"] * factor for e in entries]
            line, = ax.plot(x, mean, marker="o", ms=3, label=controller)
            low = [(e[name]["low"] if e[name]["low"] is not None else e[name]["mean"]) * factor
                   for e in entries]
            high = [(e[name]["high"] if e[name]["high"] is not None else e[name]["mean"])
                    * factor for e in entries]
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_title(axis_name)
        ax.set_xlabel(AXES[axis_name].label, fontsize=8)
        ax.set_ylabel(heading, fontsize=8)
        ax.grid(alpha=0.3)
    for k in range(len(axes), rows * cols):
        grid[k // cols, k % cols].set_visible(False)
    grid[0, 0].legend(fontsize=7)
    fig.suptitle(f"{heading} on perturbed models (mean, 95% interval)")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _cell(entry: Mapping[str, Any] | None, name: str, digits: int) -> str:
    if entry is None or name not in entry:
        return "-"
    factor = 100.0 if name == "success" else FIGURES[name][1]
    value = entry[name]
    text = f"{value['mean'] * factor:.{0 if name == 'success' else digits}f}"
    if name != "success" and value["low"] is not None and value["high"] - value["low"] > 0:
        text += f" [{value['low'] * factor:.{digits}f}, {value['high'] * factor:.{digits}f}]"
    return text + ("%" if name == "success" else "")


def _share(value: Mapping[str, Any] | None) -> str:
    if value is None:
        return "-"
    text = f"{value['mean']:.0%}"
    if value["low"] is not None and value["high"] - value["low"] > 0:
        text += f" [{max(value['low'], 0.0):.0%}, {min(value['high'], 1.0):.0%}]"
    return text


def markdown(result: Mapping[str, Any]) -> str:
    system = result["system"]
    cells = TABLE_CELLS[system]
    controllers = [c["label"] for c in result["controllers"]]
    lines = [f"# Robustness of {result['task']}", "",
             f"`{result['command_line']}`", "",
             f"{result['seeds']} perturbation seeds (env seeds {result['seed']}.."
             f"{result['seed'] + result['seeds'] - 1}); each cell: mean [95% interval] over "
             "training seeds (each averaged over the perturbation seeds), or over the "
             "perturbation seeds for a single policy.", "", "## Controllers", ""]
    for c in result["controllers"]:
        lines.append(f"- **{c['label']}** ({c['kind']}, {len(c['members'])} member(s)): "
                     + ", ".join(f"`{s}`" for s in c["sources"]))
    shown = " / ".join("success rate" if n == "success" else FIGURES[n][0] for n, _ in cells)
    for axis_name in result["axes"]:
        lines += ["", f"## {axis_name}: {AXES[axis_name].label}", "",
                  f"Cells: {shown}.", "",
                  "| level | " + " | ".join(controllers) + " |",
                  "|---|" + "---|" * len(controllers)]
        levels = sorted({e["level"] for e in result["summary"] if e["axis"] == axis_name})
        for level in levels:
            row = [f"{level:g}"]
            for controller in controllers:
                entry = next((e for e in result["summary"] if e["axis"] == axis_name
                              and e["controller"] == controller and e["level"] == level), None)
                row.append(" / ".join(_cell(entry, n, d) for n, d in cells))
            lines.append("| " + " | ".join(row) + " |")
    if result.get("overall"):
        lines += ["", "## Every perturbed model", "",
                  "Success rate on the nominal model and over every perturbed model above "
                  "(each axis's levels but 0), mean [95% interval] over training seeds.", "",
                  "| controller | nominal | perturbed models | models |", "|---|---|---|---|"]
        for entry in result["overall"]:
            lines.append(f"| {entry['controller']} | "
                         f"{_share(entry.get('nominal_success'))} | "
                         f"{_share(entry.get('perturbed_success'))} | {entry['models']} |")
    if system == "pogo":
        lines += ["", f"A pogo jump succeeds at {result['success_fraction']:.0%} of the best "
                  "apex any controller reached on the same model."]
    lines += ["", "Figures: " + ", ".join(f"`{Path(p).name}`" for p in result["figures"]), ""]
    return "\n".join(lines)


def write(result: dict[str, Any], out: Path) -> dict[str, Any]:
    """The figures, robustness.md and robustness.json (last: a run that stops early leaves no
    JSON that claims more than was written)."""
    out.mkdir(parents=True, exist_ok=True)
    controllers = [c["label"] for c in result["controllers"]]
    result["figures"] = [str(figure(result["summary"], controllers, result["axes"], name,
                                    out / f"robustness_{name}.png"))
                         for name in SYSTEM_FIGURES[result["system"]]]
    atomic_write_text(out / "robustness.md", markdown(result))
    result["files"] = [*result["figures"], str(out / "robustness.md"),
                       str(out / "robustness.json")]
    atomic_write_text(out / "robustness.json", json.dumps(result, indent=1))
    return result
