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


LEG_REWARD_TERMS = ("reward_height", "reward_distance", "reward_flow")


class LegJumpReward(Transform):
    """Paper A's reward R = R1 + R2 + R3, each term also written to the tensordict on its own.

    R1 = k1 (z_t - z_{t-1}) (``height_term="delta"``) or R1* = k1* z_t (``"absolute"``, the
    obstacle course); R2 = k2 (x_t - x_{t-1}) when ``use_distance``; R3 = k3 (q1 + q2) with q the
    two cylinders' supply flows in L/s, averaged over the decision period. z and x are the foot's
    height above the ground and distance from its start.
    """

    def __init__(self, k1: float, k2: float, k3: float, k1_star: float, height_term: str,
                 use_distance: bool):
        super().__init__(in_keys=["foot_position", "supply_flow"], out_keys=["reward"])
        self.k1, self.k2, self.k3, self.k1_star = k1, k2, k3, k1_star
        self.height_term, self.use_distance = height_term, use_distance

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        before, after = tensordict["foot_position"], next_tensordict["foot_position"]
        if self.height_term == "delta":
            r_height = self.k1 * (after[..., 1:] - before[..., 1:])
        else:
            r_height = self.k1_star * after[..., 1:]
        r_distance = self.k2 * (after[..., :1] - before[..., :1])
        if not self.use_distance:
            r_distance = torch.zeros_like(r_distance)
        r_flow = self.k3 * next_tensordict["supply_flow"].sum(-1, keepdim=True)
        reward = next_tensordict["reward"]
        for key, term in zip(LEG_REWARD_TERMS, (r_height, r_distance, r_flow)):
            next_tensordict.set(key, term.to(reward.dtype))
        next_tensordict.set("reward", (r_height + r_distance + r_flow).to(reward.dtype))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        zeros = torch.zeros(*tensordict_reset.batch_size, 1)
        for key in LEG_REWARD_TERMS:
            tensordict_reset.set(key, zeros.clone())
        return tensordict_reset

    def transform_observation_spec(self, observation_spec):
        from torchrl.data import Unbounded

        for key in LEG_REWARD_TERMS:
            observation_spec[key] = Unbounded(shape=(*observation_spec.shape, 1),
                                              dtype=torch.float32,
                                              device=observation_spec.device)
        return observation_spec
