"""The report's robustness section (``python -m hydraulic_hop.report ... robustness=DIR_OR_JSON``):
robustness.json files of ``python -m hydraulic_hop.robustness``, one per task or target, in one
table. Per file and controller: the nominal model, every perturbed model (each axis's levels but
0) and one control step late, each as successes of episodes; then each controller's episodes
pooled over the files, so that paper A's six targets, one robustness run each, read as one rate.

The counts are episodes: a member (a training seed) on a model and perturbation seed is one.
The nominal model, which every axis repeats at its level 0, counts once per member and
perturbation seed."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

ROBUSTNESS_JSON = "robustness.json"
LATE_STEPS = 1.0  # the delay level the table shows: one control step (a leg decision)
# what the late column averages beside its successes, per system: (episode key, factor, unit)
LATE_MEASURE = {"leg": ("miss", 1e2, "cm"), "pogo": ("apex", 1e3, "mm")}


def load_results(specs: Sequence[str | Path]) -> list[tuple[Path, dict[str, Any]]]:
    """The robustness results named (the report's ``robustness=``): robustness.json files, or
    dirs searched for them; a missing or malformed one is a one-line ReportError naming it."""
    from hydraulic_hop.analysis.runs import ReportError, read_named_json

    found = read_named_json(specs, "robustness", ROBUSTNESS_JSON)
    for file, data in found:
        if not (isinstance(data, dict) and data.get("system") in LATE_MEASURE
                and isinstance(data.get("controllers"), list)
                and isinstance(data.get("episodes"), list)):
            raise ReportError(f"robustness {str(file)!r} lacks its system, controllers or "
                              f"episodes: not a {ROBUSTNESS_JSON} of python -m "
                              "hydraulic_hop.robustness")
    return found


def _label(result: Mapping[str, Any]) -> str:
    """The task, and its target where it has one (a leg run per target)."""
    target = result.get("target")
    if not target:
        return result["task"]
    return f"{result['task']} ({', '.join(f'{v:g}' for v in target)} m)"


def _count(episodes: Sequence[Mapping[str, Any]]) -> list[int]:
    return [sum(float(e["success"]) > 0.5 for e in episodes), len(episodes)]


def _nominal(episodes: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """One episode per member and perturbation seed on the nominal model (level 0 of the
    first axis that has it): every axis repeats that model."""
    first = next((e["axis"] for e in episodes if float(e["level"]) == 0.0), None)
    return [e for e in episodes if e["axis"] == first and float(e["level"]) == 0.0]


def _entry(result: Mapping[str, Any], controller: Mapping[str, Any]) -> dict[str, Any]:
    episodes = [e for e in result["episodes"]
                if e["controller"] == controller["label"] and e.get("success") is not None]
    late = [e for e in episodes if e["axis"] == "delay" and float(e["level"]) == LATE_STEPS]
    key, factor, _ = LATE_MEASURE[result["system"]]
    measured = [float(e[key]) for e in late if e.get(key) is not None]
    return {"task": _label(result), "system": result["system"],
            "controller": controller["label"], "kind": controller.get("kind", ""),
            "members": len(controller.get("members", [])),
            "nominal": _count(_nominal(episodes)),
            "perturbed": _count([e for e in episodes if float(e["level"]) != 0.0]),
            "late": _count(late) if late else None,
            "late_measure": factor * sum(measured) / len(measured) if measured else None}


def _pooled(entries: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Each controller label's counts summed over the files it appears in."""
    pooled: dict[str, dict[str, Any]] = {}
    for e in entries:
        row = pooled.setdefault(e["controller"], {
            "controller": e["controller"], "files": 0, "nominal": [0, 0], "perturbed": [0, 0],
            "late": None})
        row["files"] += 1
        for name in ("nominal", "perturbed"):
            row[name] = [a + b for a, b in zip(row[name], e[name], strict=True)]
        if e["late"] is not None:
            row["late"] = [a + b for a, b in zip(row["late"] or [0, 0], e["late"], strict=True)]
    return list(pooled.values())


def robustness_rows(found: Sequence[tuple[Path, Mapping[str, Any]]]) -> dict[str, Any]:
    """report.json's robustness section: each file with its command, a row per file and
    controller, and the controllers pooled over the files."""
    entries = [_entry(result, c) for _, result in found for c in result["controllers"]]
    return {"files": [{"file": str(file), "command_line": result.get("command_line", ""),
                       "task": _label(result)} for file, result in found],
            "rows": entries, "pooled": _pooled(entries) if len(found) > 1 else []}


def _of(count: Sequence[int] | None, share: bool = True) -> str:
    if count is None or count[1] == 0:
        return "-"
    text = f"{count[0]} of {count[1]}"
    return text + (f" ({count[0] / count[1]:.0%})" if share else "")


def report_markdown(section: Mapping[str, Any] | None) -> list[str]:
    """The report's robustness section: the table, then each file's command."""
    if not section or not section.get("rows"):
        return []
    lines = ["## Robustness: successes on the nominal and the perturbed models", "",
             "Episodes that succeed (the leg: within the target's tolerance; the pogo: at the "
             "robustness command's share of the best apex on the same model), a member (training "
             "seed) on a model being one episode; perturbed models are every axis's levels but "
             "0; one step late is the delay axis at 1 control step, beside its mean miss (leg) "
             "or apex (pogo).", "",
             "| task | controller | members | nominal model | perturbed models | one step late |",
             "|---|---|---|---|---|---|"]
    for e in section["rows"]:
        late = _of(e["late"], share=False)
        if e["late_measure"] is not None:
            unit = LATE_MEASURE[e["system"]][2]
            late += f", {e['late_measure']:.1f} {unit}"
        lines.append(f"| {e['task']} | {e['controller']} | {e['members']} | "
                     f"{_of(e['nominal'], share=False)} | {_of(e['perturbed'])} | {late} |")
    for p in section["pooled"]:
        lines.append(f"| all {p['files']} | {p['controller']} | | {_of(p['nominal'])} | "
                     f"**{_of(p['perturbed'])}** | {_of(p['late'])} |")
    lines += ["", "From:", ""]
    lines += [f"- {f['task']}: `{f['file']}` (`{f['command_line']}`)" for f in section["files"]]
    return lines + [""]
