"""Planar 2-link leg kinematics and cylinder <-> joint maps (paper A; docs/design.md, 1a).

Frame: foot end relative to the hip, x forward, z up. q1 is hip flexion (q1 = 0: thigh straight
down, q1 > 0 swings the thigh forward), q2 is knee flexion relative to the thigh (q2 = 0: straight
leg, a singularity).

    x = L1 sin q1 + L2 sin(q1 + q2)
    z = -L1 cos q1 - L2 cos(q1 + q2)

Inverse kinematics uses paper A's formulas in atan2 form on the q2 >= 0 branch
(q2 = pi - acos((L1^2 + L2^2 - r^2) / (2 L1 L2)) in [0, pi], q1 = atan2(x, -z) - beta with beta the
hip angle between thigh and hip-foot line), so it is right in every quadrant, foot above the hip
included.

Each joint is driven by a linear cylinder (law of cosines; docs/design.md, 1a):
    l(q) = sqrt(a^2 + b^2 - 2 a b cos(q + phi0)),   r(q) = a b sin(q + phi0) / l = dl/dq.
Sign convention: on the operating branch q + phi0 in (0, pi) the map is monotonic and increasing, so
r > 0 means *extending the cylinder increases the joint angle*; joint torque = r * F for a cylinder
force F (positive when extending).  Stroke 0.201 m (retracted) .. 0.261 m (extended), paper A.

Default geometry (HyQ-like; HyQ's lever b = 0.045 m gives only ~85-94 deg over this short
stroke, so the lever is shortened to 0.036 m; the same cylinder mounting is used at both joints):

    joint  a [m]   b [m]   phi0 [deg]   q range [deg]      moment arm [mm]
    hip    0.232   0.036    90.0        -61.8 .. +51.1     19.6 .. 36.0
    knee   0.232   0.036     8.0        +20.2 .. +133.1    19.6 .. 36.0

(range 112.9 deg at each joint; ``python -m hydraulic_hop.physics.kinematics`` prints these
numbers.)

All functions accept python floats, numpy arrays or torch tensors (batched, broadcasting) and
return the input's kind (torch in -> torch out, dtype/device kept, differentiable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

__all__ = [
    "THIGH_LENGTH",
    "SHANK_LENGTH",
    "STROKE_MIN",
    "STROKE_MAX",
    "UnreachableTargetError",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "foot_velocity",
    "joint_velocity",
    "CylinderGeometry",
    "HIP_CYLINDER",
    "KNEE_CYLINDER",
    "cylinder_length",
    "moment_arm",
    "cylinder_velocity",
    "joint_angle",
    "joint_range",
    "moment_arm_range",
    "JointLimits",
    "joint_limits",
]

THIGH_LENGTH = 0.350  # L1 [m], paper A table / HyQ upper leg
SHANK_LENGTH = 0.350  # L2 [m], paper A table / HyQ lower leg
STROKE_MIN = 0.201  # fully retracted cylinder length [m], paper A table
STROKE_MAX = 0.261  # fully extended cylinder length [m], paper A table

# Values within this many float epsilons (relative to the length scale) of a workspace / stroke
# boundary are rounding error and are treated as on the boundary, not as unreachable.
_ROUNDING_ULPS = 16.0
# Inner radius used by clamp=True when l1 == l2 (annulus degenerates to a disk, r = 0 has no
# direction): targets are pushed at least this far from the hip [m].
_MIN_CLAMP_RADIUS = 1e-6
# How many offending values an error message lists.
_MAX_REPORTED = 5
# Jacobian determinant magnitude below which joint_velocity regularises the inverse [m^2].
_MIN_DETERMINANT = 1e-9


# ----------------------------------------------------------------------------- backend dispatch
class _NumpyOps:
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    atan2 = staticmethod(np.arctan2)
    acos = staticmethod(np.arccos)
    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    where = staticmethod(np.where)
    clip = staticmethod(np.clip)

    @staticmethod
    def stack(xs, axis):
        return np.stack(np.broadcast_arrays(*xs), axis=axis)

    @staticmethod
    def broadcast(*xs):
        return [np.array(x) for x in np.broadcast_arrays(*xs)]  # writable copies, not views

    @staticmethod
    def convert(x):
        return np.asarray(x)

    @staticmethod
    def eps(x) -> float:
        dt = np.result_type(x, np.float32)  # integer input computes in float64
        return float(np.finfo(dt).eps)

    @staticmethod
    def any(mask) -> bool:
        return bool(np.any(mask))

    @staticmethod
    def to_numpy(x):
        return np.asarray(x)

    @staticmethod
    def out(x):
        # 0-d arrays become numpy scalars (np.float64 is a float): float in -> float out.
        return x[()] if isinstance(x, np.ndarray) and x.ndim == 0 else x


class _TorchOps:
    sin = staticmethod(torch.sin)
    cos = staticmethod(torch.cos)
    atan2 = staticmethod(torch.atan2)
    acos = staticmethod(torch.acos)
    sqrt = staticmethod(torch.sqrt)
    abs = staticmethod(torch.abs)
    where = staticmethod(torch.where)
    clip = staticmethod(torch.clamp)

    def __init__(self, ref: torch.Tensor):
        self.dtype = ref.dtype if ref.is_floating_point() else torch.get_default_dtype()
        self.device = ref.device

    @staticmethod
    def stack(xs, axis):
        return torch.stack(torch.broadcast_tensors(*xs), dim=axis)

    @staticmethod
    def broadcast(*xs):
        # materialized, not expanded views
        return [x.contiguous() for x in torch.broadcast_tensors(*xs)]

    def convert(self, x):
        if isinstance(x, torch.Tensor):
            return x if x.is_floating_point() else x.to(self.dtype)
        return torch.as_tensor(x, dtype=self.dtype, device=self.device)

    @staticmethod
    def eps(x) -> float:
        return float(torch.finfo(x.dtype).eps)

    @staticmethod
    def any(mask) -> bool:
        return bool(mask.any())

    @staticmethod
    def to_numpy(x):
        return x.detach().cpu().numpy()

    @staticmethod
    def out(x):
        return x


def _backend(*xs: Any):
    """Pick numpy or torch ops for the inputs (torch if any is a tensor) and convert them."""
    ref = next((x for x in xs if isinstance(x, torch.Tensor)), None)
    ops = _NumpyOps() if ref is None else _TorchOps(ref)
    return ops, [ops.convert(x) for x in xs]


def _format_values(ops, mask, *arrays, names: str) -> str:
    """'(x, z) = (..), (..)' for the first few entries where mask is true."""
    arrs = np.broadcast_arrays(*(ops.to_numpy(a) for a in arrays), ops.to_numpy(mask))
    m = arrs[-1].astype(bool)
    picked = [a[m] for a in arrs[:-1]]
    n = int(m.sum())
    items = ", ".join(
        "(" + ", ".join(f"{float(p[i]):.6g}" for p in picked) + ")"
        if len(picked) > 1 else f"{float(picked[0][i]):.6g}"
        for i in range(min(n, _MAX_REPORTED))
    )
    more = f" (and {n - _MAX_REPORTED} more)" if n > _MAX_REPORTED else ""
    return f"{names} = {items}{more}"


# ----------------------------------------------------------------------------- leg kinematics
class UnreachableTargetError(ValueError):
    """A foot target lies outside the leg's reachable annulus |l1 - l2| <= r <= l1 + l2 (r > 0)."""


def forward_kinematics(q1, q2, *, l1: float = THIGH_LENGTH, l2: float = SHANK_LENGTH):
    """Foot position (x, z) relative to the hip from hip/knee angles [rad] (paper A;
    docs/design.md, 1a)."""
    ops, (q1, q2) = _backend(q1, q2)
    q12 = q1 + q2
    x = l1 * ops.sin(q1) + l2 * ops.sin(q12)
    z = -l1 * ops.cos(q1) - l2 * ops.cos(q12)
    return ops.out(x), ops.out(z)


def inverse_kinematics(x, z, *, l1: float = THIGH_LENGTH, l2: float = SHANK_LENGTH,
                       clamp: bool = False):
    """Joint angles (q1, q2) for a foot target (x, z), knee branch q2 in [0, pi] (paper A, atan2
    form).

    q1 is wrapped to (-pi, pi]. Targets with r = |(x, z)| outside [|l1 - l2|, l1 + l2], or r = 0,
    raise UnreachableTargetError. With ``clamp=True`` they are instead projected radially onto the
    reachable annulus (direction kept; r = 0 maps to straight down; when l1 == l2 the inner radius
    is _MIN_CLAMP_RADIUS), so the result is the nearest reachable pose. Non-finite targets always
    raise. Never returns NaN.
    Gradients are infinite at the workspace boundary (straight or fully folded leg).
    """
    ops, (x, z) = _backend(x, z)
    r_sq = x * x + z * z
    r = ops.sqrt(r_sq)
    r_lo, r_hi = abs(l1 - l2), l1 + l2
    tol = _ROUNDING_ULPS * ops.eps(r) * r_hi
    # Written as "not inside" so NaN targets count as unreachable; non-finite ones raise even with
    # clamp.
    inside = (r <= r_hi + tol) & (r >= r_lo - tol) & (r > tol)
    bad = ~(r < math.inf) if clamp else ~inside
    if ops.any(bad):
        raise UnreachableTargetError(
            f"foot target unreachable: {_format_values(ops, bad, x, z, names='(x, z)')} m; "
            f"reachable radius |(x, z)| is {r_lo:.6g} .. {r_hi:.6g} m (and > 0) "
            f"for l1={l1}, l2={l2}"
        )
    r_eff = ops.clip(r, max(r_lo, _MIN_CLAMP_RADIUS), r_hi)  # radial projection (no-op inside)
    # Direction of the hip->foot line from straight down; r = 0 has none: use straight down.
    gamma = ops.where(r > 0, ops.atan2(x, -z), 0.0)
    c2 = ops.clip((r_eff * r_eff - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)  # cos q2
    q2 = ops.acos(c2)  # == pi - acos((l1^2 + l2^2 - r^2) / (2 l1 l2)), paper A
    # Hip angle between thigh and hip-foot line (paper A's acos term), atan2 form for accuracy.
    s2 = ops.sqrt(ops.clip((1.0 - c2) * (1.0 + c2), 0.0, 1.0))  # sin q2 >= 0
    beta = ops.atan2(l2 * s2, l1 + l2 * c2)
    q1 = gamma - beta
    q1 = ops.where(q1 <= -math.pi, q1 + 2.0 * math.pi, q1)  # gamma in (-pi, pi], beta in [0, pi]
    return ops.out(q1), ops.out(q2)


def jacobian(q1, q2, *, l1: float = THIGH_LENGTH, l2: float = SHANK_LENGTH):
    """d(x, z)/d(q1, q2), shape (..., 2, 2): rows (x, z), columns (q1, q2)."""
    ops, (q1, q2) = _backend(q1, q2)
    q12 = q1 + q2
    c1, s1, c12, s12 = ops.cos(q1), ops.sin(q1), ops.cos(q12), ops.sin(q12)
    row_x = ops.stack([l1 * c1 + l2 * c12, l2 * c12], -1)
    row_z = ops.stack([l1 * s1 + l2 * s12, l2 * s12], -1)
    return ops.stack([row_x, row_z], -2)


def foot_velocity(q1, q2, dq1, dq2, *, l1: float = THIGH_LENGTH, l2: float = SHANK_LENGTH):
    """Foot velocity (vx, vz) = J(q) dq."""
    ops, (q1, q2, dq1, dq2) = _backend(q1, q2, dq1, dq2)
    q12 = q1 + q2
    vx = (l1 * ops.cos(q1) + l2 * ops.cos(q12)) * dq1 + l2 * ops.cos(q12) * dq2
    vz = (l1 * ops.sin(q1) + l2 * ops.sin(q12)) * dq1 + l2 * ops.sin(q12) * dq2
    return ops.out(vx), ops.out(vz)


def joint_velocity(q1, q2, vx, vz, *, l1: float = THIGH_LENGTH, l2: float = SHANK_LENGTH):
    """Joint rates (dq1, dq2) = J(q)^-1 (vx, vz); det J = l1 l2 sin q2 (singular at q2 = 0, pi).

    Where |det J| < _MIN_DETERMINANT the determinant is held at that magnitude (finite, large
    rates).
    """
    ops, (q1, q2, vx, vz) = _backend(q1, q2, vx, vz)
    q12 = q1 + q2
    j11, j12 = l1 * ops.cos(q1) + l2 * ops.cos(q12), l2 * ops.cos(q12)
    j21, j22 = l1 * ops.sin(q1) + l2 * ops.sin(q12), l2 * ops.sin(q12)
    det = j11 * j22 - j12 * j21
    det = ops.where(ops.abs(det) < _MIN_DETERMINANT,
                    ops.where(det < 0, -_MIN_DETERMINANT, _MIN_DETERMINANT), det)
    dq1 = (j22 * vx - j12 * vz) / det
    dq2 = (-j21 * vx + j11 * vz) / det
    return ops.out(dq1), ops.out(dq2)


# ----------------------------------------------------------------------------- cylinders
@dataclass(frozen=True)
class CylinderGeometry:
    """Cylinder mounting (docs/design.md, 1a): a joint->cylinder base [m], b joint->rod eye [m],
    phi0 angle offset [rad] (included angle at the joint is q + phi0), stroke l_min..l_max [m]."""

    a: float
    b: float
    phi0: float
    l_min: float = STROKE_MIN
    l_max: float = STROKE_MAX

    def __post_init__(self):
        if not (self.a > 0 and self.b > 0):
            raise ValueError(f"CylinderGeometry needs a > 0 and b > 0, got a={self.a}, b={self.b}")
        if not (0 < self.l_min < self.l_max):
            raise ValueError("CylinderGeometry needs 0 < l_min < l_max, "
                             f"got {self.l_min}, {self.l_max}")
        # Operating branch: the whole stroke must map to included angles strictly inside (0, pi).
        if not (abs(self.a - self.b) < self.l_min and self.l_max < self.a + self.b):
            raise ValueError(
                f"stroke {self.l_min}..{self.l_max} m is not inside the open range "
                f"(|a - b|, a + b) = ({abs(self.a - self.b):.6g}, {self.a + self.b:.6g}) m: "
                f"the length <-> angle map would not be monotonic"
            )


# Default mounting: HyQ-like base distance, lever shortened from HyQ's 0.045 m so the 60 mm
# stroke spans ~113 deg with the moment arm >= 19.6 mm (see module docstring table).
_BASE_A = 0.232  # joint -> cylinder base [m]
_LEVER_B = 0.036  # joint -> rod eye [m]
_HIP_PHI0 = math.radians(90.0)  # hip: q1 = 0 (leg down) at included angle 90 deg, near mid-stroke
# knee: range starts at q2 = 20.2 deg, clear of the q2 = 0 singularity
_KNEE_PHI0 = math.radians(8.0)

HIP_CYLINDER = CylinderGeometry(a=_BASE_A, b=_LEVER_B, phi0=_HIP_PHI0)
KNEE_CYLINDER = CylinderGeometry(a=_BASE_A, b=_LEVER_B, phi0=_KNEE_PHI0)


def cylinder_length(q, geom: CylinderGeometry):
    """Cylinder length l(q) = sqrt(a^2 + b^2 - 2ab cos(q + phi0)) [m] (law of cosines;
    docs/design.md, 1a)."""
    ops, (q,) = _backend(q)
    a, b = geom.a, geom.b
    return ops.out(ops.sqrt(a * a + b * b - 2.0 * a * b * ops.cos(q + geom.phi0)))


def moment_arm(q, geom: CylinderGeometry):
    """Moment arm r = a b sin(q + phi0) / l = dl/dq [m]; > 0 on the operating branch (extension
    increases q), joint torque = r * cylinder force."""
    ops, (q,) = _backend(q)
    a, b = geom.a, geom.b
    theta = q + geom.phi0
    length = ops.sqrt(a * a + b * b - 2.0 * a * b * ops.cos(theta))
    return ops.out(a * b * ops.sin(theta) / length)


def cylinder_velocity(q, dq, geom: CylinderGeometry):
    """Cylinder rod velocity dl/dt = r(q) dq [m/s]."""
    ops, (q, dq) = _backend(q, dq)
    return ops.out(moment_arm(q, geom) * dq)


def joint_angle(length, geom: CylinderGeometry, *, clamp: bool = False):
    """Joint angle q [rad] for a cylinder length (inverse of cylinder_length on the operating
    branch).

    Lengths outside [l_min, l_max] raise ValueError naming them; ``clamp=True`` clips them to the
    stroke instead (the joint limit). NaN always raises.
    """
    ops, (length,) = _backend(length)
    a, b = geom.a, geom.b
    tol = _ROUNDING_ULPS * ops.eps(length) * geom.l_max
    inside = (length >= geom.l_min - tol) & (length <= geom.l_max + tol)  # NaN is not inside
    outside = ~(length == length) if clamp else ~inside
    if ops.any(outside):
        raise ValueError(
            "cylinder length outside the stroke: "
            f"{_format_values(ops, outside, length, names='l')} m; "
            f"stroke is {geom.l_min:.6g} .. {geom.l_max:.6g} m"
        )
    length = ops.clip(length, geom.l_min, geom.l_max)
    cos_theta = ops.clip((a * a + b * b - length * length) / (2.0 * a * b), -1.0, 1.0)
    return ops.out(ops.acos(cos_theta) - geom.phi0)


def joint_range(geom: CylinderGeometry) -> tuple[float, float]:
    """(q_min, q_max) [rad]: joint angles at l = l_min and l = l_max (ordered)."""
    a, b = geom.a, geom.b
    q_at = [math.acos((a * a + b * b - length * length) / (2.0 * a * b)) - geom.phi0
            for length in (geom.l_min, geom.l_max)]
    return min(q_at), max(q_at)


def moment_arm_range(geom: CylinderGeometry) -> tuple[float, float]:
    """(r_min, r_max) [m] of the moment arm over the stroke (exact: r peaks at min(a, b) where
    cos(q + phi0) = min(a, b) / max(a, b), and is unimodal, so the minimum is at a stroke end)."""
    q_lo, q_hi = joint_range(geom)
    ends = [float(moment_arm(q, geom)) for q in (q_lo, q_hi)]
    theta_peak = math.acos(min(geom.a, geom.b) / max(geom.a, geom.b))
    peak_inside = q_lo <= theta_peak - geom.phi0 <= q_hi
    return min(ends), (min(geom.a, geom.b) if peak_inside else max(ends))


class JointLimits(NamedTuple):
    """Joint ranges [rad] implied by the cylinder strokes: hip = (q1_min, q1_max),
    knee = (q2_min, q2_max)."""

    hip: tuple[float, float]
    knee: tuple[float, float]


def joint_limits(hip: CylinderGeometry = HIP_CYLINDER,
                 knee: CylinderGeometry = KNEE_CYLINDER) -> JointLimits:
    """Both joint ranges [rad] from the two cylinder geometries."""
    return JointLimits(hip=joint_range(hip), knee=joint_range(knee))


def _summary() -> str:
    lines = ["joint  a [m]   b [m]   phi0 [deg]  q range [deg]        moment arm [mm]"]
    for name, g in (("hip", HIP_CYLINDER), ("knee", KNEE_CYLINDER)):
        lo, hi = joint_range(g)
        r_lo, r_hi = moment_arm_range(g)
        lines.append(
            f"{name:5s}  {g.a:.3f}   {g.b:.3f}   {math.degrees(g.phi0):6.1f}     "
            f"{math.degrees(lo):+7.1f} .. {math.degrees(hi):+7.1f}   "
            f"{r_lo * 1e3:5.1f} .. {r_hi * 1e3:5.1f}"
            f"   (range {math.degrees(hi - lo):.1f} deg)"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(_summary())
