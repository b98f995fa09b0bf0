"""Fifth-order (quintic) foot-reference segments and paper A's swing / stance formulas
(docs/design.md, 3).

A :class:`QuinticSegment` joins a start state (p0, v0, a0) to an end state (p1, v1, a1) over a
duration T (closed-form coefficients, normalized time s = t / T). With zero boundary velocities and
accelerations it is p0 + (p1 - p0) B(s), B(s) = 6 s^5 - 15 s^4 + 10 s^3 (minimum-jerk blend).

Paper A's phases (papers/000, eqs. for x_sw, z_sw, x_st, z_st), s = t / T:
    swing:  x = B(s)(xf - x0) + x0
            z = B(2s)(zp - z0) + z0         for s < 0.5
                B(2s - 1)(zf - zp) + zp     for s >= 0.5
    stance: x = B(s)(x0 - xf) + xf,  z = zf     (x runs from xf to x0, as written in the paper)

Time outside [0, T]: the swing/stance formulas hold the end states (s clipped to [0, 1], so the
velocity is zero outside); QuinticSegment takes ``out_of_range`` = "clip" (default: evaluate at the
clipped time, i.e. hold the boundary state p, v, a), "raise" or "extrapolate" (polynomial
continued).

Inputs may be floats, numpy arrays or torch tensors (batched, broadcasting); torch in -> torch out.
"""

from __future__ import annotations

import numpy as np

from hydraulic_hop.physics.kinematics import _backend

__all__ = [
    "QuinticSegment",
    "minimum_jerk_blend",
    "swing_reference",
    "swing_velocity",
    "stance_reference",
    "stance_velocity",
    "segment_from_state",
]

# Relative slack (fraction of T) for out_of_range="raise": times summed from many dt steps may
# overshoot T by rounding error.
_TIME_TOL = 1e-9
_OUT_OF_RANGE_MODES = ("clip", "raise", "extrapolate")
_SWING_MIDPOINT = 0.5  # normalized time of the swing apex z_p (paper A)
_MAX_REPORTED = 5  # offending values listed in an error message


def _offending(ops, mask, values) -> list:
    """The first few entries of ``values`` where ``mask`` holds, as python floats."""
    v, m = np.broadcast_arrays(ops.to_numpy(values), ops.to_numpy(mask))
    return v[m.astype(bool)].ravel()[:_MAX_REPORTED].tolist()


def _check_duration(ops, duration, name: str):
    bad = ~(duration > 0)  # also catches NaN
    if ops.any(bad):
        raise ValueError(f"{name} must be > 0 s, got {_offending(ops, bad, duration)}")


def minimum_jerk_blend(s, derivative: int = 0):
    """B(s) = 6 s^5 - 15 s^4 + 10 s^3 (paper A) or its ``derivative``-th derivative in s (0..3).

    Pure polynomial: s is not clipped.
    """
    ops, (s,) = _backend(s)
    if derivative == 0:
        out = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
    elif derivative == 1:
        out = 30.0 * s * s * (1.0 - s) * (1.0 - s)
    elif derivative == 2:
        out = 60.0 * s * (1.0 + s * (-3.0 + 2.0 * s))
    elif derivative == 3:
        out = 60.0 + s * (-360.0 + 360.0 * s)
    else:
        raise ValueError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}")
    return ops.out(out)


class QuinticSegment:
    """Quintic p(t) with p, v, a prescribed at t = 0 and t = T.

    p0, v0, a0, p1, v1, a1: shape (..., D) (broadcast together); duration T: scalar or batch
    shape (...) (no D axis). Coefficients are stored in normalized time s = t / T:
    p = sum_k coeffs[..., k, :] s^k, with (d = p1 - p0, V = v T, A = a T^2)
        k0 = p0, k1 = V0, k2 = A0 / 2,
        k3 = 10 d - 6 V0 - 4 V1 - 1.5 A0 + 0.5 A1,
        k4 = -15 d + 8 V0 + 7 V1 + 1.5 A0 - A1,
        k5 = 6 d - 3 V0 - 3 V1 - 0.5 A0 + 0.5 A1.
    The backend (numpy or torch) is fixed at construction: a segment built from any tensor
    returns tensors, and times passed to it are converted.
    """

    def __init__(self, p0, v0, a0, p1, v1, a1, duration, *, out_of_range: str = "clip"):
        if out_of_range not in _OUT_OF_RANGE_MODES:
            raise ValueError(f"out_of_range must be one of {_OUT_OF_RANGE_MODES}, "
                             f"got {out_of_range!r}")
        ops, (p0, v0, a0, p1, v1, a1, T) = _backend(p0, v0, a0, p1, v1, a1, duration)
        _check_duration(ops, T, "segment duration T")
        Tc = T[..., None]  # broadcast over the D axis
        d = p1 - p0
        V0, V1 = v0 * Tc, v1 * Tc
        A0, A1 = a0 * Tc * Tc, a1 * Tc * Tc
        k = [
            p0,
            V0,
            0.5 * A0,
            10.0 * d - 6.0 * V0 - 4.0 * V1 - 1.5 * A0 + 0.5 * A1,
            -15.0 * d + 8.0 * V0 + 7.0 * V1 + 1.5 * A0 - A1,
            6.0 * d - 3.0 * V0 - 3.0 * V1 - 0.5 * A0 + 0.5 * A1,
        ]
        self._ops = ops
        self.coeffs = ops.stack(k, -2)  # (..., 6, D)
        self.duration = T
        self.out_of_range = out_of_range

    @classmethod
    def from_coefficients(cls, coeffs, duration, *, out_of_range: str = "clip") -> "QuinticSegment":
        """Rebuild a segment from ``coeffs`` (..., 6, D) in normalized time and its duration."""
        if out_of_range not in _OUT_OF_RANGE_MODES:
            raise ValueError(f"out_of_range must be one of {_OUT_OF_RANGE_MODES}, "
                             f"got {out_of_range!r}")
        ops, (coeffs, T) = _backend(coeffs, duration)
        _check_duration(ops, T, "segment duration T")
        segment = cls.__new__(cls)
        segment._ops, segment.coeffs, segment.duration = ops, coeffs, T
        segment.out_of_range = out_of_range
        return segment

    @property
    def dim(self) -> int:
        return self.coeffs.shape[-1]

    @property
    def batch_shape(self) -> tuple:
        return tuple(self.coeffs.shape[:-2])

    def _normalized(self, t, extra_axis: bool):
        """s = t / T with the out-of-range policy; extra_axis puts T before a trailing time axis."""
        ops = self._ops
        t = ops.convert(t)
        T = self.duration[..., None] if extra_axis else self.duration
        if self.out_of_range == "raise":
            slack = _TIME_TOL * T
            bad = (t < -slack) | (t > T + slack)
            if ops.any(bad):
                raise ValueError(
                    f"time outside the segment [0, T]: t = {_offending(ops, bad, t)} s "
                    f"for T = {_offending(ops, bad, T)} s (out_of_range='raise')"
                )
        s = t / T
        if self.out_of_range != "extrapolate":
            s = ops.clip(s, 0.0, 1.0)
        return s, T

    def _eval(self, s, T, coeffs, order: int):
        """Derivative ``order`` (0..2) of the polynomial at normalized time s, in physical units."""
        k = [coeffs[..., i, :] for i in range(6)]
        s = s[..., None]
        if order == 0:
            return k[0] + s * (k[1] + s * (k[2] + s * (k[3] + s * (k[4] + s * k[5]))))
        T = T[..., None]
        if order == 1:
            out = k[1] + s * (2.0 * k[2] + s * (3.0 * k[3] + s * (4.0 * k[4] + s * 5.0 * k[5])))
            return out / T
        out = 2.0 * k[2] + s * (6.0 * k[3] + s * (12.0 * k[4] + s * 20.0 * k[5]))
        return out / (T * T)

    def position(self, t):
        """p(t), shape (..., D); t (seconds from segment start) broadcasts against the batch
        shape."""
        s, T = self._normalized(t, False)
        return self._ops.out(self._eval(s, T, self.coeffs, 0))

    def velocity(self, t):
        """dp/dt at t, shape (..., D)."""
        s, T = self._normalized(t, False)
        return self._ops.out(self._eval(s, T, self.coeffs, 1))

    def acceleration(self, t):
        """d^2p/dt^2 at t, shape (..., D)."""
        s, T = self._normalized(t, False)
        return self._ops.out(self._eval(s, T, self.coeffs, 2))

    def evaluate(self, t):
        """(p, v, a) at t, each shape (..., D)."""
        s, T = self._normalized(t, False)
        return tuple(self._ops.out(self._eval(s, T, self.coeffs, i)) for i in range(3))

    def sample(self, times):
        """(p, v, a) at many times at once: times shape (N,) or (..., N) -> each (..., N, D)."""
        s, T = self._normalized(times, True)
        c = self.coeffs[..., None, :, :]  # insert the time axis before (6, D)
        return tuple(self._ops.out(self._eval(s, T, c, i)) for i in range(3))


def segment_from_state(p, v, a, p_end, v_end, duration, *, a_end=None, out_of_range: str = "clip"):
    """Decoder helper (docs/design.md, 3): segment from the current reference state (p, v, a) to
    (p_end, v_end, a_end) over ``duration``; a_end defaults to zero. Evaluate with
    .sample(times)."""
    if a_end is None:
        a_end = 0.0 * a
    return QuinticSegment(p, v, a, p_end, v_end, a_end, duration, out_of_range=out_of_range)


def _phase_time(ops, t, T, name):
    _check_duration(ops, T, name)
    return ops.clip(t / T, 0.0, 1.0)


def _check_derivative(derivative: int):
    if derivative not in (0, 1, 2):
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative!r}")


def swing_reference(t, T_sw, x0, z0, xf, zf, zp, *, derivative: int = 0):
    """Paper A's swing foot reference (x, z) at t in [0, T_sw] (clipped, end states held);
    ``derivative`` 0, 1, 2 gives position, velocity or acceleration (analytic).
    z passes z_p at t = T_sw / 2 with zero vertical velocity and acceleration."""
    _check_derivative(derivative)
    ops, (t, T, x0, z0, xf, zf, zp) = _backend(t, T_sw, x0, z0, xf, zf, zp)
    s = _phase_time(ops, t, T, "swing duration T_sw")
    # B' and B'' vanish at s = 0 and 1, so the clipped (held) parts have zero velocity/acceleration.
    scale = T**-derivative
    x = minimum_jerk_blend(s, derivative) * (xf - x0) * scale
    first = s < _SWING_MIDPOINT
    # Each half runs at twice the rate: d/ds B(2s) = 2 B'(2s).
    s_half = ops.where(first, 2.0 * s, 2.0 * s - 1.0)
    z = (minimum_jerk_blend(s_half, derivative) * ops.where(first, zp - z0, zf - zp)
         * (2.0**derivative) * scale)
    if derivative == 0:
        x, z = x + x0, z + ops.where(first, z0, zp)
    x, z = ops.broadcast(x, z)
    return ops.out(x), ops.out(z)


def swing_velocity(t, T_sw, x0, z0, xf, zf, zp):
    """(vx, vz) of paper A's swing reference (analytic)."""
    return swing_reference(t, T_sw, x0, z0, xf, zf, zp, derivative=1)


def stance_reference(t, T_st, x0, xf, zf, *, derivative: int = 0):
    """Paper A's stance foot reference (x, z) at t in [0, T_st] (clipped): x = B(s)(x0 - xf) + xf
    (from xf at t = 0 to x0 at t = T_st, as written in paper A), z = zf;
    ``derivative`` 0, 1, 2 as in swing_reference."""
    _check_derivative(derivative)
    ops, (t, T, x0, xf, zf) = _backend(t, T_st, x0, xf, zf)
    s = _phase_time(ops, t, T, "stance duration T_st")
    x = minimum_jerk_blend(s, derivative) * (x0 - xf) * T**-derivative
    if derivative == 0:
        x, z = ops.broadcast(x + xf, zf)
    else:
        x, z = ops.broadcast(x, 0.0 * zf)
    return ops.out(x), ops.out(z)


def stance_velocity(t, T_st, x0, xf, zf):
    """(vx, vz) of paper A's stance reference (analytic; vz = 0)."""
    return stance_reference(t, T_st, x0, xf, zf, derivative=1)
