"""QuinticActionDecoder: paper A's action -> the quintic foot-reference segment the env tracks.

The policy outputs a = [x_end, z_end, v_end1, v_end2] normalised to [-1, 1]^4. The decoder scales
it to the configured physical ranges and builds the fifth-order segment from the env's current
reference state (position, velocity, acceleration: continuous across decisions, so the tracked
reference is C2) to (p_end, v_end, acceleration 0) over one decision period. The base env receives
the segment's 12 coefficients (``SEGMENT_LAYOUT``) as its action; the raw 4-d action stays in the
rollout.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform

SEGMENT_LAYOUT = "coefficients k0..k5 of x, then of z, in normalised time s = t / T"
REFERENCE_KEYS = ("reference_position", "reference_velocity", "reference_acceleration")
# QuinticSegment's (trajectory.py) k3, k4, k5 as weights of (d, V0, V1, A0, A1), d = p1 - p0,
# V = v T, A = a T^2
HIGH_ORDER_WEIGHTS = torch.tensor([[10.0, -6.0, -4.0, -1.5, 0.5], [-15.0, 8.0, 7.0, 1.5, -1.0],
                                   [6.0, -3.0, -3.0, -0.5, 0.5]], dtype=torch.float64)


class QuinticActionDecoder(Transform):
    """Inverse transform on ``action``: [-1, 1]^4 -> 12 quintic coefficients.

    Args:
        low, high: physical bounds of [x_end, z_end, vx_end, vz_end] (m, m, m/s, m/s), foot
            relative to the hip; action -1 maps to ``low`` and +1 to ``high``.
        duration: the decision period T (s), the length of every segment.
    """

    def __init__(self, low: Sequence[float], high: Sequence[float], duration: float):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        low_t = torch.as_tensor(low, dtype=torch.float64)
        high_t = torch.as_tensor(high, dtype=torch.float64)
        if low_t.shape != (4,) or high_t.shape != (4,) or not bool((high_t > low_t).all()):
            raise ValueError(f"decoder bounds low={list(low)} high={list(high)} must be 4 values "
                             "each with high > low")
        if not duration > 0:
            raise ValueError(f"decoder duration={duration!r} must be > 0")
        self.register_buffer("low", low_t)
        self.register_buffer("high", high_t)
        self.register_buffer("high_order_weights", HIGH_ORDER_WEIGHTS[..., None].clone())
        self.duration = float(duration)

    def end_state(self, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Physical end position and velocity (each (..., 2)) of a normalised action."""
        a = action.to(torch.float64).clamp(-1.0, 1.0)
        end = self.low + 0.5 * (a + 1.0) * (self.high - self.low)
        return end[..., :2], end[..., 2:]

    def coefficients(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The 12 coefficients (``SEGMENT_LAYOUT``) of the segment for the action in
        ``tensordict`` from its reference state: ``segment_from_state``'s, by the same float64
        operations in the same order (the same bits, tests/test_envs.py), in a third of the
        tensor operations: at N = 1 each costs microseconds whatever its size."""
        p0, v0, a0 = (tensordict.get(k).to(torch.float64) for k in REFERENCE_KEYS)
        p1, v1 = self.end_state(tensordict.get("action"))
        T = self.duration
        a1 = 0.0 * a0  # segment_from_state's a_end
        d, V0, V1, A0, A1 = p1 - p0, v0 * T, v1 * T, a0 * T * T, a1 * T * T
        # k3..k5 = sum_j w_j term_j from the left, as QuinticSegment writes them (x - w y is
        # x + (-w) y exactly): one product for all three, four additions
        terms = (self.high_order_weights * torch.stack([d, V0, V1, A0, A1], -2)[..., None, :, :]
                 ).unbind(-2)
        high = terms[0] + terms[1] + terms[2] + terms[3] + terms[4]  # (..., 3, 2)
        coeffs = torch.cat([torch.stack([p0, V0, 0.5 * A0], -2), high], -2)  # (..., 6, 2)
        return coeffs.transpose(-1, -2).reshape(*coeffs.shape[:-2], 12)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict.set("action", self.coefficients(tensordict))

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        input_spec = input_spec.clone()
        inner = input_spec["full_action_spec", "action"]
        batch = inner.shape[:-1]
        input_spec["full_action_spec", "action"] = Bounded(
            -1.0, 1.0, shape=(*batch, 4), dtype=torch.float32, device=inner.device)
        return input_spec
