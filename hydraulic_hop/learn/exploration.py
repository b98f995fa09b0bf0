"""Temporally correlated exploration: random actions and noise held for several control steps.

The pogo jumps by pumping its spring (11 Hz, 9 control steps a period). Uniform random actions
drawn afresh every 10 ms average out before the actuator moves far, so TD3's random warm-up
never fills the buffer with real jumps: of 100 uniform i.i.d. episodes the best pogo_single apex
was 10.7 mm (median 1.2 mm), while 200 episodes of +-1 held for 1-9 steps reached 29.6 mm (the
optimum first found was 34.7 mm). ``HeldNoise`` draws each env's random action (warm-up) or
Gaussian noise (learning) and holds it for a random 1..``hold_max`` steps (``hold_max=1`` is
i.i.d. sampling); ``EzGreedyNoise`` (the default recipe) takes held bang-bang segments now and
then and the noisy actor otherwise.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class _HeldDraws(TensorDictModuleBase):
    """What both modules share: the action bounds, one torch generator, a frame count (the
    warm-up's end) and, per env, the held draw and the steps it is still held for."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor, sigma: float, hold_max: int,
                 random_frames: int, seed: int):
        super().__init__()
        self.in_keys = self.out_keys = ["action"]
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))
        self.sigma, self.hold_max, self.random_frames = sigma, hold_max, random_frames
        self.generator = torch.Generator().manual_seed(seed)
        self.frames = 0
        self._value: torch.Tensor | None = None  # the held draw per env
        self._left: torch.Tensor | None = None  # steps it is still held for

    def _clip(self, action: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(action, self.high), self.low)

    def noise_state(self) -> dict:
        """What continuing the same noise stream needs (resume)."""
        return {"generator": self.generator.get_state(), "frames": self.frames,
                "value": self._value, "left": self._left}

    def set_noise_state(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
        self.frames, self._value, self._left = state["frames"], state["value"], state["left"]


class HeldNoise(_HeldDraws):
    """Exploration module after the actor: ``action = clip(actor's action + noise)``.

    For the first ``random_frames`` frames the action is replaced by a uniform random one in
    [low, high]; after that Gaussian noise of std ``sigma`` is added. Each draw is held for a
    random number of steps, uniform in 1..``hold_max``, per env (the leading batch dims).
    """

    def __init__(self, low: torch.Tensor, high: torch.Tensor, sigma: float, hold_max: int,
                 random_frames: int, seed: int):
        super().__init__(low, high, sigma, hold_max, random_frames, seed)
        self._random_phase = True

    def _redraw(self, shape: torch.Size, random_phase: bool) -> None:
        g = self.generator
        fresh = (torch.rand(shape, generator=g) * (self.high - self.low) + self.low
                 if random_phase else torch.randn(shape, generator=g) * self.sigma)
        hold = torch.randint(1, self.hold_max + 1, shape[:-1], generator=g)
        if self._value is None or self._value.shape != shape:
            self._value, self._left = fresh, hold
            return
        expired = self._left <= 0
        self._value = torch.where(expired.unsqueeze(-1), fresh, self._value)
        self._left = torch.where(expired, hold, self._left)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        random_phase = self.frames < self.random_frames
        if self._value is not None and self._random_phase != random_phase:
            self._left = torch.zeros_like(self._left)  # the warm-up's draws end with it
        self._random_phase = random_phase
        self._redraw(action.shape, random_phase)
        self._left = self._left - 1
        self.frames += action.shape[:-1].numel()
        value = self._value.to(action)
        out = value if random_phase else action + value
        tensordict.set("action", self._clip(out))
        return tensordict

    def noise_state(self) -> dict:
        return {**super().noise_state(), "random_phase": self._random_phase}

    def set_noise_state(self, state: dict) -> None:
        super().set_noise_state(state)
        self._random_phase = state["random_phase"]


class EzGreedyNoise(_HeldDraws):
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
                 epsilon: float, random_frames: int, seed: int, prefix_probability: float = 0.0,
                 prefix_max_steps: int = 1):
        super().__init__(low, high, sigma, hold_max, random_frames, seed)
        self.epsilon = epsilon  # _left 0: no segment running
        # Random prefixes ("exploring starts" from states the fixed start really reaches): an
        # episode begins, with this probability, with 1..prefix_max_steps steps of back-to-back
        # segments, as in the warm-up, before the actor takes over. Episode starts are read
        # from the env's step_count.
        self.prefix_probability, self.prefix_max_steps = prefix_probability, prefix_max_steps
        self._prefix: torch.Tensor | None = None  # prefix steps still to play, per env

    def _prefix_running(self, tensordict: TensorDictBase, batch: torch.Size) -> torch.Tensor:
        g = self.generator
        if self._prefix is None or self._prefix.shape != batch:
            self._prefix = torch.zeros(batch, dtype=torch.long)
        step_count = tensordict.get("step_count", None)
        if step_count is None:
            raise KeyError("random prefixes read episode starts from 'step_count', which this "
                           "tensordict lacks (make_env's StepCounter writes it)")
        fresh = step_count.reshape(batch) == 0
        begin = fresh & (torch.rand(batch, generator=g) < self.prefix_probability)
        steps = torch.randint(1, self.prefix_max_steps + 1, batch, generator=g)
        self._prefix = torch.where(begin, steps, torch.where(fresh, 0, self._prefix))
        running = self._prefix > 0
        self._prefix = (self._prefix - 1).clamp_min(0)
        return running

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        g, shape = self.generator, action.shape
        if self._value is None or self._value.shape != shape:
            self._value = torch.zeros(shape)
            self._left = torch.zeros(shape[:-1], dtype=torch.long)
        start_p = 1.0 if self.frames < self.random_frames else self.epsilon
        if self.prefix_probability > 0 and start_p < 1.0:  # no draws otherwise: same stream
            start_p = torch.where(self._prefix_running(tensordict, shape[:-1]), 1.0, start_p)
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

    def noise_state(self) -> dict:
        return {**super().noise_state(), "prefix": self._prefix}

    def set_noise_state(self, state: dict) -> None:
        super().set_noise_state(state)
        self._prefix = state.get("prefix")
