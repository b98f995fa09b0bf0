"""The hydraulic leg's schemas: its MuJoCo model, its valves and cylinders, its servos and paper A's
task terms (docs/design.md, 1a and 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hydraulic_hop.config.courses import CourseRanges
from hydraulic_hop.physics import kinematics
from hydraulic_hop.physics.kinematics import STROKE_MAX, STROKE_MIN, CylinderGeometry
from hydraulic_hop.validation import ConfigError, check_choice, check_range

_INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")  # MuJoCo's, for leg.integrator


@dataclass
class LegConfig:
    """Single hydraulic leg on an x/z rig (docs/design.md, 1a). Lengths m, masses kg, angles rad."""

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
                raise ConfigError(
                    f"leg.{joint}_cylinder_a/b/phi0 with the stroke "
                    f"leg.cylinder_min_length..leg.cylinder_max_length: {err}"
                ) from err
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
    """HyQ-class valve + cylinder parameters (docs/design.md, 1a). SI units throughout."""

    bore: float = 0.016  # m, piston diameter
    rod: float = 0.010  # m, rod diameter
    supply_pressure: float = 16.0e6  # Pa, ps
    tank_pressure: float = 0.1e6  # Pa, pt
    bulk_modulus: float = 1.4e9  # Pa, beta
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
        check_range(p + "tank_pressure", self.tank_pressure, 0.0, 1e8)
        check_range(p + "supply_pressure", self.supply_pressure, self.tank_pressure, 1e8,
                    low_open=True)
        check_range(p + "bulk_modulus", self.bulk_modulus, 1e7, 1e11)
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

        # The cylinder's lengths are the leg model's (task.leg.model.cylinder_min_length,
        # cylinder_max_length, the one key of each): LegTaskConfig hands them over
        # (use_stroke); alone, this is paper A's cylinder.
        self.use_stroke(STROKE_MIN, STROKE_MAX)

    def use_stroke(self, length_min: float, length_max: float) -> None:
        """Set the cylinder's fully retracted and extended lengths [m], which every derived
        quantity below (chamber volumes, oil stiffness, extensions) reads."""
        self._stroke_min, self._stroke_max = float(length_min), float(length_max)

    # ---- derived quantities
    @property
    def stroke_min(self) -> float:
        """Cylinder length fully retracted [m] (the leg model's cylinder_min_length)."""
        return self._stroke_min

    @property
    def stroke_max(self) -> float:
        """Cylinder length fully extended [m] (the leg model's cylinder_max_length)."""
        return self._stroke_max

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
    def spool_omega(self) -> float:
        return 2.0 * math.pi * self.spool_frequency_hz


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
    # (same 16 MPa supply) reach 0.98 m, so every target of the tasks (docs/design.md, 2) is
    # reachable. Relief and anti-cavitation valves grow with the 4x valve: at HyQ's sizes landing
    # impacts still drove chambers to the 0 and 24 MPa safety clip.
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
    # <= 0, per m the foot ends from where it started, paid at the end (leg_jump: a jump in
    # place; leg_distance's goal term already prices its landing against d)
    landing_weight: float = 0.0
    overshoot_margin: float = 0.05  # m, paper A's reset rule z > h + 0.05 (x > d + 0.05)
    overshoot_reset: bool = True  # False: no reset, a jump flies on to its landing
    success_tolerance: float = 0.05  # m, apex and landing within this of the target
    takeoff_height: float = 0.005  # m of foot clearance that counts as leaving the ground
    fall_hip_height: float = 0.2  # m, the hip below this is a fall
    # Obstacles: [x, height, width] boxes (m); the course ends at course_end.
    obstacles: list[list[float]] = field(default_factory=list)
    course_end: float = 0.0
    # Training courses (leg_obstacles): "fixed", every episode on the course above (paper A's),
    # or "random", each training episode of each simulation on a course drawn from
    # course_ranges (tasks/course.py; the batched engine draws them); evaluations keep the
    # course above, and every course has max_decisions.
    course: str = "fixed"
    course_ranges: CourseRanges = field(default_factory=CourseRanges)
    # What the policy sees of the course (leg_obstacles): "next", paper A's distance and height
    # of the next box (the end line's distance and 0 after the last), or "two", the distance,
    # height and width of each of the next two boxes ((end distance, 0, 0) where none is left)
    course_view: str = "next"
    # Curriculum (task.leg.course=random): 0 draws every course from the whole course_ranges;
    # L levels give each simulation a level, 0 at the start, whose courses are the easier
    # ranges of CourseRanges.at_level (lower boxes, fewer, spacings nearer the middle); a course
    # cleared moves that simulation a level up, one not cleared a level down (legged_gym's
    # terrain levels)
    course_levels: int = 0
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
    # function of what they observe. bare_state leaves it out.
    observe_apex: bool = False
    # Observation scales: positions, velocities, cylinder velocities (m, m/s, m/s).
    position_scale: float = 0.5
    velocity_scale: float = 3.0
    cylinder_velocity_scale: float = 0.5

    def __post_init__(self) -> None:
        self.hydraulics.use_stroke(self.model.cylinder_min_length, self.model.cylinder_max_length)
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
        check_range("task.leg.landing_weight", self.landing_weight, -1e3, 0.0)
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
        check_choice("task.leg.course", self.course, ("fixed", "random"))
        check_choice("task.leg.course_view", self.course_view, ("next", "two"))
        check_range("task.leg.course_levels", self.course_levels, 0, 100)
        if self.course_levels and self.course != "random":
            raise ConfigError(f"task.leg.course_levels={self.course_levels} sets the difficulty "
                              "of drawn courses: it needs task.leg.course=random")
        if self.course == "random" and self.start_ranges:
            raise ConfigError(f"task.leg.start_ranges={self.start_ranges} are positions on the "
                              "fixed course; task.leg.course=random draws a course per episode "
                              "(task.leg.start_ranges=[])")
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
