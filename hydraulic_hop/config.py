"""Typed configuration schemas (Hydra structured configs) and their range checks.

Every number the simulation or the learner uses lives here or in conf/*.yaml, which fill these
schemas. Range checks run in ``__post_init__``, i.e. when a composed config is turned into these
dataclasses with ``OmegaConf.to_object``; a bad value fails with a ``ConfigError`` naming it.
"""

from __future__ import annotations

import math
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
from omegaconf import MISSING, DictConfig, OmegaConf

from hydraulic_hop.physics import kinematics
from hydraulic_hop.physics.kinematics import STROKE_MAX, STROKE_MIN, CylinderGeometry
from hydraulic_hop.validation import ConfigError, check_choice, check_range

__all__ = ["ConfigError", "check_choice", "check_range", "HydraulicConfig", "LegConfig"]

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


# --------------------------------------------------------------------------------------------
# Hydraulic leg: the MuJoCo model (physics/leg_model.py) and the valves and cylinders
# (physics/hydraulics.py, whose docstring derives these defaults)

_INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")  # MuJoCo's, for leg.integrator


@dataclass
class LegConfig:
    """Single hydraulic leg on an x/z rig (DESIGN 1a). Lengths m, masses kg, angles rad."""

    # -- links
    thigh_length: float = kinematics.THIGH_LENGTH  # L1
    shank_length: float = kinematics.SHANK_LENGTH  # L2
    thigh_mass: float = 2.64  # hyq-description upper leg
    shank_mass: float = 0.88  # hyq-description lower leg (incl. foot)
    hip_mass: float = 2.93  # hyq-description hip assembly, rides on the z slider
    rig_z_mass: float = 3.0  # vertical slider carrying the hip (moves in x and z)
    rig_x_mass: float = 1.0  # x carriage (moves in x only); rig total ~4 kg as HyQ's slider
    thigh_radius: float = 0.025  # link cylinder radius: rod inertia and obstacle collisions
    shank_radius: float = 0.015
    foot_radius: float = 0.02
    # -- contact (foot-ground, foot/links-obstacles)
    friction: float = 0.9  # rubber on floor
    contact_timeconst: float = 0.004  # s, solref[0]; >= 2 physics steps
    contact_dampratio: float = 1.0  # solref[1]
    contact_dmin: float = 0.95  # solimp[0]
    contact_dmax: float = 0.99  # solimp[1]
    contact_width: float = 0.001  # m, solimp[2]
    limit_timeconst: float = 0.001  # s, solref of the joint and tendon end stops
    # m: the cylinder (tendon) stops act from this far inside the stroke, so that their soft
    # penetration under landing impacts stays inside 0.201-0.261 m (measured: < 1 mm).
    limit_margin: float = 0.001
    # -- physics
    physics_timestep: float = 0.0005
    gravity: float = 9.81
    integrator: str = "implicitfast"
    joint_damping: float = 0.0  # N m s/rad at hip and knee (friction is in the hydraulics)
    joint_armature: float = 0.0  # kg m^2
    rig_damping: float = 0.0  # N s/m on both rig slides
    # m, the x carriage's end stops about its start: a test rig's rail ends (the obstacle
    # course's last box ends at 3.5 m); without them random hops ran the rig 29.5 m away (soak)
    rail_min: float = -1.5
    rail_max: float = 6.0
    # -- initial stance (crouch, foot under the hip, on the ground)
    # A deep crouch, foot 0.38 m below the hip: the jump can push at once.
    initial_hip_angle: float = math.radians(-57.0)  # q1
    initial_knee_angle: float = math.radians(114.0)  # q2
    # -- cylinders: kinematics.CylinderGeometry (a, b, phi0) and the stroke
    hip_cylinder_a: float = kinematics.HIP_CYLINDER.a
    hip_cylinder_b: float = kinematics.HIP_CYLINDER.b
    hip_cylinder_phi0: float = kinematics.HIP_CYLINDER.phi0
    knee_cylinder_a: float = kinematics.KNEE_CYLINDER.a
    knee_cylinder_b: float = kinematics.KNEE_CYLINDER.b
    knee_cylinder_phi0: float = kinematics.KNEE_CYLINDER.phi0
    cylinder_min_length: float = kinematics.STROKE_MIN
    cylinder_max_length: float = kinematics.STROKE_MAX
    # Direction of the cylinder base from its joint, counter-clockwise from +x in the proximal
    # body's (x, z) frame (hip: the hip body, knee: the thigh); the rod eye sits at mount + phi0
    # in the distal body. Any value gives the same length law; these place the hip cylinder
    # behind the hip and the knee cylinder along the thigh.
    hip_cylinder_mount: float = math.pi
    knee_cylinder_mount: float = math.pi / 2

    def __post_init__(self) -> None:
        for name in ("thigh_length", "shank_length"):
            check_range(f"leg.{name}", getattr(self, name), 0.0, 2.0, low_open=True)
        for name in ("thigh_mass", "shank_mass", "hip_mass", "rig_z_mass", "rig_x_mass"):
            check_range(f"leg.{name}", getattr(self, name), 0.0, 200.0, low_open=True)
        for name in ("thigh_radius", "shank_radius", "foot_radius"):
            check_range(f"leg.{name}", getattr(self, name), 0.0, 0.2, low_open=True)
        check_range("leg.friction", self.friction, 0.0, 5.0, low_open=True)
        check_range("leg.physics_timestep", self.physics_timestep, 1e-6, 0.01)
        # MuJoCo's soft constraints need timeconst >= 2 timesteps to stay stable.
        check_range("leg.limit_margin", self.limit_margin, 0.0, 0.005)
        for name in ("contact_timeconst", "limit_timeconst"):
            check_range(f"leg.{name}", getattr(self, name), 2.0 * self.physics_timestep, 1.0)
        check_range("leg.contact_dampratio", self.contact_dampratio, 0.0, 10.0, low_open=True)
        for name in ("contact_dmin", "contact_dmax"):
            check_range(f"leg.{name}", getattr(self, name), 1e-4, 0.9999)
        check_range("leg.contact_width", self.contact_width, 0.0, 1.0, low_open=True)
        check_range("leg.gravity", self.gravity, 0.0, 100.0)
        check_choice("leg.integrator", self.integrator, _INTEGRATORS)
        if not self.rail_min < 0.0 < self.rail_max:
            raise ConfigError(f"leg.rail_min={self.rail_min} and leg.rail_max={self.rail_max} "
                              "must enclose the start, 0")
        for name in ("joint_damping", "joint_armature", "rig_damping"):
            check_range(f"leg.{name}", getattr(self, name), 0.0, 1e6)
        for name in ("hip_cylinder_a", "hip_cylinder_b", "knee_cylinder_a", "knee_cylinder_b",
                     "cylinder_min_length", "cylinder_max_length"):
            check_range(f"leg.{name}", getattr(self, name), 0.0, 2.0, low_open=True)
        for name in ("hip_cylinder_phi0", "knee_cylinder_phi0", "hip_cylinder_mount",
                     "knee_cylinder_mount"):
            check_range(f"leg.{name}", getattr(self, name), -2.0 * math.pi, 2.0 * math.pi)
        if self.cylinder_min_length >= self.cylinder_max_length:
            raise ConfigError(f"leg.cylinder_min_length={self.cylinder_min_length} must be below "
                              f"leg.cylinder_max_length={self.cylinder_max_length}")
        for joint in ("hip", "knee"):
            try:
                self._geometry(joint)
            except ValueError as err:
                raise ConfigError(f"leg.{joint}_cylinder_a/b/phi0 with the stroke "
                                  f"leg.cylinder_min_length..leg.cylinder_max_length: {err}") from err
        # The initial stance must lie inside the joint ranges the strokes imply.
        for name, joint in (("initial_hip_angle", "hip"), ("initial_knee_angle", "knee")):
            lo, hi = kinematics.joint_range(self._geometry(joint))
            check_range(f"leg.{name}", getattr(self, name), lo, hi)

    def _geometry(self, joint: str) -> CylinderGeometry:
        return CylinderGeometry(a=getattr(self, f"{joint}_cylinder_a"),
                                b=getattr(self, f"{joint}_cylinder_b"),
                                phi0=getattr(self, f"{joint}_cylinder_phi0"),
                                l_min=self.cylinder_min_length, l_max=self.cylinder_max_length)

    @property
    def hip_cylinder(self) -> CylinderGeometry:
        return self._geometry("hip")

    @property
    def knee_cylinder(self) -> CylinderGeometry:
        return self._geometry("knee")

    @property
    def hip_range(self) -> tuple[float, float]:
        """(q1_min, q1_max) [rad] from the hip cylinder's stroke."""
        return kinematics.joint_range(self.hip_cylinder)

    @property
    def knee_range(self) -> tuple[float, float]:
        """(q2_min, q2_max) [rad] from the knee cylinder's stroke."""
        return kinematics.joint_range(self.knee_cylinder)

    @property
    def total_mass(self) -> float:
        return self.rig_x_mass + self.rig_z_mass + self.hip_mass + self.thigh_mass + self.shank_mass

    def stance_hip_height(self, q1: float | None = None, q2: float | None = None) -> float:
        """Hip height [m] with the foot sphere resting on the ground at joint angles (q1, q2)."""
        q1 = self.initial_hip_angle if q1 is None else q1
        q2 = self.initial_knee_angle if q2 is None else q2
        _, z = kinematics.forward_kinematics(q1, q2, l1=self.thigh_length, l2=self.shank_length)
        return float(-z) + self.foot_radius


@dataclass
class HydraulicConfig:
    """HyQ-class valve + cylinder parameters (DESIGN 1a). SI units throughout."""

    bore: float = 0.016  # m, piston diameter
    rod: float = 0.010  # m, rod diameter
    stroke_min: float = STROKE_MIN  # m, cylinder length fully retracted
    stroke_max: float = STROKE_MAX  # m, cylinder length fully extended
    supply_pressure: float = 16.0e6  # Pa, ps
    tank_pressure: float = 0.1e6  # Pa, pt
    bulk_modulus: float = 1.4e9  # Pa, beta
    oil_density: float = 800.0  # kg/m^3 (only for the equivalent orifice area)
    dead_volume_a: float = 2.0e-6  # m^3, V0A: clearance + manifold passages + line, A side
    dead_volume_b: float = 2.0e-6  # m^3, V0B, B (rod) side
    rated_flow: float = 7.5 / 60000.0  # m^3/s (7.5 L/min) at full spool opening
    rated_pressure_drop: float = 7.0e6  # Pa, at which rated_flow is specified
    rated_drop_convention: str = "total"  # "total": both lands (35 bar/edge); "per_edge"
    spool_frequency_hz: float = 100.0  # spool natural frequency
    spool_damping: float = 0.7  # spool damping ratio
    viscous_friction: float = 700.0  # N s/m, fv
    coulomb_friction: float = 20.0  # N, Fc
    coulomb_velocity: float = 0.01  # m/s, vc: Fc tanh(x'/vc) smoothing band
    leakage: float = 1.7e-13  # m^3/(s Pa), Cl, across the piston
    laminar_pressure: float = 2.0e4  # Pa, dl: laminar region of the signed square root
    relief_pressure: float = 21.0e6  # Pa, port relief valves open above this
    relief_conductance: float = 1.25e-10  # m^3/(s Pa); 0 disables the relief valves
    anticavitation_conductance: float = 1.0e-8  # m^3/(s Pa); 0 disables the check valves
    anticavitation_pressure: float = 0.05e6  # Pa, check valves (tank -> chamber) open below
    pressure_min: float = 0.0  # Pa, safety clip (vapour pressure of the oil ~ 0)
    pressure_max: float = 24.0e6  # Pa, safety clip (1.5 ps)
    integrator: str = "ros2"  # pressure sub-step: "ros2" (2nd order) or "euler" (1st order)
    substeps: int = 1  # minimum number of hydraulic sub-steps per physics step
    max_substep: float = 5.0e-4  # s; more sub-steps are used when dt exceeds this

    def __post_init__(self) -> None:
        p = "hydraulics."
        check_range(p + "bore", self.bore, 1e-3, 0.5)
        check_range(p + "rod", self.rod, 0.0, self.bore, low_open=True, high_open=True)
        check_range(p + "stroke_min", self.stroke_min, 0.0, 10.0, low_open=True)
        check_range(p + "stroke_max", self.stroke_max, self.stroke_min, 10.0, low_open=True)
        check_range(p + "tank_pressure", self.tank_pressure, 0.0, 1e8)
        check_range(p + "supply_pressure", self.supply_pressure, self.tank_pressure, 1e8,
                    low_open=True)
        check_range(p + "bulk_modulus", self.bulk_modulus, 1e7, 1e11)
        check_range(p + "oil_density", self.oil_density, 100.0, 5000.0)
        check_range(p + "dead_volume_a", self.dead_volume_a, 1e-9, 1e-2)
        check_range(p + "dead_volume_b", self.dead_volume_b, 1e-9, 1e-2)
        check_range(p + "rated_flow", self.rated_flow, 0.0, 1.0, low_open=True)
        check_range(p + "rated_pressure_drop", self.rated_pressure_drop, 1e4, 1e8)
        check_choice(p + "rated_drop_convention", self.rated_drop_convention,
                     ("total", "per_edge"))
        check_range(p + "spool_frequency_hz", self.spool_frequency_hz, 0.1, 1e4)
        check_range(p + "spool_damping", self.spool_damping, 0.0, 5.0, low_open=True)
        check_range(p + "viscous_friction", self.viscous_friction, 0.0, 1e6)
        check_range(p + "coulomb_friction", self.coulomb_friction, 0.0, 1e5)
        check_range(p + "coulomb_velocity", self.coulomb_velocity, 1e-6, 10.0)
        check_range(p + "leakage", self.leakage, 0.0, 1e-9)
        check_range(p + "laminar_pressure", self.laminar_pressure, 1.0,
                    0.01 * self.rated_pressure_drop)
        check_range(p + "relief_pressure", self.relief_pressure, self.supply_pressure, 1e9)
        check_range(p + "relief_conductance", self.relief_conductance, 0.0, 1e-6)
        check_range(p + "anticavitation_conductance", self.anticavitation_conductance, 0.0, 1e-6)
        check_range(p + "pressure_min", self.pressure_min, 0.0, self.tank_pressure)
        check_range(p + "pressure_max", self.pressure_max, self.supply_pressure, 1e9,
                    low_open=True)
        check_range(p + "anticavitation_pressure", self.anticavitation_pressure,
                    self.pressure_min, self.tank_pressure)
        check_choice(p + "integrator", self.integrator, ("ros2", "euler"))
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int):
            raise ConfigError(f"{p}substeps={self.substeps!r} must be an integer")
        check_range(p + "substeps", self.substeps, 1, 10000)
        check_range(p + "max_substep", self.max_substep, 1e-7, 0.1)

    # ---- derived quantities
    @property
    def stroke(self) -> float:
        """S = stroke_max - stroke_min [m]."""
        return self.stroke_max - self.stroke_min

    @property
    def AA(self) -> float:
        """Piston (cap side) area [m^2]."""
        return 0.25 * math.pi * self.bore ** 2

    @property
    def AB(self) -> float:
        """Annulus (rod side) area [m^2]."""
        return 0.25 * math.pi * (self.bore ** 2 - self.rod ** 2)

    @property
    def edge_rated_drop(self) -> float:
        """Pressure drop per metering edge at which rated_flow passes [Pa]."""
        if self.rated_drop_convention == "total":
            return 0.5 * self.rated_pressure_drop
        return self.rated_pressure_drop

    @property
    def Kv(self) -> float:
        """Valve coefficient [m^3/(s Pa^0.5)]: Q = Kv xv sqrt(dp_edge)."""
        return self.rated_flow / math.sqrt(self.edge_rated_drop)

    @property
    def orifice_area(self) -> float:
        """Equivalent full-open metering area per edge with Cd = 0.61 [m^2] (information)."""
        return self.Kv / (0.61 * math.sqrt(2.0 / self.oil_density))

    @property
    def spool_omega(self) -> float:
        return 2.0 * math.pi * self.spool_frequency_hz

    def extension(self, length: Any) -> np.ndarray:
        """Piston extension x = length - stroke_min."""
        return np.asarray(length, dtype=float) - self.stroke_min

    def chamber_volumes(self, extension: Any) -> tuple[np.ndarray, np.ndarray]:
        """(VA, VB) [m^3] at extension x (clipped to [0, S])."""
        x = np.clip(np.asarray(extension, dtype=float), 0.0, self.stroke)
        return self.dead_volume_a + self.AA * x, self.dead_volume_b + self.AB * (self.stroke - x)

    def hydraulic_stiffness(self, extension: Any) -> np.ndarray:
        """Oil-column stiffness beta (AA^2/VA + AB^2/VB) [N/m] (closed valve)."""
        va, vb = self.chamber_volumes(extension)
        return self.bulk_modulus * (self.AA ** 2 / va + self.AB ** 2 / vb)

    def balanced_pressures(self, load_force: Any = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Rest pressures that produce ``load_force`` (N, extending) with pA + pB = ps + pt.

        pA + pB = ps + pt is the null condition of a zero-lapped valve whose two edges leak alike:
        at zero load both chambers sit 'mid-level' (pA = 6.10 MPa, pB = 10.00 MPa for the default
        areas; pA AA = pB AB).  Forces beyond what [pt, ps] can produce are clamped.
        """
        ps, pt, aa, ab = self.supply_pressure, self.tank_pressure, self.AA, self.AB
        f = np.asarray(load_force, dtype=float)
        pa = np.clip(((ps + pt) * ab + f) / (aa + ab), pt, ps)
        # = ps + pt - pa unless pa was clamped; then re-balance as far as [pt, ps] allows
        pb = np.clip((pa * aa - f) / ab, pt, ps)
        return pa, pb


# --------------------------------------------------------------------------------------------
# Pogo stick (DESIGN 1b, paper B)


@dataclass
class PogoConfig:
    rod_mass: float = 0.175  # kg, m_l
    actuator_mass: float = 1.003  # kg, m_a
    natural_frequency_hz: float = 11.13  # of the linear spring with the total mass
    damping_ratio: float = 0.01  # zeta; c = 2 zeta wn m_t
    spring: str = "linear"  # "linear" (k from the frequency) or "cubic" (MECC paper)
    cubic_stiffness: float = 2.0e5  # N/m^3, used when spring == "cubic"
    stroke: float = 0.025  # m, actuator travel along the rod
    actuator_speed_limit: float = 2.0  # m/s
    actuator_accel_limit: float = 10.0  # m/s^2; the action in [-1, 1] is scaled by this
    gravity: float = 9.81  # m/s^2
    physics_timestep: float = 0.0005  # s; spring and actuator forces are updated every substep
    control_timestep: float = 0.01  # s (100 Hz, paper B)
    max_steps: int = 500  # control steps per episode (5 s)
    # Drawing only: the equations treat rod and actuator as point masses.
    rod_length: float = 0.4  # m

    def __post_init__(self) -> None:
        for name in ("rod_mass", "actuator_mass", "natural_frequency_hz", "stroke",
                     "actuator_speed_limit", "actuator_accel_limit", "rod_length"):
            check_range(f"pogo.{name}", getattr(self, name), 0.0, low_open=True)
        check_range("pogo.damping_ratio", self.damping_ratio, 0.0, 2.0)
        check_range("pogo.cubic_stiffness", self.cubic_stiffness, 0.0, low_open=True)
        check_range("pogo.gravity", self.gravity, 0.0, 100.0)
        check_choice("pogo.spring", self.spring, ("linear", "cubic"))
        check_range("pogo.physics_timestep", self.physics_timestep, 1e-6, 0.01)
        check_range("pogo.control_timestep", self.control_timestep, self.physics_timestep, 1.0)
        ratio = self.control_timestep / self.physics_timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                f"pogo.control_timestep={self.control_timestep} must be a whole multiple of "
                f"pogo.physics_timestep={self.physics_timestep}")
        check_range("pogo.max_steps", self.max_steps, 1, 10**7)

    @property
    def total_mass(self) -> float:
        return self.rod_mass + self.actuator_mass

    @property
    def stiffness(self) -> float:
        """Linear spring constant k = m_t (2 pi f)^2 (about 5761 N/m)."""
        return self.total_mass * (2.0 * math.pi * self.natural_frequency_hz) ** 2

    @property
    def damping(self) -> float:
        """c = 2 zeta wn m_t."""
        return 2.0 * self.damping_ratio * 2.0 * math.pi * self.natural_frequency_hz * self.total_mass

    @property
    def static_deflection(self) -> float:
        """Spring compression at rest (positive number, m): m_t g / k, or cube root for cubic."""
        weight = self.total_mass * self.gravity
        if self.spring == "linear":
            return weight / self.stiffness
        return (weight / self.cubic_stiffness) ** (1.0 / 3.0)


@dataclass
class RewardConfig:
    """Paper B's two rewards, both normalised and clipped to [clip_low, clip_high]."""

    kind: str = "height"  # "height": (x - x_min)/(x_max - x_min); "efficiency": e_t / e_max
    height_min: float = 0.0  # m; the ground: reward is earned only in flight
    height_max: float = 0.05  # m, height that earns full reward
    efficiency_min: float = 0.0  # m / W (paper B: e_min = 0)
    efficiency_max: float = 0.002  # paper B: e_max = 0.002
    clip_low: float = 0.0
    clip_high: float = 1.0

    def __post_init__(self) -> None:
        check_choice("task.reward.kind", self.kind, ("height", "efficiency"))
        if self.height_min >= self.height_max:
            raise ConfigError(f"task.reward.height_min={self.height_min} must be below "
                              f"task.reward.height_max={self.height_max}")
        if self.efficiency_min >= self.efficiency_max:
            raise ConfigError(f"task.reward.efficiency_max={self.efficiency_max} must exceed "
                              f"task.reward.efficiency_min={self.efficiency_min}")
        if self.clip_low >= self.clip_high:
            raise ConfigError(f"task.reward.clip_high={self.clip_high} must exceed "
                              f"task.reward.clip_low={self.clip_low}")


@dataclass
class ServoConfig:
    """Cylinder position servo with velocity feed-forward: u = kp (l_ref - l) + kff l_ref'."""

    # Below the leg's hydraulic resonance (about 14 Hz with the link inertia reflected through
    # 20-36 mm moment arms): kp = 300 oscillates, kp = 30 settles in about 0.15 s.
    position_gain: float = 30.0  # valve command per metre of cylinder-length error
    velocity_feedforward: float = 1.0  # valve command per m/s of reference cylinder rate

    def __post_init__(self) -> None:
        check_range("task.leg.servo.position_gain", self.position_gain, 0.0, 1e5, low_open=True)
        check_range("task.leg.servo.velocity_feedforward", self.velocity_feedforward, 0.0, 100.0)


def _scaled_hydraulics() -> HydraulicConfig:
    # HyQ's class (bore 16 mm, 7.5 L/min valve) lifts the foot only 0.39 m in the scripted jump:
    # the valve and then the relief pressure cap the push. A 20 mm bore and a 30 L/min valve
    # (same 16 MPa supply) reach 0.98 m, so every target of DESIGN 2 is physically reachable.
    # Relief and anti-cavitation valves grow with the 4x valve: at HyQ's sizes landing impacts
    # still drove chambers to the 0 and 24 MPa safety clip.
    return HydraulicConfig(bore=0.020, rated_flow=30.0 / 60000.0, relief_conductance=5e-10,
                           anticavitation_conductance=4e-8)


@dataclass
class LegTaskConfig:
    """The hydraulic leg, its hydraulics and servos, the decoder ranges and paper A's rewards."""

    model: LegConfig = field(default_factory=LegConfig)
    hydraulics: HydraulicConfig = field(default_factory=_scaled_hydraulics)
    servo: ServoConfig = field(default_factory=ServoConfig)
    decision_period: float = 0.05  # s, one quintic segment per decision
    max_decisions: int = 40  # 2 s
    settle_time: float = 0.3  # s of holding the stance before the first decision
    # Decoder ranges of paper A's action [x_end, z_end, v_end1, v_end2] (foot relative to the
    # hip: m, m, m/s, m/s); -1 maps to low, +1 to high.
    action_low: list[float] = field(default_factory=lambda: [-0.40, -0.68, -4.0, -4.0])
    action_high: list[float] = field(default_factory=lambda: [0.40, -0.30, 4.0, 4.0])
    # Paper A's reward coefficients: R1 = k1 dz, R2 = k2 dx, R3 = k3 (q1 + q2), R1* = k1* z.
    k1: float = 10.0
    k2: float = 10.0
    k3: float = -0.5  # per L/s of summed supply flow (mean over the decision period)
    k1_star: float = -2.0
    height_term: str = "delta"  # "delta": R1 (leg_jump, leg_distance); "absolute": R1*
    use_distance_term: bool = False  # R2
    # Paper A's R1 + R2 telescope to 0 height reward for a landed jump but pay k1 (h + 0.05) for
    # triggering the overshoot reset (rewards.LegJumpReward). Both off is paper A as printed.
    close_shaping: bool = False  # at the episode's end R1, R2 pay -(k1 z + k2 x): pure shaping
    goal_weight: float = 0.0  # <= 0, per m of |apex - h| (+ |x_end - d|), paid at the end
    overshoot_penalty: float = 0.0  # <= 0, paid when the overshoot reset ends the episode
    fall_penalty: float = 0.0  # <= 0, paid when a fall (fall_hip_height) ends the episode
    collision_penalty: float = 0.0  # <= 0, paid when hitting an obstacle ends the episode
    overshoot_margin: float = 0.05  # m, paper A's reset rule z > h + 0.05 (x > d + 0.05)
    overshoot_reset: bool = True  # False: no reset, a jump flies on to its landing
    success_tolerance: float = 0.05  # m, apex and landing within this of the target
    takeoff_height: float = 0.005  # m of foot clearance that counts as leaving the ground
    fall_hip_height: float = 0.2  # m, the hip below this is a fall
    # Obstacles: [x, height, width] boxes (m); the course ends at course_end.
    obstacles: list[list[float]] = field(default_factory=list)
    course_end: float = 0.0
    # Training curriculum (the course): each training episode's foot starts at a course
    # position drawn from one of these [low, high] intervals (m; an interval picked uniformly,
    # then a point in it), so that every hop is practised from the stance, not only the first;
    # evaluations always start at 0. Empty: every episode starts at 0, as in paper A.
    start_ranges: list[list[float]] = field(default_factory=list)
    # Training curriculum (leg_jump, leg_distance): each training episode's target is drawn
    # uniformly within this many m of the task's target, each value (h, d) on its own, and the
    # policy sees it in the observed context, as on leg_goal; evaluations keep the target. 0:
    # every episode at the target, as in paper A.
    target_jitter: float = 0.0
    bare_state: bool = False  # True: the policy sees exactly paper A's S (no context, no apex)
    # The goal term pays |apex - h| at the landing, where the apex is history, not state: with
    # this the policy and critic also see the highest foot height so far, so that reward is a
    # function of what they observe (README, Results). bare_state leaves it out.
    observe_apex: bool = False
    # Observation scales: positions, velocities, cylinder velocities (m, m/s, m/s).
    position_scale: float = 0.5
    velocity_scale: float = 3.0
    cylinder_velocity_scale: float = 0.5

    def __post_init__(self) -> None:
        check_range("task.leg.decision_period", self.decision_period,
                    self.model.physics_timestep, 1.0)
        ratio = self.decision_period / self.model.physics_timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(f"task.leg.decision_period={self.decision_period} must be a whole "
                              f"multiple of the physics timestep {self.model.physics_timestep}")
        check_range("task.leg.max_decisions", self.max_decisions, 1, 10**6)
        check_range("task.leg.settle_time", self.settle_time, 0.0, 10.0)
        if len(self.action_low) != 4 or len(self.action_high) != 4 or any(
                lo >= hi for lo, hi in zip(self.action_low, self.action_high)):
            raise ConfigError(f"task.leg.action_low={self.action_low} and task.leg.action_high="
                              f"{self.action_high} must be 4 values each with low < high")
        check_choice("task.leg.height_term", self.height_term, ("delta", "absolute"))
        check_range("task.leg.goal_weight", self.goal_weight, -1e3, 0.0)
        check_range("task.leg.overshoot_penalty", self.overshoot_penalty, -1e3, 0.0)
        check_range("task.leg.fall_penalty", self.fall_penalty, -1e3, 0.0)
        check_range("task.leg.collision_penalty", self.collision_penalty, -1e3, 0.0)
        if ((self.close_shaping or self.goal_weight or self.overshoot_penalty)
                and self.height_term != "delta"):
            raise ConfigError("task.leg.close_shaping, goal_weight and overshoot_penalty need "
                              f"height_term='delta', not {self.height_term!r}")
        for name in ("overshoot_margin", "success_tolerance", "takeoff_height"):
            check_range(f"task.leg.{name}", getattr(self, name), 0.0, 1.0, low_open=True)
        for i, box in enumerate(self.obstacles):
            if len(box) != 3 or box[1] <= 0 or box[2] <= 0:
                raise ConfigError(f"task.leg.obstacles[{i}]={box} must be [x, height, width] "
                                  "with positive height and width")
        self._check_start_ranges()

    def _check_start_ranges(self) -> None:
        # The stance spans a thigh length behind the foot (the knee) to its radius ahead: a start
        # with any of it inside a box would begin in a collision.
        behind, ahead = self.model.thigh_length, self.model.foot_radius
        for i, span in enumerate(self.start_ranges):
            name = f"task.leg.start_ranges[{i}]={span}"
            if len(span) != 2 or span[0] > span[1]:
                raise ConfigError(f"{name} must be [low, high] with low <= high")
            if span[0] < self.model.rail_min or span[1] > self.model.rail_max:
                raise ConfigError(f"{name} leaves the rail [{self.model.rail_min}, "
                                  f"{self.model.rail_max}] (task.leg.model.rail_min, rail_max)")
            for x, _, width in self.obstacles:
                if span[0] - behind < x + width / 2 and span[1] + ahead > x - width / 2:
                    raise ConfigError(f"{name} puts the leg (a thigh length behind the foot) "
                                      f"inside the box at x = {x}: give this course its own "
                                      "task.leg.start_ranges ([] for none)")


# Values in a leg task's target: h (leg_jump); h and d (leg_distance and leg_goal, the
# goal-conditioned leg_distance); none on the obstacle course.
LEG_TARGET_SIZES = {"leg_jump": 1, "leg_distance": 2, "leg_goal": 2}

PAPER_B_OBSERVATION = ("height", "height_velocity", "actuator_position", "actuator_velocity")
POGO_OBSERVABLE = PAPER_B_OBSERVATION + ("elapsed_time", "landings")


@dataclass
class TaskConfig:
    name: str = MISSING
    system: str = "pogo"
    jumps: int = 1  # pogo: landings that end the episode: 1 single jump, 2 stutter jump
    reward: RewardConfig = field(default_factory=RewardConfig)
    pogo: Optional[PogoConfig] = None
    # Pogo: the signals the policy sees, each divided by its observation_scale entry. Paper B's
    # four are the state; "elapsed_time" (s since the rest state) and "landings" let a policy
    # time its jump (the start is always the same, so the best jump is a function of time).
    observation: list[str] = field(default_factory=lambda: list(PAPER_B_OBSERVATION))
    observation_scale: list[float] = field(default_factory=lambda: [0.01, 0.5, 0.0125, 0.5])
    leg: Optional[LegTaskConfig] = None
    # Leg targets: [h] (leg_jump) or [h, d] (leg_distance, leg_goal), m; or a preset name from
    # ``presets``. leg_goal: a target given here is every episode's (evaluating the one policy
    # at one target); with none, each episode draws its own from ``target_range``.
    target: list[float] = field(default_factory=list)
    preset: Optional[str] = None
    presets: dict[str, list[float]] = field(default_factory=dict)
    # leg_goal: [[h_low, h_high], [d_low, d_high]] (m), each episode's target drawn uniformly
    # from it; evaluations run the target_grid x target_grid grid over it (endpoints included).
    target_range: list[list[float]] = field(default_factory=list)
    # leg_goal: [h_margin, d_margin] (m) by which the training episodes' draws reach past
    # target_range on each side (empty: none), so the grid's edges are not also the edges of
    # what the policy trains on; evaluations and validation stay on target_range.
    training_target_margin: list[float] = field(default_factory=list)
    target_grid: int = 5
    # leg_goal: each evaluation also runs the (target_grid - 1)^2 validation targets halfway
    # between the grid's points (none on the grid), logged as val_return and val_success; with
    # algo.result=best the evaluation with the highest val_return is the run's result, so the
    # grid that scores the policy does not also pick it.
    validation_grid: bool = False

    def __post_init__(self) -> None:
        check_choice("task.system", self.system, ("pogo", "leg"))
        if self.system == "pogo":
            self.pogo = self.pogo or PogoConfig()
            check_range("task.jumps", self.jumps, 1, 10)
            for key in self.observation:
                check_choice("task.observation entry", key, POGO_OBSERVABLE)
            if not self.observation or len(set(self.observation)) != len(self.observation):
                raise ConfigError(f"task.observation={self.observation} must name distinct "
                                  f"signals of {list(POGO_OBSERVABLE)}")
            if (len(self.observation_scale) != len(self.observation)
                    or min(self.observation_scale) <= 0):
                raise ConfigError(f"task.observation_scale={self.observation_scale} must be "
                                  f"{len(self.observation)} positive numbers, one per "
                                  f"task.observation entry {self.observation}")
            return
        self.leg = self.leg or LegTaskConfig()
        if self.preset is not None:
            if self.preset not in self.presets:
                raise ConfigError(f"task.preset={self.preset!r} is not one of "
                                  f"{sorted(self.presets)}")
            self.target = list(self.presets[self.preset])
        needed = LEG_TARGET_SIZES.get(self.name, 0)
        if self.name == "leg_goal":
            if (len(self.target_range) != needed
                    or any(len(r) != 2 or not 0.0 < r[0] < r[1] <= 5.0
                           for r in self.target_range)):
                raise ConfigError(f"task.target_range={self.target_range} must be [[h_low, "
                                  "h_high], [d_low, d_high]] with 0 < low < high <= 5 m")
            check_range("task.target_grid", self.target_grid, 2, 20)
            self._check_training_target_margin()
            if self.target and len(self.target) != needed:
                raise ConfigError(f"task.target={self.target} needs {needed} values (or none: "
                                  f"targets drawn from task.target_range) for {self.name}")
        elif self.target_range or self.training_target_margin:
            key, value = (("target_range", self.target_range) if self.target_range
                          else ("training_target_margin", self.training_target_margin))
            raise ConfigError(f"task.{key}={value} applies to leg_goal, not to {self.name}")
        elif self.validation_grid:
            raise ConfigError(f"task.validation_grid=true validates over leg_goal's target "
                              f"range, which {self.name} does not have")
        elif len(self.target) < needed:
            raise ConfigError(f"task.target={self.target} needs {needed} value(s) for {self.name}")
        for i, value in enumerate(self.target):
            check_range(f"task.target[{i}]", value, 0.0, 5.0, low_open=True)
        self._check_target_jitter()

    def _check_training_target_margin(self) -> None:
        margin = self.training_target_margin
        if not margin:
            return
        if len(margin) != len(self.target_range) or min(margin) < 0:
            raise ConfigError(f"task.training_target_margin={margin} must be [h_margin, "
                              "d_margin], each >= 0 m")
        wide = self.training_range
        if any(not (0.0 < low and high <= 5.0) for low, high in wide):
            raise ConfigError(f"task.training_target_margin={margin} widens task.target_range="
                              f"{self.target_range} to {wide}, outside 0 < low and high <= 5 m")

    def _check_target_jitter(self) -> None:
        jitter = self.leg.target_jitter
        check_range("task.leg.target_jitter", jitter, 0.0, 1.0)
        if jitter and self.name not in ("leg_jump", "leg_distance"):
            raise ConfigError(f"task.leg.target_jitter={jitter} draws targets around a task's "
                              f"one target (leg_jump, leg_distance), not on {self.name}")
        if jitter and self.leg.bare_state:
            raise ConfigError(f"task.leg.target_jitter={jitter} needs the target in the "
                              "observation: task.leg.bare_state=true leaves it out")
        if jitter and min(self.target) <= jitter:
            raise ConfigError(f"task.leg.target_jitter={jitter} would draw targets at or "
                              f"below 0 around task.target={self.target}")

    @property
    def samples_targets(self) -> bool:
        """Each episode draws its target from ``target_range`` (leg_goal without a target)."""
        return bool(self.target_range) and not self.target

    @property
    def training_range(self) -> list[list[float]]:
        """The range training episodes draw their targets from (leg_goal): target_range
        widened by training_target_margin on each side."""
        margins = self.training_target_margin or [0.0] * len(self.target_range)
        # rounded so that 0.4 - 0.05 is 0.35, the range a user would write, not 0.35000000000000003
        return [[round(low - m, 9), round(high + m, 9)]
                for (low, high), m in zip(self.target_range, margins)]

    def target_grid_points(self) -> list[list[float]]:
        """The evaluation grid over ``target_range``: every (h, d), h major."""
        axes = [np.linspace(lo, hi, self.target_grid) for lo, hi in self.target_range]
        return [[float(h), float(d)] for h in axes[0] for d in axes[1]]

    def validation_points(self) -> list[list[float]]:
        """The validation targets: the middle of each cell of the evaluation grid, h major."""
        axes = [np.linspace(lo, hi, self.target_grid) for lo, hi in self.target_range]
        mids = [(a[1:] + a[:-1]) / 2 for a in axes]
        return [[float(h), float(d)] for h in mids[0] for d in mids[1]]


# --------------------------------------------------------------------------------------------
# Learner, logging, run


@dataclass
class ScriptedJumpConfig:
    """Paper A's stance (push) and swing (flight) formulas as a jump; see scripted.py."""

    push_time: float = 0.15  # s
    push_depth: float = -0.66  # m, foot z relative to the hip at the end of the push
    push_x: float = 0.0  # m, foot x relative to the hip at the end of the push (< 0: forward jump)
    swing_time: float = 0.30  # s
    swing_peak: float = -0.40  # m, z_p: the retracted foot in flight
    landing_x: float = 0.0  # m
    landing_z: float = -0.55  # m
    # The formulas are sampled at every decision's end, so the jump runs at its own decision
    # period in place of the task's (the leg tasks' 0.25 s for TD3 would miss a 0.15 s push);
    # the episode keeps the task's time limit (learn/scripted.py, scripted_task_config).
    decision_period: float = 0.05  # s

    def __post_init__(self) -> None:
        check_range("algo.scripted.decision_period", self.decision_period, 0.0, 1.0,
                    low_open=True)
        check_range("algo.scripted.push_time", self.push_time, 0.0, 2.0, low_open=True)
        check_range("algo.scripted.swing_time", self.swing_time, 0.0, 2.0, low_open=True)
        for name in ("push_depth", "swing_peak", "landing_z"):
            check_range(f"algo.scripted.{name}", getattr(self, name), -0.7, -0.3)


RESULTS = ("last", "best")  # algo.result
DEPLOYED_POLICIES = ("actor", "target", "average")  # algo.deployed_policy; evaluate's deployed=


@dataclass
class AlgoConfig:
    name: str = "td3"  # "td3", or "scripted": run the scripted jump, no learning
    total_frames: int = 10_000
    frames_per_batch: int = 100  # env steps collected between rounds of updates
    init_random_frames: int = 2_000  # uniform random actions before learning starts
    updates_per_batch: int = 100  # gradient steps per collected batch (update-to-data 1)
    buffer_size: int = 500_000
    batch_size: int = 100
    gamma: float = 0.99
    tau: float = 0.005  # soft target update
    # 1e-4, not the papers' 1e-3: at 1e-3 the tanh actor saturates at +1 within a few thousand
    # steps and freezes in an 8.5 mm hop; at 1e-4 it reaches 20 mm (README, "Results").
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    policy_delay: int = 2
    exploration_noise: float = 0.1  # std of Gaussian noise on the normalised action
    # exploration=gaussian: the std falls linearly from exploration_noise to this over the
    # learning frames (init_random_frames to total_frames), so the last episodes, which the
    # critic's values near the final policy come from, explore less; None: constant.
    exploration_noise_final: Optional[float] = None
    # actor_lr and critic_lr fall linearly over the learning frames to this fraction of
    # themselves, so the last updates move a policy that TD3 keeps swinging between
    # evaluations less; None: constant (the papers').
    lr_final_fraction: Optional[float] = None
    # the rates hold until this fraction of the learning frames, then fall: a target learned
    # late still gets the full rates while it is being learned
    lr_decay_start: float = 0.0
    # "gaussian": the papers' i.i.d. noise and uniform random warm-up; "held": each random action
    # and noise draw is held for 1..noise_hold_max control steps; "ez_greedy": Gaussian noise,
    # and with probability random_segment_probability per step a bang-bang random action held
    # for 1..noise_hold_max steps (learn/exploration.py)
    exploration: str = "gaussian"
    noise_hold_max: int = 8  # used by exploration=held and ez_greedy
    random_segment_probability: float = 0.1  # used by exploration=ez_greedy
    # ez_greedy: with this probability an episode starts with 1..random_prefix_max_steps steps
    # of back-to-back random segments before the actor takes over (exploration.py); 0: none
    random_prefix_probability: float = 0.0
    random_prefix_max_steps: int = 20
    target_policy_noise: float = 0.2
    target_noise_clip: float = 0.5
    hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    # Weight of mean(pre-tanh activation^2) added to the actor loss. While the critic is still
    # flat, Adam walks the actor into tanh saturation, where its gradient vanishes for good:
    # without it pogo seeds 1 and 2 froze in a 1.5 mm hop, with 0.01 they reach 16-18 mm.
    actor_preactivation_penalty: float = 0.01
    # Action search (beyond TD3): at each actor step, the best of this many uniform random
    # actions per state under Q_1 pulls the actor toward it where it beats the actor's own
    # action (agent.py); 0: TD3's actor loss alone. The weight scales that pull.
    action_search_samples: int = 0
    action_search_weight: float = 1.0
    # Which value ranks the sampled actions and the actor's: "first" (Q_1, as the actor loss),
    # or "min" (min(Q_1, Q_2), TD3's clipped double-Q): a pull only where both critics agree,
    # which the max over samples of one noisy critic overestimates less.
    action_search_critic: str = "first"
    # Target search (beyond TD3): the critic's target takes the best, under min(Q'_1, Q'_2), of
    # the target actor's smoothed action and this many uniform random actions at s' (QT-Opt's
    # max over sampled actions): values of actions better than the actor's propagate back
    # without waiting for the actor to find them (agent.py); 0: TD3's target.
    target_search_samples: int = 0
    # Critic targets over n steps of collected rewards, bootstrapped with gamma^n (TorchRL's
    # MultiStep); 1: TD3's one-step target.
    n_steps: int = 1
    # Hindsight goals (HER's "final" strategy, learn/hindsight.py; goal-conditioned leg_goal
    # only): each landed episode is also stored with the target it reached as its target.
    hindsight_goals: bool = False
    # The policy that is evaluated, saved as the run's result and replayed by evaluate:
    # "actor", TD3's actor as trained, or "target", its Polyak average (the target actor, tau):
    # the same learning, without the last updates' jitter (README, Results).
    # "average", a slower Polyak average of the actor: deployed_average_tau per actor update
    # (about 1/tau updates, against the target actor's 1/algo.tau), saved in the checkpoint.
    deployed_policy: str = "actor"
    deployed_average_tau: float = 0.001  # read by deployed_policy=average only
    # Which evaluation's policy is the run's result (its recording, the report's row, evaluate's
    # default checkpoint): "last", the final policy's; or "best", the policy of the evaluation
    # with the highest return (best_checkpoint.pt). From a fixed start the physics and the
    # deterministic policy are deterministic, so that evaluation is its policy's exact return.
    # leg_goal picks by its validation targets' return instead (task.validation_grid).
    result: str = "last"
    eval_every_frames: int = 1_000
    eval_episodes: int = 1
    # A resume point (learn/resume.py) at every this-many evaluations; 0: none. Each one dumps
    # the whole preallocated replay storage (min(buffer_size, total_frames) transitions).
    resume_every_evals: int = 1

    scripted: ScriptedJumpConfig = field(default_factory=ScriptedJumpConfig)

    def __post_init__(self) -> None:
        check_choice("algo.name", self.name, ("td3", "scripted"))
        check_choice("algo.exploration", self.exploration, ("gaussian", "held", "ez_greedy"))
        check_choice("algo.deployed_policy", self.deployed_policy, DEPLOYED_POLICIES)
        check_choice("algo.result", self.result, RESULTS)
        check_choice("algo.action_search_critic", self.action_search_critic, ("first", "min"))
        if self.exploration_noise_final is not None:
            check_range("algo.exploration_noise_final", self.exploration_noise_final, 0.0,
                        self.exploration_noise)
            if self.exploration != "gaussian":
                raise ConfigError(f"algo.exploration_noise_final={self.exploration_noise_final} "
                                  f"anneals exploration=gaussian, not {self.exploration!r}")
        if self.lr_final_fraction is not None:
            check_range("algo.lr_final_fraction", self.lr_final_fraction, 0.0, 1.0)
        check_range("algo.lr_decay_start", self.lr_decay_start, 0.0, 0.99)
        if self.lr_decay_start > 0 and self.lr_final_fraction is None:
            raise ConfigError(f"algo.lr_decay_start={self.lr_decay_start} starts a decay that "
                              "algo.lr_final_fraction=null turns off")
        check_range("algo.random_segment_probability", self.random_segment_probability, 0.0, 1.0)
        check_range("algo.noise_hold_max", self.noise_hold_max, 1, 10**6)
        check_range("algo.random_prefix_probability", self.random_prefix_probability, 0.0, 1.0)
        check_range("algo.random_prefix_max_steps", self.random_prefix_max_steps, 1, 10**6)
        if self.random_prefix_probability > 0 and self.exploration != "ez_greedy":
            raise ConfigError(f"algo.random_prefix_probability={self.random_prefix_probability} "
                              f"is part of exploration=ez_greedy, not {self.exploration!r}")
        for name in ("total_frames", "frames_per_batch", "buffer_size", "batch_size",
                     "eval_every_frames", "eval_episodes", "policy_delay"):
            check_range(f"algo.{name}", getattr(self, name), 1, 10**9)
        check_range("algo.init_random_frames", self.init_random_frames, 0, 10**9)
        check_range("algo.updates_per_batch", self.updates_per_batch, 0, 10**6)
        check_range("algo.gamma", self.gamma, 0.0, 1.0, high_open=True)
        check_range("algo.tau", self.tau, 0.0, 1.0, low_open=True)
        check_range("algo.deployed_average_tau", self.deployed_average_tau, 0.0, 1.0,
                    low_open=True)
        for name in ("actor_lr", "critic_lr"):
            check_range(f"algo.{name}", getattr(self, name), 0.0, 1.0, low_open=True)
        check_range("algo.action_search_samples", self.action_search_samples, 0, 10**4)
        check_range("algo.target_search_samples", self.target_search_samples, 0, 10**4)
        check_range("algo.n_steps", self.n_steps, 1, 1000)
        if self.hindsight_goals and self.n_steps > 1:
            raise ConfigError(f"algo.hindsight_goals=true relabels one-step transitions, not "
                              f"algo.n_steps={self.n_steps}")
        check_range("algo.resume_every_evals", self.resume_every_evals, 0, 10**6)
        for name in ("exploration_noise", "target_policy_noise", "target_noise_clip",
                     "actor_preactivation_penalty", "action_search_weight"):
            check_range(f"algo.{name}", getattr(self, name), 0.0, 10.0)
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ConfigError(f"algo.hidden_sizes={self.hidden_sizes} must be positive widths")


@dataclass
class LoggerConfig:
    # "rerun" (default: scalars into <run>/<task>.rrd) or TorchRL's own "csv", "tensorboard",
    # "wandb" (offline) for the scalars; episodes always go to the .rrd.
    kind: str = "rerun"
    flush_every: int = 50  # scalars between flushes of the recording to disk

    def __post_init__(self) -> None:
        check_choice("logger.kind", self.kind, ("rerun", "csv", "tensorboard", "wandb"))
        check_range("logger.flush_every", self.flush_every, 1, 10**6)


@dataclass
class EnvConfig:
    """How training steps its simulations (evaluation always uses one dm_control env)."""

    num_envs: int = 1  # simulations stepped together; each collected batch is split across them
    # "batched" (batched.py: N simulations per step, Python floats at N=1) or "dm" (the
    # dm_control reference); identical numbers (tests/test_batched.py); batched is faster (bench.py).
    # "auto" is make_env's default: dm for one env, batched for more.
    engine: str = "batched"

    def __post_init__(self) -> None:
        check_range("env.num_envs", self.num_envs, 1, 4096)
        check_choice("env.engine", self.engine, ("auto", "batched", "dm"))


@dataclass
class TrainConfig:
    task: TaskConfig = field(default_factory=TaskConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    seed: int = 0
    # Where the networks and their updates run: "cpu", or "cuda" / "cuda:N" (a GPU); collection
    # and evaluation always step the CPU simulations with a CPU copy of the actor (agent.py).
    device: str = "cpu"
    torch_threads: int = 1  # the networks are tiny: more threads only add overhead
    progress: bool = True  # show a progress bar
    debug: bool = False  # a user error shows its traceback (as HYDRA_FULL_ERROR=1 does)
    # resume=RUN_DIR: continue that (killed) run from its last evaluation (learn/resume.py)
    resume: Optional[str] = None

    def __post_init__(self) -> None:
        check_range("seed", self.seed, 0, 2**32 - 1)
        check_range("torch_threads", self.torch_threads, 1, 256)
        self._check_device()
        if self.algo.hindsight_goals:
            if not self.task.samples_targets:
                raise ConfigError(f"algo.hindsight_goals=true needs a task whose episodes draw "
                                  f"their target (leg_goal), not task={self.task.name}")
            if self.task.leg.overshoot_reset:
                raise ConfigError("algo.hindsight_goals=true needs task.leg.overshoot_reset="
                                  "false: the reset ends an episode by its target, so a "
                                  "relabelled copy would not be the episode it claims")
            if self.task.leg.bare_state:
                raise ConfigError("algo.hindsight_goals=true needs the target in the "
                                  "observation, not task.leg.bare_state=true")
        if (self.algo.result == "best" and self.task.samples_targets
                and not self.task.validation_grid):
            raise ConfigError("algo.result=best on leg_goal would let the grid that scores the "
                              "policy also pick it: set task.validation_grid=true to pick it "
                              "by the validation targets between the grid's points, or "
                              "algo.result=last to keep the final policy")
        for name in ("frames_per_batch", "init_random_frames"):
            value = getattr(self.algo, name)
            if value % self.env.num_envs:
                raise ConfigError(f"algo.{name}={value} must be a multiple of env.num_envs="
                                  f"{self.env.num_envs} (every env steps equally per batch)")

    def _check_device(self) -> None:
        """The CPU, or a CUDA GPU that is present: fail here, naming the value, not mid-run."""
        import torch

        try:
            device = torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ConfigError(f"device={self.device!r} is not a torch device ('cpu', 'cuda', "
                              "'cuda:1')") from err
        if device.type not in ("cpu", "cuda"):
            raise ConfigError(f"device={self.device!r}: training runs on 'cpu' or 'cuda'")
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"device={self.device!r} but no CUDA device is available")
        if device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count():
            raise ConfigError(f"device={self.device!r} but only {torch.cuda.device_count()} "
                              "CUDA device(s) are available")


# --------------------------------------------------------------------------------------------
# Open-loop optimizer (python -m hydraulic_hop.optimize, tools/optimize.py; conf/optimize.yaml)


def _check_search(prefix: str, population: int, evaluations: int, restarts: int, sigma: float,
                  sigma_max: float) -> None:
    check_range(f"{prefix}.population", population, 2, 4096)
    check_range(f"{prefix}.evaluations", evaluations, 0, 10**8)
    check_range(f"{prefix}.restarts", restarts, 0, 1000)
    check_range(f"{prefix}.sigma", sigma, 0.0, sigma_max, low_open=True)


@dataclass
class BangBangConfig:
    """Vaughan 2013's commands: full acceleration +1, -1, +1, ... (the action, i.e. the
    commanded acceleration over its limit) in phases whose durations CMA-ES picks, then 0 (the
    actuator coasts; its controller brakes it before the stroke end)."""

    switches: int = 8  # phases (switch times); a phase of length 0 merges its neighbours
    max_phase: float = 0.15  # s, the longest phase (1.7 periods of the 11.13 Hz spring)
    random_samples: int = 4096  # random commands (durations uniform in [0, max_phase]) tried first
    population: int = 64  # CMA-ES's first population (simulations stepped together)
    evaluations: int = 40_000  # budget of CMA-ES and its restarts
    restarts: int = 19  # BIPOP restarts (cma.fmin2), from random durations, after a stall
    sigma: float = 0.2  # CMA-ES's initial step, in units of max_phase

    def __post_init__(self) -> None:
        check_range("bang_bang.switches", self.switches, 1, 64)
        check_range("bang_bang.max_phase", self.max_phase, 0.0, 5.0, low_open=True)
        check_range("bang_bang.random_samples", self.random_samples, 1, 100_000)
        _check_search("bang_bang", self.population, self.evaluations, self.restarts,
                      self.sigma, 1.0)


@dataclass
class HeldActionsConfig:
    """Random +-1 actions, each held for 1..max_hold control steps, over the whole episode:
    commands that pump the spring for as many cycles as they like, which the bang-bang phases
    (and free actions refined from them) do not reach. The best of them, if better, starts the
    free stage."""

    samples: int = 4096  # random commands (0: no held stage)
    max_hold: int = 6  # control steps a level is held at most (uniform in 1..max_hold)

    def __post_init__(self) -> None:
        check_range("held.samples", self.samples, 0, 1_000_000)
        check_range("held.max_hold", self.max_hold, 1, 10_000)


@dataclass
class FreeActionsConfig:
    """Free per-step actions in [-1, 1], started from the best command so far (bang-bang, held
    or a warm start)."""

    extra_steps: int = 10  # free steps beyond the starting command's episode (then action 0)
    population: int = 64
    evaluations: int = 10_000
    restarts: int = 0  # a local refinement: restarts start from the bang-bang optimum again
    sigma: float = 0.2  # CMA-ES's initial step, in action units

    def __post_init__(self) -> None:
        check_range("free.extra_steps", self.extra_steps, 0, 10**6)
        _check_search("free", self.population, self.evaluations, self.restarts, self.sigma, 2.0)


@dataclass
class ParetoConfig:
    """The apex vs sum-p front: for each weight w, bang-bang CMA-ES maximizes
    (1 - w) apex / apex* - w sum_p / sum_p*, (apex*, sum_p*) the run's optimum; each weight's
    point is the best for it among every command the run evaluated (so the front is monotone)."""

    weights: list[float] = field(default_factory=lambda: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6,
                                                          0.7, 0.8, 0.9])
    population: int = 32
    evaluations: int = 1_000  # per weight
    restarts: int = 2
    sigma: float = 0.1  # in units of bang_bang.max_phase, around the run's bang-bang optimum

    def __post_init__(self) -> None:
        for i, weight in enumerate(self.weights):
            check_range(f"pareto.weights[{i}]", weight, 0.0, 1.0, high_open=True)
        _check_search("pareto", self.population, self.evaluations, self.restarts, self.sigma,
                      1.0)


@dataclass
class OptimizeConfig:
    """``python -m hydraulic_hop.optimize``: the best open-loop command for a pogo task."""

    task: TaskConfig = field(default_factory=TaskConfig)
    # "return": the episode return the agent maximizes; "apex": the highest jump (Vaughan 2013);
    # "efficiency": the highest e_t = x_t / sum_{0..t} p (what task.reward.efficiency_max scales)
    objective: str = "return"
    # "bang_bang": switch times only; "free": then free per-step actions from that optimum
    parameterization: str = "free"
    bang_bang: BangBangConfig = field(default_factory=BangBangConfig)
    held: HeldActionsConfig = field(default_factory=HeldActionsConfig)
    free: FreeActionsConfig = field(default_factory=FreeActionsConfig)
    pareto: ParetoConfig = field(default_factory=ParetoConfig)
    seed: int = 0  # random commands and CMA-ES (the physics and the start are deterministic)
    max_envs: int = 256  # simulations stepped together at most (~0.5 MB each); more: in chunks
    # optimize.json files (or their run dirs) of earlier runs: their commands and Pareto points
    # are evaluated in this task config and join the search (free actions start from the best)
    warm_start: list[str] = field(default_factory=list)
    torch_threads: int = 1
    progress: bool = True
    debug: bool = False  # a user error shows its traceback (as HYDRA_FULL_ERROR=1 does)
    out: Optional[str] = None  # output directory; None: outputs/optimize/<task>_<reward>_<objective>_<id>

    def __post_init__(self) -> None:
        check_choice("objective", self.objective, ("return", "apex", "efficiency"))
        check_choice("parameterization", self.parameterization, ("bang_bang", "free"))
        check_range("seed", self.seed, 0, 2**31 - 2)
        check_range("max_envs", self.max_envs, 1, 4096)
        for i, source in enumerate(self.warm_start):
            path = Path(source)
            if not (path.is_file() or (path / "optimize.json").is_file()):
                raise ConfigError(f"warm_start[{i}]={source!r} is neither a file nor a "
                                  "directory holding optimize.json")
        check_range("torch_threads", self.torch_threads, 1, 256)
        if self.task.system != "pogo":
            raise ConfigError(f"task={self.task.name!r} is a {self.task.system} task: the "
                              "optimizer drives the pogo tasks")


RUN_ID_VARIABLE = "HYDRAULIC_HOP_RUN_ID"


def run_id() -> str:
    """A random id of this launch, shared with the processes it starts (a joblib sweep's
    workers inherit it through the environment): conf/config.yaml puts it in every run and
    sweep directory, so two runs started in the same second never share one."""
    if RUN_ID_VARIABLE not in os.environ:
        os.environ[RUN_ID_VARIABLE] = secrets.token_hex(3)
    return os.environ[RUN_ID_VARIABLE]


@dataclass
class SoakConfig:
    """``python -m hydraulic_hop.soak``: drive a task's batched envs with hostile actions and
    count what must never happen (tools/soak.py)."""

    task: TaskConfig = field(default_factory=TaskConfig)
    steps: int = 100_000  # env steps in all, shared equally by the action kinds
    num_envs: int = 64  # simulations stepped together
    # random: uniform each step; bang_bang: +-1 held for 1..hold_max steps; extreme: +-1 at
    # random each step (every actuator at a bound)
    kinds: list[str] = field(default_factory=lambda: ["random", "bang_bang", "extreme"])
    hold_max: int = 20
    seed: int = 0
    progress: bool = True
    debug: bool = False  # a user error shows its traceback (as HYDRA_FULL_ERROR=1 does)
    # Tolerances of the checks: the cylinder end stops are soft (MuJoCo contacts), relief valves
    # are proportional, so small excursions past the nominal bounds are physical.
    stroke_tolerance: float = 0.001  # m past 0.201 / 0.261
    pressure_tolerance: float = 1.0e6  # Pa past [0, relief pressure]
    penetration_limit: float = 0.005  # m, deepest foot penetration allowed (leg)

    def __post_init__(self) -> None:
        check_range("steps", self.steps, 1, 10**10)
        check_range("num_envs", self.num_envs, 1, 4096)
        check_range("hold_max", self.hold_max, 1, 10**6)
        check_range("seed", self.seed, 0, 2**31 - 1)
        if not self.kinds:
            raise ConfigError("kinds=[] must name at least one of random, bang_bang, extreme")
        for kind in self.kinds:
            check_choice("kinds entry", kind, ("random", "bang_bang", "extreme"))
        for name in ("stroke_tolerance", "pressure_tolerance", "penetration_limit"):
            check_range(name, getattr(self, name), 0.0)


def register_configs() -> None:
    """Make the schemas known to Hydra (conf/config.yaml lists ``train_schema`` first) and the
    ``${run_id:}`` resolver its directories use."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="soak_schema", node=SoakConfig)
    OmegaConf.register_new_resolver("run_id", run_id, replace=True)


def load_task_config(task: str, overrides: dict[str, Any] | None = None) -> TaskConfig:
    """Compose ``conf/task/<task>.yaml`` onto the schema, apply nested ``overrides``, validate."""
    path = CONF_DIR / "task" / f"{task}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml"))
        raise ConfigError(f"unknown task {task!r}; known tasks: {known}")
    node = OmegaConf.load(path)
    node.pop("defaults", None)  # Hydra's defaults list (the task's algo preset), not task keys
    return to_task_config(node, overrides)


def to_task_config(node: DictConfig | dict, overrides: dict[str, Any] | None = None) -> TaskConfig:
    """Validate a task config node (from Hydra or a file) into a ``TaskConfig``."""
    schema = OmegaConf.structured(TaskConfig)
    try:
        merged = OmegaConf.merge(schema, node, OmegaConf.create(overrides or {}))
        return OmegaConf.to_object(merged)
    except ConfigError:
        raise
    except Exception as err:  # omegaconf's errors name the key; re-raise as ours
        raise ConfigError(f"invalid task config: {err}") from err
