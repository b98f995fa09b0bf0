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

    def _reset(self, tensordict: TensorDictBase,
               tensordict_reset: TensorDictBase) -> TensorDictBase:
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


LEG_REWARD_TERMS = ("reward_height", "reward_distance", "reward_flow", "reward_goal")


class LegJumpReward(Transform):
    """Paper A's reward R = R1 + R2 + R3 (+ the goal term below), each term also written to the
    tensordict on its own.

    R1 = k1 (z_t - z_{t-1}) (``height_term="delta"``) or R1* = k1* z_t (``"absolute"``, the
    obstacle course); R2 = k2 (x_t - x_{t-1}) when ``use_distance``; R3 = k3 (q1 + q2) with q the
    two cylinders' supply flows in L/s, averaged over the decision period. z and x are the foot's
    height above the ground and distance from its start.

    As printed, R1 and R2 sum over an episode to k1 (z_end - z_0) + k2 (x_end - x_0): 0 in height
    for any jump that lands, while paper A's overshoot reset ends an episode in mid-air with
    k1 (h + 0.05) banked, so the overshoot beats every landed jump and TD3 learns to trigger it.
    Two switches turn them into a goal-directed reward (both off reproduces paper A):
      ``close_shaping``  at the episode's end R1 and R2 also pay -(k1 z_end + k2 x_end), which
                         makes them potential-based shaping (Ng et al. 1999): they still reward
                         rising and advancing step by step, but their episode sum is a constant;
      ``goal_weight``    at the episode's end ``reward_goal`` = goal_weight (|apex - h|
                         [+ |x_end - d| with the distance term]), the miss in metres that
                         defines success;
                         h and d are the episode's own, read from the observed ``context``
                         (drawn per episode on leg_goal);
                         with ``overshoot_reset`` (the task's reset rule is on), an episode it
                         ended (apex > h + margin or x_end > d + margin) also pays
                         ``overshoot_penalty``: its miss is only a lower bound of the jump's,
                         which had not landed yet;
      ``fall_penalty``   an episode that ended in a fall (the kernel's ``fell`` signal, its
                         end rule: the hip below task.leg.fall_hip_height) also pays this. On
                         leg_jump, whose goal term is the apex miss alone, a throw that flings
                         the foot up as the leg falls is otherwise a cheap way to end an
                         episode near the target (docs/models.md, "Leg rewards and resets").
      ``collision_penalty``  an episode that ended in a collision with an obstacle also pays
                         this. On the course paper A's R2 has paid for every metre before the
                         box, so running into the last one costs only the distance not yet
                         covered (docs/models.md, "Leg rewards and resets").
      ``landing_weight``  at the episode's end also landing_weight |x_end|, the metres the foot
                         ends from its start: on leg_jump, whose goal term is the apex alone,
                         the price of jumping forward instead of in place.
    """

    def __init__(self, k1: float, k2: float, k3: float, k1_star: float, height_term: str,
                 use_distance: bool, target_size: int = 0, close_shaping: bool = False,
                 goal_weight: float = 0.0,
                 overshoot_penalty: float = 0.0, overshoot_margin: float = 0.05,
                 overshoot_reset: bool = True, fall_penalty: float = 0.0,
                 collision_penalty: float = 0.0, landing_weight: float = 0.0):
        super().__init__(in_keys=["foot_position", "supply_flow"], out_keys=["reward"])
        self.fall_penalty, self.collision_penalty = fall_penalty, collision_penalty
        self.landing_weight = landing_weight
        self.k1, self.k2, self.k3, self.k1_star = k1, k2, k3, k1_star
        self.height_term, self.use_distance = height_term, use_distance
        self.close_shaping, self.goal_weight = close_shaping, goal_weight
        # Without the reset no episode ends in mid-air: there is nothing to penalise.
        self.overshoot_penalty = overshoot_penalty if overshoot_reset else 0.0
        self.overshoot_margin = overshoot_margin
        needed = 2 if use_distance else 1
        if (close_shaping or goal_weight) and height_term != "delta":
            raise ValueError("close_shaping and goal_weight apply to R1 = k1 dz (height_term="
                             f"'delta'), not to height_term={height_term!r}")
        if (goal_weight or overshoot_penalty) and target_size < needed:
            raise ValueError(f"goal_weight={goal_weight} and overshoot_penalty="
                             f"{overshoot_penalty} need a target of {needed} values in the "
                             f"observed context, the task has {target_size}")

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
        r_goal = torch.zeros_like(r_flow)
        if (self.close_shaping or self.goal_weight or self.overshoot_penalty or self.fall_penalty
                or self.collision_penalty or self.landing_weight):
            ended = next_tensordict["done"].to(r_flow.dtype)
            if self.close_shaping:
                r_height = r_height - ended * self.k1 * after[..., 1:]
                if self.use_distance:
                    r_distance = r_distance - ended * self.k2 * after[..., :1]
            target = next_tensordict["context"]  # this episode's (h[, d])
            if self.goal_weight:
                miss = (next_tensordict["apex"] - target[..., :1]).abs()
                if self.use_distance:
                    miss = miss + (after[..., :1] - target[..., 1:2]).abs()
                r_goal = ended * self.goal_weight * miss
            if self.overshoot_penalty:
                over = next_tensordict["apex"] > target[..., :1] + self.overshoot_margin
                if self.use_distance:
                    over = over | (after[..., :1] > target[..., 1:2] + self.overshoot_margin)
                r_goal = r_goal + ended * over.to(r_goal.dtype) * self.overshoot_penalty
            if self.fall_penalty:
                fell = next_tensordict["fell"].to(r_goal.dtype)
                r_goal = r_goal + ended * fell * self.fall_penalty
            if self.collision_penalty:
                collided = next_tensordict["collided"].to(r_goal.dtype)
                r_goal = r_goal + ended * collided * self.collision_penalty
            if self.landing_weight:
                r_goal = r_goal + ended * self.landing_weight * after[..., :1].abs()
        reward = next_tensordict["reward"]
        for key, term in zip(LEG_REWARD_TERMS, (r_height, r_distance, r_flow, r_goal)):
            next_tensordict.set(key, term.to(reward.dtype))
        next_tensordict.set("reward", (r_height + r_distance + r_flow + r_goal).to(reward.dtype))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase,
               tensordict_reset: TensorDictBase) -> TensorDictBase:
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
