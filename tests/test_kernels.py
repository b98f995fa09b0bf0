"""The compiled kernels (physics/*_kernel.py): the one implementation every engine runs.

- their scalar formulas equal the public, vectorized kinematics.py and trajectory.py;
- the dm_control task and the batched engine hold identical float64 state (not only identical
  float32 observations) after the same actions, at N = 1 and N > 1, obstacles included;
- the MjData addresses the kernels use read what MuJoCo's bindings read.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np
import pytest

from hydraulic_hop.config import load_task_config
from hydraulic_hop.physics import kinematics as kin
from hydraulic_hop.physics import leg_kernel as K
from hydraulic_hop.physics.mjc import COLUMN, DataPointers
from hydraulic_hop.physics.trajectory import QuinticSegment

L1, L2 = kin.THIGH_LENGTH, kin.SHANK_LENGTH


def test_inverse_kinematics_equals_kinematics_py():
    rng = np.random.default_rng(0)
    # inside the workspace, outside it (clamped), and above the hip
    points = np.concatenate([rng.uniform(-0.8, 0.8, (400, 2)), [[0.0, -0.7], [0.0, -0.1],
                                                               [0.3, 0.2], [1e-9, 0.0]]])
    for x, z in points:
        want = kin.inverse_kinematics(x, z, clamp=True)
        got = K.inverse_kinematics(x, z, L1, L2, kin._MIN_CLAMP_RADIUS)
        assert got == pytest.approx(want, rel=1e-14, abs=1e-14), (x, z)


def test_joint_velocity_and_cylinder_maps_equal_kinematics_py():
    rng = np.random.default_rng(1)
    for q1, q2, vx, vz in rng.uniform([-1.0, 0.0, -3, -3], [1.0, 2.5, 3, 3], (300, 4)):
        want = kin.joint_velocity(q1, q2, vx, vz)
        got = K.joint_velocity(q1, q2, vx, vz, L1, L2, kin._MIN_DETERMINANT)
        assert got == pytest.approx(want, rel=1e-13, abs=1e-13)
        for q, geom in ((q1, kin.HIP_CYLINDER), (q2, kin.KNEE_CYLINDER)):
            assert K.cylinder_length(q, geom.a, geom.b, geom.phi0) == pytest.approx(
                kin.cylinder_length(q, geom), rel=1e-15)
            assert K.moment_arm(q, geom.a, geom.b, geom.phi0) == pytest.approx(
                kin.moment_arm(q, geom), rel=1e-14)


def test_reference_equals_quintic_segment():
    rng = np.random.default_rng(2)
    period = 0.05
    for _ in range(20):
        start, end = rng.uniform(-1, 1, (2, 3, 2))
        segment = QuinticSegment(start[0], start[1], start[2], end[0], end[1], end[2], period)
        coeffs = np.asarray(segment.coeffs)  # (6, 2): k0..k5 per axis
        flat = coeffs.T.reshape(12)
        for t in (0.0, 0.013, 0.05, 0.08):  # after the end it holds the end state
            want = np.concatenate(segment.evaluate(t))
            assert K.reference(flat, t, period) == pytest.approx(want, rel=1e-12, abs=1e-12)


def _dm_and_engine(task: str, n: int, training: bool = False, **overrides):
    from hydraulic_hop.envs.leg_engine import LegEngine
    from hydraulic_hop.tasks.leg import make_leg_environment

    cfg = load_task_config(task, overrides)
    singles = [make_leg_environment(cfg, training=training) for _ in range(n)]
    for env in singles:
        env.reset()
    return singles, LegEngine(cfg, n, training=training)


@pytest.mark.parametrize("task,n,starts", [("leg_jump", 1, []), ("leg_distance", 3, []),
                                           ("leg_obstacles", 2, []),
                                           ("leg_obstacles", 2, [[1.2, 1.2]])])
def test_engine_state_equals_dm_task_in_float64(task, n, starts):
    """Identical kernel state, MuJoCo state and cylinder state, bit for bit, step by step
    (also from a training start moved along the course)."""
    singles, engine = _dm_and_engine(task, n, training=bool(starts),
                                     leg={"max_decisions": 6, "start_ranges": starts})
    rng = np.random.default_rng(3)
    hold = engine.segment.reshape(n, 12)
    for _ in range(6):
        action = hold + rng.normal(0.0, 0.05, hold.shape)
        engine.step(action)
        check = np.ones(n, dtype=bool)
        over = engine.termination(check)
        for i, env in enumerate(singles):
            timestep = env.step(action[i])
            physics = env.physics
            assert np.array_equal(engine.state[i], physics.state[0], equal_nan=True)
            assert np.array_equal(engine.datas[i].qpos, physics.data.qpos)
            assert np.array_equal(engine.datas[i].qvel, physics.data.qvel)
            assert np.array_equal(engine.cylinders.state[2 * i:2 * i + 2],
                                  physics.cylinders.state)
            assert over[i] == (timestep.last() and timestep.discount == 0.0)
        if over.any():
            engine.reset(over)
            for i in np.flatnonzero(over):
                singles[i].reset()


def test_data_pointers_read_what_the_bindings_read():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='plane' size='1 1 1'/><body pos='0 0 .05'><freejoint/>"
        "<geom type='sphere' size='.1'/></body></worldbody></mujoco>")
    datas = [mujoco.MjData(model) for _ in range(2)]
    pointers = DataPointers(datas)
    for i, data in enumerate(datas):
        mujoco.mj_forward(model, data)
        data.time = 1.5 + i
        row = pointers.table[i]
        assert ctypes.c_int.from_address(int(row[COLUMN["ncon"]])).value == data.ncon == 1
        assert ctypes.c_double.from_address(int(row[COLUMN["time"]])).value == data.time
        assert ctypes.c_double.from_address(int(row[COLUMN["contact_dist"]])).value == \
            data.contact.dist[0]
        assert ctypes.c_int.from_address(int(row[COLUMN["contact_geom2"]])).value == \
            data.contact.geom2[0]
        assert int(row[COLUMN["qpos"]]) == data.qpos.ctypes.data
