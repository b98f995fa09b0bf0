"""What a finished run prints last: the few facts a person looks for, one per line."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def _duration(seconds: float) -> str:
    minutes, seconds = divmod(round(seconds), 60)
    return f"{minutes} min {seconds:02d} s" if minutes else f"{seconds} s"


def _target(summary: dict[str, Any]) -> str:
    target = summary.get("target") or []
    if not target:
        return ""
    parts = [f"h {target[0]:.2f} m"] + ([f"d {target[1]:.2f} m"] if len(target) > 1 else [])
    return "target " + ", ".join(parts)


def _success(summary: dict[str, Any]) -> str:
    success = summary["result_eval_success"]
    if success in (0.0, 1.0):
        return "yes" if success else "no"
    return f"{success:.0%} of the evaluation's episodes"  # leg_goal's grid of targets


def result_lines(summary: dict[str, Any], run_dir: str | Path) -> list[str]:
    """The run's last lines: task (and target), the result's return and which evaluation it is,
    success and landing (leg), apex, wall time and the run directory."""
    task = summary["task"] + (f"  ({_target(summary)})" if _target(summary) else "")
    if summary.get("algo") == "scripted":
        which = "the scripted jump, no learning"
    else:
        which = (f"{summary['result']} evaluation, at {summary['result_eval_frames']} of "
                 f"{summary['total_frames']} frames")
    lines = [f"task       {task}",
             f"result     return {summary['result_eval_return']:.4g} ({which})"]
    apex = summary["result_eval_apex"]
    if "result_eval_success" in summary:
        landing = summary.get("result_eval_landing_x", float("nan"))
        lines.append(f"success    {_success(summary)}")
        lines.append(f"apex       {apex:.3f} m (foot); landing {landing:+.3f} m from the start")
    else:
        lines.append(f"apex       {1e3 * apex:.1f} mm" if apex > 0 else "apex       none: it "
                     "never left the ground")
    if "result_design_natural_frequency_hz" in summary:  # a learned pogo design
        lines.append(f"design     spring {summary['result_design_natural_frequency_hz']:.2f} Hz "
                     f"(k {summary['result_design_stiffness_n_per_m']:.0f} N/m), damping ratio "
                     f"{summary['result_design_damping_ratio']:.3f}, actuator "
                     f"{summary['result_design_actuator_mass_kg']:.3f} kg")
    elif "result_design_supply_pressure_mpa" in summary:  # a learned leg design
        lines.append(f"design     supply pressure "
                     f"{summary['result_design_supply_pressure_mpa']:.2f} MPa")
    lines.append(f"wall time  {_duration(summary['wall_time_s'])}")
    lines.append(f"run dir    {Path(run_dir).resolve()}")
    return lines
