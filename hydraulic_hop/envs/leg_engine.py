"""N hydraulic legs of one leg task (tasks/leg.py) stepped together by the compiled kernel.

One MjModel and one MjData per simulation; ``leg_kernel.control_step`` runs every simulation's
tracking loop, hydraulics and MuJoCo substeps in compiled code, the same function the dm_control
task runs for its single simulation, so the two agree bit for bit by construction. An env whose
episode ends mid-step stops at that substep, as the dm task does. See batched.py for the TorchRL
side.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from hydraulic_hop.config import TaskConfig
from hydraulic_hop.physics import hydraulics_kernel as hk
from hydraulic_hop.physics import leg_kernel as K
from hydraulic_hop.physics.divergence import INSTABILITY_IDS
from hydraulic_hop.physics.hydraulics import HydraulicCylinders
from hydraulic_hop.physics.mjc import DataPointers, mujoco_states, set_mujoco_states
from hydraulic_hop.tasks.leg import KINDS, EpisodeStarts, EpisodeTargets, make_leg_environment

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_INSTABILITY_IDS = np.array(INSTABILITY_IDS, dtype=np.int64)


class LegEngine:
    """N hydraulic legs of one leg task; ``step`` advances one decision period for all."""

    system = "leg"

    def __init__(self, task: TaskConfig, num_envs: int, training: bool = False):
        """``training``: episodes start where ``task.leg.start_ranges`` says and draw targets
        within ``task.leg.target_jitter`` (tasks/leg.py's EpisodeStarts, EpisodeTargets);
        otherwise every episode starts at 0 at the task's target."""
        self.task, self.cfg, self.num_envs = task, task.leg, num_envs
        self.reference_env = env = make_leg_environment(task)
        physics = env.physics
        self.model = m = physics.model.ptr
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
        self._start_state = physics.state[0].copy()  # the settled hold segment and signals
        self._start_cylinders = copy.deepcopy(env.task._settled[1])
        self.params, self.ids = physics.params, physics.ids
        self._rig_x = int(physics._qpos_rig[0])
        self.obstacle_geoms, self.obstacle_boxes = physics.obstacle_geoms, physics.obstacle_boxes
        self.datas = [mujoco.MjData(m) for _ in range(num_envs)]
        self.pointers = DataPointers(self.datas)
        self.state = np.zeros((num_envs, K.STATE_SIZE))
        self.cylinders = HydraulicCylinders(self.cfg.hydraulics, batch_shape=(num_envs, 2))
        self._plan = self.cylinders.plan(m.opt.timestep)
        self.cylinders._match_substeps(int(self._plan[hk.L_N]))
        self.episodes = np.zeros(num_envs, dtype=np.int64)  # resets so far, per env
        # each env's targets and starts, drawn with its own RNG (BatchedEnv seeds them)
        self.targets = [EpisodeTargets(task, training) for _ in range(num_envs)]
        self.starts = [EpisodeStarts(task, training) for _ in range(num_envs)]
        self.rngs = [np.random.RandomState(None) for _ in range(num_envs)]
        self._all = np.ones(num_envs, dtype=np.bool_)
        self._obs_sizes = K.observation_sizes(KINDS[task.name])
        self._no_samples = np.zeros((0, len(K.RECORD)))
        self.reset(None)

    @property
    def diverged(self) -> np.ndarray:
        return self.state[:, K.DIVERGED] != 0.0

    def runtime_state(self) -> dict:
        """What ``step`` carries from one call to the next (BatchedEnv.runtime_state)."""
        return {"mujoco": mujoco_states(self.datas), "state": self.state.copy(),
                "cylinders": self.cylinders.state.copy(),
                "cylinder_outputs": self.cylinders.outputs.copy(),
                "episodes": self.episodes.copy()}

    def set_runtime_state(self, saved: dict) -> None:
        set_mujoco_states(self.model, self.datas, saved["mujoco"])
        self.state[:] = saved["state"]
        self.cylinders.state[:] = saved["cylinders"]
        self.cylinders.outputs[:] = saved["cylinder_outputs"]
        self.episodes[:] = saved["episodes"]

    @property
    def segment(self) -> np.ndarray:
        """(N, 2, 6) quintic coefficients of the current segments."""
        return self.state[:, K.SEGMENT:K.SEGMENT + 12].reshape(-1, 2, 6).copy()

    # -- episodes --------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None) -> None:
        """LegJumpTask.initialize_episode for the envs in ``mask`` (all when None)."""
        ids = range(self.num_envs) if mask is None else np.flatnonzero(mask)
        settled = self._start_cylinders  # the settled single env's two cylinder rows
        for i in ids:
            data = self.datas[i]
            row = self._first_row if self.episodes[i] == 0 else self._later_row
            self.episodes[i] += 1
            target = self.targets[i].next(self.rngs[i])
            offset = self.starts[i].next(self.rngs[i])
            mujoco.mj_setState(self.model, data, row, _STATE)
            data.qpos[self._rig_x] += offset  # the carriage moves the whole leg
            mujoco.mj_forward(self.model, data)
            self.state[i] = self._start_state
            self.cylinders.state[2 * i:2 * i + 2] = settled.state
            self.cylinders.outputs[2 * i:2 * i + 2] = settled.outputs
            foot = data.site_xpos[self.ids[K.I_FOOT_SITE]]
            self.state[i, K.APEX] = foot[2] - self.cfg.model.foot_radius
            self.state[i, K.START_X] = foot[0] - offset  # course positions from the start
            self.state[i, K.TARGET:K.TARGET + 2] = target

    def step(self, action: np.ndarray) -> None:
        """One decision period: ``action`` (N, 12) quintic coefficients (the decoder's)."""
        self.state[:, K.SEGMENT:K.SEGMENT + 12] = action
        self.state[:, K.SEGMENT_TIME] = 0.0
        cyl = self.cylinders
        K.control_step(self.model._address, self.pointers.table, self._all, self.state,
                       cyl.state, cyl.outputs, cyl.constants, self._plan, self.params, self.ids,
                       self.obstacle_geoms, self.pointers.contact_stride, self.n_sub_steps,
                       True, _INSTABILITY_IDS, 0, 0, self._no_samples, 0.0)

    # -- task ------------------------------------------------------------------------------------
    def termination(self, check: np.ndarray) -> np.ndarray:
        """LegJumpTask.get_termination (without divergence) for the envs in ``check``."""
        return K.end_of_step(self.pointers.table, self.state, self.ids, self.params,
                             np.ascontiguousarray(check & ~self.diverged))

    def observation_array(self, keys: list) -> np.ndarray:
        """``observation()``'s entries side by side in ``keys``' order."""
        values = np.empty((self.num_envs, sum(n for _, n in self._obs_sizes)))
        K.observe(self.model._address, self.pointers.table, self.state, self.cylinders.state,
                  self.params, self.ids, self.obstacle_boxes, values)
        if keys == [k for k, _ in self._obs_sizes]:
            return values
        obs = self._split(values)
        return np.concatenate([obs[k] for k in keys], axis=1)

    def _split(self, values: np.ndarray) -> dict:
        out, start = {}, 0
        for key, size in self._obs_sizes:
            out[key] = values[:, start:start + size]
            start += size
        return out

    def observation(self) -> dict:
        """LegJumpTask.get_observation for all envs, each (N, k); never NaN."""
        return self._split(self.observation_array([k for k, _ in self._obs_sizes]))
