"""One rule for the actions every env takes (make_env, any engine, N = 1 or more, the Gymnasium
adapter): a non-finite action raises ``ValueError`` naming it and its env; a finite one outside
the action spec is clipped to the spec's bounds, as TorchRL's bounded specs project it. No NaN
reaches the physics, so none reaches the replay buffer through it."""

from __future__ import annotations

import torch
from torchrl.envs.transforms import Transform


class ActionGuard(Transform):
    """The outermost transform of every env: it sees the policy's action first."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        self.register_buffer("low", torch.as_tensor(low))
        self.register_buffer("high", torch.as_tensor(high))

    def _inv_apply_transform(self, action: torch.Tensor) -> torch.Tensor:
        if not bool(torch.isfinite(action).all()):
            raise ValueError(non_finite_message(action))
        return torch.maximum(torch.minimum(action, self.high.to(action)), self.low.to(action))


def non_finite_message(action: torch.Tensor) -> str:
    """'action [nan] of env 3 (of 8) is not finite': the first env whose action is not."""
    rows = action.reshape(-1, action.shape[-1]) if action.ndim else action.reshape(1, 1)
    env = int((~torch.isfinite(rows)).any(-1).nonzero()[0, 0])
    return (f"action {rows[env].tolist()} of env {env} (of {rows.shape[0]}) is not finite; it "
            "was not applied")
