"""A batched TorchRL env: N simulations of one task stepped together.

``BatchedEnv`` is an ``EnvBase`` of batch size [N] that emits exactly what N independent
``DMControlWrapper`` envs of the dm_control tasks (tasks/pogo.py, tasks/leg.py) emit, stacked: the
same keys, shapes (with a leading N), dtypes, terminations, truncation and values. The physics
lives in an *engine* (pogo_engine.py, leg_engine.py) that holds one MjData per simulation and
steps them with the compiled kernels of physics/ -- the same functions the dm_control tasks run
for their one simulation, so the values agree by construction (tests/test_batched.py asserts
equality, at N = 1 and N > 1).

Design:
  * a control step is one kernel call for all N: per simulation, its substeps (the force law,
    then MuJoCo's own mj_step2/mj_step1 called from compiled code, physics/mjc.py) with no
    Python in between, then the bookkeeping and divergence checks; an env whose episode ends
    mid-step (leg: landing, overshoot, fall, collision) stops at that substep;
  * observations are written by one kernel call into an (N, k) array, split into the spec's
    keys as views (no per-entry copies or checks);
  * the dm_control tasks stay the reference the engines are built from: the engine takes its
    specs, its settled start state and its time limit from one of them.
Speed (``python -m hydraulic_hop.bench``): with the loop compiled, a substep costs about one raw
mj_step plus the force law (pogo: a few ns; leg: the servo loop and hydraulics), and the per-step
cost is TorchRL's env.step machinery.
"""

from __future__ import annotations

import numba
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import DMControlWrapper, EnvBase

from hydraulic_hop.physics.divergence import warn_diverged

if hasattr(TensorDict, "_new_unsafe"):
    def _new_td(source: dict, batch_size: torch.Size) -> TensorDict:
        """``TensorDict(source, batch_size)`` without its per-entry checks (``source``'s
        tensors are built with the right leading shape by ``BatchedEnv._step``)."""
        return TensorDict._new_unsafe(source, batch_size=batch_size)
else:  # older tensordict
    def _new_td(source: dict, batch_size: torch.Size) -> TensorDict:
        return TensorDict(source, batch_size=batch_size)


@numba.njit(cache=True)
def _count_steps(step_count, step_limit, running):
    """One more step for every env; running[i]: env i is still below the step limit."""
    for i in range(step_count.shape[0]):
        step_count[i] += 1
        running[i] = step_count[i] < step_limit


@numba.njit(cache=True)
def _done_flags(running, over, diverged, done, terminated, truncated):
    """The flags (N, 1) of every env: terminated when its episode is over or its physics
    diverged, truncated at the step limit, done for either; returns how many diverged."""
    count = 0
    for i in range(running.shape[0]):
        broke = diverged[i] and running[i]
        count += broke
        terminated[i, 0] = over[i] or broke
        truncated[i, 0] = not running[i]
        done[i, 0] = terminated[i, 0] or truncated[i, 0]
    return count


def step_limit(dm_env) -> float:
    """The dm_control Environment's step limit (its truncation rule: step_count >= limit)."""
    return dm_env._step_limit


class BatchedEnv(EnvBase):
    """N simulations of one task as a TorchRL env of batch size [N].

    Args:
        engine: a ``PogoEngine`` or ``LegEngine`` (it owns the simulations); its
            ``reference_env`` (a dm_control Environment of the same task) gives the specs.
        seed: env i is seeded ``seed + i``: its RNG (``rngs[i]``) draws what its episodes
            draw (leg_goal's targets, the course's training starts, the pogo's randomized
            models).

    ``episode_levels``: {axis: (N,) levels} of the current episodes' perturbations
    (task.randomize's axes, config/perturb.py; 0 = nominal), set by every reset before the
    transforms' own reset runs; empty for an engine that perturbs nothing.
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
        # the engine draws with them (leg_goal's targets, the course's training starts, the
        # pogo's randomized models)
        if hasattr(engine, "rngs"):
            engine.rngs = self.rngs
        self.episode_levels = self._engine_levels()
        if seed is not None:
            self.set_seed(seed)

    @property
    def num_envs(self) -> int:
        return self.engine.num_envs

    def _engine_levels(self) -> dict[str, np.ndarray]:
        return dict(getattr(self.engine, "episode_levels", {}))

    def pin_levels(self, levels: dict[str, float] | None) -> None:
        """Every later episode of every simulation runs the perturbation ``levels`` ({axis:
        level}, config/perturb.py) instead of its draws (an evaluation of one perturbed
        model); None goes back to the engine's own rule."""
        if not hasattr(self.engine, "pin_levels"):
            raise TypeError(f"the {self.engine.system} engine has no perturbation levels to pin")
        self.engine.pin_levels(levels)

    def training_figures(self) -> dict[str, float]:
        """The engine's own figures for the training recording (the leg's curriculum levels);
        none for an engine without any."""
        figures = getattr(self.engine, "training_figures", None)
        return figures() if figures is not None else {}

    def set_level_distribution(self, distribution: dict[str, tuple[float, float]]) -> None:
        """Later draws of each axis in ``distribution`` ({axis: (mean, std)}) come from that
        Gaussian truncated to its task.randomize range (randomization.py; learned co-design)."""
        if not hasattr(self.engine, "randomization"):
            raise TypeError(f"the {self.engine.system} engine draws no perturbation levels")
        self.engine.randomization.set_distribution(distribution)

    def use_designs(self, designs) -> None:
        """Simulation i's later episodes run ``designs[i]`` (the pogo engine's
        ``use_designs``: one PogoConfig each); None goes back to the engine's own rule."""
        if not hasattr(self.engine, "use_designs"):
            raise TypeError(f"the {self.engine.system} engine takes no per-simulation designs")
        self.engine.use_designs(designs)

    def runtime_state(self) -> dict:
        """Everything the simulations carry between steps (MuJoCo's integration state, the
        kernels' arrays, step counters, RNGs): ``set_runtime_state`` continues from it exactly
        (a resumed training run, learn/resume.py)."""
        return {"flags": {k: v.copy() for k, v in self._flags.items()},
                "rngs": [rng.get_state() for rng in self.rngs],
                "engine": self.engine.runtime_state()}

    def set_runtime_state(self, state: dict) -> None:
        for key, value in state["flags"].items():
            self._flags[key][:] = value
        for rng, rng_state in zip(self.rngs, state["rngs"], strict=True):
            rng.set_state(rng_state)
        self.engine.set_runtime_state(state["engine"])
        self.episode_levels = self._engine_levels()

    def _set_seed(self, seed: int | None):
        self.rngs = [np.random.RandomState(None if seed is None else seed + i)
                     for i in range(self.num_envs)]
        if hasattr(self.engine, "rngs"):
            self.engine.rngs = self.rngs
            if seed is not None and getattr(self.engine, "reset_on_seed", True):
                # DMControlWrapper.set_seed resets its env, which draws a leg_goal target: so
                # does the engine, and both go on drawing the same targets
                self.engine.reset(None)
                self.episode_levels = self._engine_levels()

    def _observation_td(self, obs: dict) -> dict:
        return {k: torch.from_numpy(np.ascontiguousarray(obs[k])) for k in self._obs_keys}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).numpy().astype(bool)
            if mask.all():
                mask = None
        self.engine.reset(mask)
        # before the transforms' _reset, which read them (action delay, observation noise)
        self.episode_levels = self._engine_levels()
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
        if action.device.type != "cpu":
            action = action.cpu()
        engine, n = self.engine, self.num_envs
        engine.step(action.numpy().astype(np.float64, copy=False).reshape(n, -1))
        # dm_control's order: the observation, then the termination (which may change state:
        # leg_obstacles starts the next hop there); at the step limit the task's termination is
        # not consulted (discount 1)
        obs = engine.observation_array(self._obs_keys)
        flags = self._flags  # plain numpy: EnvBase's __setattr__ costs microseconds
        running = np.empty(n, dtype=np.bool_)
        _count_steps(flags["step_count"], self._step_limit, running)
        over = engine.termination(running)
        # fresh arrays every step: callers keep the tensors
        done, terminated, truncated = (np.empty((n, 1), dtype=np.bool_) for _ in range(3))
        if _done_flags(running, over, engine.diverged, done, terminated, truncated):
            warn_diverged(engine.system, np.flatnonzero(engine.diverged & running).tolist())
        flags["terminated"], flags["truncated"] = terminated[:, 0].copy(), truncated[:, 0].copy()
        out = dict(zip(self._obs_keys,
                       torch.from_numpy(obs).split_with_sizes(self._obs_sizes, 1)))
        out["reward"] = torch.zeros(n, 1, dtype=self._reward_dtype)
        out["done"], out["terminated"], out["truncated"] = (
            torch.from_numpy(done), torch.from_numpy(terminated), torch.from_numpy(truncated))
        return _new_td(out, self.batch_size)

    def step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """EnvBase.step, without the passes a plain step does not need (about 9 us of the pogo's
        70 us at N=1): with no partial-step mask ("_step"), no preset "next" entry and no type
        checks, ``_step``'s output (complete: every key in its spec's shape) becomes "next"
        directly. Anything else goes through EnvBase.step."""
        if (self.run_type_checks or tensordict.batch_size != self.batch_size
                or "_step" in tensordict.keys() or "next" in tensordict.keys()):
            return super().step(tensordict)
        tensordict._set_str("next", self._step(tensordict), validated=True, inplace=False)
        return tensordict

    def _step_proc_data(self, next_tensordict_out):
        """EnvBase's post-step pass reshapes the reward and adds missing done keys: ``_step``
        emits every key in its spec's shape already, so there is nothing to complete."""
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out
