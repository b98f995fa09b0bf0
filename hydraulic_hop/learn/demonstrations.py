"""Guided replay (algo.demonstrations, config/guide.py): the optimizer's command played once on
the task, its episode kept in a replay buffer of its own, and every update's batch drawn partly
from it (RLPD's symmetric sampling, Ball et al. 2023): the critic sees the optimum's
transitions from the first update to the last, however rarely the exploring policy finds them.
The run's own replay stores only what the run collects."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.postprocs import MultiStep

from hydraulic_hop.config import AlgoConfig, TaskConfig
from hydraulic_hop.tools.open_loop import replay


def demonstration_episode(task: TaskConfig, algo: AlgoConfig, seed: int) -> TensorDictBase:
    """The command's episode on the task's model (the dm task, as evaluations run it), as the
    run's replay would store it: with n-step targets, through the same MultiStep."""
    episode = replay(task, algo.demonstrations.command, seed=seed)
    if algo.loss.n_steps > 1:
        episode = MultiStep(algo.loss.gamma, algo.loss.n_steps)(episode.unsqueeze(0))[0]
    return episode


class DemonstrationMix:
    """The run's replay as training uses it: ``extend`` stores collected transitions in it,
    ``sample`` draws an update's batch, ``batch_split`` of it from the demonstrations and the
    rest from the replay, in one tensordict (demonstrations first)."""

    def __init__(self, replay: TensorDictReplayBuffer, episode: TensorDictBase,
                 algo: AlgoConfig, keys: tuple, device: str):
        self.replay = replay
        demos, own = algo.demonstrations.batch_split(algo.optim.batch_size)
        self.own = own
        self.demonstrations = TensorDictReplayBuffer(
            storage=LazyTensorStorage(episode.numel(), device=device), batch_size=demos)
        self.demonstrations.extend(episode.select(*keys).to(device))

    def extend(self, data: TensorDictBase) -> None:
        self.replay.extend(data)

    def sample(self) -> TensorDictBase:
        # the replay's own batch size, cut: a uniform draw either way, and no batch-size
        # conflict with the buffer the rest of the run samples
        return torch.cat([self.demonstrations.sample(), self.replay.sample()[:self.own]], 0)
