"""A world that is not the model: the perturbation axes, each a change of existing config keys.

A perturbation is an axis and a level. ``perturbation_overrides(task, axis, level)`` turns it
into nested task-config overrides, so a perturbed model is built, validated and recorded like any
other config (``to_task_config(task, overrides)``). Both consumers go through it, so each axis
has one implementation: the robustness command (hydraulic_hop/robustness.py) evaluates policies
on perturbed models, and ``task.randomize`` (RandomizeConfig) draws a level per axis for every
training episode.

Levels: a *relative* axis scales its quantity to ``nominal * (1 + level)`` (level 0.1: 10%
more; the damping's x0.5 .. x3 is -0.5 .. 2); an *absolute* axis adds the level (a delay in
control steps, a noise level, a start offset). Each axis changes one physical quantity and keeps
the others: a heavier actuator keeps the spring's k and c (its natural frequency and damping
ratio, which the config holds, move), a stiffer spring keeps c.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, make_dataclass
from typing import Any

from hydraulic_hop.validation import ConfigError, unknown_name

RELATIVE, ABSOLUTE = "relative", "absolute"


@dataclass(frozen=True)
class Axis:
    name: str
    systems: tuple[str, ...]
    kind: str  # RELATIVE or ABSOLUTE
    label: str  # what the level is, for figures and tables
    levels: tuple[float, ...]  # the robustness command's default levels
    low: float  # the smallest level the model can take
    high: float  # the largest
    overrides: Callable[[Any, float], dict]  # (nominal TaskConfig, level) -> nested overrides
    integer: bool = False

    def check(self, level: float, what: str) -> None:
        if self.integer and float(level) != int(level):
            raise ConfigError(f"{what}={level} must be a whole number of steps for {self.name}")
        if not self.low <= level <= self.high:
            raise ConfigError(f"{what}={level} is outside what the model can take for "
                              f"{self.name}: [{self.low}, {self.high}] ({self.label})")


# -- pogo --------------------------------------------------------------------------------------
def _pogo_stiffness(task, level: float) -> dict:
    p = task.pogo
    return {"pogo": p.spring_settings(p.stiffness * (1.0 + level), p.damping, p.total_mass)}


def _pogo_damping(task, level: float) -> dict:
    p = task.pogo
    return {"pogo": {"damping_ratio": p.damping_ratio * (1.0 + level)}}


def _pogo_mass(key: str) -> Callable[[Any, float], dict]:
    def overrides(task, level: float) -> dict:
        p = task.pogo
        mass = getattr(p, key) * (1.0 + level)
        total = p.total_mass - getattr(p, key) + mass
        return {"pogo": {key: mass, **p.spring_settings(p.stiffness, p.damping, total)}}
    return overrides


def _scale(path: str, *keys: str) -> Callable[[Any, float], dict]:
    """Scale every ``keys`` of the config group at dotted ``path`` (under the task)."""
    def overrides(task, level: float) -> dict:
        node = task
        for part in path.split("."):
            node = getattr(node, part)
        tree: dict = {k: getattr(node, k) * (1.0 + level) for k in keys}
        for part in reversed(path.split(".")):
            tree = {part: tree}
        return tree
    return overrides


def _offset(path: str, key: str) -> Callable[[Any, float], dict]:
    def overrides(task, level: float) -> dict:
        node = task
        for part in path.split("."):
            node = getattr(node, part)
        tree: dict = {key: getattr(node, key) + level}
        for part in reversed(path.split(".")):
            tree = {part: tree}
        return tree
    return overrides


def _task_key(key: str, cast: type = float) -> Callable[[Any, float], dict]:
    return lambda task, level: {key: cast(getattr(task, key) + level)}


# -- leg ---------------------------------------------------------------------------------------
def _piston_area(task, level: float) -> dict:
    """Both piston areas (the cap side's and the annulus's) ``1 + level`` times as large: bore
    and rod scaled alike by its square root, so the cylinder's area ratio stays."""
    h = task.leg.hydraulics
    scale = math.sqrt(1.0 + level)
    return {"leg": {"hydraulics": {"bore": h.bore * scale, "rod": h.rod * scale}}}


def _start_posture(task, level: float) -> dict:
    """The knee bent ``level`` degrees more, the hip turned back half as much: with equal thigh
    and shank the foot stays under the hip while the stance deepens (level > 0) or rises."""
    model = task.leg.model
    knee = math.radians(level)
    return {"leg": {"model": {"initial_knee_angle": model.initial_knee_angle + knee,
                              "initial_hip_angle": model.initial_hip_angle - knee / 2.0}}}


_BOTH = ("pogo", "leg")
AXES: dict[str, Axis] = {a.name: a for a in (
    Axis("stiffness", ("pogo",), RELATIVE, "relative change of the spring's k",
         (-0.2, -0.1, 0.0, 0.1, 0.2), -0.9, 9.0, _pogo_stiffness),
    Axis("damping", ("pogo",), RELATIVE, "relative change of the spring's c",
         (-0.5, 0.0, 1.0, 2.0), -1.0, 99.0, _pogo_damping),
    Axis("rod_mass", ("pogo",), RELATIVE, "relative change of the rod's mass",
         (-0.2, -0.1, 0.0, 0.1, 0.2), -0.9, 9.0, _pogo_mass("rod_mass")),
    Axis("actuator_mass", ("pogo",), RELATIVE, "relative change of the actuator's mass",
         (-0.2, -0.1, 0.0, 0.1, 0.2), -0.9, 9.0, _pogo_mass("actuator_mass")),
    Axis("accel_limit", ("pogo",), RELATIVE, "relative change of the actuator's acceleration "
         "limit", (-0.2, -0.1, 0.0, 0.1, 0.2), -0.9, 9.0,
         _scale("pogo", "actuator_accel_limit")),
    Axis("speed_limit", ("pogo",), RELATIVE, "relative change of the actuator's speed limit",
         (-0.2, -0.1, 0.0, 0.1, 0.2), -0.9, 9.0, _scale("pogo", "actuator_speed_limit")),
    Axis("start_height", ("pogo",), ABSOLUTE, "start height above the rest state (m)",
         (-0.002, -0.001, 0.0, 0.001, 0.002), -0.02, 0.1, _offset("pogo", "start_height")),
    Axis("start_velocity", ("pogo",), ABSOLUTE, "start velocity of the rod (m/s)",
         (-0.1, -0.05, 0.0, 0.05, 0.1), -2.0, 2.0, _offset("pogo", "start_velocity")),
    Axis("start_actuator_position", ("pogo",), ABSOLUTE, "start position of the actuator from "
         "mid-stroke (m)", (-0.005, -0.0025, 0.0, 0.0025, 0.005), -0.0125, 0.0125,
         _offset("pogo", "start_actuator_position")),
    Axis("supply_pressure", ("leg",), RELATIVE, "relative change of the supply pressure",
         (-0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15), -0.9, 0.3,
         _scale("leg.hydraulics", "supply_pressure")),
    Axis("piston_area", ("leg",), RELATIVE, "relative change of both cylinders' piston areas",
         (-0.3, -0.15, 0.0, 0.15, 0.3), -0.9, 9.0, _piston_area),
    Axis("valve_bandwidth", ("leg",), RELATIVE, "relative change of the spool's natural "
         "frequency", (-0.3, -0.15, 0.0, 0.15, 0.3), -0.9, 9.0,
         _scale("leg.hydraulics", "spool_frequency_hz")),
    Axis("flow_gain", ("leg",), RELATIVE, "relative change of the valve's rated flow",
         (-0.2, -0.1, 0.0, 0.1, 0.2), -0.9, 9.0, _scale("leg.hydraulics", "rated_flow")),
    Axis("friction", ("leg",), RELATIVE, "relative change of the cylinders' viscous and "
         "Coulomb friction", (-0.5, -0.25, 0.0, 0.25, 0.5), -1.0, 9.0,
         _scale("leg.hydraulics", "viscous_friction", "coulomb_friction")),
    Axis("rig_mass", ("leg",), RELATIVE, "relative change of the rig's slider masses",
         (-0.15, -0.075, 0.0, 0.075, 0.15), -0.9, 9.0,
         _scale("leg.model", "rig_z_mass", "rig_x_mass")),
    Axis("leg_mass", ("leg",), RELATIVE, "relative change of the hip, thigh and shank masses",
         (-0.15, -0.075, 0.0, 0.075, 0.15), -0.9, 9.0,
         _scale("leg.model", "hip_mass", "thigh_mass", "shank_mass")),
    Axis("bulk_modulus", ("leg",), RELATIVE, "relative change of the oil's bulk modulus",
         (-0.5, -0.25, 0.0, 0.25, 0.5), -0.9, 9.0, _scale("leg.hydraulics", "bulk_modulus")),
    Axis("start_posture", ("leg",), ABSOLUTE, "knee bent further at the start (degrees; the "
         "hip turns back half as much)", (-6.0, -3.0, 0.0, 3.0, 6.0), -20.0, 20.0,
         _start_posture),
    Axis("delay", _BOTH, ABSOLUTE, "actuation delay (control steps; the leg's decisions)",
         (0, 1, 2), 0, 10, _task_key("action_delay", int), integer=True),
    Axis("observation_noise", _BOTH, ABSOLUTE, "noise on the policy's observation (std in its "
         "scaled units)", (0.0, 0.02, 0.05, 0.1), 0.0, 10.0, _task_key("observation_noise")),
)}


def axis(name: str, system: str | None = None) -> Axis:
    """The axis ``name`` (one of ``AXES``, of ``system`` when given); a one-line error
    otherwise."""
    names = [n for n, a in AXES.items() if system is None or system in a.systems]
    if name not in names:
        raise unknown_name(f"perturbation axis{'' if system is None else ' of the ' + system}",
                           name, names)
    return AXES[name]


def axes_of(system: str) -> list[str]:
    return [n for n, a in AXES.items() if system in a.systems]


def merge_overrides(into: dict, tree: dict) -> dict:
    for key, value in tree.items():
        if isinstance(value, dict):
            merge_overrides(into.setdefault(key, {}), value)
        else:
            into[key] = value
    return into


def replaced(node, tree: dict):
    """``node`` (a config dataclass) with the nested values of ``tree``, checked again by each
    dataclass's __post_init__: the schema's own range checks, at a fraction of a millisecond
    where an OmegaConf merge takes a tenth of a second (a randomized reset builds one per
    simulation)."""
    changes = {key: replaced(getattr(node, key), value) if isinstance(value, dict) else value
               for key, value in tree.items()}
    return dataclasses.replace(node, **changes)


def _applied(task, levels: dict[str, float] | Sequence[tuple[str, float]]) -> tuple[dict, Any]:
    items = list(levels.items()) if isinstance(levels, dict) else list(levels)
    overrides: dict = {}
    current = task
    for name, level in items:
        ax = axis(name, task.system)
        ax.check(level, f"{name} level")
        tree = ax.overrides(current, level)
        merge_overrides(overrides, tree)
        current = replaced(current, tree)
    return overrides, current


def perturbation_overrides(task, levels: dict[str, float] | Sequence[tuple[str, float]]
                           ) -> dict:
    """Nested task-config overrides for the axes at ``levels`` ({axis: level}) on top of the
    nominal ``task`` (a TaskConfig). Axes are applied in turn, each to the config the ones
    before it made, so each keeps what the others changed (a heavier actuator on a stiffer
    spring keeps the stiffer k)."""
    return _applied(task, levels)[0]


def perturbed_task(task, levels: dict[str, float]):
    """The TaskConfig of ``task`` with the axes at ``levels``, checked by the schemas."""
    return _applied(task, levels)[1]


# -- training on perturbed models --------------------------------------------------------------
def _randomize_fields() -> list:
    return [(name, list[float], field(default_factory=list)) for name in AXES]


def _check_randomize(self) -> None:
    for name in AXES:
        bounds = getattr(self, name)
        if not bounds:
            continue
        if len(bounds) != 2 or bounds[0] > bounds[1]:
            raise ConfigError(f"task.randomize.{name}={list(bounds)} must be [low, high] with "
                              "low <= high")
        for value in bounds:
            AXES[name].check(value, f"task.randomize.{name}")


RandomizeConfig = make_dataclass(
    "RandomizeConfig",
    _randomize_fields() + [("observe", bool, False)],
    namespace={"__post_init__": _check_randomize,
               "__doc__": "Each training episode's model, per simulation: every axis given a "
                          "[low, high] range (in its level units, config/perturb.py) draws its "
                          "level uniformly (the delay: a whole number of steps); axes left "
                          "empty stay nominal. ``observe``: the drawn levels are appended to "
                          "the policy's observation (so the policy may adapt to them); off, the "
                          "policy must cope without knowing them. Evaluations run the nominal "
                          "model."})
RandomizeConfig.__module__ = __name__


def randomized_axes(randomize) -> list[str]:
    """The axes a RandomizeConfig draws, in AXES order."""
    return [name for name in AXES if getattr(randomize, name)]
