"""The hydraulic leg's MuJoCo model (hydraulic_hop.physics.leg_model) against kinematics.py and
physics."""

import math

import mujoco
import numpy as np
import pytest

from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.physics import kinematics as K
from hydraulic_hop.physics import leg_kernel
from hydraulic_hop.physics.leg_model import LegConfig, LegPhysics, leg_mjcf
from hydraulic_hop.physics.mjc import DataPointers
from hydraulic_hop.tasks.leg import kernel_ids, kernel_parameters

TOL = 1e-6


def _custom_config() -> LegConfig:
    """A non-default mounting: other a, b, phi0 and base directions (the length law must hold
    for any mount angle) and other link lengths."""
    hip = K.CylinderGeometry(a=0.22, b=0.05, phi0=math.radians(70.0))
    knee = K.CylinderGeometry(a=0.225, b=0.045, phi0=math.radians(20.0))
    return LegConfig(
        thigh_length=0.30, shank_length=0.40,
        hip_cylinder_a=hip.a, hip_cylinder_b=hip.b, hip_cylinder_phi0=hip.phi0,
        knee_cylinder_a=knee.a, knee_cylinder_b=knee.b, knee_cylinder_phi0=knee.phi0,
        hip_cylinder_mount=0.3, knee_cylinder_mount=-2.0,
        initial_hip_angle=float(np.mean(K.joint_range(hip))),
        initial_knee_angle=float(np.mean(K.joint_range(knee))))


CONFIGS = {"default": LegConfig, "custom": _custom_config}


@pytest.fixture(scope="module", params=sorted(CONFIGS))
def leg(request) -> LegPhysics:
    return LegPhysics.from_config(CONFIGS[request.param]())


@pytest.fixture(scope="module")
def default_leg() -> LegPhysics:
    return LegPhysics.from_config(LegConfig())


def joint_samples(cfg: LegConfig, n_grid: int = 25, n_random: int = 200, seed: int = 0):
    """(q1, q2) pairs: a grid over both joint ranges (ends included) plus uniform random ones."""
    (a1, b1), (a2, b2) = cfg.hip_range, cfg.knee_range
    g1, g2 = np.meshgrid(np.linspace(a1, b1, n_grid), np.linspace(a2, b2, n_grid))
    rng = np.random.default_rng(seed)
    r1, r2 = rng.uniform(a1, b1, n_random), rng.uniform(a2, b2, n_random)
    return np.column_stack([np.concatenate([g1.ravel(), r1]), np.concatenate([g2.ravel(), r2])])


def put(physics: LegPhysics, q1, q2, hip_x=0.0, hip_z=2.0, **velocities):
    """Place the leg (default: hanging in the air) and update all position-dependent fields."""
    physics.set_leg_state(float(q1), float(q2), hip_x=hip_x, hip_z=hip_z, **velocities)


# the touch tolerance the tasks give the kernel
_TOUCH = kernel_parameters(load_task_config("leg_jump"))[leg_kernel.P_TOUCH]


def kernel_contacts(physics: LegPhysics) -> tuple[bool, bool]:
    """(foot on the ground, leg touching an obstacle): the compiled kernel's own contact rule
    (leg_kernel.contacts, what take-off, landing and collisions read) on MuJoCo's contact list."""
    pointers = DataPointers([physics.data.ptr])
    obstacles = np.array(sorted(physics._obstacle_geoms), dtype=np.int64)
    on_ground, hit = leg_kernel.contacts(pointers.table[0], kernel_ids(physics), obstacles, _TOUCH,
                                         pointers.contact_stride)
    return bool(on_ground), bool(hit)


# ------------------------------------------------------------------------------- geometry
def test_tendon_lengths_equal_kinematics(leg):
    cfg = leg.cfg
    worst = 0.0
    for q1, q2 in joint_samples(cfg):
        put(leg, q1, q2)
        expected = [K.cylinder_length(q1, cfg.hip_cylinder),
                    K.cylinder_length(q2, cfg.knee_cylinder)]
        worst = max(worst, np.max(np.abs(leg.cylinder_lengths() - expected)))
    assert worst < TOL


def test_moment_arms_equal_kinematics(leg):
    cfg = leg.cfg
    for q1, q2 in joint_samples(cfg, n_grid=15, n_random=100, seed=1):
        put(leg, q1, q2, hip_x=0.3, hip_z=1.1)
        expected = [K.moment_arm(q1, cfg.hip_cylinder), K.moment_arm(q2, cfg.knee_cylinder)]
        np.testing.assert_allclose(leg.moment_arms(), expected, atol=TOL, rtol=0)
        jac = leg.tendon_jacobian()
        # Each cylinder depends only on its own joint: no rig or cross-joint terms.
        hip_dof, knee_dof = (leg.model.jnt_dofadr[leg.model.name2id(j, "joint")]
                             for j in ("hip", "knee"))
        mask = np.ones_like(jac, dtype=bool)
        mask[0, hip_dof] = mask[1, knee_dof] = False
        assert np.all(np.abs(jac[mask]) < 1e-12)


def test_moment_arms_match_finite_difference_of_mujoco_lengths(default_leg):
    leg, h = default_leg, 1e-6
    for q1, q2 in joint_samples(leg.cfg, n_grid=5, n_random=10, seed=2):
        q1 = np.clip(q1, leg.cfg.hip_range[0] + h, leg.cfg.hip_range[1] - h)
        q2 = np.clip(q2, leg.cfg.knee_range[0] + h, leg.cfg.knee_range[1] - h)
        put(leg, q1 + h, q2 + h)
        plus = leg.cylinder_lengths()
        put(leg, q1 - h, q2 - h)
        minus = leg.cylinder_lengths()
        put(leg, q1, q2)
        np.testing.assert_allclose((plus - minus) / (2 * h), leg.moment_arms(), atol=1e-7)


def test_foot_position_and_velocity_equal_kinematics(leg):
    cfg = leg.cfg
    rng = np.random.default_rng(3)
    for q1, q2 in joint_samples(cfg, n_grid=9, n_random=100, seed=4):
        hip = rng.uniform([-1.0, 0.8], [1.0, 1.5])
        dq = rng.normal(0.0, 5.0, 2)
        put(leg, q1, q2, hip_x=hip[0], hip_z=hip[1], joint_velocity=dq)
        fk = K.forward_kinematics(q1, q2, l1=cfg.thigh_length, l2=cfg.shank_length)
        np.testing.assert_allclose(leg.foot_position_relative_to_hip(), fk, atol=TOL, rtol=0)
        np.testing.assert_allclose(leg.hip_position(), hip, atol=1e-12)
        np.testing.assert_allclose(leg.foot_position(), hip + np.asarray(fk), atol=TOL, rtol=0)
        np.testing.assert_allclose(leg.joint_angles(), (q1, q2), atol=1e-12)
        v = K.foot_velocity(q1, q2, dq[0], dq[1], l1=cfg.thigh_length, l2=cfg.shank_length)
        np.testing.assert_allclose(leg.foot_velocity(), v, atol=TOL, rtol=0)
        np.testing.assert_allclose(leg.joint_velocities(), dq, atol=1e-12)
        # The cylinder rod velocities are r(q) dq (MuJoCo's ten_velocity).
        np.testing.assert_allclose(
            leg.cylinder_velocities(),
            [K.cylinder_velocity(q1, dq[0], cfg.hip_cylinder),
             K.cylinder_velocity(q2, dq[1], cfg.knee_cylinder)],
            atol=TOL, rtol=0)
    # A moving rig adds its velocity to the foot's.
    put(leg, cfg.initial_hip_angle, cfg.initial_knee_angle, hip_velocity=(0.7, -1.2),
        joint_velocity=(1.0, -2.0))
    v = K.foot_velocity(cfg.initial_hip_angle, cfg.initial_knee_angle, 1.0, -2.0,
                        l1=cfg.thigh_length, l2=cfg.shank_length)
    np.testing.assert_allclose(leg.foot_velocity(), np.add(v, (0.7, -1.2)), atol=TOL)
    np.testing.assert_allclose(leg.hip_velocity(), (0.7, -1.2))


def test_joint_ranges_and_stroke_ends(leg):
    cfg, model = leg.cfg, leg.model
    for joint, tendon, geom in (("hip", "hip_cylinder", cfg.hip_cylinder),
                                ("knee", "knee_cylinder", cfg.knee_cylinder)):
        jid, tid = model.name2id(joint, "joint"), model.name2id(tendon, "tendon")
        assert model.jnt_limited[jid] and model.tendon_limited[tid]
        np.testing.assert_allclose(model.jnt_range[jid], K.joint_range(geom), atol=1e-12)
        np.testing.assert_allclose(model.tendon_range[tid], (geom.l_min, geom.l_max), atol=1e-12)
    (a1, b1), (a2, b2) = cfg.hip_range, cfg.knee_range
    for q1, q2, expected in ((a1, a2, 0.201), (b1, b2, 0.261)):
        put(leg, q1, q2)
        np.testing.assert_allclose(leg.cylinder_lengths(), [expected, expected], atol=1e-9)


def test_defaults_follow_design():
    cfg = LegConfig()
    assert cfg.hip_cylinder == K.HIP_CYLINDER and cfg.knee_cylinder == K.KNEE_CYLINDER
    assert (cfg.thigh_length, cfg.shank_length) == (0.35, 0.35)
    lo, hi = cfg.knee_range
    assert math.degrees(hi - lo) >= 100.0
    assert min(K.moment_arm_range(cfg.hip_cylinder)[0],
               K.moment_arm_range(cfg.knee_cylinder)[0]) >= 0.015


# ------------------------------------------------------------------------------- actuation
def _push(physics: LegPhysics, forces, steps: int = 40) -> np.ndarray:
    """Change of the cylinder lengths after ``steps`` substeps under ``forces`` with the rig held
    fixed in the air (rig slides reset every substep), gravity on."""
    cfg = physics.cfg
    put(physics, cfg.initial_hip_angle, cfg.initial_knee_angle, hip_z=1.5)
    rig = physics.named.data.qpos[["rig_x", "rig_z"]].copy()
    start = physics.cylinder_lengths()
    for _ in range(steps):
        physics.named.data.qpos[["rig_x", "rig_z"]] = rig
        physics.named.data.qvel[["rig_x", "rig_z"]] = 0.0
        physics.forward()
        physics.set_cylinder_forces(forces)
        physics.step()
        assert np.allclose(physics.cylinder_forces(), forces)
    return physics.cylinder_lengths() - start


@pytest.mark.parametrize("joint", [0, 1], ids=["hip", "knee"])
def test_positive_cylinder_force_extends(default_leg, joint):
    force = np.zeros(2)
    force[joint] = 200.0
    passive = _push(default_leg, np.zeros(2))
    extended = _push(default_leg, force)
    retracted = _push(default_leg, -force)
    assert extended[joint] - passive[joint] > 1e-4  # > 0.1 mm in 20 ms
    assert retracted[joint] - passive[joint] < -1e-4
    _push(default_leg, force)
    assert default_leg.cylinder_velocities()[joint] > 0.0
    # The other cylinder is not driven directly; only the coupling through the dynamics moves it.
    assert abs(extended[1 - joint] - passive[1 - joint]) < abs(extended[joint] - passive[joint])


def test_generalized_torque_is_moment_arm_times_force(leg):
    cfg = leg.cfg
    rng = np.random.default_rng(5)
    for q1, q2 in joint_samples(cfg, n_grid=5, n_random=20, seed=6):
        put(leg, q1, q2)
        forces = rng.uniform(-3000.0, 3000.0, 2)
        leg.set_cylinder_forces(forces)
        leg.forward()
        r = (K.moment_arm(q1, cfg.hip_cylinder), K.moment_arm(q2, cfg.knee_cylinder))
        np.testing.assert_allclose(leg.cylinder_joint_torques(), np.multiply(r, forces),
                                   atol=1e-6 * 3000)
        np.testing.assert_allclose(leg.named.data.qfrc_actuator[["rig_x", "rig_z"]], 0.0, atol=1e-9)
        np.testing.assert_allclose(leg.data.actuator_force, forces)  # not clipped


def test_set_cylinder_forces_rejects_bad_input(default_leg):
    with pytest.raises(ValueError):
        default_leg.set_cylinder_forces([1.0, float("nan")])
    with pytest.raises(ValueError):
        default_leg.set_cylinder_forces([1.0, 2.0, 3.0])


# ------------------------------------------------------------------------------- ground contact
def test_reset_and_set_stance_put_the_foot_on_the_ground(default_leg):
    leg, cfg = default_leg, default_leg.cfg
    leg.reset()  # qpos0 is the configured stance
    np.testing.assert_allclose(leg.joint_angles(), (cfg.initial_hip_angle, cfg.initial_knee_angle),
                               atol=1e-12)
    assert abs(leg.foot_height()) < 1e-9 and kernel_contacts(leg) == (True, False)
    q1, q2 = math.radians(-30.0), math.radians(60.0)
    leg.set_stance(q1, q2, x=0.4)
    np.testing.assert_allclose(leg.joint_angles(), (q1, q2))
    assert abs(leg.foot_height()) < 1e-9 and kernel_contacts(leg) == (True, False)
    assert leg.hip_position()[0] == pytest.approx(0.4)
    assert np.all(leg.data.qvel == 0.0) and np.all(leg.cylinder_forces() == 0.0)
    put(leg, q1, q2, hip_z=1.0)
    assert kernel_contacts(leg) == (False, False)


def test_drop_onto_ground_with_joints_held(default_leg):
    leg, cfg = default_leg, default_leg.cfg
    q_hold = np.array([cfg.initial_hip_angle, cfg.initial_knee_angle])
    put(leg, *q_hold, hip_z=cfg.stance_hip_height() + 0.05)  # foot 5 cm above the ground
    kp, kd = 3000.0, 30.0  # N m/rad, N m s/rad: stiff joint-space PD through qfrc_applied
    lowest = np.inf
    for _ in range(int(round(1.0 / cfg.physics_timestep))):
        leg.named.data.qfrc_applied[["hip", "knee"]] = (-kp * (leg.joint_angles() - q_hold)
                                                        - kd * leg.joint_velocities())
        leg.step()
        lowest = min(lowest, leg.foot_height())
    state = np.concatenate([leg.data.qpos, leg.data.qvel])
    assert np.all(np.isfinite(state))
    assert kernel_contacts(leg) == (True, False)
    assert -0.002 < leg.foot_height() <= 1e-6  # resting, sunk by less than 2 mm
    assert lowest > -0.002  # also during the 1 m/s touchdown
    assert np.max(np.abs(leg.data.qvel)) < 1e-2  # at rest
    assert np.max(np.abs(leg.joint_angles() - q_hold)) < 0.02  # PD holds the crouch


def test_total_mass_equals_configured(leg):
    cfg, model = leg.cfg, leg.model
    assert float(np.sum(model.body_mass)) == pytest.approx(cfg.total_mass, rel=1e-12)
    named = leg.named.model.body_mass
    assert named["thigh"] == pytest.approx(cfg.thigh_mass)
    assert named["shank"] == pytest.approx(cfg.shank_mass)
    assert named["hip"] == pytest.approx(cfg.rig_z_mass + cfg.hip_mass)
    assert named["rig_x"] == pytest.approx(cfg.rig_x_mass)
    # The links' inertias are solid rods': what MuJoCo computes itself for a cylinder geom of
    # the link's mass, length and radius.
    for link, mass, length, radius in (
            ("thigh", cfg.thigh_mass, cfg.thigh_length, cfg.thigh_radius),
            ("shank", cfg.shank_mass, cfg.shank_length, cfg.shank_radius)):
        rod = mujoco.MjModel.from_xml_string(
            f"<mujoco><worldbody><body><geom type='cylinder' size='{radius!r} {length / 2!r}' "
            f"mass='{mass!r}'/></body></worldbody></mujoco>")
        np.testing.assert_allclose(sorted(leg.named.model.body_inertia[link]),
                                   sorted(rod.body_inertia[1]), rtol=1e-12)


def test_default_contact_parameters():
    cfg = LegConfig()
    assert 0.8 <= cfg.friction <= 1.0
    assert cfg.physics_timestep == 0.0005
    assert cfg.foot_radius == 0.02


# ------------------------------------------------------------------------------- obstacles
def test_obstacles_collide_with_foot_and_links():
    boxes = [(0.4, 0.35, 0.2), (1.6, 0.45, 0.2), (3.2, 0.60, 0.2)]
    leg = LegPhysics.from_config(LegConfig(), obstacles=boxes)
    for i, (x, h, w) in enumerate(boxes):
        name = f"obstacle_{i}"
        np.testing.assert_allclose(leg.named.model.geom_pos[name], (x, 0.0, h / 2))
        np.testing.assert_allclose(leg.named.model.geom_size[name][[0, 2]], (w / 2, h / 2))
    cfg = leg.cfg
    q1, q2 = cfg.initial_hip_angle, cfg.initial_knee_angle
    fx, fz = K.forward_kinematics(q1, q2)
    # Foot sphere 1 mm into the top of the second box.
    put(leg, q1, q2, hip_x=1.6 - fx, hip_z=0.45 + cfg.foot_radius - 0.001 - fz)
    assert ("foot", "obstacle_1") in leg.obstacle_contacts()
    assert kernel_contacts(leg) == (False, True)  # a collision; a box top is not the ground
    # Foot just above the box: no contact.
    put(leg, q1, q2, hip_x=1.6 - fx, hip_z=0.45 + cfg.foot_radius + 0.001 - fz)
    assert leg.obstacle_contacts() == [] and kernel_contacts(leg) == (False, False)
    # The shank lying 1 mm into the top of box 0 (thigh and foot clear of it).
    put(leg, 0.0, math.radians(90.0), hip_x=0.22,
        hip_z=0.35 + cfg.shank_radius - 0.001 + cfg.thigh_length)
    assert set(leg.obstacle_contacts()) == {("shank", "obstacle_0")}
    assert kernel_contacts(leg) == (False, True)
    # The thigh (vertical) 1 mm into the back face of box 0, shank pointing away from it.
    put(leg, 0.0, math.radians(90.0), hip_x=0.5 + cfg.thigh_radius - 0.001, hip_z=0.6)
    assert set(leg.obstacle_contacts()) == {("thigh", "obstacle_0")}
    assert kernel_contacts(leg) == (False, True)


def test_link_crossing_a_box_is_detected():
    # The shank passes right through box 0 with both of its ends outside it (MuJoCo's capsule-box
    # test misses this case; the links are cylinders for that reason).
    leg = LegPhysics.from_config(LegConfig(), obstacles=[(0.4, 0.35, 0.2)])
    for depth in (0.05, 0.1, 0.2, 0.3):  # shank this far below the box top
        put(leg, 0.0, math.radians(90.0), hip_x=0.2, hip_z=0.35 - depth + leg.cfg.thigh_length)
        assert ("shank", "obstacle_0") in leg.obstacle_contacts(), depth
    # The foot sphere's centre inside the box.
    q1, q2 = leg.cfg.initial_hip_angle, leg.cfg.initial_knee_angle
    fx, fz = K.forward_kinematics(q1, q2)
    put(leg, q1, q2, hip_x=0.45 - fx, hip_z=0.2 - fz)
    assert ("foot", "obstacle_0") in leg.obstacle_contacts()


def test_links_do_not_collide_with_ground_or_each_other(default_leg):
    leg = default_leg
    # Hip 0.1 m above ground: thigh and shank cross the ground plane; only the foot may touch it.
    put(leg, math.radians(-60.0), math.radians(130.0), hip_z=0.1)
    names = {g for pair in leg.contact_pairs() for g in pair}
    assert names <= {"foot", "ground"}
    assert leg.obstacle_contacts() == []


def test_mjcf_builds_without_obstacles_and_names_geoms():
    xml = leg_mjcf(LegConfig(), obstacles=[(1.0, 0.3, 0.1)])
    model = mujoco.MjModel.from_xml_string(xml)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_0") >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_1") == -1
    for name in ("hip_force", "knee_force"):
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert model.actuator_trntype[aid] == mujoco.mjtTrn.mjTRN_TENDON
        assert model.actuator_gear[aid][0] == 1.0 and not model.actuator_ctrllimited[aid]


# ------------------------------------------------------------------------------- config errors
@pytest.mark.parametrize("field, value", [
    ("thigh_length", -0.1),
    ("shank_length", float("nan")),
    ("thigh_mass", 0.0),
    ("rig_x_mass", -1.0),
    ("foot_radius", 0.0),
    ("friction", -0.5),
    ("physics_timestep", 0.1),
    ("contact_timeconst", 0.0005),  # below 2 physics steps
    ("contact_dmax", 1.0),
    ("integrator", "leapfrog"),
    ("joint_damping", -1.0),
    ("initial_knee_angle", 0.0),  # outside the knee range the stroke allows
    ("initial_hip_angle", math.radians(80.0)),
    ("cylinder_min_length", 0.3),
    ("knee_cylinder_a", 0.1),  # stroke no longer reachable on the monotonic branch
    ("hip_cylinder_b", -0.01),
])
def test_bad_config_values_raise(field, value):
    with pytest.raises(ConfigError, match=f"leg.{field}"):
        LegConfig(**{field: value})


def test_bad_obstacles_raise():
    with pytest.raises(ConfigError, match="obstacle.height"):
        LegPhysics.from_config(LegConfig(), obstacles=[(0.4, -0.35, 0.2)])
    with pytest.raises(ConfigError, match="obstacle 0"):
        LegPhysics.from_config(LegConfig(), obstacles=[(0.4, 0.35)])


def test_summary_runs():
    from hydraulic_hop.physics.leg_model import summary

    text = summary()
    for word in ("hip_cylinder_base", "knee_cylinder_eye", "moment arm", "total"):
        assert word in text
