"""The pogo stick (pogo.py) as N simulations in one ``mujoco.batch.Batch``, forces in numpy.

Per substep, for all N at once and in pogo.py's arithmetic order: the limited actuator
acceleration (``limit_actuator_acceleration``), the ground spring and damper, the actuator force
from MuJoCo's own mass matrix (one ``mj_solveM`` call for all N right-hand sides: the pogo's two
slide joints make M constant, so one factorization serves every simulation), then one batched
MuJoCo substep that ends with the new state's position/velocity stages (mj_step1's), from which
the next substep's qfrc_bias and qfrc_passive are read. See batched.py for the design.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from mujoco.batch import Batch

from hydraulic_hop.envs.batched import STAGE_VEL, batch_step, clip, instability_counts, observation_array
from hydraulic_hop.config import PogoConfig
from hydraulic_hop.physics.divergence import INSTABILITY_WARNINGS
from hydraulic_hop.tasks.pogo import make_pogo_environment

_INSTABILITY_IDS = [int(w) for w in INSTABILITY_WARNINGS]
_VEL = mujoco.mjtStage.mjSTAGE_VEL.value
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _instability_count_one(batch) -> int:
    """instability_counts(batch)[0] for a batch of one, in Python ints."""
    counts = batch.warning[0, :, 1].tolist()
    return sum(counts[i] for i in _INSTABILITY_IDS)


def _cube(x: float) -> float:
    """x**3 as numpy computes it (pow), inf instead of Python's OverflowError."""
    try:
        return x**3
    except OverflowError:
        return math.copysign(math.inf, x)


class PogoEngine:
    """N pogo sticks; ``step`` advances one control step (``n_sub_steps`` substeps) for all."""

    system = "pogo"

    def __init__(self, cfg: PogoConfig, jumps: int, num_envs: int, nthread: int = 1):
        self.cfg, self.jumps, self.num_envs = cfg, jumps, num_envs
        self.reference_env = make_pogo_environment(cfg, jumps)
        self.reference_env.reset()
        physics = self.reference_env.physics
        self.model = physics.model.ptr
        self.n_sub_steps = self.reference_env._n_sub_steps
        self.dt = self.model.opt.timestep
        self._start_row = np.empty(mujoco.mj_stateSize(self.model, _STATE))
        mujoco.mj_getState(self.model, physics.data.ptr, self._start_row, _STATE)
        self._solver = mujoco.MjData(self.model)  # holds the (constant) factorized M
        mujoco.mj_setState(self.model, self._solver, self._start_row, _STATE)
        mujoco.mj_forward(self.model, self._solver)
        self.batch = Batch(self.model, num_envs, nthread=nthread, persistent=True)
        b = self.batch
        self.qpos, self.qvel, self.time = b.bind("qpos"), b.bind("qvel"), b.bind("time")
        self.qfrc_applied = b.bind("qfrc_applied")
        self.qfrc_passive, self.qfrc_bias = b.bind("qfrc_passive"), b.bind("qfrc_bias")
        n = num_envs
        self._rows = np.empty((n + 1, 2))  # [tau_0 .. tau_{N-1}, e_a]
        self._rows[n] = (0.0, 1.0)
        self._solved = np.empty((n + 1, 2))
        self._room = np.empty((2, n))
        a_max = cfg.actuator_accel_limit
        self._limits = (a_max, cfg.stroke / 2.0, cfg.actuator_speed_limit, 2.0 * a_max,
                        self.dt)
        self.command = np.zeros(n)
        self.power = np.zeros(n)
        self.cumulative_power = np.zeros(n)
        self.energy = np.zeros(n)
        self.actuator_acceleration = np.zeros(n)
        self.landings = np.zeros(n, dtype=np.int64)
        self.airborne = np.zeros(n, dtype=bool)
        self.apex = np.zeros(n)
        self.diverged = np.zeros(n, dtype=bool)
        self.reset(None)

    # -- episodes --------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None) -> None:
        """Paper B's rest state for the envs in ``mask`` (all when None)."""
        ids = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if ids.size == 0:
            return
        self.batch.state[ids] = self._start_row
        self.batch.forward(ids, stage=_VEL)
        self.command[ids] = 0.0
        for arr in (self.power, self.cumulative_power, self.energy, self.actuator_acceleration):
            arr[ids] = 0.0
        self.landings[ids] = 0
        self.airborne[ids] = False
        self.apex[ids] = self.qpos[ids, 0]
        self.diverged[ids] = False

    # -- physics ---------------------------------------------------------------------------------
    def _limited_acceleration(self, position, velocity):
        """pogo.limit_actuator_acceleration for all envs (same operations, elementwise; the
        stroke's two ends stacked: row 0 up, row 1 down)."""
        a_max, half, speed, two_a, dt = self._limits
        accel = clip(self.command, -a_max, a_max)
        room = self._room
        np.subtract(half, position, out=room[0])
        np.add(position, half, out=room[1])
        np.maximum(room, 0.0, out=room)
        v = np.minimum(np.minimum(speed, np.sqrt(two_a * room)), room / dt)
        next_velocity = clip(velocity + accel * dt, -v[1], v[0])
        return (next_velocity - velocity) / dt

    def _spring_force(self, x, xdot):
        cfg = self.cfg
        elastic = cfg.stiffness * x if cfg.spring == "linear" else cfg.cubic_stiffness * x**3
        return np.where(x > 0.0, 0.0, -elastic - cfg.damping * xdot)

    def step(self, action: np.ndarray) -> None:
        """One control step: the commanded accelerations ``action`` (N, 1) in [-1, 1]."""
        if self.num_envs == 1:
            return self._step_one(float(action[0, 0]))
        cfg, dt, n = self.cfg, self.dt, self.num_envs
        self.command = action[:, 0] * cfg.actuator_accel_limit
        saved = (self.qpos.copy(), self.qvel.copy(), self.time.copy())
        warnings_before = instability_counts(self.batch)
        power_sum = np.zeros(n)
        rows, solved, m_a = self._rows, self._solved, cfg.actuator_mass
        tau = rows[:n]
        qpos, qvel, applied = self.qpos, self.qvel, self.qfrc_applied
        model, solver, batch = self.model, self._solver, self.batch
        with np.errstate(all="ignore"):
            for _ in range(self.n_sub_steps):
                accel = self._limited_acceleration(qpos[:, 1], qvel[:, 1])
                spring = self._spring_force(qpos[:, 0], qvel[:, 0])
                tau[:, 0] = spring
                tau[:, 1] = 0.0
                tau += self.qfrc_passive
                tau -= self.qfrc_bias
                mujoco.mj_solveM(model, solver, solved, rows)
                applied[:, 0] = spring
                applied[:, 1] = (accel - solved[:n, 1]) / solved[n, 1]
                batch_step(batch)
                step_power = np.abs(m_a * accel * qvel[:, 1])
                power_sum += step_power
                self.energy += step_power * dt
                self._track_flight(qpos[:, 0])
            self.actuator_acceleration = accel
        finite = np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        bad = ~finite | (instability_counts(self.batch) > warnings_before)
        if bad.any():
            # as PogoPhysics.step: restore the state before the step and flag it
            ids = np.flatnonzero(bad)
            self.qpos[ids], self.qvel[ids], self.time[ids] = (s[ids] for s in saved)
            self.batch.forward(ids)
            self.diverged |= bad
        ok = ~bad
        self.power = np.where(ok, power_sum / self.n_sub_steps, self.power)
        self.cumulative_power = np.where(ok, self.cumulative_power + self.power,
                                         self.cumulative_power)

    def _step_one(self, action: float) -> None:
        """``step`` for N = 1 in Python floats: numpy's per-call cost (~1 us) dominated a substep
        of one pogo. The same operations in the same order as pogo.py, which computes in Python
        floats too (np.clip of floats = min(max()), sqrt correctly rounded either way), so the
        results are bit-identical (tests/test_batched.py checks N = 1 against the dm task)."""
        cfg, dt = self.cfg, self.dt
        a_max, half, speed, two_a, _ = self._limits
        m_a, k, c = cfg.actuator_mass, cfg.stiffness, cfg.damping
        linear, k3 = cfg.spring == "linear", cfg.cubic_stiffness
        command = action * cfg.actuator_accel_limit
        self.command[0] = command
        accel_c = min(max(command, -a_max), a_max)
        qpos, qvel, time_ = self.qpos, self.qvel, self.time
        saved = (qpos.tolist(), qvel.tolist(), time_.tolist())
        warnings_before = _instability_count_one(self.batch)
        rows, solved = self._rows, self._solved
        passive, bias, applied = self.qfrc_passive, self.qfrc_bias, self.qfrc_applied
        model, solver, batch, sqrt = self.model, self._solver, self.batch, math.sqrt
        solve_m, b_step = mujoco.mj_solveM, batch._b.step
        airborne, landings = bool(self.airborne[0]), int(self.landings[0])
        apex, energy = float(self.apex[0]), float(self.energy[0])
        power_sum = 0.0
        (x, x_a), = qpos.tolist()
        (xdot, v_a), = qvel.tolist()
        accel = 0.0
        for _ in range(self.n_sub_steps):
            # limit_actuator_acceleration
            room_up = max(half - x_a, 0.0)
            room_down = max(x_a + half, 0.0)
            v_up = min(speed, sqrt(two_a * room_up), room_up / dt)  # as pogo.py's
            v_down = min(speed, sqrt(two_a * room_down), room_down / dt)
            accel = (min(max(v_a + accel_c * dt, -v_down), v_up) - v_a) / dt
            # spring_force
            if x > 0.0:
                spring = 0.0
            elif linear:
                spring = -(k * x) - c * xdot
            else:
                spring = -(k3 * _cube(x)) - c * xdot
            (p0, p1), = passive.tolist()
            (b0, b1), = bias.tolist()
            rows[0, 0] = spring + p0 - b0
            rows[0, 1] = 0.0 + p1 - b1
            solve_m(model, solver, solved, rows)
            (s0, s1), (_, sa) = solved.tolist()
            applied[0, 0] = spring
            applied[0, 1] = (accel - s1) / sa
            nfail = b_step(None, 1, STAGE_VEL)  # batch_step(batch), inlined
            if nfail:
                batch._check(None, nfail)
            (x, x_a), = qpos.tolist()
            (xdot, v_a), = qvel.tolist()
            step_power = abs(m_a * accel * v_a)
            power_sum += step_power
            energy += step_power * dt
            # _track_flight
            if x > 0.0 and not airborne:
                airborne = True
            elif x <= 0.0 and airborne:
                airborne = False
                landings += 1
            apex = max(apex, x)
        self.actuator_acceleration[0] = accel
        self.airborne[0], self.landings[0], self.apex[0], self.energy[0] = (airborne, landings,
                                                                            apex, energy)
        if not (math.isfinite(x) and math.isfinite(x_a) and math.isfinite(xdot)
                and math.isfinite(v_a)) or _instability_count_one(self.batch) > warnings_before:
            qpos[:], qvel[:], time_[:] = saved
            self.batch.forward(np.arange(1))
            self.diverged[0] = True
            return
        power = power_sum / self.n_sub_steps
        self.power[0] = power
        self.cumulative_power[0] = self.cumulative_power[0] + power

    def _track_flight(self, x: np.ndarray) -> None:
        up = (x > 0.0) & ~self.airborne
        down = (x <= 0.0) & self.airborne
        self.airborne = (self.airborne | up) & ~down
        self.landings += down
        self.apex = np.maximum(self.apex, x)

    # -- task ------------------------------------------------------------------------------------
    def termination(self, check: np.ndarray) -> np.ndarray:
        """PogoJump.get_termination (without the divergence case): the jumps-th landing."""
        return check & (self.landings >= self.jumps)

    _OBS_KEYS = ["height", "height_velocity", "actuator_position", "actuator_velocity",
                 "actuator_acceleration", "power", "cumulative_power", "apex"]

    def observation_array(self, keys: list) -> np.ndarray:
        """``observation()``'s entries side by side in ``keys``' order, (N, 8)."""
        if keys != self._OBS_KEYS:
            return observation_array(self.observation(), keys)
        qpos, qvel = self.qpos, self.qvel
        out = np.empty((self.num_envs, 8))
        out[:, 0], out[:, 1], out[:, 2], out[:, 3] = qpos[:, 0], qvel[:, 0], qpos[:, 1], qvel[:, 1]
        out[:, 4], out[:, 5] = self.actuator_acceleration, self.power
        out[:, 6], out[:, 7] = self.cumulative_power, self.apex
        return out if np.isfinite(out).all() else np.nan_to_num(out, copy=False)

    def observation(self) -> dict:
        col = lambda a: np.nan_to_num(np.asarray(a, dtype=np.float64)).reshape(-1, 1)
        return {"height": col(self.qpos[:, 0]), "height_velocity": col(self.qvel[:, 0]),
                "actuator_position": col(self.qpos[:, 1]),
                "actuator_velocity": col(self.qvel[:, 1]),
                "actuator_acceleration": col(self.actuator_acceleration),
                "power": col(self.power), "cumulative_power": col(self.cumulative_power),
                "apex": col(self.apex)}
