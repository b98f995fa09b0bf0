"""Gymnasium adapter: the project's TorchRL env as a ``gymnasium.Env`` (for SB3 and others).

```python
from hydraulic_hop.envs.gym import HydraulicHopEnv
env = HydraulicHopEnv("pogo_single", reward={"kind": "efficiency"})   # make_env's overrides
obs, info = env.reset(seed=0)        # obs: the TorchRL env's "observation" (float32)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
info["height"], info["power"], info["cumulative_power"], info["apex"]    # physical signals

import gymnasium
env = gymnasium.make("hydraulic_hop.envs.gym:hydraulic_hop/PogoSingle-v0")  # imports and registers
```

It wraps ``make_env(task, num_envs=1, ...)`` and nothing else, so a Gymnasium user gets exactly
what TorchRL training sees: the normalised observation (``task.observation_scale`` or the leg's
scales), the reward after the project's reward transform, ``terminated`` / ``truncated`` from the
env (the pogo's first or second landing; the 500-step limit) and, in ``info``, every other signal
of the step's tensordict (pogo: height, velocities, actuator signals, power, cumulative power,
apex; leg: foot, hip, joint and cylinder states, pressures, flows, reward terms, apex, landing;
both: step_count and episode_reward). One-element signals become Python floats (ints, bools),
longer ones float32 arrays.

Actions are the policy's normalised ones, a float array of ``action_space.shape`` in [-1, 1]
(pogo: the actuator's commanded acceleration / its limit; leg: paper A's decoded foot segment).
A wrong shape raises ``ValueError``; so does a non-finite value, naming it, as every env of the
project does (envs/actions.py); a finite value outside [-1, 1] is clipped to it, as in TorchRL.

Seeding: ``reset(seed=s)`` seeds ``self.np_random`` (Gymnasium's convention) and the TorchRL env
(``env.set_seed(s)``: the dm_control task's random state); ``reset()`` without a seed keeps
the streams going. The pogo's start state is deterministic in any case.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from hydraulic_hop.envs.make import make_env

__all__ = ["HydraulicHopEnv", "ENV_IDS", "register_envs"]

# Keys of the step's tensordict that are not reported in ``info``: the observation and action
# themselves, the reward and the done flags (returned as such).
_NOT_INFO = frozenset({"observation", "action", "reward", "done", "terminated", "truncated"})

# Gymnasium ids -> task names (conf/task/).
ENV_IDS = {
    "hydraulic_hop/PogoSingle-v0": "pogo_single",
    "hydraulic_hop/PogoStutter-v0": "pogo_stutter",
    "hydraulic_hop/LegJump-v0": "leg_jump",
    "hydraulic_hop/LegDistance-v0": "leg_distance",
    "hydraulic_hop/LegObstacles-v0": "leg_obstacles",
}


def _info_value(value: torch.Tensor) -> Any:
    if value.numel() == 1:
        return value.reshape(()).item()
    return value.detach().cpu().numpy().astype(np.float32, copy=False).reshape(value.shape)


class HydraulicHopEnv(gymnasium.Env):
    """``task`` (a name from conf/task/) with nested config ``overrides``, as in ``make_env``.

    ``seed`` seeds the underlying TorchRL env at construction (as ``make_env(seed=...)``);
    ``reset(seed=...)`` reseeds it. ``self.torchrl_env`` is the wrapped env and
    ``self.task_config`` its validated ``TaskConfig``.
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str = "pogo_single", *, seed: int | None = None,
                 render_mode: str | None = None, **overrides: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: this env does not render; its "
                             "episodes are recorded with Rerun (hydraulic_hop.recording)")
        self.render_mode = None
        self.torchrl_env = make_env(task, num_envs=1, seed=seed, **overrides)
        self.task_config = self.torchrl_env.task_config
        self.task = task
        obs_spec = self.torchrl_env.observation_spec["observation"]
        if obs_spec.dtype != torch.float32:
            raise TypeError(f"{task}: observation dtype {obs_spec.dtype}, expected float32")
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=tuple(obs_spec.shape),
                                            dtype=np.float32)
        action_spec = self.torchrl_env.action_spec
        low, high = action_spec.space.low.numpy(), action_spec.space.high.numpy()
        if not (np.all(low == -1.0) and np.all(high == 1.0)):
            raise TypeError(f"{task}: action spec [{low}, {high}] is not the normalised [-1, 1]")
        self.action_space = spaces.Box(-1.0, 1.0, shape=tuple(action_spec.shape),
                                       dtype=np.float32)
        self._td = None  # the current state's tensordict; None: reset() needed

    # -- helpers ---------------------------------------------------------------------------
    def _observation(self, td) -> np.ndarray:
        return td["observation"].detach().cpu().numpy().astype(np.float32, copy=True)

    @staticmethod
    def _info(td) -> dict[str, Any]:
        return {key: _info_value(value) for key, value in td.items()
                if key not in _NOT_INFO and isinstance(value, torch.Tensor)}

    def _check_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float32)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action {action!r} is not a numeric array: {err}") from err
        if a.shape != self.action_space.shape:
            raise ValueError(f"action shape {a.shape} does not match the action space "
                             f"{self.action_space.shape} of {self.task}")
        return a  # non-finite: the env's ActionGuard raises; out of range: it clips

    # -- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options {sorted(options)} are not supported; pass config "
                             "overrides to the constructor")
        if seed is not None:
            self.torchrl_env.set_seed(int(seed))
        td = self.torchrl_env.reset()
        self._td = td
        return self._observation(td), self._info(td)

    def step(self, action):
        if self._td is None:
            raise RuntimeError("step() before reset(), or after the episode ended: call reset()")
        a = self._check_action(action)
        td = self._td
        td["action"] = torch.from_numpy(a)
        nxt = self.torchrl_env.step(td)["next"]
        terminated = bool(nxt["terminated"].any())
        truncated = bool(nxt["truncated"].any())
        self._td = None if (terminated or truncated) else nxt
        return (self._observation(nxt), float(nxt["reward"].reshape(())), terminated, truncated,
                self._info(nxt))

    def close(self) -> None:
        if not self.torchrl_env.is_closed:
            self.torchrl_env.close()
        super().close()


def register_envs() -> None:
    """Register ``ENV_IDS`` with Gymnasium (done on import; repeated calls do nothing)."""
    for env_id, task in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="hydraulic_hop.envs.gym:HydraulicHopEnv",
                               kwargs={"task": task})


register_envs()
