"""The hydraulic leg's tracking loop and task rules (docs/design.md, 1a, 2), compiled: the only
copy.

Every engine runs ``control_step``: the dm_control task (tasks/leg.py, one simulation, also while
it settles and while recordings sample it) and the batched engine (envs/leg_engine.py, N). Every
physics substep, in this order:
  quintic foot reference (relative to the hip)            ``reference``
  -> inverse kinematics (clamped onto the workspace)      ``inverse_kinematics``
  -> joint rates J^-1 v                                   ``joint_velocity``
  -> joint references clipped to the stops -> cylinder length references and rates
     (law of cosines, moment arms)                        ``cylinder_length``, ``moment_arm``
  -> valve commands u = kp (l_ref - l) + kff l_ref'       ``servo_command``
  -> servo valves and cylinders                            hydraulics_kernel.cylinder_step
  -> forces along the cylinder tendons, mj_step2, mj_step1 (tendon lengths and velocities of the
     new state are then current: no one-substep lag, which acted as negative damping and made
     the cylinders chatter at 150 Hz)
  -> supply-flow bookkeeping, flight tracking (take-off, apex, landing, collisions) and, where
     ``check_end``, the end rules (docs/design.md, 2): the episode ends at the substep where one
     fires.
The formulas are the scalar forms of kinematics.py and trajectory.py (their vectorized, torch-
capable public versions; tests check the two agree).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hydraulic_hop.physics import hydraulics_kernel as hk
from hydraulic_hop.physics.divergence import N_WARNINGS
from hydraulic_hop.physics.mjc import (
    COLUMN,
    as_pointer,
    int_view,
    mj_jacSite,
    mj_step1,
    mj_step2,
    view,
)
from hydraulic_hop.physics.pogo_kernel import instability_count

_DATA, _QPOS, _QVEL, _CTRL = COLUMN["data"], COLUMN["qpos"], COLUMN["qvel"], COLUMN["ctrl"]
_TEN_LENGTH, _TEN_VELOCITY = COLUMN["ten_length"], COLUMN["ten_velocity"]
_SITE_XPOS, _NCON, _WARN, _TIME = (COLUMN["site_xpos"], COLUMN["ncon"], COLUMN["warning_number"],
                                   COLUMN["time"])
_GEOM1, _GEOM2, _DIST = COLUMN["contact_geom1"], COLUMN["contact_geom2"], COLUMN["contact_dist"]

# Per-simulation state columns (float64, (N, STATE_SIZE)).
SEGMENT = 0  # 12 quintic coefficients: x's k0..k5, then z's (the decoder's layout)
(SEGMENT_TIME, VALVE_COMMAND, SUPPLY_FLOW, SUPPLY_VOLUME, HYDRAULIC_ENERGY, PEAK_PRESSURE,
 TOOK_OFF, LANDED, APEX, LANDING_X, START_X, COLLIDED, DIVERGED, OVER, SAMPLES) = (
    12, 13, 15, 17, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29)
# The episode's target (h, d) [m]: per simulation, since a goal-conditioned task (leg_goal)
# draws one for every episode; set at each reset (tasks/leg.py, envs/leg_engine.py).
TARGET = 30
STATE_SIZE = 32
# Task kinds.
LEG_JUMP, LEG_DISTANCE, LEG_OBSTACLES = 0, 1, 2
# Parameter vector (``tasks.leg.kernel_parameters``); the kernels take one row per simulation
# (N, len(PARAMETERS)), so that each may run its own model (domain randomization).
PARAMETERS = ("dt", "decision_period", "thigh", "shank", "hip_low", "hip_high", "knee_low",
              "knee_high", "hip_a", "hip_b", "hip_phi0", "knee_a", "knee_b", "knee_phi0",
              "position_gain", "velocity_feedforward", "stroke_min", "supply_pressure",
              "foot_radius", "takeoff_height", "fall_hip_height", "touch_tolerance", "kind",
              "overshoot_reset", "overshoot_margin",
              "course_end", "min_clamp_radius", "min_determinant", "boxes_seen")
P = {name: i for i, name in enumerate(PARAMETERS)}
(P_DT, P_T, P_L1, P_L2, P_HIP_LOW, P_HIP_HIGH, P_KNEE_LOW, P_KNEE_HIGH, P_HIP_A, P_HIP_B,
 P_HIP_PHI0, P_KNEE_A, P_KNEE_B, P_KNEE_PHI0, P_KP, P_KFF, P_LMIN, P_PS, P_FOOT_R, P_TAKEOFF,
 P_FALL, P_TOUCH, P_KIND, P_RESET, P_MARGIN, P_COURSE_END, P_MIN_RADIUS,
 P_MIN_DET, P_BOXES_SEEN) = range(len(PARAMETERS))
# Model ids (int64 vector): tendons, actuators, joint qpos addresses, sites, geoms.
IDS = ("hip_tendon", "knee_tendon", "hip_actuator", "knee_actuator", "hip_qpos", "knee_qpos",
       "foot_site", "hip_site", "foot_geom", "ground_geom", "nq", "nv", "ntendon", "nu", "nsite")
(I_TEN_HIP, I_TEN_KNEE, I_ACT_HIP, I_ACT_KNEE, I_Q_HIP, I_Q_KNEE, I_FOOT_SITE, I_HIP_SITE,
 I_FOOT_GEOM, I_GROUND_GEOM, I_NQ, I_NV, I_NTENDON, I_NU, I_NSITE) = range(len(IDS))
# Columns of a recorded substep (recording.LegSubstepRecorder).
RECORD = ("time", "hip_x", "hip_z", "q1", "q2", "foot_x", "foot_height", "reference_x",
          "reference_z", "length_hip", "length_knee", "velocity_hip", "velocity_knee",
          "pressure_a_hip", "pressure_a_knee", "pressure_b_hip", "pressure_b_knee",
          "command_hip", "command_knee", "supply_hip", "supply_knee", "force_hip", "force_knee")
M3S_TO_LPS = 1000.0


# -- the reference and the servo -------------------------------------------------------------------
@numba.njit(cache=True)
def reference(segment, t, period):
    """(x, z, vx, vz, ax, az) of the quintic foot reference at time t into its segment [m, m/s,
    m/s^2]; after its end the segment holds its end state."""
    s = min(max(t / period, 0.0), 1.0)
    out = np.empty(6)
    for axis in range(2):
        k0, k1, k2, k3, k4, k5 = (segment[6 * axis], segment[6 * axis + 1],
                                  segment[6 * axis + 2], segment[6 * axis + 3],
                                  segment[6 * axis + 4], segment[6 * axis + 5])
        out[axis] = k0 + s * (k1 + s * (k2 + s * (k3 + s * (k4 + s * k5))))
        out[2 + axis] = (k1 + s * (2.0 * k2 + s * (3.0 * k3 + s * (4.0 * k4 + s * 5.0 * k5)))
                         ) / period
        out[4 + axis] = (2.0 * k2 + s * (6.0 * k3 + s * (12.0 * k4 + s * 20.0 * k5))
                         ) / (period * period)
    return out


@numba.njit(cache=True)
def inverse_kinematics(x, z, l1, l2, min_radius):
    """Joint angles (q1, q2) [rad] of the foot target (x, z) [m] relative to the hip, knee branch
    q2 in [0, pi]; a target outside the reachable annulus is projected radially onto it."""
    r = math.sqrt(x * x + z * z)
    r_eff = min(max(r, max(abs(l1 - l2), min_radius)), l1 + l2)
    gamma = math.atan2(x, -z) if r > 0 else 0.0  # hip -> foot line from straight down
    c2 = min(max((r_eff * r_eff - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0), 1.0)  # cos q2
    q2 = math.acos(c2)
    s2 = math.sqrt(min(max((1.0 - c2) * (1.0 + c2), 0.0), 1.0))  # sin q2 >= 0
    q1 = gamma - math.atan2(l2 * s2, l1 + l2 * c2)
    if q1 <= -math.pi:
        q1 = q1 + 2.0 * math.pi
    return q1, q2


@numba.njit(cache=True)
def joint_velocity(q1, q2, vx, vz, l1, l2, min_determinant):
    """Joint rates (dq1, dq2) [rad/s] = J(q)^-1 (vx, vz); |det J| held above min_determinant."""
    q12 = q1 + q2
    c12, s12 = math.cos(q12), math.sin(q12)
    j11, j12 = l1 * math.cos(q1) + l2 * c12, l2 * c12
    j21, j22 = l1 * math.sin(q1) + l2 * s12, l2 * s12
    det = j11 * j22 - j12 * j21
    if abs(det) < min_determinant:
        det = -min_determinant if det < 0 else min_determinant
    return (j22 * vx - j12 * vz) / det, (-j21 * vx + j11 * vz) / det


@numba.njit(cache=True)
def cylinder_length(q, a, b, phi0):
    """l(q) = sqrt(a^2 + b^2 - 2 a b cos(q + phi0)) [m] (law of cosines)."""
    return math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(q + phi0))


@numba.njit(cache=True)
def moment_arm(q, a, b, phi0):
    """r(q) = a b sin(q + phi0) / l(q) = dl/dq [m]."""
    return a * b * math.sin(q + phi0) / cylinder_length(q, a, b, phi0)


@numba.njit(cache=True)
def servo_command(segment, t, length_hip, length_knee, p):
    """Valve commands (hip, knee) in [-1, 1] that make the cylinders follow the foot reference:
    u = kp (l_ref - l) + kff l_ref', l_ref of the joint reference clipped to its stops."""
    ref = reference(segment, t, p[P_T])
    q1, q2 = inverse_kinematics(ref[0], ref[1], p[P_L1], p[P_L2], p[P_MIN_RADIUS])
    dq1, dq2 = joint_velocity(q1, q2, ref[2], ref[3], p[P_L1], p[P_L2], p[P_MIN_DET])
    # a reference beyond the end stops aims at the stop
    q1 = min(max(q1, p[P_HIP_LOW]), p[P_HIP_HIGH])
    q2 = min(max(q2, p[P_KNEE_LOW]), p[P_KNEE_HIGH])
    l_hip = cylinder_length(q1, p[P_HIP_A], p[P_HIP_B], p[P_HIP_PHI0])
    l_knee = cylinder_length(q2, p[P_KNEE_A], p[P_KNEE_B], p[P_KNEE_PHI0])
    rate_hip = moment_arm(q1, p[P_HIP_A], p[P_HIP_B], p[P_HIP_PHI0]) * dq1
    rate_knee = moment_arm(q2, p[P_KNEE_A], p[P_KNEE_B], p[P_KNEE_PHI0]) * dq2
    u_hip = p[P_KP] * (l_hip - length_hip) + p[P_KFF] * rate_hip
    u_knee = p[P_KP] * (l_knee - length_knee) + p[P_KFF] * rate_knee
    return min(max(u_hip, -1.0), 1.0), min(max(u_knee, -1.0), 1.0)


# -- contacts, flight and the end rules ----------------------------------------------------------
@numba.njit(cache=True)
def contacts(row, ids, obstacle_geoms, touch, stride):
    """(foot on the ground, leg touching an obstacle) from MuJoCo's contact list: pairs
    penetrating or within ``touch`` [m]."""
    ncon = int_view(row[_NCON], 1)[0]
    foot, hit = False, False
    if ncon == 0:
        return foot, hit
    ints, floats = stride // 4, stride // 8
    geom1 = int_view(row[_GEOM1], ncon * ints)
    geom2 = int_view(row[_GEOM2], ncon * ints)
    dist = view(row[_DIST], ncon * floats)
    for k in range(ncon):
        if dist[k * floats] > touch:
            continue
        g1, g2 = geom1[k * ints], geom2[k * ints]
        if (g1 == ids[I_FOOT_GEOM] and g2 == ids[I_GROUND_GEOM]) or (
                g2 == ids[I_FOOT_GEOM] and g1 == ids[I_GROUND_GEOM]):
            foot = True
        for g in obstacle_geoms:
            if g1 == g or g2 == g:
                hit = True
    return foot, hit


@numba.njit(cache=True)
def track_flight(s, row, ids, obstacle_geoms, p, stride):
    """Take-off (the foot clear of the ground by takeoff_height), apex, the first landing after
    it (and where), collisions with obstacles."""
    site = view(row[_SITE_XPOS], 3 * ids[I_NSITE])
    foot_x, height = site[3 * ids[I_FOOT_SITE]], site[3 * ids[I_FOOT_SITE] + 2] - p[P_FOOT_R]
    on_ground, hit = contacts(row, ids, obstacle_geoms, p[P_TOUCH], stride)
    if s[TOOK_OFF] == 0.0 and not on_ground and height > p[P_TAKEOFF]:
        s[TOOK_OFF] = 1.0
    if s[TOOK_OFF] != 0.0:
        s[APEX] = max(s[APEX], height)
        if on_ground and s[LANDED] == 0.0:
            s[LANDED] = 1.0
            s[LANDING_X] = foot_x - s[START_X]
    if hit:
        s[COLLIDED] = 1.0


@numba.njit(cache=True)
def fell(site, ids, p):
    """The fall rule: the hip below fall_hip_height (``site``: the sites' world positions)."""
    return site[3 * ids[I_HIP_SITE] + 2] < p[P_FALL]


@numba.njit(cache=True)
def episode_over(s, row, ids, p):
    """The end rules (docs/design.md, 2): landing (past the course's end on leg_obstacles),
    collision, fall, or, with paper A's reset, the foot passing h + margin (or d + margin)."""
    site = view(row[_SITE_XPOS], 3 * ids[I_NSITE])
    if s[COLLIDED] != 0.0 or fell(site, ids, p):
        return True
    x = site[3 * ids[I_FOOT_SITE]] - s[START_X]
    landed = s[LANDED] != 0.0
    if p[P_KIND] == LEG_OBSTACLES:
        return landed and x > p[P_COURSE_END]
    if landed:
        return True
    if p[P_RESET] == 0.0:
        return False
    if site[3 * ids[I_FOOT_SITE] + 2] - p[P_FOOT_R] > s[TARGET] + p[P_MARGIN]:
        return True
    return p[P_KIND] == LEG_DISTANCE and x > s[TARGET + 1] + p[P_MARGIN]


@numba.njit(cache=True)
def end_of_step(table, state, ids, params, check):
    """The episode ends (True) for each simulation in ``check`` whose end rule holds; on the
    obstacle course a landing before the end starts the next hop."""
    over = np.zeros(table.shape[0], dtype=np.bool_)
    for i in range(table.shape[0]):
        if not check[i]:
            continue
        s, row, p = state[i], table[i], params[i]
        over[i] = episode_over(s, row, ids, p)
        if p[P_KIND] == LEG_OBSTACLES and not over[i] and s[LANDED] != 0.0 \
                and s[DIVERGED] == 0.0:
            site = view(row[_SITE_XPOS], 3 * ids[I_NSITE])
            s[TOOK_OFF] = s[LANDED] = 0.0
            s[APEX] = site[3 * ids[I_FOOT_SITE] + 2] - p[P_FOOT_R]
    return over


# -- the control step ------------------------------------------------------------------------------
@numba.njit(cache=True)
def _record(samples, s, row, cyl_state, cyl_out, ids, p, t0):
    """One recorded substep (``RECORD``'s columns) into samples[s[SAMPLES]]."""
    k = int(s[SAMPLES])
    if k >= samples.shape[0]:
        return
    site = view(row[_SITE_XPOS], 3 * ids[I_NSITE])
    qpos = view(row[_QPOS], ids[I_NQ])
    ten_length, ten_velocity = view(row[_TEN_LENGTH], ids[I_NTENDON]), view(
        row[_TEN_VELOCITY], ids[I_NTENDON])
    ctrl = view(row[_CTRL], ids[I_NU])
    ref = reference(s[SEGMENT:SEGMENT + 12], s[SEGMENT_TIME], p[P_T])
    fs, hs = 3 * ids[I_FOOT_SITE], 3 * ids[I_HIP_SITE]
    values = (view(row[_TIME], 1)[0] - t0, site[hs], site[hs + 2], qpos[ids[I_Q_HIP]],
              qpos[ids[I_Q_KNEE]], site[fs] - s[START_X], site[fs + 2] - p[P_FOOT_R], ref[0],
              ref[1], ten_length[ids[I_TEN_HIP]], ten_length[ids[I_TEN_KNEE]],
              ten_velocity[ids[I_TEN_HIP]], ten_velocity[ids[I_TEN_KNEE]], cyl_state[0, hk.PA],
              cyl_state[1, hk.PA], cyl_state[0, hk.PB], cyl_state[1, hk.PB],
              s[VALVE_COMMAND], s[VALVE_COMMAND + 1],
              max(cyl_out[0, hk.SUPPLY_FLOW], 0.0) * M3S_TO_LPS,
              max(cyl_out[1, hk.SUPPLY_FLOW], 0.0) * M3S_TO_LPS,
              ctrl[ids[I_ACT_HIP]], ctrl[ids[I_ACT_KNEE]])
    for j in range(len(values)):
        samples[k, j] = values[j]
    s[SAMPLES] = k + 1


@numba.njit(cache=True)
def control_step(models, table, active, state, cyl_state, cyl_out, hyd, plan, params, ids,
                 obstacle_geoms, contact_stride, n_substeps, check_end, instability_ids,
                 record_every, record_count, samples, t0):
    """Up to ``n_substeps`` substeps of every simulation i with ``active[i]``: its MjModel at
    address ``models[i]``, its parameters ``params[i]``, its cylinders in rows 2i, 2i + 1 of
    ``cyl_state``/``cyl_out``/``hyd``/``plan``. Stops a simulation at the substep where its
    episode ends (``check_end``) or its physics break. ``record_every`` > 0 (one simulation only):
    samples every record_every-th substep, counted from ``record_count``; returns the count."""
    for i in range(table.shape[0]):
        if not active[i]:
            continue
        m, p = as_pointer(models[i]), params[i]
        dt, lmin, ps = p[P_DT], p[P_LMIN], p[P_PS]
        hyd_hip, hyd_knee = hyd[2 * i], hyd[2 * i + 1]
        plan_hip, plan_knee = plan[2 * i], plan[2 * i + 1]
        row, s = table[i], state[i]
        d = as_pointer(row[_DATA])
        qpos, qvel = view(row[_QPOS], ids[I_NQ]), view(row[_QVEL], ids[I_NV])
        ctrl = view(row[_CTRL], ids[I_NU])
        ten_length = view(row[_TEN_LENGTH], ids[I_NTENDON])
        ten_velocity = view(row[_TEN_VELOCITY], ids[I_NTENDON])
        warnings = numba.carray(as_pointer(row[_WARN]), (2 * N_WARNINGS,), np.int32)[::2]
        warnings_before = instability_count(warnings, instability_ids)
        cyl, out = cyl_state[2 * i:2 * i + 2], cyl_out[2 * i:2 * i + 2]
        flow_hip = flow_knee = 0.0
        done = 0
        broke = False
        s[OVER] = 0.0
        for _ in range(n_substeps):
            t_hip, t_knee = ids[I_TEN_HIP], ids[I_TEN_KNEE]
            u_hip, u_knee = servo_command(s[SEGMENT:SEGMENT + 12], s[SEGMENT_TIME],
                                          ten_length[t_hip], ten_length[t_knee], p)
            f_hip = hk.cylinder_step(cyl[0], out[0], u_hip, ten_length[t_hip] - lmin,
                                     ten_velocity[t_hip], hyd_hip, plan_hip)
            f_knee = hk.cylinder_step(cyl[1], out[1], u_knee, ten_length[t_knee] - lmin,
                                      ten_velocity[t_knee], hyd_knee, plan_knee)
            finite_force = math.isfinite(f_hip) and math.isfinite(f_knee)
            # gear +1: a tendon actuator pushes along increasing length (extending)
            ctrl[ids[I_ACT_HIP]] = f_hip if finite_force else 0.0
            ctrl[ids[I_ACT_KNEE]] = f_knee if finite_force else 0.0
            mj_step2(m, d)
            mj_step1(m, d)  # positions, velocities, contacts of the new state
            s[SEGMENT_TIME] += dt
            s[VALVE_COMMAND], s[VALVE_COMMAND + 1] = u_hip, u_knee
            q_hip = max(out[0, hk.SUPPLY_FLOW], 0.0)  # the pump only delivers
            q_knee = max(out[1, hk.SUPPLY_FLOW], 0.0)
            flow_hip += q_hip
            flow_knee += q_knee
            s[SUPPLY_VOLUME] += q_hip * dt
            s[SUPPLY_VOLUME + 1] += q_knee * dt
            s[HYDRAULIC_ENERGY] += ps * (q_hip + q_knee) * dt
            s[PEAK_PRESSURE] = max(s[PEAK_PRESSURE], cyl[0, hk.PA], cyl[1, hk.PA],
                                   cyl[0, hk.PB], cyl[1, hk.PB])
            done += 1
            track_flight(s, row, ids, obstacle_geoms, p, contact_stride)
            finite = finite_force
            for j in range(ids[I_NQ]):
                finite = finite and math.isfinite(qpos[j])
            if not finite:
                broke = True
                break
            if record_every > 0:
                record_count += 1
                if record_count % record_every == 0:
                    _record(samples, s, row, cyl, out, ids, p, t0)
            if check_end and episode_over(s, row, ids, p):
                s[OVER] = 1.0
                break
        finite = not broke
        for j in range(ids[I_NQ]):
            finite = finite and math.isfinite(qpos[j])
        for j in range(ids[I_NV]):
            finite = finite and math.isfinite(qvel[j])
        if not finite or instability_count(warnings, instability_ids) > warnings_before:
            s[DIVERGED] = 1.0
            continue
        n = max(done, 1)
        s[SUPPLY_FLOW], s[SUPPLY_FLOW + 1] = flow_hip / n, flow_knee / n
    return record_count


# -- the observation -------------------------------------------------------------------------------
OBSERVATION = (("foot_position", 2), ("foot_velocity", 2), ("cylinder_velocity", 2),
               ("context", 0), ("reference_position", 2), ("reference_velocity", 2),
               ("reference_acceleration", 2), ("cylinder_length", 2), ("pressure_a", 2),
               ("pressure_b", 2), ("valve_command", 2), ("supply_flow", 2),
               ("hydraulic_power", 1), ("joint_angles", 2), ("hip_position", 2),
               ("supply_volume", 2), ("hydraulic_energy", 1), ("peak_pressure", 1), ("apex", 1),
               ("landing_x", 1), ("collided", 1), ("fell", 1))  # context: see below


def observation_sizes(kind: int, boxes_seen: int = 0) -> list[tuple[str, int]]:
    """The observation's (key, size) in ``observe``'s order for a task kind: the context is
    leg_jump's h, leg_distance's (h, d), or on the course paper A's (distance, height) of the
    next box (``boxes_seen`` 0) or (distance, height, width) of each of the next ``boxes_seen``
    boxes."""
    if kind == LEG_OBSTACLES:
        context = 2 if boxes_seen == 0 else 3 * boxes_seen
    else:
        context = 1 if kind == LEG_JUMP else 2
    return [(k, context if k == "context" else n) for k, n in OBSERVATION]


@numba.njit(cache=True)
def observe(models, table, state, cyl_state, params, ids, obstacles, out):
    """LegJumpTask's observation of every simulation, one row of ``out`` each (``OBSERVATION``'s
    order; foot position x from the start, height of the foot's lowest point; flows in L/s,
    volumes in L); non-finite values (a diverged step) read as 0. ``models``, ``params``: as
    ``control_step``'s; ``obstacles`` (N, boxes, 3): each simulation's (x, height, width)."""
    nv = ids[I_NV]
    jacp = np.zeros(3 * nv)
    for i in range(table.shape[0]):
        m, p = as_pointer(models[i]), params[i]
        kind = p[P_KIND]
        row, s = table[i], state[i]
        site = view(row[_SITE_XPOS], 3 * ids[I_NSITE])
        qpos, qvel = view(row[_QPOS], ids[I_NQ]), view(row[_QVEL], nv)
        ten_length = view(row[_TEN_LENGTH], ids[I_NTENDON])
        ten_velocity = view(row[_TEN_VELOCITY], ids[I_NTENDON])
        fs, hs = 3 * ids[I_FOOT_SITE], 3 * ids[I_HIP_SITE]
        mj_jacSite(m, as_pointer(row[_DATA]), as_pointer(jacp.ctypes.data), as_pointer(0),
                   ids[I_FOOT_SITE])
        foot_vx = foot_vz = 0.0
        for j in range(nv):
            foot_vx += jacp[j] * qvel[j]
            foot_vz += jacp[2 * nv + j] * qvel[j]
        foot_x = site[fs] - s[START_X]
        ref = reference(s[SEGMENT:SEGMENT + 12], s[SEGMENT_TIME], p[P_T])
        cyl = cyl_state[2 * i:2 * i + 2]
        values = [foot_x, site[fs + 2] - p[P_FOOT_R], foot_vx, foot_vz,
                  ten_velocity[ids[I_TEN_HIP]], ten_velocity[ids[I_TEN_KNEE]]]
        if kind == LEG_JUMP:
            values.append(s[TARGET])
        elif kind == LEG_DISTANCE:
            values.append(s[TARGET])
            values.append(s[TARGET + 1])
        else:  # the boxes ahead (a box until the foot is past its far edge), then the end
            # line: distance, height (and width); boxes past the end line are a shorter
            # course's unused slots (tasks/course.py)
            seen = int(p[P_BOXES_SEEN])
            wanted = 1 if seen == 0 else seen
            boxes = obstacles[i]
            found = 0
            for k in range(boxes.shape[0]):
                if found == wanted or boxes[k, 0] > p[P_COURSE_END]:
                    break
                if foot_x < boxes[k, 0] + boxes[k, 2] / 2:
                    values.append(boxes[k, 0] - foot_x)
                    values.append(boxes[k, 1])
                    if seen:
                        values.append(boxes[k, 2])
                    found += 1
            for _ in range(found, wanted):
                values.append(p[P_COURSE_END] - foot_x)
                values.append(0.0)
                if seen:
                    values.append(0.0)
        for j in range(6):
            values.append(ref[j])
        supply_hip, supply_knee = s[SUPPLY_FLOW], s[SUPPLY_FLOW + 1]
        values += [ten_length[ids[I_TEN_HIP]], ten_length[ids[I_TEN_KNEE]],
                   cyl[0, hk.PA], cyl[1, hk.PA], cyl[0, hk.PB], cyl[1, hk.PB],
                   s[VALVE_COMMAND], s[VALVE_COMMAND + 1],
                   supply_hip * M3S_TO_LPS, supply_knee * M3S_TO_LPS,
                   p[P_PS] * (supply_hip + supply_knee),
                   qpos[ids[I_Q_HIP]], qpos[ids[I_Q_KNEE]], site[hs], site[hs + 2],
                   s[SUPPLY_VOLUME] * M3S_TO_LPS, s[SUPPLY_VOLUME + 1] * M3S_TO_LPS,
                   s[HYDRAULIC_ENERGY], s[PEAK_PRESSURE], s[APEX],
                   s[LANDING_X] if s[LANDED] != 0.0 else 0.0, s[COLLIDED],
                   1.0 if fell(site, ids, p) else 0.0]
        for j in range(len(values)):
            v = values[j]
            out[i, j] = v if math.isfinite(v) else 0.0
