"""leg_obstacles policies on courses they never trained on: a seeded set of generated courses, or
the run's own course with its boxes moved, one deterministic episode each.

A course is cleared by leg_obstacles's own rule (a landing past the end line, no collision, no
fall). Each episode is sampled every 1 ms (LegSubstepRecorder, which changes nothing it
records), so that the clearance over each box (the foot's lowest height above the box's top
while over it) and each hop's apex come from the foot path, as the report's course table reads
them from a recording (analysis/leg_report.py's ``course_hops``).
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from hydraulic_hop.analysis.controllers import Controller
from hydraulic_hop.analysis.leg_report import course_hops
from hydraulic_hop.analysis.plotting import DPI, pyplot
from hydraulic_hop.analysis.stats import CONFIDENCE
from hydraulic_hop.config import TaskConfig
from hydraulic_hop.config.courses import CoursesConfig
from hydraulic_hop.files import atomic_write_text
from hydraulic_hop.tasks.course import Course, generate, load_courses, moved

COURSES_JSON = "courses.json"
GENERATED, MOVED = "generated", "moved"
# what courses.json keeps of the episodes courses_paths.png draws
PATH_KEYS = ("cleared", "collided", "foot_x", "foot_height")
RECORD_EVERY = 2  # physics substeps between foot samples: 1 ms at the leg's 0.5 ms step


def course_set(cfg: CoursesConfig, task: TaskConfig) -> list[Course]:
    """The courses of ``cfg.set``: drawn from the set's seed alone (a generated or moved set),
    so the same config gives the same courses; or a file's."""
    rng = np.random.default_rng(cfg.seed)
    if cfg.set == GENERATED:
        return [generate(cfg.course_ranges, rng) for _ in range(cfg.n)]
    if cfg.set == MOVED:
        base = Course.of_task(task)
        return [moved(base, rng, cfg.shift, cfg.lift) for _ in range(cfg.n)]
    return load_courses(cfg.set)


def run_course(controller: Controller, course: Course, seed: int) -> dict[str, Any]:
    """The controller's (one run's) deterministic episode on ``course``: cleared or not, how it
    ended, the clearance over each box, each hop's apex, its oil and energy, and the foot path."""
    from hydraulic_hop.analysis.robustness import apply_overrides
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.rollouts import leg_episode_metrics, run_episode
    from hydraulic_hop.recording.leg_substeps import LegSubstepRecorder

    member = controller.members[0]
    task = apply_overrides(member.task, course.overrides(member.task))
    env = make_env_from_config(task, seed=seed)
    try:
        with LegSubstepRecorder(env, every=RECORD_EVERY) as recorder:
            episode = run_episode(env, member.policy_for(env))
        foot = recorder.arrays()["foot_position"]
    finally:
        env.close()
    metrics = leg_episode_metrics(episode, task)
    nxt = episode["next"]
    hops = course_hops(foot[:, 0], foot[:, 1], course.boxes, task.leg.takeoff_height)
    return {"cleared": bool(metrics["success"]), "collided": bool(metrics["collided"]),
            "fell": bool(nxt["fell"][-1]), "end_x": float(foot[-1, 0]),
            "boxes_passed": sum(c is not None for c in hops["clearance_m"]), **hops,
            "supply_volume_l": metrics["supply_volume_l"],
            "hydraulic_energy_j": metrics["hydraulic_energy_j"],
            "foot_x": foot[:, 0].tolist(), "foot_height": foot[:, 1].tolist()}


def measure(controllers: Sequence[Controller], courses: Sequence[Course], seed: int,
            progress: bool, log: IO[str] | None = None) -> dict[str, list[dict[str, Any]]]:
    """Every controller on every course: {label: one row per course}, each row also written to
    ``log`` (JSON lines) as it is done."""
    from tqdm.auto import tqdm

    rows: dict[str, list[dict[str, Any]]] = {c.label: [] for c in controllers}
    with tqdm(total=len(controllers) * len(courses), unit="course", dynamic_ncols=True,
              desc="courses", disable=not progress) as bar:
        for controller in controllers:
            for k, course in enumerate(courses):
                bar.set_postfix_str(f"{controller.label}: course {k}", refresh=False)
                row = {"course": k, **run_course(controller, course, seed)}
                rows[controller.label].append(row)
                if log is not None:
                    log.write(json.dumps({"controller": controller.label,
                                          **{key: v for key, v in row.items()
                                             if key not in ("foot_x", "foot_height")}}) + "\n")
                    log.flush()
                bar.update(1)
    return rows


def _wilson(k: int, n: int) -> list[float]:
    from scipy.stats import binomtest

    interval = binomtest(k, n).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return [float(interval.low), float(interval.high)]


def _quartiles(values: Sequence[float]) -> list[float] | None:
    return [float(q) for q in np.percentile(values, [25, 50, 75])] if values else None


def summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One controller over the set: the share cleared (Wilson 95% interval), the courses whose
    first box its foot got over with room (clearance above 0), the boxes it got over per
    course, collisions and falls, the clearance over every box it got over (quartiles), and the
    median hop apex, oil and energy per hop of the cleared courses."""
    n = len(rows)
    cleared = [r for r in rows if r["cleared"]]
    clearances = [c for r in rows for c in r["clearance_m"] if c is not None]
    per_hop = [(r["supply_volume_l"] / len(r["hop_apex_m"]),
                r["hydraulic_energy_j"] / len(r["hop_apex_m"]))
               for r in cleared if r["hop_apex_m"]]
    first = sum(1 for r in rows if r["clearance_m"] and r["clearance_m"][0] is not None
                and r["clearance_m"][0] > 0.0)
    return {"courses": n, "cleared": len(cleared), "cleared_share": len(cleared) / n,
            "first_box_cleared": first,
            "mean_boxes_passed": statistics.mean(r["boxes_passed"] for r in rows),
            "cleared_interval": _wilson(len(cleared), n),
            "collided": sum(r["collided"] for r in rows), "fell": sum(r["fell"] for r in rows),
            "clearance_quartiles_m": _quartiles(clearances),
            "median_hop_apex_m": (statistics.median([a for r in cleared for a in r["hop_apex_m"]])
                                  if cleared else None),
            "median_oil_per_hop_l": statistics.median([o for o, _ in per_hop]) if per_hop
            else None,
            "median_energy_per_hop_j": statistics.median([e for _, e in per_hop]) if per_hop
            else None}


# ----------------------------------------------------------------------------------------------
# Outputs


def _cm(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}"


def set_sentence(cfg: Mapping[str, Any], count: int) -> str:
    """What the set is: its kind, size and seed."""
    return {GENERATED: f"{cfg['n']} courses generated from seed {cfg['seed']} (ranges: "
                       + ", ".join(f"{k} {v}" for k, v in cfg["course_ranges"].items()) + ")",
            MOVED: f"the run's course, {cfg['n']} times with every box moved by up to "
                   f"{cfg['shift']:g} m and its height changed by up to {cfg['lift']:g} m "
                   f"(seed {cfg['seed']})"}.get(cfg["set"], f"the {count} courses of "
                                                            f"`{cfg['set']}`")


_TABLE_HEAD = ["| run | cleared | 95% interval | first box cleared | boxes passed, mean | "
               "collisions | falls | clearance q1 / median / q3 [cm] | hop apex [m] | "
               "oil per hop [L] | energy per hop [J] |",
               "|---|---|---|---|---|---|---|---|---|---|---|"]


def summary_lines(summaries: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The table: a row per run (courses.md's and the report's)."""
    lines = list(_TABLE_HEAD)
    for label, s in summaries.items():
        q = s["clearance_quartiles_m"] or [None] * 3
        apex, oil, energy = (s["median_hop_apex_m"], s["median_oil_per_hop_l"],
                             s["median_energy_per_hop_j"])
        lines.append(
            f"| {label} | {s['cleared']} of {s['courses']} | "
            f"{s['cleared_interval'][0]:.0%}-{s['cleared_interval'][1]:.0%} | "
            f"{s['first_box_cleared']} | {s['mean_boxes_passed']:.2f} | {s['collided']} | "
            f"{s['fell']} | {' / '.join(_cm(v) for v in q)} | "
            f"{'-' if apex is None else f'{apex:.2f}'} | "
            f"{'-' if oil is None else f'{oil:.3f}'} | "
            f"{'-' if energy is None else f'{energy:.0f}'} |")
    return lines


def markdown(result: Mapping[str, Any]) -> str:
    cfg = result["config"]
    what = set_sentence(cfg, len(result["courses"]))
    lines = ["# Leg policies on courses they never trained on", "",
             f"`{result['command_line']}`", "",
             f"The set: {what}. One deterministic episode per run and course; cleared = a "
             "landing past the end line without a collision or a fall. Clearance: the foot's "
             "lowest height above a box's top while over it, over every box a run got over "
             "(quartiles); hop apex, oil and energy per hop: medians over the cleared "
             "courses.", "", *summary_lines(result["summary"])]
    figure = (f" Figure: `courses_paths.png` (the first {paths_count(result)} courses, each "
              "run's foot path)." if paths_count(result) else "")
    lines += ["", f"The courses are in `{COURSES_JSON}` (\"courses\"); `set=<that file>` runs "
              f"them again.{figure}", ""]
    return "\n".join(lines)


def paths_count(result: Mapping[str, Any]) -> int:
    """How many courses ``result["paths"]`` holds every run's foot path over (0: none saved)."""
    return min((len(rows) for rows in (result.get("paths") or {}).values()), default=0)


def paths_figure(result: Mapping[str, Any], out: Path) -> Path | None:
    """The courses ``result["paths"]`` holds, each with its boxes, end line and every run's foot
    path; None where it holds none."""
    count, paths = paths_count(result), result.get("paths") or {}
    if count == 0:
        return None
    plt = pyplot()
    courses = result["courses"][:count]
    fig, grid = plt.subplots(len(courses), 1, figsize=(9.0, 2.2 * len(courses)), squeeze=False,
                             constrained_layout=True)
    for k, course in enumerate(courses):
        ax = grid[k, 0]
        for x, h, w in course["boxes"]:
            ax.add_patch(plt.Rectangle((x - w / 2, 0.0), w, h, color="0.55"))
        ax.axvline(course["end"], color="k", ls="--", lw=0.8)
        for label, rows in paths.items():
            row = rows[k]
            mark = "cleared" if row["cleared"] else ("collision" if row["collided"] else "missed")
            ax.plot(row["foot_x"], row["foot_height"], lw=1, label=f"{label} ({mark})")
        ax.set_title(f"course {k}", fontsize=9)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("foot height [m]", fontsize=8)
        ax.set_xlim(-0.5, course["end"] + 0.8)
        ax.set_ylim(bottom=0.0)
        ax.legend(fontsize=6, loc="upper right")
    fig.suptitle("Foot paths over courses the policies never trained on (end line dashed)")
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out


def write(result: dict[str, Any], out: Path) -> dict[str, Any]:
    """courses_paths.png, courses.md and COURSES_JSON (last: a run stopped early leaves no JSON
    that claims more than was written)."""
    out.mkdir(parents=True, exist_ok=True)
    figure = paths_figure(result, out / "courses_paths.png")
    result["figures"] = [str(figure)] if figure is not None else []
    atomic_write_text(out / "courses.md", markdown(result))
    result["files"] = [*result["figures"], str(out / "courses.md"), str(out / COURSES_JSON)]
    atomic_write_text(out / COURSES_JSON, json.dumps(_finite(result), indent=1))
    return result


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def load_course_sets(specs: Sequence[str | Path]) -> list[tuple[Path, dict[str, Any]]]:
    """The course sets named (the report's ``courses=``): courses.json files, or dirs searched
    for them; a missing or malformed one is a one-line ReportError naming it."""
    from hydraulic_hop.analysis.runs import ReportError, read_named_json

    found = read_named_json(specs, "courses", COURSES_JSON)
    for file, data in found:
        if not isinstance(data, dict) or not {"config", "courses", "summary"} <= data.keys():
            raise ReportError(f"courses {str(file)!r} lacks its config, courses or summary: "
                              f"not a {COURSES_JSON} of python -m hydraulic_hop.courses")
    return found


def report_markdown(sets: Sequence[Mapping[str, Any]]) -> list[str]:
    """The report's section: each set's table, with its command."""
    if not sets:
        return []
    lines = ["## The obstacle course: courses the policies never trained on", ""]
    for entry in sets:
        lines += [f"From `{entry['file']}` (`{entry['command_line']}`): "
                  + set_sentence(entry["config"], entry["count"]) + ".", "",
                  *summary_lines(entry["summary"]), ""]
    return lines
