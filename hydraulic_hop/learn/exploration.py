"""Temporally correlated exploration: bang-bang segments held for several control steps.

The pogo jumps by pumping its spring (11 Hz, 9 control steps a period). Uniform random actions
drawn afresh every 10 ms average out before the actuator moves far, so TD3's random warm-up
never fills the buffer with real jumps: of 100 uniform i.i.d. episodes the best pogo_single apex
was 10.7 mm (median 1.2 mm), while 200 episodes of +-1 held for 1-9 steps reached 29.6 mm (the
optimum first found was 34.7 mm). ``EzGreedyNoise`` (the default recipe) takes held bang-bang
segments now and then and the noisy actor otherwise.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class EzGreedyNoise(TensorDictModuleBase):
    """Temporally extended epsilon-greedy (Dabney, Ostrovski and Barreto 2021, "ez-greedy"),
    with bang-bang segments: at each step an env not inside a random segment starts one with
    probability ``epsilon``: a random corner of the action box (every entry at -1 or +1, the
    shape of the pogo's optimal commands) held for 1..``hold_max`` steps; otherwise it takes the
    actor's action plus Gaussian noise of std ``sigma``. The warm-up (``random_frames``) is
    segments only.

    Why: the pogo's learned single jump (19 mm) improves to 29 mm when its first two actions are
    forced to -1 (a counter-movement) and the policy does the rest; Gaussian noise of 0.1 around
    the policy's +1 never tries that, and the warm-up's random segments are followed by random
    actions, not by the policy.
    """

    def __init__(self, low: torch.Tensor, high: torch.Tensor, sigma: float, hold_max: int,
                 epsilon: float, random_frames: int, seed: int):
        super().__init__()
        self.in_keys = self.out_keys = ["action"]
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))
        self.sigma, self.hold_max, self.random_frames = sigma, hold_max, random_frames
        self.epsilon = epsilon
        self.generator = torch.Generator().manual_seed(seed)
        self.frames = 0  # collected so far: the warm-up's end
        self._value: torch.Tensor | None = None  # the running segment's corner, per env
        self._left: torch.Tensor | None = None  # steps it is still held for (0: no segment)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        g, shape = self.generator, action.shape
        if self._value is None or self._value.shape != shape:
            self._value = torch.zeros(shape)
            self._left = torch.zeros(shape[:-1], dtype=torch.long)
        start_p = 1.0 if self.frames < self.random_frames else self.epsilon
        start = (self._left <= 0) & (torch.rand(shape[:-1], generator=g) < start_p)
        corner = torch.where(torch.rand(shape, generator=g) < 0.5, self.low, self.high)
        hold = torch.randint(1, self.hold_max + 1, shape[:-1], generator=g)
        self._value = torch.where(start.unsqueeze(-1), corner, self._value)
        self._left = torch.where(start, hold, self._left)
        noisy = action + torch.randn(shape, generator=g).to(action) * self.sigma
        inside = (self._left > 0).unsqueeze(-1)
        out = torch.where(inside, self._value.to(action), noisy)
        self._left = (self._left - 1).clamp_min(0)
        self.frames += shape[:-1].numel()
        tensordict.set("action", self._clip(out))
        return tensordict

    def _clip(self, action: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(action, self.high), self.low)

    def noise_state(self) -> dict:
        """What continuing the same noise stream needs (resume)."""
        return {"generator": self.generator.get_state(), "frames": self.frames,
                "value": self._value, "left": self._left}

    def set_noise_state(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
        self.frames, self._value, self._left = state["frames"], state["value"], state["left"]
