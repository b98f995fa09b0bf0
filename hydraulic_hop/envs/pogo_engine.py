"""N pogo sticks (tasks/pogo.py) stepped together by the compiled kernel (physics/pogo_kernel.py).

One MjModel and one MjData per simulation; ``pogo_kernel.control_step`` runs every simulation's
substeps (forces and MuJoCo's own mj_step1/mj_step2) in compiled code, the same function the
dm_control task runs for its single simulation, so the two agree bit for bit by construction.
See batched.py for the TorchRL side.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydraulic_hop.config import PogoConfig
from hydraulic_hop.physics import pogo_kernel as K
from hydraulic_hop.physics.divergence import INSTABILITY_IDS
from hydraulic_hop.physics.mjc import DataPointers, mujoco_states, set_mujoco_states
from hydraulic_hop.tasks.pogo import make_pogo_environment

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_INSTABILITY_IDS = np.array(INSTABILITY_IDS, dtype=np.int64)


class PogoEngine:
    """N pogo sticks; ``step`` advances one control step (``n_sub_steps`` substeps) for all."""

    system = "pogo"

    def __init__(self, cfg: PogoConfig, jumps: int, num_envs: int):
        self.cfg, self.jumps, self.num_envs = cfg, jumps, num_envs
        self.reference_env = make_pogo_environment(cfg, jumps)
        self.reference_env.reset()
        physics = self.reference_env.physics
        self.model = physics.model.ptr
        self.n_sub_steps = self.reference_env._n_sub_steps
        self._start_row = np.empty(mujoco.mj_stateSize(self.model, _STATE))
        mujoco.mj_getState(self.model, physics.data.ptr, self._start_row, _STATE)
        self.datas = [mujoco.MjData(self.model) for _ in range(num_envs)]
        self.pointers = DataPointers(self.datas)
        self.params = K.parameters(cfg)
        self.state = np.zeros((num_envs, K.STATE_SIZE))
        self._all = np.ones(num_envs, dtype=np.bool_)
        self._columns: dict[tuple, np.ndarray] = {}  # observation_array's columns per key list
        self.reset(None)

    @property
    def diverged(self) -> np.ndarray:
        return self._diverged

    def runtime_state(self) -> dict:
        """What ``step`` carries from one call to the next (BatchedEnv.runtime_state)."""
        return {"mujoco": mujoco_states(self.datas), "state": self.state.copy()}

    def set_runtime_state(self, saved: dict) -> None:
        set_mujoco_states(self.model, self.datas, saved["mujoco"])
        self.state[:] = saved["state"]
        self._diverged = self.state[:, K.DIVERGED] != 0.0


    # -- episodes --------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None) -> None:
        """Paper B's rest state for the envs in ``mask`` (all when None)."""
        ids = range(self.num_envs) if mask is None else np.flatnonzero(mask)
        for i in ids:
            data = self.datas[i]
            mujoco.mj_setState(self.model, data, self._start_row, _STATE)
            mujoco.mj_forward(self.model, data)
            self.state[i] = 0.0
            self.state[i, K.APEX] = data.qpos[0]
        self._diverged = self.state[:, K.DIVERGED] != 0.0

    def step(self, action: np.ndarray) -> None:
        """One control step: the commanded accelerations ``action`` (N, 1) in [-1, 1]."""
        self.state[:, K.COMMAND] = action[:, 0] * self.cfg.actuator_accel_limit
        K.control_step(self.model._address, self.pointers.table, self._all, self.state,
                       self.params, self.n_sub_steps, _INSTABILITY_IDS)
        self._diverged = self.state[:, K.DIVERGED] != 0.0

    # -- task ------------------------------------------------------------------------------------
    def termination(self, check: np.ndarray) -> np.ndarray:
        """PogoJump.get_termination (without the divergence case): the jumps-th landing."""
        return K.landed(self.state, self.jumps, check)

    _OBS_KEYS = list(K.OBSERVATION)

    def observation_array(self, keys: list) -> np.ndarray:
        """``observation()``'s entries side by side in ``keys``' order, (N, len(keys))."""
        columns = self._columns.get(tuple(keys))
        if columns is None:
            columns = self._columns[tuple(keys)] = np.array(
                [self._OBS_KEYS.index(k) for k in keys], dtype=np.int64)
        out = np.empty((self.num_envs, len(keys)))
        K.observe(self.pointers.table, self.state, out, columns)
        return out

    def observation(self) -> dict:
        values = self.observation_array(self._OBS_KEYS)
        return {k: values[:, [j]] for j, k in enumerate(self._OBS_KEYS)}
