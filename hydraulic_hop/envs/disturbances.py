"""The world not being the model, between policy and env: a late actuator and a noisy sensor.

``ActionDelay`` (an inverse transform on the policy's normalised action): the env applies each
action ``delay`` control steps (the leg: decisions) after the policy chose it; until the
episode's first chosen action arrives it applies the actuator's neutral command: the pogo's zero
commanded acceleration, or the leg's hold of the foot where the episode starts
(``LegActionDelay``).

``ObservationNoise`` (a forward transform on "observation", the scaled vector TaskSignals
writes): Gaussian noise of std ``std`` on every entry, at reset and every step. The physical
signals, the reward and everything computed from them stay exact.

With ``observed_slots`` the delay also appends to "observation" the actions still on their way:
for each of the first ``observed_slots`` queued actions, the action and a 1 where the episode's
delay has yet to apply it (zeros where it has none).

Both keep one state per simulation, set on that simulation's own reset (the rows of a batched
env's "_reset" mask). Per-simulation levels: a ``BatchedEnv`` may carry ``episode_levels``
({axis: (N,) array}, set in its reset before these transforms' ``_reset`` runs); its "delay"
(whole steps) and "observation_noise" (std) are added to the configured value for the episode
each reset simulation starts, as config/perturb.py's absolute axes add their level (domain
randomization, ``task.randomize``).

The noise does not depend on the actions: simulation i's noise in its episode j is drawn from a
torch.Generator seeded from (the env's seed, i, j), so a seeded evaluation repeats it exactly
and two controllers evaluated with the same seed meet the same noise, however long their
episodes. TorchRL seeds only the base env, so make.py's env hands its seed to
``ObservationNoise.set_seed``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform


def _reset_rows(tensordict: TensorDictBase, count: int) -> torch.Tensor:
    """(count,) bool: the simulations this reset restarts (all of them without a "_reset")."""
    if "_reset" not in tensordict.keys():
        return torch.ones(count, dtype=torch.bool)
    return tensordict.get("_reset").reshape(count, -1).any(-1)


def _episode_levels(transform: Transform, axis: str, rows: torch.Tensor) -> np.ndarray | None:
    """The base env's per-simulation levels of ``axis`` for ``rows``; None where it has none."""
    levels = getattr(transform.parent.base_env, "episode_levels", {})
    if axis not in levels:
        return None
    return np.asarray(levels[axis]).reshape(-1)[rows.numpy()]


class ActionDelay(Transform):
    """Inverse transform on "action": the env receives the action the policy chose ``delay``
    steps ago, the neutral action (``neutral_action``) before the episode's first one.

    Args:
        delay: the configured delay (control steps), each episode's unless the base env's
            ``episode_levels`` add a level for that simulation.
        max_delay: the largest delay an episode may take (the length of the queue).
        observed_slots: how many queued actions the observation carries (0: none); at most
            ``max_delay``.
    """

    def __init__(self, delay: int, max_delay: int, observed_slots: int = 0):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        if not 0 <= delay <= max_delay:
            raise ValueError(f"delay={delay} must be in [0, max_delay={max_delay}]")
        if not 0 <= observed_slots <= max_delay:
            raise ValueError(f"observed_slots={observed_slots} must be in [0, max_delay="
                             f"{max_delay}]")
        self.delay, self.max_delay = int(delay), int(max_delay)
        self.observed_slots = int(observed_slots)
        self._pending: torch.Tensor | None = None  # (S, max_delay, A): chosen 1, 2, ... ago
        self._delays: torch.Tensor | None = None  # (S,): each simulation's episode delay

    def neutral_action(self, tensordict_reset: TensorDictBase) -> torch.Tensor:
        """(S, A): the pogo's neutral command, zero commanded acceleration."""
        spec = self.parent.action_spec
        return torch.zeros(spec.shape.numel() // spec.shape[-1], spec.shape[-1],
                           dtype=spec.dtype)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
               ) -> TensorDictBase:
        neutral = self.neutral_action(tensordict_reset)
        count = neutral.shape[0]
        rows = _reset_rows(tensordict, count)
        if self._pending is None:
            self._pending = neutral.new_zeros(count, self.max_delay, neutral.shape[-1])
            self._delays = torch.full((count,), self.delay, dtype=torch.int64)
        self._pending[rows] = neutral[rows].unsqueeze(1).expand(-1, self.max_delay, -1)
        levels = _episode_levels(self, "delay", rows)
        if levels is not None:
            delays = self.delay + np.rint(levels).astype(np.int64)
            if delays.min(initial=0) < 0 or delays.max(initial=0) > self.max_delay:
                raise ValueError(f"episode delays {delays.tolist()} must be whole steps in "
                                 f"[0, {self.max_delay}] (the longest delay this env was "
                                 "built for)")
            self._delays[rows] = torch.from_numpy(delays)
        else:
            self._delays[rows] = self.delay
        return self._observe_pending(tensordict_reset)

    def _observe_pending(self, tensordict: TensorDictBase) -> TensorDictBase:
        """``tensordict``'s observation with the pending slots appended (observed_slots > 0)."""
        if not self.observed_slots:
            return tensordict
        observation = tensordict.get("observation")
        slots = torch.arange(self.observed_slots)
        pending = (slots[None, :] < self._delays[:, None]).to(observation.dtype)  # (S, slots)
        actions = self._pending[:, :self.observed_slots].to(observation.dtype)
        features = torch.cat([actions * pending.unsqueeze(-1), pending.unsqueeze(-1)], -1)
        features = features.reshape(*observation.shape[:-1], -1)
        return tensordict.set("observation", torch.cat([observation, features], -1))

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
              ) -> TensorDictBase:
        return self._observe_pending(next_tensordict)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self.observed_slots:
            spec = observation_spec["observation"]
            action_size = self.parent.action_spec.shape[-1]
            size = spec.shape[-1] + self.observed_slots * (action_size + 1)
            observation_spec["observation"] = Unbounded(
                shape=(*spec.shape[:-1], size), dtype=spec.dtype, device=spec.device)
        return observation_spec

    def runtime_state(self) -> dict:
        """The queued actions and episode delays (a resumed run continues from them)."""
        return {"pending": None if self._pending is None else self._pending.clone(),
                "delays": None if self._delays is None else self._delays.clone()}

    def set_runtime_state(self, state: dict) -> None:
        self._pending, self._delays = state["pending"], state["delays"]

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        chosen = action.detach().reshape(-1, 1, action.shape[-1]).to(self._pending.dtype)
        queue = torch.cat([chosen, self._pending], 1)  # chosen 0, 1, ... max_delay steps ago
        applied = queue[torch.arange(queue.shape[0]), self._delays]
        self._pending = queue[:, :-1]
        return tensordict.set("action", applied.reshape(action.shape))


class LegActionDelay(ActionDelay):
    """ActionDelay whose neutral action holds the leg's foot where the episode starts.

    Args:
        delay, max_delay, observed_slots: as ActionDelay's.
        low, high: the decoder's bounds of the end state (x, z, vx, vz) (task.leg.action_low,
            action_high): the normalised action -1 is ``low``, +1 ``high``.
    """

    def __init__(self, delay: int, max_delay: int, low: Sequence[float],
                 high: Sequence[float], observed_slots: int = 0):
        super().__init__(delay, max_delay, observed_slots)
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float64))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float64))

    def neutral_action(self, tensordict_reset: TensorDictBase) -> torch.Tensor:
        # QuinticActionDecoder builds each segment from the current reference state to the
        # action's end state (position, velocity; acceleration 0). At reset the reference holds
        # the settled stance: position p0, velocity and acceleration 0. The action whose end
        # state is (p0, 0) therefore decodes to that same hold: the servos go on tracking what
        # they track, which is what a valve does before its first command. p0 is
        # "reference_position", the settled start in the action's own frame (foot relative to
        # the hip); "foot_position" is not (x from the start, the height of the foot's lowest
        # point). Clipped to [-1, 1] as the decoder clips every action: a start outside
        # action_low/high is held as near as an action reaches.
        start = tensordict_reset.get("reference_position").to(torch.float64).reshape(-1, 2)
        end = torch.cat([start, torch.zeros_like(start)], -1)
        action = 2.0 * (end - self.low) / (self.high - self.low) - 1.0
        return action.clamp(-1.0, 1.0).to(self.parent.action_spec.dtype)


def _episode_seed(seed: int, simulation: int, episode: int) -> int:
    return int(np.random.SeedSequence([seed, simulation, episode]).generate_state(1, np.uint64)[0])


class ObservationNoise(Transform):
    """Gaussian noise of std ``std`` (the policy's scaled units) on every entry of
    "observation", at reset and every step, from one generator per simulation reseeded at each
    of its episodes (see the module docstring).

    Args:
        std: the configured std, each episode's plus the level the base env's
            ``episode_levels`` give that simulation.
    """

    def __init__(self, std: float):
        super().__init__(in_keys=["observation"], out_keys=["observation"])
        self.std = float(std)
        self._seed: int | None = None
        self._generators: list[torch.Generator] = []
        self._episodes: np.ndarray | None = None  # (S,) episodes begun since the seed
        self._stds: torch.Tensor | None = None  # (S, 1) each simulation's episode std

    def set_seed(self, seed: int | None) -> None:
        """Every later episode's noise follows from ``seed`` (None: from fresh entropy)."""
        self._seed = seed
        self._episodes = None

    def runtime_state(self) -> dict:
        """The generators' states, episode counts and stds (a resumed run draws on)."""
        return {"seed": self._seed,
                "episodes": None if self._episodes is None else self._episodes.copy(),
                "generators": [g.get_state() for g in self._generators],
                "stds": None if self._stds is None else self._stds.clone()}

    def set_runtime_state(self, state: dict) -> None:
        self._seed, self._episodes, self._stds = state["seed"], state["episodes"], state["stds"]
        self._generators = []
        for saved in state["generators"]:
            generator = torch.Generator()
            generator.set_state(saved)
            self._generators.append(generator)

    def _noise(self, simulations: Sequence[int], size: int, dtype: torch.dtype
               ) -> torch.Tensor:
        return torch.stack([torch.randn(size, generator=self._generators[i], dtype=dtype)
                            for i in simulations])

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
               ) -> TensorDictBase:
        observation = tensordict_reset.get("observation")
        count = observation.shape[:-1].numel()
        rows = _reset_rows(tensordict, count)
        if self._episodes is None:
            self._episodes = np.zeros(count, dtype=np.int64)
            self._generators = [torch.Generator() for _ in range(count)]
            self._stds = torch.full((count, 1), self.std)
        simulations = rows.nonzero()[:, 0].tolist()
        for i in simulations:
            if self._seed is None:
                self._generators[i].seed()
            else:
                self._generators[i].manual_seed(_episode_seed(self._seed, i, self._episodes[i]))
            self._episodes[i] += 1
        levels = _episode_levels(self, "observation_noise", rows)
        self._stds[rows] = self.std if levels is None else self.std + torch.as_tensor(
            levels, dtype=self._stds.dtype).unsqueeze(-1)
        # the rows not reset are TorchRL's to keep: only the reset ones draw
        noisy = observation.reshape(count, -1).clone()
        noisy[rows] += self._stds[rows] * self._noise(simulations, noisy.shape[-1],
                                                      noisy.dtype)
        tensordict_reset.set("observation", noisy.reshape(observation.shape))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
              ) -> TensorDictBase:
        observation = next_tensordict.get("observation")
        noise = self._noise(range(len(self._generators)), observation.shape[-1],
                            observation.dtype)
        next_tensordict.set("observation",
                            observation + (self._stds * noise).reshape(observation.shape))
        return next_tensordict
