"""``TaskSignals``: the task's float32 signals, reward and policy observation in one transform.

At N = 1 a TorchRL transform costs its tensordict traffic and per-op dispatch (microseconds per
key and per op), not its arithmetic: DoubleToFloat -> <reward> -> CatTensors -> ObservationNorm
cost more per step than the pogo's physics. ``TaskSignals`` does the work of those four with the
same float32 values, bit for bit (tests/test_envs.py), in one pass: one cast for every float64
signal, the reward transform's own arithmetic, one concatenation and one division for the
observation.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import DoubleToFloat
from torchrl.envs.transforms import Transform


class TaskSignals(DoubleToFloat):
    """DoubleToFloat (its keys, specs and inverse cast), then ``reward`` (a reward transform,
    run on the float32 signals as it was after DoubleToFloat), then "observation" =
    cat(``observation_keys``) / ``scale``.

    Args:
        reward: the task's reward transform (rewards.py); its ``_step``, ``_reset`` and
            observation spec are used, it is not a transform of the env itself.
        observation_keys: the signals the observation concatenates, in order.
        scale: one divisor per observation entry, so the networks see O(1) inputs.
        in_keys: the float64 keys to cast; None: every float64 observation and reward entry.
    """

    def __init__(self, reward: Transform, observation_keys: Sequence[str], scale: torch.Tensor,
                 in_keys: Sequence[str] | None = None):
        super().__init__(in_keys=in_keys)
        self.reward = reward
        self.observation_keys = list(observation_keys)
        self.register_buffer("scale", scale.to(torch.float32))

    @staticmethod
    def _cast(tensordict: TensorDictBase, keys: list) -> None:
        """Every entry of ``keys`` to float32 with one cast (the entries share the last axis)."""
        values = [tensordict.get(key) for key in keys]
        flat = torch.cat(values, -1).to(torch.float32)
        parts = flat.split_with_sizes([v.shape[-1] for v in values], -1)
        tensordict.update(dict(zip(keys, parts)))

    def _observe(self, tensordict: TensorDictBase) -> None:
        observation = torch.cat([tensordict.get(key) for key in self.observation_keys], -1)
        # "+ 0.0" is ObservationNorm's last operation: it turns -0.0 into 0.0
        tensordict.set("observation", observation / self.scale + 0.0)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
              ) -> TensorDictBase:
        self._cast(next_tensordict, self.in_keys)
        next_tensordict = self.reward._step(tensordict, next_tensordict)
        self._observe(next_tensordict)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
               ) -> TensorDictBase:
        present = tensordict_reset.keys()
        self._cast(tensordict_reset, [key for key in self.in_keys if key in present])
        tensordict_reset = self.reward._reset(tensordict, tensordict_reset)
        self._observe(tensordict_reset)
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec = self.reward.transform_observation_spec(
            super().transform_observation_spec(observation_spec))
        size = sum(observation_spec[key].shape[-1] for key in self.observation_keys)
        observation_spec["observation"] = Unbounded(
            shape=(*observation_spec.shape, size), dtype=torch.float32,
            device=observation_spec.device)
        return observation_spec
