"""Reward transforms: the task's physics report signals, these turn them into paper B's rewards.

Each transform reads the signals of the step it rewards from the ``next`` tensordict and writes
``reward``; they are chosen by ``task.reward.kind`` in config.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

from hydraulic_hop.config import RewardConfig


class NormalizedReward(Transform):
    """Base class: reward = clip((signal - low) / (high - low), clip_low, clip_high)."""

    def __init__(self, low: float, high: float, clip_low: float, clip_high: float,
                 in_keys: list[str]):
        super().__init__(in_keys=in_keys, out_keys=["reward"])
        self.low, self.high = low, high
        self.clip_low, self.clip_high = clip_low, clip_high

    def signal(self, next_tensordict: TensorDictBase) -> torch.Tensor:
        raise NotImplementedError

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        value = (self.signal(next_tensordict) - self.low) / (self.high - self.low)
        reward = value.clamp(self.clip_low, self.clip_high)
        next_tensordict.set("reward", reward.to(next_tensordict["reward"].dtype))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset


class PogoHeightReward(NormalizedReward):
    """Paper B's height reward (x - x_min) / (x_max - x_min), x the foot height."""

    def __init__(self, height_min: float, height_max: float, clip_low: float = 0.0,
                 clip_high: float = 1.0):
        super().__init__(height_min, height_max, clip_low, clip_high, in_keys=["height"])

    def signal(self, next_tensordict: TensorDictBase) -> torch.Tensor:
        return next_tensordict["height"]


class PogoEfficiencyReward(NormalizedReward):
    """Paper B's efficiency reward e_t / e_max with e_t = x_t / sum_{0..t} p.

    Before the actuator has used any power the ratio is undefined; it is taken as 0 there.
    """

    def __init__(self, efficiency_min: float, efficiency_max: float, clip_low: float = 0.0,
                 clip_high: float = 1.0, min_power: float = 1e-9):
        super().__init__(efficiency_min, efficiency_max, clip_low, clip_high,
                         in_keys=["height", "cumulative_power"])
        self.min_power = min_power

    def signal(self, next_tensordict: TensorDictBase) -> torch.Tensor:
        height = next_tensordict["height"]
        used = next_tensordict["cumulative_power"]
        spent = used > self.min_power
        return torch.where(spent, height / used.clamp_min(self.min_power), torch.zeros_like(height))


def pogo_reward_transform(cfg: RewardConfig) -> NormalizedReward:
    if cfg.kind == "height":
        return PogoHeightReward(cfg.height_min, cfg.height_max, cfg.clip_low, cfg.clip_high)
    return PogoEfficiencyReward(cfg.efficiency_min, cfg.efficiency_max, cfg.clip_low,
                                cfg.clip_high)
