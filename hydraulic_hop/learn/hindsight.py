"""Hindsight goals (Andrychowicz et al. 2017, HER's "final" strategy) for leg_goal.

On leg_goal the target (h, d) changes only the reward, never the physics: without paper A's
overshoot reset (``task.leg.overshoot_reset=false``, leg_goal's default) no end rule reads it.
So every episode that lands is also a perfect episode for the target it reached: the same
transitions, with the observed context set to its (apex, landing x) and no goal term (a landed
episode's ``reward_goal`` is its miss alone, which is 0 at the target it reached).
``HindsightGoals`` keeps each simulation's episode in progress across collected batches and
returns those relabelled copies when the episode ends, for the replay buffer beside the real
ones. Copies are made only for landings whose outcome lies in the range training draws its
targets from (``task.training_range``): the goals the policy is asked for.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from hydraulic_hop.config import TaskConfig

# What the collector's batch must carry (train.py's replay keys and the signals relabelling
# reads); the copies carry the replay keys.
_SIGNALS = (("next", "apex"), ("next", "foot_position"), ("next", "reward_goal"),
            ("next", "fell"), ("next", "collided"))


def context_columns(observation_keys: list[str], sizes: dict[str, int]) -> slice:
    """Where ``context`` sits in the observation that concatenates ``observation_keys``."""
    start = sum(sizes[k] for k in observation_keys[:observation_keys.index("context")])
    return slice(start, start + sizes["context"])


class HindsightGoals:
    """Relabelled copies of the landed episodes in a stream of collected (N, T) batches.

    Args:
        task: the goal-conditioned task (``task.samples_targets``, no overshoot reset, the
            context observed: what TrainConfig checks for ``algo.hindsight_goals``).
        num_envs: N, the simulations the collector steps.
        columns: the context's columns in the observation (``context_columns``).
        scale: what the observation divides the context by (task.leg.position_scale).
        replay_keys: the keys the copies keep (train.py's REPLAY_KEYS).
    """

    def __init__(self, task: TaskConfig, num_envs: int, columns: slice, scale: float,
                 replay_keys: tuple):
        self.ranges = torch.tensor(task.training_range, dtype=torch.float32)  # (2, 2): h, d
        self.columns, self.scale = columns, scale
        self.keys = list(replay_keys) + [k for k in _SIGNALS if k not in replay_keys]
        self.replay_keys = list(replay_keys)
        self.pending: list[list[TensorDictBase]] = [[] for _ in range(num_envs)]
        self.relabelled = 0  # episodes copied so far

    def __call__(self, data: TensorDictBase) -> TensorDictBase | None:
        """The copies of the episodes that ended in ``data`` (N, T), flat, or None."""
        data = data.select(*self.keys)
        if data.ndim == 1:  # one simulation (the dm engine): (T,)
            data = data.unsqueeze(0)
        done = data["next", "done"].squeeze(-1)
        copies = []
        for i, steps in enumerate(self.pending):
            start = 0
            for t in torch.nonzero(done[i]).flatten().tolist():
                steps.append(data[i, start:t + 1])
                copy = self._relabel(torch.cat(steps))
                if copy is not None:
                    copies.append(copy)
                steps.clear()
                start = t + 1
            if start < done.shape[1]:
                steps.append(data[i, start:])
        return torch.cat(copies) if copies else None

    def _relabel(self, episode: TensorDictBase) -> TensorDictBase | None:
        last = episode[-1]
        nxt = last["next"]
        landed = (bool(nxt["terminated"]) and not bool(nxt["fell"].item())
                  and not bool(nxt["collided"].item()))
        if not landed:  # a fall or the time limit: no outcome to aim at
            return None
        reached = torch.stack([nxt["apex"].reshape(()), nxt["foot_position"][0]])
        if ((reached < self.ranges[:, 0]) | (reached > self.ranges[:, 1])).any():
            return None
        copy = episode.select(*self.replay_keys).clone()
        for key in ("observation", ("next", "observation")):
            copy[key][:, self.columns] = reached / self.scale
        # rewards.LegJumpReward's goal term for the target reached is 0; the other terms do not
        # read the target (the test replays every copy through the env with that target)
        copy["next", "reward"] = copy["next", "reward"] - episode["next", "reward_goal"]
        self.relabelled += 1
        return copy
