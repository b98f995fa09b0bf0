"""The single hydraulic leg of paper A (docs/design.md, 1a) as MJCF + a dm_control Physics.

No task and no hydraulics here: the cylinders are force actuators along spatial tendons, and the
hydraulic model (valves, chambers) later computes the forces and applies them with
``LegPhysics.set_cylinder_forces``.

Rig (a boom / slider test rig, no pitch)
----------------------------------------
    world ── rig_x (slide x: the x carriage) ── hip (slide z ``rig_z``: the vertical slider that
    carries the hip assembly) ── thigh (hinge ``hip``) ── shank (hinge ``knee``) ── foot sphere

qpos = [x_hip, z_hip, q1, q2] (both slides read world coordinates of the hip joint directly; the
hinges carry ``ref`` = the initial stance, so ``mj_resetData`` / ``Physics.reset`` put the leg in
the configured crouch with its foot on the ground).

Frames and signs: world x forward, z up, y lateral. Both hinges turn about -y, which makes a
positive angle a counter-clockwise rotation in the (x, z) plane, i.e. the foot follows
kinematics.forward_kinematics: x = L1 sin q1 + L2 sin(q1+q2), z = -L1 cos q1 - L2 cos(q1+q2).

Masses (HyQ, hyq-description URDF; the x/z split of the rig is ours)
--------------------------------------------------------------------
    rig_x  x carriage (moves in x only)                1.00 kg  } HyQ single-leg rig slider,
    hip    z slider (moves in x and z)                 3.00 kg  } ~4 kg in all
           + hip assembly (HAA link, abduction locked)  2.93 kg
    thigh  upper leg (incl. hip cylinder, as in HyQ)   2.64 kg
    shank  lower leg + foot (incl. knee cylinder)      0.88 kg
    → 10.45 kg move horizontally, 9.45 kg vertically.
The cylinders themselves are massless spatial tendons (HyQ's URDF lumps the actuators into the
link masses, and so do we). Link inertias: uniform solid cylinder (rod) of the link length L and
drawing radius r about its centre (COM at mid-length): I_pitch = m (3 r^2 + L^2) / 12,
I_axial = m r^2 / 2 (thigh: I_pitch = 0.0274 kg m^2, shank 0.0090 kg m^2). Rig bodies
only translate, their rotational inertia is irrelevant (a box formula keeps MuJoCo happy).

Cylinder mounting (law of cosines; docs/design.md, 1a)
---------------------------------------------
l = sqrt(a^2 + b^2 - 2ab cos(q + phi0)) is the distance between a point at radius a on the
proximal body and a point at radius b on the distal body, both in the joint's (x, z) plane, when
the angle between the two attachment vectors seen from the joint is q + phi0. With the base
direction at angle ``mount`` (counter-clockwise from +x, in the proximal body's frame) and the rod
eye at angle ``mount + phi0`` in the distal body's frame, the distal body turned by q puts the eye
at world angle mount + phi0 + q, so the included angle is exactly q + phi0 for any ``mount``:
    hip   base  on ``hip``   at a (cos m_h, sin m_h),  m_h = 180 deg: 0.232 m straight behind the
                                                        hip joint (a bracket on the z slider);
          eye   on ``thigh`` at b (cos(m_h + phi0_h), sin(m_h + phi0_h)) = 36 mm down the thigh
                                                        axis (phi0_h = 90 deg);
    knee  base  on ``thigh`` at a (cos m_k, sin m_k) relative to the knee, m_k = 90 deg: 0.232 m up
                                                        the thigh axis from the knee;
          eye   on ``shank`` at b (cos(m_k + phi0_k), sin(m_k + phi0_k)), a 36 mm lever just
                                                        behind the knee (phi0_k = 8 deg).
MuJoCo's spatial tendon between the two sites then has ten_length == cylinder_length(q) to
rounding, ten_J == moment_arm(q) (tests check both).

Actuator sign: a MuJoCo actuator with tendon transmission applies qfrc = ten_J^T * gear * force,
i.e. a POSITIVE actuator force acts to LENGTHEN the tendon (unlike a real tendon it can push).
With gear = +1 a positive ctrl is therefore an extending cylinder force, matching the hydraulics'
F = pA AA - pB AB; ``set_cylinder_forces`` writes F straight to ctrl. ctrl is not limited
(ctrllimited="false"): MuJoCo must never clip the hydraulic force silently.

Stops: the joint ranges are kinematics.joint_range of each cylinder, and the tendons are limited
to the stroke [l_min, l_max]; both describe the same end stop (redundant constraints, which
MuJoCo's soft constraint solver handles), with the limit softness ``limit_timeconst`` (4 ms: a
free swing driven into a stop by 3 kN overshoots the stroke by 1-3 mm, then rests within 0.01 mm).
The x carriage's rail ends at ``rail_min`` / ``rail_max`` from the start, with the same softness.

Contacts: only the foot collides with the ground; obstacle boxes collide with the foot, thigh and
shank; no self-collisions (contype/conaffinity bits: foot 2, links 4; ground accepts 2, obstacles
2|4). The links are CYLINDER geoms, not capsules: MuJoCo's analytic capsule-box test misses a
capsule whose segment crosses a box with both end caps outside (no contact, or a depth of only
the radius); cylinder-box goes through the general convex (GJK/EPA) path and gets it right.
Rubber on floor: friction 0.9 (both geoms; MuJoCo takes the max), condim 3. Softness: solref
(timeconst 4 ms = 8 physics steps, dampratio 1), solimp (0.95, 0.99, 1 mm): at rest MuJoCo's
acceleration-space contact sinks by r = (1 - d) g / (d k) with k = 1 / (d^2 tc^2 dr^2), i.e.
~0.03 mm whatever the mass, and a 1 m/s touchdown peaks near v tc / e ~ 1.3 mm (tests: < 2 mm).
Colliding geoms carry margin = gap = 1 um so that a foot put exactly on the ground (distance
+-1e-16 after rounding) is still listed as a contact, inactive until it penetrates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import mujoco
import numpy as np
from dm_control.mujoco import engine

from hydraulic_hop.config import LegConfig
from hydraulic_hop.physics import kinematics
from hydraulic_hop.validation import ConfigError, check_range

__all__ = ["LegConfig", "Obstacle", "leg_mjcf", "LegPhysics", "summary"]

# Collision bits (contype/conaffinity).
_FOOT_BIT = 2
_LINK_BIT = 4
# Lateral half-width of the obstacle boxes and the ground's drawn size (planar model) [m].
_OBSTACLE_HALF_DEPTH = 0.3
_GROUND_HALF_SIZE = (10.0, 1.0)
# Drawing sizes of the rig bodies (no collisions) [m].
_CARRIAGE_HALF_SIZE = (0.08, 0.04, 0.02)
_HIP_HALF_SIZE = (0.05, 0.05, 0.05)
_CYLINDER_DRAW_WIDTH = 0.008
_SITE_SIZE = 0.006
# A contact counts as touching up to this separation [m]: set_stance puts the foot exactly on the
# ground, where rounding leaves the distance at +-1e-16, and MuJoCo only lists contacts closer than
# the margin. Colliding geoms get margin = gap = this value: contacts within it are listed in
# mjData.contact but are inactive (no force) until the geoms actually penetrate.
_TOUCH_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Obstacle:
    """A box on the ground: centre at ``x`` [m], ``height`` [m] tall, ``width`` [m] along x."""

    x: float
    height: float
    width: float

    def __post_init__(self) -> None:
        check_range("obstacle.x", self.x, -1e3, 1e3)
        check_range("obstacle.height", self.height, 0.0, 10.0, low_open=True)
        check_range("obstacle.width", self.width, 0.0, 10.0, low_open=True)


def _rod_inertia(mass: float, length: float, radius: float) -> tuple[float, float, float]:
    """Solid cylinder along z about its centre: (Ixx, Iyy, Izz) = (m(3r^2+L^2)/12, same,
    m r^2/2)."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return transverse, transverse, 0.5 * mass * radius**2


def _box_inertia(mass: float, half: Sequence[float]) -> tuple[float, float, float]:
    x, y, z = (2.0 * h for h in half)
    return mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12


def _xz(radius: float, angle: float, origin_z: float = 0.0) -> str:
    """MJCF position of a point at ``radius`` and ``angle`` (ccw from +x) in a body's x-z plane."""
    return f"{radius * math.cos(angle):.17g} 0 {origin_z + radius * math.sin(angle):.17g}"


def _floats(values: Iterable[float]) -> str:
    return " ".join(f"{v:.17g}" for v in values)


def _as_obstacles(obstacles: Iterable) -> list[Obstacle]:
    out = []
    for i, ob in enumerate(obstacles):
        if isinstance(ob, Obstacle):
            out.append(ob)
            continue
        try:
            x, height, width = (float(v) for v in ob)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"obstacle {i}: expected (x, height, width), got {ob!r}") from err
        out.append(Obstacle(x, height, width))
    return out


def _contact_attributes(cfg: LegConfig) -> str:
    """The colliders' contact: friction, MuJoCo's touch margin, soft-contact solref / solimp."""
    return (f'friction="{cfg.friction} 0.005 0.0001" condim="3" '
            f'margin="{_TOUCH_TOLERANCE}" gap="{_TOUCH_TOLERANCE}" '
            f'solref="{cfg.contact_timeconst} {cfg.contact_dampratio}" '
            f'solimp="{cfg.contact_dmin} {cfg.contact_dmax} {cfg.contact_width} 0.5 2"')


def _limit_attributes(cfg: LegConfig) -> str:
    """The softness of the joint, rail and cylinder end stops."""
    return (f'solreflimit="{cfg.limit_timeconst} 1" '
            f'solimplimit="{cfg.contact_dmin} {cfg.contact_dmax} {cfg.contact_width} 0.5 2"')


def _obstacle_geoms(obstacles: Iterable) -> str:
    """One box geom ``obstacle_<i>`` per (x, height, width), standing on the ground."""
    return "\n".join(
        f'    <geom name="obstacle_{i}" class="collider" type="box" '
        f'pos="{ob.x:.17g} 0 {ob.height / 2:.17g}" '
        f'size="{ob.width / 2:.17g} {_OBSTACLE_HALF_DEPTH} {ob.height / 2:.17g}" '
        f'contype="0" conaffinity="{_FOOT_BIT | _LINK_BIT}" rgba="0.8 0.5 0.2 1"/>'
        for i, ob in enumerate(_as_obstacles(obstacles)))


def _cylinder_tendons(cfg: LegConfig, limit: str) -> str:
    """The two cylinders as spatial tendons between their base and eye sites, limited to the
    stroke, each driven by a force motor (the hydraulics set its force)."""
    hip_geom, knee_geom = cfg.hip_cylinder, cfg.knee_cylinder
    return f"""  <tendon>
    <spatial name="hip_cylinder" limited="true" range="{hip_geom.l_min:.17g} {hip_geom.l_max:.17g}"
             width="{_CYLINDER_DRAW_WIDTH}" rgba="0.2 0.6 0.9 1" {limit}
             margin="{cfg.limit_margin}">
      <site site="hip_cylinder_base"/>
      <site site="hip_cylinder_eye"/>
    </spatial>
    <spatial name="knee_cylinder" limited="true"
             range="{knee_geom.l_min:.17g} {knee_geom.l_max:.17g}"
             width="{_CYLINDER_DRAW_WIDTH}" rgba="0.2 0.6 0.9 1" {limit}
             margin="{cfg.limit_margin}">
      <site site="knee_cylinder_base"/>
      <site site="knee_cylinder_eye"/>
    </spatial>
  </tendon>
  <actuator>
    <motor name="hip_force" tendon="hip_cylinder" gear="1" ctrllimited="false"/>
    <motor name="knee_force" tendon="knee_cylinder" gear="1" ctrllimited="false"/>
  </actuator>
"""


def leg_mjcf(cfg: LegConfig, obstacles: Iterable = ()) -> str:
    """MJCF of the leg on its x/z rig; ``obstacles``: (x, height, width) boxes ``obstacle_<i>``."""
    l1, l2 = cfg.thigh_length, cfg.shank_length
    hip_geom, knee_geom = cfg.hip_cylinder, cfg.knee_cylinder
    q1_lo, q1_hi = kinematics.joint_range(hip_geom)
    q2_lo, q2_hi = kinematics.joint_range(knee_geom)
    q1_0, q2_0 = cfg.initial_hip_angle, cfg.initial_knee_angle
    h0 = cfg.stance_hip_height()
    hip_body_mass = cfg.rig_z_mass + cfg.hip_mass  # the rig's z carriage moves with the hip
    contact, limit = _contact_attributes(cfg), _limit_attributes(cfg)
    boxes = _obstacle_geoms(obstacles)
    hinge = f'damping="{cfg.joint_damping}" armature="{cfg.joint_armature}" limited="true" {limit}'
    # Hinges: axis -y (positive angle = ccw in x-z = kinematics' sign). Each child body is drawn
    # turned by its initial angle and the hinge's ref is that angle, so qpos is the absolute joint
    # angle and qpos0 is the initial stance.
    return f"""
<mujoco model="hydraulic_leg">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="{cfg.physics_timestep}" gravity="0 0 {-cfg.gravity}"
          integrator="{cfg.integrator}"/>
  <visual><global azimuth="90" elevation="-10"/></visual>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.6 0.6 0.7 1"/>
    <site size="{_SITE_SIZE}" rgba="0.9 0.1 0.1 1"/>
    <default class="collider"><geom {contact}/></default>
  </default>
  <worldbody>
    <light name="sun" pos="0 -2 3" dir="0 0.5 -1" directional="true"/>
    <geom name="ground" class="collider" type="plane"
          size="{_GROUND_HALF_SIZE[0]} {_GROUND_HALF_SIZE[1]} 0.05"
          contype="0" conaffinity="{_FOOT_BIT}" rgba="0.4 0.4 0.4 1"/>
{boxes}
    <camera name="side" pos="0 -2.5 0.6" xyaxes="1 0 0 0 0 1" mode="trackcom"/>
    <body name="rig_x">
      <joint name="rig_x" type="slide" axis="1 0 0" damping="{cfg.rig_damping}"
             limited="true" range="{cfg.rail_min} {cfg.rail_max}" {limit}/>
      <inertial pos="0 0 {h0:.17g}" mass="{cfg.rig_x_mass}"
                diaginertia="{_floats(_box_inertia(cfg.rig_x_mass, _CARRIAGE_HALF_SIZE))}"/>
      <geom name="carriage" type="box" pos="0 0 {h0 + 0.1:.17g}"
            size="{_floats(_CARRIAGE_HALF_SIZE)}"/>
      <body name="hip" pos="0 0 {h0:.17g}">
        <joint name="rig_z" type="slide" axis="0 0 1" ref="{h0:.17g}" damping="{cfg.rig_damping}"/>
        <inertial pos="0 0 0" mass="{hip_body_mass}"
                  diaginertia="{_floats(_box_inertia(hip_body_mass, _HIP_HALF_SIZE))}"/>
        <geom name="hip_assembly" type="box" size="{_floats(_HIP_HALF_SIZE)}" rgba="0.3 0.3 0.5 1"/>
        <site name="hip"/>
        <site name="hip_cylinder_base" pos="{_xz(hip_geom.a, cfg.hip_cylinder_mount)}"/>
        <body name="thigh" axisangle="0 -1 0 {q1_0:.17g}">
          <joint name="hip" type="hinge" axis="0 -1 0" range="{q1_lo:.17g} {q1_hi:.17g}"
                 ref="{q1_0:.17g}" {hinge}/>
          <inertial pos="0 0 {-l1 / 2:.17g}" mass="{cfg.thigh_mass}"
                    diaginertia="{_floats(_rod_inertia(cfg.thigh_mass, l1, cfg.thigh_radius))}"/>
          <geom name="thigh" class="collider" type="cylinder" fromto="0 0 0 0 0 {-l1:.17g}"
                size="{cfg.thigh_radius}" contype="{_LINK_BIT}" conaffinity="0"/>
          <site name="hip_cylinder_eye"
                pos="{_xz(hip_geom.b, cfg.hip_cylinder_mount + hip_geom.phi0)}"/>
          <site name="knee_cylinder_base" pos="{_xz(knee_geom.a, cfg.knee_cylinder_mount, -l1)}"/>
          <body name="shank" pos="0 0 {-l1:.17g}" axisangle="0 -1 0 {q2_0:.17g}">
            <joint name="knee" type="hinge" axis="0 -1 0" range="{q2_lo:.17g} {q2_hi:.17g}"
                   ref="{q2_0:.17g}" {hinge}/>
            <inertial pos="0 0 {-l2 / 2:.17g}" mass="{cfg.shank_mass}"
                      diaginertia="{_floats(_rod_inertia(cfg.shank_mass, l2, cfg.shank_radius))}"/>
            <geom name="shank" class="collider" type="cylinder" fromto="0 0 0 0 0 {-l2:.17g}"
                  size="{cfg.shank_radius}" contype="{_LINK_BIT}" conaffinity="0"/>
            <geom name="foot" class="collider" type="sphere" pos="0 0 {-l2:.17g}"
                  size="{cfg.foot_radius}" contype="{_FOOT_BIT}" conaffinity="0"
                  rgba="0.1 0.1 0.1 1"/>
            <site name="foot" pos="0 0 {-l2:.17g}"/>
            <site name="knee_cylinder_eye"
                  pos="{_xz(knee_geom.b, cfg.knee_cylinder_mount + knee_geom.phi0)}"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
{_cylinder_tendons(cfg, limit)}</mujoco>
"""


class LegPhysics(engine.Physics):
    """MuJoCo physics of the leg; all positions and velocities are planar (x, z) pairs.

    Joint, tendon and actuator order is always (hip, knee). Readings are of the current mjData:
    they are in sync with qpos/qvel after ``step`` (dm_control's legacy step ends with mj_step1)
    and after ``forward``/``reset_context``.
    """

    cfg: LegConfig
    obstacles: tuple[Obstacle, ...]

    @classmethod
    def from_config(cls, cfg: LegConfig | None = None, obstacles: Iterable = ()) -> "LegPhysics":
        cfg = LegConfig() if cfg is None else cfg
        obstacles = tuple(_as_obstacles(obstacles))
        physics = cls.from_xml_string(leg_mjcf(cfg, obstacles))
        physics.cfg = cfg
        physics.obstacles = obstacles
        physics._cache_ids()
        physics.set_stance(cfg.initial_hip_angle, cfg.initial_knee_angle)
        return physics

    def _cache_ids(self) -> None:
        m = self.model.ptr

        def ids(kind, names):
            return np.array([mujoco.mj_name2id(m, kind, n) for n in names])

        self._qpos_rig = m.jnt_qposadr[ids(mujoco.mjtObj.mjOBJ_JOINT, ("rig_x", "rig_z"))]
        self._qpos_leg = m.jnt_qposadr[ids(mujoco.mjtObj.mjOBJ_JOINT, ("hip", "knee"))]
        self._dof_rig = m.jnt_dofadr[ids(mujoco.mjtObj.mjOBJ_JOINT, ("rig_x", "rig_z"))]
        self._dof_leg = m.jnt_dofadr[ids(mujoco.mjtObj.mjOBJ_JOINT, ("hip", "knee"))]
        self._tendons = ids(mujoco.mjtObj.mjOBJ_TENDON, ("hip_cylinder", "knee_cylinder"))
        self._actuators = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, ("hip_force", "knee_force"))
        self._foot_site = int(ids(mujoco.mjtObj.mjOBJ_SITE, ("foot",))[0])
        self._hip_site = int(ids(mujoco.mjtObj.mjOBJ_SITE, ("hip",))[0])
        self._foot_geom = int(ids(mujoco.mjtObj.mjOBJ_GEOM, ("foot",))[0])
        self._ground_geom = int(ids(mujoco.mjtObj.mjOBJ_GEOM, ("ground",))[0])
        self._obstacle_geoms = frozenset(
            int(i) for i in ids(mujoco.mjtObj.mjOBJ_GEOM,
                                [f"obstacle_{i}" for i in range(len(self.obstacles))]))

    # -- state -------------------------------------------------------------------------------
    def joint_angles(self) -> np.ndarray:
        """(q1, q2) [rad]."""
        return self.data.qpos[self._qpos_leg].copy()

    def joint_velocities(self) -> np.ndarray:
        """(dq1, dq2) [rad/s]."""
        return self.data.qvel[self._dof_leg].copy()

    def cylinder_lengths(self) -> np.ndarray:
        """(l_hip, l_knee) [m]: MuJoCo's ten_length of the two cylinder tendons."""
        return self.data.ten_length[self._tendons].copy()

    def cylinder_velocities(self) -> np.ndarray:
        """(dl_hip, dl_knee) [m/s], positive extending: MuJoCo's ten_velocity."""
        return self.data.ten_velocity[self._tendons].copy()

    def hip_position(self) -> np.ndarray:
        """World (x, z) of the hip joint [m]."""
        return self.data.site_xpos[self._hip_site][[0, 2]].copy()

    def hip_velocity(self) -> np.ndarray:
        """World (vx, vz) of the hip [m/s] (the rig slides' velocities)."""
        return self.data.qvel[self._dof_rig].copy()

    def foot_position(self) -> np.ndarray:
        """World (x, z) of the foot sphere's centre [m]."""
        return self.data.site_xpos[self._foot_site][[0, 2]].copy()

    def foot_position_relative_to_hip(self) -> np.ndarray:
        """(x, z) of the foot centre relative to the hip [m] (kinematics.forward_kinematics)."""
        return self.foot_position() - self.hip_position()

    def foot_velocity(self) -> np.ndarray:
        """World (vx, vz) of the foot centre [m/s]: site Jacobian times qvel."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model.ptr, self.data.ptr, jacp, None, self._foot_site)
        return (jacp @ self.data.qvel)[[0, 2]]

    def foot_height(self) -> float:
        """Height of the lowest point of the foot sphere above the ground [m] (< 0: sinking)."""
        return float(self.foot_position()[1] - self.cfg.foot_radius)

    def _contact_geoms(self):
        ncon = self.data.ncon
        return zip(self.data.contact.geom1[:ncon], self.data.contact.geom2[:ncon],
                   self.data.contact.dist[:ncon])

    def contact_pairs(self) -> list[tuple[str, str]]:
        """Names of the geom pairs in contact (penetrating or touching)."""
        name = lambda g: mujoco.mj_id2name(self.model.ptr, mujoco.mjtObj.mjOBJ_GEOM, int(g))
        return [(name(g1), name(g2)) for g1, g2, dist in self._contact_geoms()
                if dist <= _TOUCH_TOLERANCE]

    def obstacle_contacts(self) -> list[tuple[str, str]]:
        """(leg geom, obstacle geom) pairs in contact: foot, thigh or shank touching a box."""
        out = []
        for g1, g2 in self.contact_pairs():
            if g1.startswith("obstacle_"):
                g1, g2 = g2, g1
            if g2.startswith("obstacle_"):
                out.append((g1, g2))
        return out

    # -- actuation ---------------------------------------------------------------------------
    def set_cylinder_forces(self, forces) -> None:
        """Cylinder forces (F_hip, F_knee) [N], positive EXTENDING (pushes the mounts apart)."""
        forces = np.asarray(forces, dtype=float).reshape(-1)
        if forces.shape != (2,) or not np.all(np.isfinite(forces)):
            raise ValueError(f"set_cylinder_forces needs 2 finite forces (hip, knee), got {forces}")
        # gear = +1 and MuJoCo's tendon actuators push along increasing length: no sign flip.
        self.data.ctrl[self._actuators] = forces

    def cylinder_forces(self) -> np.ndarray:
        """(F_hip, F_knee) [N] currently applied, positive extending."""
        return self.data.ctrl[self._actuators].copy()

    def cylinder_joint_torques(self) -> np.ndarray:
        """Generalized forces (tau_hip, tau_knee) [N m] the cylinder actuators produce
        (qfrc_actuator)."""
        return self.data.qfrc_actuator[self._dof_leg].copy()

    def tendon_jacobian(self) -> np.ndarray:
        """Dense d(l_hip, l_knee)/d qvel, shape (2, nv) (MuJoCo 4 stores ten_J sparse)."""
        m, d = self.model.ptr, self.data.ptr
        dense = np.zeros((m.ntendon, m.nv))
        mujoco.mju_sparse2dense(dense, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        return dense[self._tendons]

    def moment_arms(self) -> np.ndarray:
        """(r_hip, r_knee) [m] = d l / d q from MuJoCo's tendon Jacobian (kinematics.moment_arm)."""
        jac = self.tendon_jacobian()
        return np.array([jac[0, self._dof_leg[0]], jac[1, self._dof_leg[1]]])

    # -- state setting ---------------------------------------------------------------------------
    def set_stance(self, q1: float, q2: float, x: float = 0.0) -> None:
        """Reset to joint angles (q1, q2) with the foot sphere resting on the ground (touching,
        no penetration), the hip at horizontal position ``x``, everything at rest, forces zero."""
        self.set_leg_state(q1, q2, hip_x=x)

    def set_leg_state(self, q1: float, q2: float, hip_x: float = 0.0, hip_z: float | None = None,
                  hip_velocity=(0.0, 0.0), joint_velocity=(0.0, 0.0)) -> None:
        """Reset to an arbitrary state: joint angles, hip (x, z) (``hip_z=None``: foot resting
        on the ground) and velocities; forces zero."""
        z = self.cfg.stance_hip_height(q1, q2) if hip_z is None else hip_z
        with self.reset_context():
            self.data.qpos[self._qpos_rig] = (hip_x, z)
            self.data.qpos[self._qpos_leg] = (q1, q2)
            self.data.qvel[self._dof_rig] = hip_velocity
            self.data.qvel[self._dof_leg] = joint_velocity


def summary(cfg: LegConfig | None = None) -> str:
    """Human-readable geometry: site positions, joint ranges, moment arms, masses."""
    cfg = LegConfig() if cfg is None else cfg
    physics = LegPhysics.from_config(cfg)
    m = physics.model
    lines = ["Hydraulic leg (hydraulic_hop.physics.leg_model), stance q1 = "
             f"{math.degrees(cfg.initial_hip_angle):.1f} deg, "
             f"q2 = {math.degrees(cfg.initial_knee_angle):.1f} deg, "
             f"hip height {cfg.stance_hip_height():.4f} m", "", "sites (body frame, x z) [m]:"]
    for i in range(m.nsite):
        name = m.id2name(i, "site")
        body = m.id2name(int(m.site_bodyid[i]), "body")
        pos = m.site_pos[i]
        lines.append(f"  {name:20s} on {body:6s}  ({pos[0]:+.4f}, {pos[2]:+.4f})")
    lines += ["", "joint  a [m]  b [m]  phi0 [deg]  mount [deg]  range [deg]          "
              "stroke [m]       moment arm [mm]"]
    for joint in ("hip", "knee"):
        g = cfg._geometry(joint)
        lo, hi = kinematics.joint_range(g)
        r_lo, r_hi = kinematics.moment_arm_range(g)
        mount = getattr(cfg, f"{joint}_cylinder_mount")
        lines.append(f"{joint:5s}  {g.a:.3f}  {g.b:.3f}  {math.degrees(g.phi0):9.1f}  "
                     f"{math.degrees(mount):10.1f}  "
                     f"{math.degrees(lo):+7.1f} .. {math.degrees(hi):+7.1f}  "
                     f"{g.l_min:.3f} .. {g.l_max:.3f}  {r_lo * 1e3:5.1f} .. {r_hi * 1e3:5.1f}")
    lines += ["", "bodies: mass [kg], inertia diag [kg m^2]:"]
    for i in range(1, m.nbody):
        inertia = " ".join(f"{v:.3e}" for v in m.body_inertia[i])
        lines.append(f"  {m.id2name(i, 'body'):6s}  {m.body_mass[i]:6.3f}   {inertia}")
    lines.append(f"  total   {float(np.sum(m.body_mass)):6.3f}  (moving in z: "
                 f"{float(m.body_subtreemass[m.name2id('hip', 'body')]):.3f})")
    lines.append(f"contact: friction {cfg.friction}, solref ({cfg.contact_timeconst}, "
                 f"{cfg.contact_dampratio}), solimp ({cfg.contact_dmin}, {cfg.contact_dmax}, "
                 f"{cfg.contact_width}); timestep {cfg.physics_timestep} s, {cfg.integrator}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(summary())
