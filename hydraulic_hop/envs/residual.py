"""The residual action of a guided pogo (config/guide.py): the env plays the optimizer's command
and the policy's action corrects it, clip(command[t] + scale * action, -1, 1), t the row's step
count (action 0 after the command's end, as tools/open_loop.OpenLoopPolicy plays it). A
policy that outputs 0 replays the command exactly; the policy's own action, not the sum, is what
the replay buffer stores, so its critic learns corrections (t is in its observation, as
"elapsed_time")."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform


class ResidualCommand(Transform):
    def __init__(self, command: Sequence[float], scale: float):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        self.register_buffer("command", torch.tensor(list(command) + [0.0], dtype=torch.float64))
        self.scale = float(scale)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"]
        steps = tensordict["step_count"].reshape(action.shape[:-1])
        base = self.command[steps.clamp(max=self.command.numel() - 1)].unsqueeze(-1)
        total = (base + self.scale * action.to(torch.float64)).clamp(-1.0, 1.0)
        return tensordict.set("action", total.to(action.dtype))
