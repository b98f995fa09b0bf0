"""``make_env``: a task name -> the dm_control task wrapped as a TorchRL env with its transforms.

Transform stack for the pogo tasks (DESIGN 5), in order:
  DoubleToFloat            dm_control's float64 signals -> float32
  <reward transform>       paper B's height or efficiency reward (task.reward.kind)
  CatTensors               height, height velocity, actuator position, velocity -> "observation"
  ObservationNorm          observation / task.observation_scale, so the networks see O(1) inputs
  StepCounter, RewardSum   episode length and return, for logging
The physical signals (height, power, cumulative_power, apex, ...) stay in the tensordict.
"""

from __future__ import annotations

from typing import Any

import torch
from torchrl.envs import (CatTensors, DMControlWrapper, DoubleToFloat, EnvBase, ObservationNorm,
                          RewardSum, SerialEnv, StepCounter, TransformedEnv)

from hydraulic_hop.config import TaskConfig, load_task_config
from hydraulic_hop.pogo import make_pogo_environment
from hydraulic_hop.rewards import pogo_reward_transform

POGO_OBSERVATION_KEYS = ["height", "height_velocity", "actuator_position", "actuator_velocity"]


def _base_env(cfg: TaskConfig, seed: int | None) -> EnvBase:
    return DMControlWrapper(make_pogo_environment(cfg.pogo, cfg.jumps, seed=seed))


def make_env_from_config(cfg: TaskConfig, *, num_envs: int = 1, seed: int | None = None
                         ) -> TransformedEnv:
    """Build the env for an already validated ``TaskConfig`` (what Hydra runs use)."""
    if not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} must be a positive integer")
    if num_envs == 1:
        base = _base_env(cfg, seed)
    else:
        base = SerialEnv(num_envs, [lambda i=i: _base_env(cfg, None if seed is None else seed + i)
                                    for i in range(num_envs)])
    env = TransformedEnv(base)
    env.append_transform(DoubleToFloat())
    env.append_transform(pogo_reward_transform(cfg.reward))
    env.append_transform(CatTensors(POGO_OBSERVATION_KEYS, "observation", del_keys=False,
                                     sort=False))
    scale = torch.tensor(cfg.observation_scale, dtype=torch.float32)
    env.append_transform(ObservationNorm(loc=torch.zeros_like(scale), scale=scale,
                                         in_keys=["observation"], standard_normal=True))
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    if seed is not None:
        env.set_seed(seed)
    env.task_config = cfg
    return env


def make_env(task: str, *, num_envs: int = 1, seed: int | None = None,
             **overrides: Any) -> TransformedEnv:
    """The TorchRL env of ``task`` (a name from conf/task/) with its full transform stack.

    ``overrides`` are nested config values, e.g. ``make_env("pogo_single",
    reward={"kind": "efficiency"}, pogo={"damping_ratio": 0.0})``; unknown names or values out of
    range raise ``ConfigError`` naming them.
    """
    return make_env_from_config(load_task_config(task, overrides), num_envs=num_envs, seed=seed)
