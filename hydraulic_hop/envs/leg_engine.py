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

from hydraulic_hop.physics import kinematics as kin
from hydraulic_hop.envs.batched import batch_step, instability_counts, observation_array
from hydraulic_hop.envs.batched import clip as _clip
from hydraulic_hop.config import TaskConfig
from hydraulic_hop.physics.hydraulics import HydraulicCylinders, ScalarPair, _nan_max
from hydraulic_hop.physics.leg_model import _TOUCH_TOLERANCE
from hydraulic_hop.tasks.leg import M3S_TO_LPS, make_leg_environment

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
        # one env without obstacles: the Python-float path (_step_one)
        pair = ScalarPair(self.cylinders, self.dt) if num_envs == 1 else None
        self._pair = pair if pair is not None and pair.supported and not self.obstacles else None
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
        if self._pair is not None:
            return self._step_one()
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

    def _step_one(self) -> None:
        """``step`` for one env without obstacles, in Python floats (numpy's per-call cost was
        most of a substep): the same operations in the same order as ``step``,
        ``servo_command``, ``_track_flight`` and ``episode_over`` (and so as leg_task.py), the
        cylinders through ``ScalarPair``. arctan2 and arccos stay numpy calls (their numpy loops
        round differently from libm; sqrt, cos and sin agree); NaN-propagating max where numpy's
        propagates. Bit-identical to the dm task (tests/test_batched.py)."""
        cfg, dt, pair, cyl = self.cfg, self.dt, self._pair, self.cylinders
        lmin, ps = cfg.hydraulics.stroke_min, cfg.hydraulics.supply_pressure
        foot_r, takeoff_h, fall_h = cfg.model.foot_radius, cfg.takeoff_height, cfg.fall_hip_height
        kind = self.kind
        resets = kind != "leg_obstacles" and cfg.overshoot_reset  # paper A's overshoot reset
        over_h = self.target[0] + cfg.overshoot_margin if resets else math.inf
        over_x = self.target[1] + cfg.overshoot_margin if resets and kind == "leg_distance" \
            else None
        l1, l2, r_lo, r_hi, r_min, l1sq, l2sq, two_l1l2 = self._ik
        pi, two_pi, small = math.pi, 2.0 * math.pi, kin._MIN_DETERMINANT
        cos, sin, sqrt, isfinite = math.cos, math.sin, math.sqrt, math.isfinite
        c0a, c0b = self._cyl_c0.tolist()
        c1a, c1b = self._cyl_c1.tolist()
        aba, abb = self._cyl_ab.tolist()
        ph_a, ph_b = self._cyl_phi0.tolist()
        lo_a, lo_b = self._q_low.tolist()
        hi_a, hi_b = self._q_high.tolist()
        kp, kff = self._kp, self._kff
        T = float(self._T)
        (k0x, k0z), (k1x, k1z), (k2x, k2z), (k3x, k3z), (k4x, k4z), (k5x, k5z) = \
            self._coeffs[0].tolist()
        t_a, t_b = (int(t) for t in self._tendons)
        a_a, a_b = (int(a) for a in self._actuators)
        fs, hs = self._foot_site, self._hip_site
        ten_length, ten_velocity, ctrl = self.ten_length, self.ten_velocity, self.ctrl
        site_xpos, ncon, qpos, qvel = self.site_xpos, self.ncon, self.qpos, self.qvel
        batch = self.batch
        y_buf, x_buf, out_buf, one_buf = np.empty(2), np.empty(2), np.empty(2), np.empty(1)
        pair.load()
        st = float(self.segment_time[0])
        sv_a, sv_b = self.supply_volume[0].tolist()
        energy, peak = float(self.hydraulic_energy[0]), float(self.peak_pressure[0])
        took_off, landed = bool(self.took_off[0]), bool(self.landed[0])
        apex, landing_x = float(self.apex[0]), float(self.landing_x[0])
        start_x, collided = float(self.start_x[0]), bool(self.collided[0])
        command = None
        warnings_before = instability_counts(batch)
        fsum_a = fsum_b = 0.0
        count, broke = 0, False
        for _ in range(self.n_sub_steps):
            # reference(order=2)
            s = min(max(st / T, 0.0), 1.0)
            x = k0x + s * (k1x + s * (k2x + s * (k3x + s * (k4x + s * k5x))))
            z = k0z + s * (k1z + s * (k2z + s * (k3z + s * (k4z + s * k5z))))
            vx = (k1x + s * (2.0 * k2x + s * (3.0 * k3x + s * (4.0 * k4x + s * 5.0 * k5x)))) / T
            vz = (k1z + s * (2.0 * k2z + s * (3.0 * k3z + s * (4.0 * k4z + s * 5.0 * k5z)))) / T
            # servo_command: inverse kinematics
            r = sqrt(x * x + z * z)
            r_eff = min(max(r, r_min), r_hi)
            c2 = min(max((r_eff * r_eff - l1sq - l2sq) / two_l1l2, -1.0), 1.0)
            one_buf[0] = c2
            q2 = np.arccos(one_buf, out=one_buf).item()
            s2 = sqrt(min(max((1.0 - c2) * (1.0 + c2), 0.0), 1.0))
            y_buf[0], y_buf[1] = x, l2 * s2
            x_buf[0], x_buf[1] = -z, l1 + l2 * c2
            at_gamma, at_q = np.arctan2(y_buf, x_buf, out=out_buf).tolist()
            gamma = at_gamma if r > 0 else 0.0
            q1 = gamma - at_q
            if q1 <= -pi:
                q1 = q1 + two_pi
            q12 = q1 + q2
            c12, s12 = cos(q12), sin(q12)
            j11, j12 = l1 * cos(q1) + l2 * c12, l2 * c12
            j21, j22 = l1 * sin(q1) + l2 * s12, l2 * s12
            det = j11 * j22 - j12 * j21
            if abs(det) < small:
                det = -small if det < 0 else small
            dq1 = (j22 * vx - j12 * vz) / det
            dq2 = (-j21 * vx + j11 * vz) / det
            th_a = min(max(q1, lo_a), hi_a) + ph_a
            th_b = min(max(q2, lo_b), hi_b) + ph_b
            lr_a = sqrt(c0a - c1a * cos(th_a))
            lr_b = sqrt(c0b - c1b * cos(th_b))
            lengths = ten_length[0].tolist()
            len_a, len_b = lengths[t_a], lengths[t_b]
            u_a = kp * (lr_a - len_a) + kff * (aba * sin(th_a) / lr_a * dq1)
            u_b = kp * (lr_b - len_b) + kff * (abb * sin(th_b) / lr_b * dq2)
            u_a, u_b = min(max(u_a, -1.0), 1.0), min(max(u_b, -1.0), 1.0)
            # the cylinders
            vel = ten_velocity[0].tolist()
            args = (u_a, u_b, len_a - lmin, len_b - lmin, vel[t_a], vel[t_b])
            forces = pair.step(*args)
            if forces is None:  # a rare branch: HydraulicCylinders itself
                pair.store()
                force = cyl.step(np.array([args[:2]]), np.array([args[2:4]]),
                                 np.array([args[4:]]), dt)
                pair.load()
                forces = force[0].tolist()
                sf_a, sf_b = cyl.supply_flow[0].tolist()
            else:
                sf_a, sf_b = pair.outputs["supply_flow"]
            f_a, f_b = forces
            finite_force = isfinite(f_a) and isfinite(f_b)
            if not finite_force:
                f_a = f_b = 0.0  # ctrl stays finite
            ctrl[0, a_a], ctrl[0, a_b] = f_a, f_b
            batch_step(batch)
            st += dt
            command = (u_a, u_b)
            fl_a, fl_b = max(sf_a, 0.0), max(sf_b, 0.0)
            fsum_a += fl_a
            fsum_b += fl_b
            sv_a += fl_a * dt
            sv_b += fl_b * dt
            energy += ps * (fl_a + fl_b) * dt
            p = pair.state
            p_max = max(p[0], p[1], p[2], p[3])
            if p[0] != p[0] or p[1] != p[1] or p[2] != p[2] or p[3] != p[3]:
                p_max = math.nan
            peak = _nan_max(peak, p_max)
            count += 1
            # _track_flight
            (fx, _, fz), (_, _, hip_z) = site_xpos[0, fs].tolist(), site_xpos[0, hs].tolist()
            height = fz - foot_r
            contact = int(ncon[0]) > 0 and height <= _TOUCH_TOLERANCE
            took_off = took_off or (not contact and height > takeoff_h)
            if took_off:
                apex = _nan_max(apex, height)
            if took_off and contact and not landed:
                landed = True
                landing_x = fx - start_x
            # episode_over
            over = collided or hip_z < fall_h
            if kind == "leg_obstacles":
                over = over or (landed and fx - start_x > cfg.course_end)
            else:
                over = over or landed or height > over_h
                if over_x is not None:
                    over = over or fx - start_x > over_x
            bad = not finite_force or not all(map(isfinite, qpos[0].tolist()))
            broke = broke or bad
            if bad or over:
                break
        # state back into the arrays
        pair.store()
        self.segment_time[0] = st
        if command is not None:
            self.valve_command[0] = command
        self.supply_volume[0] = (sv_a, sv_b)
        self.hydraulic_energy[0], self.peak_pressure[0] = energy, peak
        self.took_off[0], self.landed[0], self.apex[0], self.landing_x[0] = (took_off, landed,
                                                                             apex, landing_x)
        bad = (broke or not np.isfinite(qpos).all() or not np.isfinite(qvel).all()
               or bool(instability_counts(batch)[0] > warnings_before[0]))
        if bad:
            self.diverged[0] = True
        else:
            c = max(count, 1)
            self.supply_flow[0] = (fsum_a / c, fsum_b / c)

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

    def observation_array(self, keys: list) -> np.ndarray:
        """``observation()``'s entries side by side in ``keys``' order."""
        return observation_array(self.observation(), keys)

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
