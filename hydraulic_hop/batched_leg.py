"""The hydraulic leg tasks (leg_task.py) as N simulations in one ``mujoco.batch.Batch``.

Per substep, for all N at once and in HydraulicLegPhysics.step's order: quintic reference ->
inverse kinematics -> joint references clipped to the stops -> cylinder length references and
rates -> valve commands; the hydraulic cylinders (``HydraulicCylinders`` with batch shape (N, 2));
their forces into ctrl; one batched MuJoCo substep ending with the new state's position/velocity
stages (so ten_length/ten_velocity are current: no one-substep lag); supply-flow bookkeeping,
flight tracking and DESIGN 2's end rules. An env whose episode ends stops integrating for the
rest of the control step, exactly like LegJumpTask's stop_check (its cylinders are kept as they
were). Foot contact: without obstacles the only possible contact is foot-ground, and MuJoCo's
sphere-plane distance is the foot height with the same arithmetic, so ``ncon > 0 and height <=
tolerance`` is LegPhysics.foot_in_contact; with obstacles an env in contact is materialized
(``Batch.get_data``) to read its contact list, which is slower. See batched.py for the design.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
from mujoco.batch import Batch

from hydraulic_hop import kinematics as kin
from hydraulic_hop.batched import batch_step, instability_counts
from hydraulic_hop.batched import clip as _clip
from hydraulic_hop.config import TaskConfig
from hydraulic_hop.hydraulics import HydraulicCylinders
from hydraulic_hop.leg import _TOUCH_TOLERANCE
from hydraulic_hop.leg_task import M3S_TO_LPS, make_leg_environment

_VEL = mujoco.mjtStage.mjSTAGE_VEL.value
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
# HydraulicCylinders attributes: state stacked (2,) + batch (env axis 1), outputs batch (axis 0)
_CYL_STACKED = ("_p", "_sx", "_sv")
_CYL_OUTPUTS = ("extension", "force", "leakage_flow", "clip_count") + HydraulicCylinders._OUTPUTS


class LegEngine:
    """N hydraulic legs of one leg task; ``step`` advances one decision period for all."""

    system = "leg"

    def __init__(self, task: TaskConfig, num_envs: int, nthread: int = 1):
        self.task, self.cfg, self.num_envs = task, task.leg, num_envs
        self.kind, self.target = task.name, list(task.target)
        self.reference_env = env = make_leg_environment(task)
        physics = env.physics
        self.model = m = physics.model.ptr
        self.dt = m.opt.timestep
        self.n_sub_steps = env._n_sub_steps
        # dm_control's first reset settles the servos and keeps the MuJoCo data that settling
        # left (time, warm start); later resets start from mj_resetData plus the settled state.
        rows = []
        for _ in range(2):
            env.reset()
            row = np.empty(mujoco.mj_stateSize(m, _STATE))
            mujoco.mj_getState(m, physics.data.ptr, row, _STATE)
            rows.append(row)
        self._first_row, self._later_row = rows
        _, self._settled_cylinders, self._settled_reference = env.task._settled
        self.geometries = physics.geometries
        self.joint_ranges = physics.joint_ranges
        self._tendons = physics._tendons
        self._actuators = physics._actuators
        self._qpos_leg = physics._qpos_leg
        self._foot_site, self._hip_site = physics._foot_site, physics._hip_site
        self._foot_body = int(m.site_bodyid[physics._foot_site])
        self._foot_geom, self._ground_geom = physics._foot_geom, physics._ground_geom
        self._obstacle_geoms = physics._obstacle_geoms
        self.obstacles = bool(self.cfg.obstacles)
        self._scratch = mujoco.MjData(m) if self.obstacles else None
        self._T = np.asarray(self.cfg.decision_period, dtype=np.float64)
        self._servo_constants()

        self.batch = b = Batch(m, num_envs, nthread=nthread, persistent=True)
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.ten_length, self.ten_velocity = b.bind("ten_length"), b.bind("ten_velocity")
        self.site_xpos, self.ncon = b.bind("site_xpos"), b.bind("ncon")
        self.cylinders = HydraulicCylinders(self.cfg.hydraulics, batch_shape=(num_envs, 2))
        n = num_envs
        self.episodes = np.zeros(n, dtype=np.int64)  # resets so far, per env
        self.segment = np.zeros((n, 2, 6))
        self._coeffs = np.zeros((n, 6, 2))
        self.segment_time = np.zeros(n)
        self.valve_command = np.zeros((n, 2))
        self.supply_flow = np.zeros((n, 2))
        self.supply_volume = np.zeros((n, 2))
        self.hydraulic_energy = np.zeros(n)
        self.peak_pressure = np.zeros(n)
        self.took_off = np.zeros(n, dtype=bool)
        self.landed = np.zeros(n, dtype=bool)
        self.apex = np.zeros(n)
        self.landing_x = np.full(n, np.nan)
        self.start_x = np.zeros(n)
        self.collided = np.zeros(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self.reset(None)

    # -- episodes --------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None) -> None:
        """LegJumpTask.initialize_episode for the envs in ``mask`` (all when None)."""
        ids = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if ids.size == 0:
            return
        first = self.episodes[ids] == 0
        self.batch.state[ids] = np.where(first[:, None], self._first_row, self._later_row)
        self.episodes[ids] += 1
        self.batch.forward(ids, stage=_VEL)
        self._load_cylinders(ids)
        hold = np.zeros((2, 6))
        hold[:, 0] = self._settled_reference
        self.set_segments(hold, ids)
        self.valve_command[ids] = 0.0
        self.supply_flow[ids] = 0.0
        self.supply_volume[ids] = 0.0
        self.hydraulic_energy[ids] = 0.0
        self.peak_pressure[ids] = 0.0
        self.took_off[ids] = False
        self.landed[ids] = False
        self.apex[ids] = self.site_xpos[ids, self._foot_site, 2] - self.cfg.model.foot_radius
        self.landing_x[ids] = np.nan
        self.start_x[ids] = self.site_xpos[ids, self._foot_site, 0]
        self.collided[ids] = False
        self.diverged[ids] = False

    def _load_cylinders(self, ids: np.ndarray) -> None:
        """Rows ``ids`` of the batched cylinders <- a copy of the settled single env's."""
        cyl, settled = self.cylinders, copy.deepcopy(self._settled_cylinders)
        for name in _CYL_STACKED:
            getattr(cyl, name)[:, ids] = getattr(settled, name)[:, None]
        if len(cyl._spool_avg) != len(settled._spool_avg):
            cyl._spool_avg = tuple(np.broadcast_to(cyl._spool_avg[0], cyl._sx.shape).copy()
                                   for _ in settled._spool_avg)
        avg = tuple(np.array(a) for a in cyl._spool_avg)
        for a, s in zip(avg, settled._spool_avg):
            a[:, ids] = s[:, None]
        cyl._spool_avg = avg
        for name in _CYL_OUTPUTS:
            arr = np.array(getattr(cyl, name))
            arr[ids] = getattr(settled, name)
            setattr(cyl, name, arr)

    def _cylinder_snapshot(self) -> dict:
        cyl = self.cylinders
        snap = {name: np.array(getattr(cyl, name)) for name in _CYL_STACKED + _CYL_OUTPUTS}
        snap["_spool_avg"] = tuple(np.array(a) for a in cyl._spool_avg)
        return snap

    def _restore_cylinders(self, snap: dict, ids: np.ndarray) -> None:
        """Undo the last cylinder step for the envs ``ids`` (their episode ended earlier)."""
        cyl = self.cylinders
        for name in _CYL_STACKED:
            arr = np.array(getattr(cyl, name))
            arr[:, ids] = snap[name][:, ids]
            setattr(cyl, name, arr)
        if len(cyl._spool_avg) == len(snap["_spool_avg"]):
            avg = tuple(np.array(a) for a in cyl._spool_avg)
            for a, s in zip(avg, snap["_spool_avg"]):
                a[:, ids] = s[:, ids]
            cyl._spool_avg = avg
        for name in _CYL_OUTPUTS:
            arr = np.array(getattr(cyl, name))
            arr[ids] = snap[name][ids]
            setattr(cyl, name, arr)

    # -- the reference ---------------------------------------------------------------------------
    def set_segments(self, coeffs: np.ndarray, ids=slice(None)) -> None:
        """HydraulicLegPhysics.set_segment for ``ids``: coeffs (..., 12) or (..., 2, 6)."""
        seg = np.asarray(coeffs, dtype=np.float64).reshape(-1, 2, 6)
        self.segment[ids] = seg
        self._coeffs[ids] = self.segment[ids].transpose(0, 2, 1)
        self.segment_time[ids] = 0.0

    def reference(self, order: int = 3, rows=slice(None)):
        """(p, v, a) of the foot reference, each (N, 2) (QuinticSegment.evaluate, clipped)."""
        T = self._T
        s = _clip(self.segment_time[rows] / T, 0.0, 1.0)[:, None]
        coeffs = self._coeffs[rows]
        k = [coeffs[:, i, :] for i in range(6)]
        p = k[0] + s * (k[1] + s * (k[2] + s * (k[3] + s * (k[4] + s * k[5]))))
        v = (k[1] + s * (2.0 * k[2] + s * (3.0 * k[3] + s * (4.0 * k[4] + s * 5.0 * k[5])))) / T
        if order < 3:
            return p, v
        a = (2.0 * k[2] + s * (6.0 * k[3] + s * (12.0 * k[4] + s * 20.0 * k[5]))) / (T * T)
        return p, v, a

    def _servo_constants(self) -> None:
        leg, servo = self.cfg.model, self.cfg.servo
        l1, l2 = leg.thigh_length, leg.shank_length
        # the same python-float products as kinematics.py evaluates, so the same values
        self._ik = (l1, l2, abs(l1 - l2), l1 + l2, max(abs(l1 - l2), kin._MIN_CLAMP_RADIUS),
                    l1 * l1, l2 * l2, 2.0 * l1 * l2)
        geoms = self.geometries
        self._cyl_c0 = np.array([g.a * g.a + g.b * g.b for g in geoms])
        self._cyl_c1 = np.array([2.0 * g.a * g.b for g in geoms])
        self._cyl_ab = np.array([g.a * g.b for g in geoms])
        self._cyl_phi0 = np.array([g.phi0 for g in geoms])
        self._q_low = np.array([r[0] for r in self.joint_ranges])
        self._q_high = np.array([r[1] for r in self.joint_ranges])
        self._kp, self._kff = servo.position_gain, servo.velocity_feedforward

    def servo_command(self, lengths: np.ndarray, rows=slice(None)) -> np.ndarray:
        """HydraulicLegPhysics.servo_command for all envs: valve commands (N, 2).

        kinematics.inverse_kinematics (clamp=True), joint_velocity, cylinder_length and
        moment_arm written out with their exact operations, for both joints at once.
        """
        l1, l2, r_lo, r_hi, r_min, l1sq, l2sq, two_l1l2 = self._ik
        p, v = self.reference(order=2, rows=rows)
        x, z = p[:, 0], p[:, 1]
        vx, vz = v[:, 0], v[:, 1]
        # inverse kinematics, radially clamped onto the workspace
        r = np.sqrt(x * x + z * z)
        r_eff = _clip(r, r_min, r_hi)
        gamma = np.where(r > 0, np.arctan2(x, -z), 0.0)
        c2 = _clip((r_eff * r_eff - l1sq - l2sq) / two_l1l2, -1.0, 1.0)
        q = np.empty_like(lengths)
        q[:, 1] = np.arccos(c2)
        s2 = np.sqrt(_clip((1.0 - c2) * (1.0 + c2), 0.0, 1.0))
        q1 = gamma - np.arctan2(l2 * s2, l1 + l2 * c2)
        q[:, 0] = np.where(q1 <= -math.pi, q1 + 2.0 * math.pi, q1)
        q1, q2 = q[:, 0], q[:, 1]
        # joint velocity J^-1 (vx, vz)
        q12 = q1 + q2
        c12, s12 = np.cos(q12), np.sin(q12)
        j11, j12 = l1 * np.cos(q1) + l2 * c12, l2 * c12
        j21, j22 = l1 * np.sin(q1) + l2 * s12, l2 * s12
        det = j11 * j22 - j12 * j21
        small = kin._MIN_DETERMINANT
        det = np.where(np.abs(det) < small, np.where(det < 0, -small, small), det)
        dq = np.empty_like(lengths)
        dq[:, 0] = (j22 * vx - j12 * vz) / det
        dq[:, 1] = (-j21 * vx + j11 * vz) / det
        # a reference beyond the end stops aims at the stop; cylinder length and rate refs
        q = np.minimum(np.maximum(q, self._q_low), self._q_high)
        theta = q + self._cyl_phi0
        l_ref = np.sqrt(self._cyl_c0 - self._cyl_c1 * np.cos(theta))
        rate_ref = self._cyl_ab * np.sin(theta) / l_ref * dq
        command = self._kp * (l_ref - lengths) + self._kff * rate_ref
        return _clip(command, -1.0, 1.0)

    # -- contacts --------------------------------------------------------------------------------
    def _contacts(self, height: np.ndarray, rows):
        """(foot_in_contact, obstacle contact) of the envs ``rows`` (ids or a slice)."""
        in_contact = self.ncon[rows] > 0
        if not self.obstacles:
            return in_contact & (height <= _TOUCH_TOLERANCE), None
        rows = np.arange(self.num_envs)[rows]
        foot = np.zeros(rows.size, dtype=bool)
        hit = np.zeros(rows.size, dtype=bool)
        pair = {self._foot_geom, self._ground_geom}
        for j in np.flatnonzero(in_contact):
            data = self.batch.get_data(int(rows[j]), self._scratch)
            ncon = data.ncon
            for g1, g2, dist in zip(data.contact.geom1[:ncon], data.contact.geom2[:ncon],
                                    data.contact.dist[:ncon]):
                if dist > _TOUCH_TOLERANCE:
                    continue
                g1, g2 = int(g1), int(g2)
                foot[j] |= {g1, g2} == pair
                hit[j] |= g1 in self._obstacle_geoms or g2 in self._obstacle_geoms
        return foot, hit

    # -- physics ---------------------------------------------------------------------------------
    def step(self, action: np.ndarray) -> None:
        """One decision period: ``action`` (N, 12) quintic coefficients (the decoder's)."""
        self.set_segments(action)
        n, dt, cfg = self.num_envs, self.dt, self.cfg
        lmin = cfg.hydraulics.stroke_min
        ps = cfg.hydraulics.supply_pressure
        foot_r = cfg.model.foot_radius
        warnings_before = instability_counts(self.batch)
        flow_sum = np.zeros((n, 2))
        count = np.zeros(n, dtype=np.int64)
        active = np.ones(n, dtype=bool)
        broke = np.zeros(n, dtype=bool)
        tendons = self._tendons
        with np.errstate(all="ignore"):
            for _ in range(self.n_sub_steps):
                if not active.all():
                    if not active.any():
                        break
                    ids = np.flatnonzero(active)
                    snap = self._cylinder_snapshot()
                else:
                    ids = None
                lengths = self.ten_length[:, tendons]
                command = self.servo_command(lengths)
                force = self.cylinders.step(command, lengths - lmin,
                                            self.ten_velocity[:, tendons], dt)
                all_finite = bool(np.isfinite(force).all())
                finite_force = None if all_finite else np.isfinite(force).all(axis=1)
                if not all_finite:
                    force = np.where(finite_force[:, None], force, 0.0)  # ctrl stays finite
                if ids is None:
                    rows = slice(None)
                    self.ctrl[:, self._actuators] = force
                else:
                    rows = ids
                    self._restore_cylinders(snap, np.flatnonzero(~active))
                    self.ctrl[ids[:, None], self._actuators] = force[ids]
                    command = command[ids]
                    if finite_force is not None:
                        finite_force = finite_force[ids]
                batch_step(self.batch, ids)
                self.segment_time[rows] += dt
                self.valve_command[rows] = command
                flow = np.maximum(self.cylinders.supply_flow[rows], 0.0)
                flow_sum[rows] += flow
                self.supply_volume[rows] += flow * dt
                self.hydraulic_energy[rows] += ps * flow.sum(axis=1) * dt
                self.peak_pressure[rows] = np.maximum(
                    self.peak_pressure[rows], self.cylinders._p[:, rows].max(axis=(0, 2)))
                count[rows] += 1
                self._track_flight(rows, foot_r)
                over = self.episode_over(rows)
                if finite_force is None and np.isfinite(self.qpos).all():
                    active[rows] = ~over
                    continue
                bad = ~np.isfinite(self.qpos[rows]).all(axis=1)
                if finite_force is not None:
                    bad |= ~finite_force
                broke[rows] |= bad
                active[rows] = ~(bad | over)
        bad = (broke | ~np.isfinite(self.qpos).all(axis=1) | ~np.isfinite(self.qvel).all(axis=1)
               | (instability_counts(self.batch) > warnings_before))
        self.diverged |= bad
        ok = ~bad
        self.supply_flow[ok] = flow_sum[ok] / np.maximum(count[ok], 1)[:, None]

    def _track_flight(self, rows: np.ndarray, foot_r: float) -> None:
        """HydraulicLegPhysics._track_flight for the envs ``rows``."""
        foot = self.site_xpos[rows, self._foot_site]
        height = foot[:, 2] - foot_r
        contact, hit = self._contacts(height, rows)
        took_off = self.took_off[rows] | (~contact & (height > self.cfg.takeoff_height))
        self.took_off[rows] = took_off
        self.apex[rows] = np.where(took_off, np.maximum(self.apex[rows], height), self.apex[rows])
        landing = took_off & contact & ~self.landed[rows]
        self.landed[rows] |= landing
        self.landing_x[rows] = np.where(landing, foot[:, 0] - self.start_x[rows],
                                        self.landing_x[rows])
        if hit is not None:
            self.collided[rows] |= hit

    # -- task ------------------------------------------------------------------------------------
    def episode_over(self, rows=slice(None)) -> np.ndarray:
        """LegJumpTask.episode_over for the envs ``rows``."""
        cfg = self.cfg
        hip_z = self.site_xpos[rows, self._hip_site, 2]
        foot = self.site_xpos[rows, self._foot_site]
        over = self.collided[rows] | (hip_z < cfg.fall_hip_height)
        x = foot[:, 0] - self.start_x[rows]
        landed = self.landed[rows]
        if self.kind == "leg_obstacles":
            return over | (landed & (x > cfg.course_end))
        over = over | landed
        if not cfg.overshoot_reset:
            return over
        height = foot[:, 2] - cfg.model.foot_radius
        over = over | (height > self.target[0] + cfg.overshoot_margin)
        if self.kind == "leg_distance":
            over = over | (x > self.target[1] + cfg.overshoot_margin)
        return over

    def termination(self, check: np.ndarray) -> np.ndarray:
        """LegJumpTask.get_termination (without divergence) for the envs in ``check``."""
        over = check & self.episode_over()
        if self.kind == "leg_obstacles":
            # landed between obstacles: the next hop starts from here
            hop = check & ~over & self.landed & ~self.diverged
            self.took_off[hop] = self.landed[hop] = False
            self.apex[hop] = self.site_xpos[hop, self._foot_site, 2] - self.cfg.model.foot_radius
        return over

    def _context(self) -> np.ndarray:
        n = self.num_envs
        if self.kind == "leg_jump":
            return np.tile(np.array(self.target[:1], dtype=np.float64), (n, 1))
        if self.kind == "leg_distance":
            return np.tile(np.array(self.target[:2], dtype=np.float64), (n, 1))
        foot_x = self.site_xpos[:, self._foot_site, 0] - self.start_x
        out = np.empty((n, 2))
        for i in range(n):
            out[i] = (self.cfg.course_end - foot_x[i], 0.0)
            for x, height, width in self.cfg.obstacles:
                if foot_x[i] < x + width / 2:
                    out[i] = (x - foot_x[i], height)
                    break
        return out

    def observation(self) -> dict:
        """LegJumpTask.get_observation for all envs, each (N, k); never NaN."""
        n = self.num_envs
        foot = self.site_xpos[:, self._foot_site]
        jacp, _ = self.batch.jac(np.full(n, self._foot_body), foot)
        qvel = self.qvel
        foot_velocity = np.stack([(jacp[i] @ qvel[i])[[0, 2]] for i in range(n)])
        p, v, a = self.reference()
        cyl, ps = self.cylinders, self.cfg.hydraulics.supply_pressure
        col = lambda x: np.asarray(x, dtype=np.float64).reshape(n, 1)
        obs = {
            "foot_position": np.stack([foot[:, 0] - self.start_x,
                                       foot[:, 2] - self.cfg.model.foot_radius], axis=1),
            "foot_velocity": foot_velocity,
            "cylinder_velocity": self.ten_velocity[:, self._tendons],
            "context": self._context(),
            "reference_position": p, "reference_velocity": v, "reference_acceleration": a,
            "cylinder_length": self.ten_length[:, self._tendons],
            "pressure_a": cyl.pressure_a.copy(), "pressure_b": cyl.pressure_b.copy(),
            "valve_command": self.valve_command.copy(),
            "supply_flow": self.supply_flow * M3S_TO_LPS,
            "hydraulic_power": col(ps * self.supply_flow.sum(axis=1)),
            "joint_angles": self.qpos[:, self._qpos_leg],
            "hip_position": self.site_xpos[:, self._hip_site][:, [0, 2]],
            "supply_volume": self.supply_volume * M3S_TO_LPS,
            "hydraulic_energy": col(self.hydraulic_energy),
            "peak_pressure": col(self.peak_pressure),
            "apex": col(self.apex),
            "landing_x": col(np.where(self.landed, self.landing_x, 0.0)),
            "collided": col(self.collided.astype(np.float64)),
        }
        return {k: np.nan_to_num(np.asarray(val, dtype=np.float64)) for k, val in obs.items()}
