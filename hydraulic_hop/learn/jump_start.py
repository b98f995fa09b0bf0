"""Jump-start collection (algo.jump_start, config/guide.py): the optimizer's command plays the
first ``steps`` of every training episode, the exploring policy the rest. The last module of
the collection policy, it overwrites the action of the rows whose step count is below
``steps``; the buffer stores what the env played, so TD3 learns from the command's steps as
from its own. Evaluations run the deployed actor alone."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class JumpStart(TensorDictModuleBase):
    def __init__(self, command: Sequence[float]):
        super().__init__()
        self.in_keys, self.out_keys = ["action", "step_count"], ["action"]
        self.command = torch.tensor(list(command), dtype=torch.float32)
        self.steps = len(self.command)  # the trainer lowers it as the run goes on

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.steps <= 0:
            return tensordict
        action = tensordict["action"]
        t = tensordict["step_count"].reshape(action.shape[:-1])
        guided = t < self.steps
        played = self.command.to(action.dtype)[t.clamp(max=self.command.numel() - 1)]
        return tensordict.set("action", torch.where(guided.unsqueeze(-1),
                                                    played.unsqueeze(-1), action))
