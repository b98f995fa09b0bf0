"""A batched TorchRL env: N simulations of one task stepped together (issue 4).

``BatchedEnv`` is an ``EnvBase`` of batch size [N] that emits exactly what N independent
``DMControlWrapper`` envs of the dm_control tasks (pogo.py, leg_task.py) emit, stacked: the same
keys, shapes (with a leading N), dtypes, terminations, truncation and values. The physics lives in
an *engine* (batched_pogo.py, batched_leg.py) that holds the N simulations as numpy arrays.

Design (why this and not SerialEnv or mujoco.rollout):
  * one MjModel, N simulations in a persistent ``mujoco.batch.Batch`` (MuJoCo 4): its ``step``
    runs mj_step in C for all N (one Python call per substep, not N), keeps one MjData per
    simulation and, with ``stage=mjSTAGE_VEL``, ends every substep with the position/velocity
    stages of the NEW state (what mj_step1 computes) and continues the next substep from them.
    That is exactly the dm tasks' substep order (leg: mj_step2 then mj_step1; pogo: mj_step1,
    forces, mj_step2), so ten_length/ten_velocity, site positions, qfrc_bias are current when
    the forces are computed (no one-substep lag: the 150 Hz chatter of leg_task.py's comment).
  * everything between two MuJoCo substeps (pogo spring/actuator limits, the leg's quintic
    reference -> IK -> cylinder references -> valve commands, the hydraulic cylinders with
    batch shape (N, 2), flight/landing tracking, DESIGN 2's end rules) is one numpy expression
    over (N, ...) arrays, written in the same arithmetic order as the dm tasks: the results are
    bit-identical to the dm_control envs (tests/test_batched.py asserts equality).
  * mujoco.rollout was not used: its records are those of mj_step (the state before the last
    substep's integration), so the forces would lag one substep, and it cannot run our numpy
    force law between substeps anyway.
  * an env whose episode ends mid-step (leg: landing, overshoot, fall, collision, checked every
    substep like LegJumpTask's stop_check) leaves the batch's ``ids`` for the rest of that step.
The dm_control tasks stay the reference implementation (recordings and evaluation use them);
the engine builds one of them to take its specs, its settled start state and its time limit.

Speed (``python -m hydraulic_hop.bench``): every numpy call costs ~1-2 us whatever its size, and
a leg substep makes ~150 of them (hydraulics, servo loop, bookkeeping), a pogo substep ~25. At
N = 1 that is about what the dm tasks spend per substep, so N = 1 gains little (leg) or loses
(pogo, whose dm task uses Python floats; TorchRL's per-step overhead, ~0.3 ms, also weighs on
its 20-substep control step). From N ~ 64 on, MuJoCo dominates; the persistent batch then costs
about one raw mj_step per simulation at moderate N, more at N >= 256 as the N MjData outgrow the
caches, which bounds the ratio to raw mj_step.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import DMControlWrapper, EnvBase

from hydraulic_hop.divergence import INSTABILITY_WARNINGS

# np.clip's python wrapper costs microseconds per call; the ufunc is the same computation
clip = getattr(getattr(np, "_core", None), "umath", None)
clip = getattr(clip, "clip", None) or np.clip
STAGE_VEL = 2  # mujoco.mjtStage.mjSTAGE_VEL: position and velocity stages (mj_step1's)


def batch_step(batch, ids=None) -> None:
    """``batch.step(ids, stage=mjSTAGE_VEL)`` without the wrapper's per-call argument checks
    (ids: None for all, else sorted unique int ids)."""
    nfail = batch._b.step(ids if ids is None else ids.astype(np.int32), 1, STAGE_VEL)
    if nfail:
        batch._check(ids, nfail)


def instability_counts(batch) -> np.ndarray:
    """(N,) how many times MuJoCo reset each simulation for a non-finite state."""
    return batch.warning[:, [int(w) for w in INSTABILITY_WARNINGS], 1].sum(axis=1)  # (lastinfo, number)


def step_limit(dm_env) -> float:
    """The dm_control Environment's step limit (its truncation rule: step_count >= limit)."""
    return dm_env._step_limit


class BatchedEnv(EnvBase):
    """N simulations of one task as a TorchRL env of batch size [N].

    Args:
        engine: a ``PogoEngine`` or ``LegEngine`` (it owns the simulations); its
            ``reference_env`` (a dm_control Environment of the same task) gives the specs.
        seed: env i is seeded ``seed + i`` (the tasks are deterministic; the seeds are kept
            per env for reproducibility of anything random added later).
    """

    def __init__(self, engine, seed: int | None = None):
        n = engine.num_envs
        super().__init__(batch_size=torch.Size([n]), device="cpu")
        self.engine = engine
        reference = DMControlWrapper(engine.reference_env)
        self.full_observation_spec = reference.full_observation_spec.expand(n).clone()
        self.full_action_spec = reference.full_action_spec.expand(n).clone()
        self.full_reward_spec = reference.full_reward_spec.expand(n).clone()
        self.full_done_spec = reference.full_done_spec.expand(n).clone()
        self._obs_keys = list(reference.observation_spec.keys())
        self._reward_dtype = reference.reward_spec.dtype
        self._step_limit = step_limit(engine.reference_env)
        self._step_count = np.zeros(n, dtype=np.int64)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self.rngs = [np.random.RandomState(None) for _ in range(n)]
        if seed is not None:
            self.set_seed(seed)

    @property
    def num_envs(self) -> int:
        return self.engine.num_envs

    def _set_seed(self, seed: int | None):
        self.rngs = [np.random.RandomState(None if seed is None else seed + i)
                     for i in range(self.num_envs)]
        if hasattr(self.engine, "rngs"):
            self.engine.rngs = self.rngs

    def _observation_td(self, obs: dict) -> dict:
        return {k: torch.from_numpy(np.ascontiguousarray(obs[k])) for k in self._obs_keys}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).numpy().astype(bool)
            if mask.all():
                mask = None
        self.engine.reset(mask)
        reset = np.ones(self.num_envs, bool) if mask is None else mask
        self._step_count[reset] = 0
        self._terminated[reset] = self._truncated[reset] = False
        # envs not reset keep their flags (TorchRL takes only the reset rows from here)
        flag = lambda a: torch.from_numpy(a.copy()).unsqueeze(-1)
        out = self._observation_td(self.engine.observation())
        out.update(done=flag(self._terminated | self._truncated),
                   terminated=flag(self._terminated), truncated=flag(self._truncated))
        return TensorDict(out, batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().to(torch.float64).cpu().numpy()
        engine = self.engine
        engine.step(action.reshape(self.num_envs, -1))
        # dm_control's order: the observation, then the termination (which may change state:
        # leg_obstacles starts the next hop there)
        obs = self._observation_td(engine.observation())
        self._step_count += 1
        truncated = self._step_count >= self._step_limit
        # dm_control: at the step limit the task's termination is not consulted (discount 1)
        terminated = engine.termination(~truncated)
        diverged = engine.diverged & ~truncated
        if diverged.any():
            warnings.warn(f"{engine.system} physics diverged (non-finite state) in envs "
                          f"{np.flatnonzero(diverged).tolist()}; ending their episodes",
                          RuntimeWarning, stacklevel=2)
        terminated = terminated | diverged
        done = terminated | truncated
        self._terminated, self._truncated = terminated, truncated
        to_t = lambda a: torch.from_numpy(a.copy()).unsqueeze(-1)
        obs.update(reward=torch.zeros(self.num_envs, 1, dtype=self._reward_dtype),
                   done=to_t(done), terminated=to_t(terminated), truncated=to_t(truncated))
        return TensorDict(obs, batch_size=self.batch_size)
