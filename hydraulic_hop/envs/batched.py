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
N = 1 that was about what the dm tasks spend per substep, so the engines run one env in Python
floats instead (``PogoEngine._step_one``, ``LegEngine._step_one`` with
``hydraulics.ScalarPair``): the same operations in the same order, numpy kept only for the
functions whose numpy loops round differently from libm (arctan2, arccos, ``**``, tanh), so the
results stay bit-identical. With ``_step`` building its TensorDict from two fresh arrays (views,
no per-entry checks) that makes N = 1 about 3x (pogo, whose 20-substep control step is dominated
by MuJoCo's own step and TorchRL's per-step overhead) and 7x (leg) DMControlWrapper around the dm
task. From N ~ 64 on, MuJoCo dominates; the persistent batch then costs about one raw mj_step per
simulation at moderate N, more at N >= 256 as the N MjData outgrow the caches, which bounds the
ratio to raw mj_step.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import DMControlWrapper, EnvBase

from hydraulic_hop.physics.divergence import INSTABILITY_WARNINGS

# np.clip's python wrapper costs microseconds per call; the ufunc is the same computation
clip = getattr(getattr(np, "_core", None), "umath", None)
clip = getattr(clip, "clip", None) or np.clip
STAGE_VEL = 2  # mujoco.mjtStage.mjSTAGE_VEL: position and velocity stages (mj_step1's)


if hasattr(TensorDict, "_new_unsafe"):
    def _new_td(source: dict, batch_size: torch.Size) -> TensorDict:
        """``TensorDict(source, batch_size)`` without its per-entry checks (``source``'s
        tensors are built with the right leading shape by ``BatchedEnv._step``)."""
        return TensorDict._new_unsafe(source, batch_size=batch_size)
else:  # older tensordict
    def _new_td(source: dict, batch_size: torch.Size) -> TensorDict:
        return TensorDict(source, batch_size=batch_size)


def observation_array(obs: dict, keys: list) -> np.ndarray:
    """The observation dict's entries (N, k_i) side by side, (N, sum k_i), float64."""
    return np.concatenate([np.asarray(obs[k], dtype=np.float64).reshape(len(obs[keys[0]]), -1)
                           for k in keys], axis=1)


def batch_step(batch, ids=None) -> None:
    """``batch.step(ids, stage=mjSTAGE_VEL)`` without the wrapper's per-call argument checks
    (ids: None for all, else sorted unique int ids)."""
    nfail = batch._b.step(ids if ids is None else ids.astype(np.int32), 1, STAGE_VEL)
    if nfail:
        batch._check(ids, nfail)


_ONES3 = [1, 1, 1]
_INSTABILITY = np.array([int(w) for w in INSTABILITY_WARNINGS])


def instability_counts(batch) -> np.ndarray:
    """(N,) how many times MuJoCo reset each simulation for a non-finite state."""
    return batch.warning[:, _INSTABILITY, 1].sum(axis=1)  # (lastinfo, number)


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
        self._obs_sizes = [reference.observation_spec[k].shape.numel()
                           for k in self._obs_keys]
        assert all(len(spec.shape) == 1 and spec.dtype == torch.float64
                   for spec in reference.observation_spec.values())  # _step's flat layout
        self._reward_dtype = reference.reward_spec.dtype
        self._step_limit = step_limit(engine.reference_env)
        self._flags = {"step_count": np.zeros(n, dtype=np.int64),
                       "terminated": np.zeros(n, dtype=bool), "truncated": np.zeros(n, dtype=bool)}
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
        flags = self._flags
        flags["step_count"][reset] = 0
        flags["terminated"][reset] = flags["truncated"][reset] = False
        # envs not reset keep their flags (TorchRL takes only the reset rows from here)
        flag = lambda a: torch.from_numpy(a.copy()).unsqueeze(-1)
        out = self._observation_td(self.engine.observation())
        out.update(done=flag(flags["terminated"] | flags["truncated"]),
                   terminated=flag(flags["terminated"]), truncated=flag(flags["truncated"]))
        return TensorDict(out, batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach()
        if action.dtype != torch.float64 or action.device.type != "cpu":
            action = action.to("cpu", torch.float64)
        engine, n = self.engine, self.num_envs
        engine.step(action.numpy().reshape(n, -1))
        # dm_control's order: the observation, then the termination (which may change state:
        # leg_obstacles starts the next hop there)
        obs = engine.observation_array(self._obs_keys)
        flags = self._flags  # [done, terminated, truncated] (plain numpy: EnvBase's
        # __setattr__ costs microseconds)
        step_count = flags["step_count"]
        step_count += 1
        truncated = step_count >= self._step_limit
        # dm_control: at the step limit the task's termination is not consulted (discount 1)
        running = ~truncated
        terminated = engine.termination(running)
        diverged = engine.diverged & running if engine.diverged.any() else None
        if diverged is not None and diverged.any():
            warnings.warn(f"{engine.system} physics diverged (non-finite state) in envs "
                          f"{np.flatnonzero(diverged).tolist()}; ending their episodes",
                          RuntimeWarning, stacklevel=2)
            terminated = terminated | diverged
        flags["terminated"], flags["truncated"] = terminated, truncated
        # fresh tensors every step (callers keep them), views of two new arrays
        done = np.empty((n, 3), dtype=bool)
        done[:, 0] = terminated | truncated
        done[:, 1] = terminated
        done[:, 2] = truncated
        out = dict(zip(self._obs_keys,
                       torch.from_numpy(obs).split_with_sizes(self._obs_sizes, 1)))
        out["reward"] = torch.zeros(n, 1, dtype=self._reward_dtype)
        out["done"], out["terminated"], out["truncated"] = \
            torch.from_numpy(done).split_with_sizes(_ONES3, 1)
        return _new_td(out, self.batch_size)

    def _step_proc_data(self, next_tensordict_out):
        """EnvBase's post-step pass reshapes the reward and adds missing done keys: ``_step``
        emits every key in its spec's shape already, so there is nothing to complete."""
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out
