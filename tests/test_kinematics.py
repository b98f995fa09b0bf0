"""Tests for hydraulic_hop.physics.kinematics (leg FK/IK, Jacobian, cylinder <-> joint maps;
docs/design.md, 1a)."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from hydraulic_hop.physics import kinematics as K
from hydraulic_hop.physics.kinematics import (
    HIP_CYLINDER,
    KNEE_CYLINDER,
    SHANK_LENGTH,
    THIGH_LENGTH,
    CylinderGeometry,
    UnreachableTargetError,
    cylinder_length,
    cylinder_velocity,
    foot_velocity,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    joint_angle,
    joint_limits,
    joint_range,
    joint_velocity,
    moment_arm,
    moment_arm_range,
)

FAST = settings(max_examples=150, deadline=None)
LINKS = [(THIGH_LENGTH, SHANK_LENGTH), (0.40, 0.25), (0.25, 0.40)]
GEOMS = {"hip": HIP_CYLINDER, "knee": KNEE_CYLINDER}
MIN_MOMENT_ARM = 0.015  # docs/design.md, 1a: moment arm never below about 15 mm
ATOL = 1e-9


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


# ----------------------------------------------------------------------------- FK / IK
def test_forward_kinematics_known_poses():
    l1, l2 = THIGH_LENGTH, SHANK_LENGTH
    np.testing.assert_allclose(forward_kinematics(0.0, 0.0), (0.0, -(l1 + l2)), atol=1e-15)
    # Thigh straight down, shank bent 90 deg forward (q2 > 0 moves the foot forward, +x).
    np.testing.assert_allclose(forward_kinematics(0.0, math.pi / 2), (l2, -l1), atol=1e-15)
    # Whole leg horizontal forward.
    np.testing.assert_allclose(forward_kinematics(math.pi / 2, 0.0), (l1 + l2, 0.0), atol=1e-15)
    np.testing.assert_allclose(forward_kinematics(0.3, 0.4, l1=0.2, l2=0.1),
                               (0.2 * math.sin(0.3) + 0.1 * math.sin(0.7),
                                -0.2 * math.cos(0.3) - 0.1 * math.cos(0.7)))


@FAST
@given(
    links=st.sampled_from(LINKS),
    frac=st.floats(0.0, 1.0),
    angle=st.floats(-math.pi, math.pi),
)
def test_fk_of_ik_is_identity_over_whole_workspace(links, frac, angle):
    """All quadrants: the direction angle (from straight down) covers the full circle, so feet above
    the hip (z > 0) and behind it (x < 0) are included; radius spans the whole annulus."""
    l1, l2 = links
    r_lo = max(abs(l1 - l2), 1e-3)
    r = r_lo + frac * (l1 + l2 - r_lo)
    x, z = r * math.sin(angle), -r * math.cos(angle)
    q1, q2 = inverse_kinematics(x, z, l1=l1, l2=l2)
    assert math.isfinite(q1) and math.isfinite(q2)
    assert 0.0 <= q2 <= math.pi
    assert -math.pi < q1 <= math.pi
    xf, zf = forward_kinematics(q1, q2, l1=l1, l2=l2)
    np.testing.assert_allclose((xf, zf), (x, z), atol=ATOL)


@pytest.mark.parametrize(
    "x, z",
    [(0.0, 0.5), (0.3, 0.2), (-0.3, 0.2), (-0.2, -0.5), (0.2, -0.5), (0.5, 0.0), (-0.5, 0.0),
     (0.0, -0.7), (0.0, 0.7)],
)
def test_ik_quadrants_explicit(x, z):
    q1, q2 = inverse_kinematics(x, z)
    np.testing.assert_allclose(forward_kinematics(q1, q2), (x, z), atol=ATOL)
    assert 0.0 <= q2 <= math.pi


def test_ik_vectorized_dense_grid():
    xs, zs = np.meshgrid(np.linspace(-0.72, 0.72, 101), np.linspace(-0.72, 0.72, 101))
    r = np.hypot(xs, zs)
    keep = (r > 1e-3) & (r <= THIGH_LENGTH + SHANK_LENGTH)
    q1, q2 = inverse_kinematics(xs[keep], zs[keep])
    assert np.all(np.isfinite(q1)) and np.all(np.isfinite(q2))
    x, z = forward_kinematics(q1, q2)
    np.testing.assert_allclose(x, xs[keep], atol=ATOL)
    np.testing.assert_allclose(z, zs[keep], atol=ATOL)


def test_ik_matches_paper_formula_below_hip():
    """Paper A's (non-atan2) formula is right for z < 0; our atan2 form must agree there."""
    l1, l2 = THIGH_LENGTH, SHANK_LENGTH
    x, z = np.array([0.1, -0.15, 0.0]), np.array([-0.5, -0.45, -0.6])
    r2 = x**2 + z**2
    q1_paper = -np.arctan(x / z) - np.arccos((l1**2 - l2**2 + r2) / (2 * l1 * np.sqrt(r2)))
    q2_paper = np.pi - np.arccos((l1**2 + l2**2 - r2) / (2 * l1 * l2))
    q1, q2 = inverse_kinematics(x, z)
    np.testing.assert_allclose(q1, q1_paper, atol=1e-12)
    np.testing.assert_allclose(q2, q2_paper, atol=1e-12)


@FAST
@given(u=st.floats(0.0, 1.0), v=st.floats(0.0, 1.0))
def test_ik_of_fk_is_identity_over_joint_ranges(u, v):
    (h_lo, h_hi), (k_lo, k_hi) = joint_limits()
    q1 = h_lo + u * (h_hi - h_lo)
    q2 = k_lo + v * (k_hi - k_lo)
    q1b, q2b = inverse_kinematics(*forward_kinematics(q1, q2))
    np.testing.assert_allclose((q1b, q2b), (q1, q2), atol=ATOL)


def test_ik_of_fk_wide_angles_up_to_wrap():
    rng = np.random.default_rng(0)
    q1 = rng.uniform(-3 * np.pi, 3 * np.pi, 500)
    q2 = rng.uniform(0.05, np.pi - 0.05, 500)
    q1b, q2b = inverse_kinematics(*forward_kinematics(q1, q2))
    np.testing.assert_allclose(_wrap(q1b - q1), 0.0, atol=ATOL)
    np.testing.assert_allclose(q2b, q2, atol=ATOL)


def test_jacobian_matches_central_differences():
    rng = np.random.default_rng(1)
    q1 = rng.uniform(-np.pi, np.pi, 50)
    q2 = rng.uniform(-np.pi, np.pi, 50)
    J = jacobian(q1, q2)
    assert J.shape == (50, 2, 2)
    h = 1e-6
    for col, (d1, d2) in enumerate([(h, 0.0), (0.0, h)]):
        xp, zp = forward_kinematics(q1 + d1, q2 + d2)
        xm, zm = forward_kinematics(q1 - d1, q2 - d2)
        np.testing.assert_allclose(J[:, 0, col], (xp - xm) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(J[:, 1, col], (zp - zm) / (2 * h), atol=1e-8)


def test_jacobian_respects_link_lengths():
    J = jacobian(0.0, 0.0, l1=0.2, l2=0.5)
    np.testing.assert_allclose(J, [[0.7, 0.5], [0.0, 0.0]], atol=1e-15)


def test_foot_and_joint_velocity_are_inverse():
    rng = np.random.default_rng(2)
    q1, q2 = rng.uniform(-1, 1, 20), rng.uniform(0.4, 2.3, 20)
    dq1, dq2 = rng.normal(size=20), rng.normal(size=20)
    vx, vz = foot_velocity(q1, q2, dq1, dq2)
    J = jacobian(q1, q2)
    np.testing.assert_allclose(np.stack([vx, vz], -1),
                               np.einsum("nij,nj->ni", J, np.stack([dq1, dq2], -1)), atol=1e-12)
    np.testing.assert_allclose(joint_velocity(q1, q2, vx, vz), (dq1, dq2), atol=1e-9)
    assert np.all(np.isfinite(joint_velocity(0.1, 0.0, 1.0, 1.0)))  # singular pose stays finite


# ----------------------------------------------------------------------------- unreachable / clamp
@pytest.mark.parametrize(
    "x, z, links",
    [
        (1.0, 0.2, LINKS[0]),  # beyond full extension
        (0.0, -0.70001, LINKS[0]),
        (0.05, -0.05, (0.40, 0.25)),  # inside the inner hole |l1 - l2| = 0.15
        (0.0, 0.0, LINKS[0]),  # the hip itself
    ],
)
def test_unreachable_target_raises_with_value(x, z, links):
    l1, l2 = links
    with pytest.raises(UnreachableTargetError) as info:
        inverse_kinematics(x, z, l1=l1, l2=l2)
    msg = str(info.value)
    assert f"{x:.6g}" in msg and f"{z:.6g}" in msg
    assert f"{l1 + l2:.6g}" in msg  # reachable radius range is reported
    assert isinstance(info.value, ValueError)


def test_unreachable_in_batch_names_only_offenders():
    x = np.array([0.1, 0.9, 0.2])
    z = np.array([-0.5, -0.123, -0.4])
    with pytest.raises(UnreachableTargetError, match=r"\(0\.9, -0\.123\)") as info:
        inverse_kinematics(x, z)
    assert "-0.5" not in str(info.value)
    with pytest.raises(UnreachableTargetError, match="0.9"):
        inverse_kinematics(torch.tensor(x), torch.tensor(z))


@pytest.mark.parametrize("clamp", [False, True])
def test_non_finite_targets_raise(clamp):
    with pytest.raises(UnreachableTargetError, match="nan"):
        inverse_kinematics(np.array([0.1, np.nan]), np.array([-0.5, -0.5]), clamp=clamp)
    with pytest.raises(UnreachableTargetError, match="inf"):
        inverse_kinematics(torch.tensor([np.inf]), torch.tensor([-0.5]), clamp=clamp)
    with pytest.raises(ValueError, match="nan"):
        joint_angle(np.array([0.23, np.nan]), KNEE_CYLINDER, clamp=clamp)


def test_boundary_points_are_reachable_without_clamp():
    """Exactly straight / exactly folded (rounding noise at the boundary is not an error)."""
    for q2 in (0.0, math.pi):
        for q1 in (-2.0, 0.0, 0.7, 3.0):
            x, z = forward_kinematics(q1, q2, l1=0.4, l2=0.25)
            q1b, q2b = inverse_kinematics(x, z, l1=0.4, l2=0.25)
            np.testing.assert_allclose(forward_kinematics(q1b, q2b, l1=0.4, l2=0.25), (x, z),
                                       atol=1e-9)


def test_clamp_projects_radially_onto_annulus():
    l1, l2 = 0.40, 0.25
    x = np.array([1.0, -0.3, 0.0, 0.01, 0.0, 0.0])
    z = np.array([0.5, -2.0, 0.0, 0.02, 0.05, -0.3])
    q1, q2 = inverse_kinematics(x, z, l1=l1, l2=l2, clamp=True)
    assert np.all(np.isfinite(q1)) and np.all(np.isfinite(q2))
    xf, zf = forward_kinematics(q1, q2, l1=l1, l2=l2)
    r_in, r_out = np.hypot(x, z), np.hypot(xf, zf)
    r_expected = np.clip(r_in, l1 - l2, l1 + l2)
    np.testing.assert_allclose(r_out, r_expected, atol=1e-9)
    nz = r_in > 0
    # Direction kept (cross product zero, same side).
    np.testing.assert_allclose(x[nz] * zf[nz] - z[nz] * xf[nz], 0.0, atol=1e-9)
    assert np.all(x[nz] * xf[nz] + z[nz] * zf[nz] > 0)
    # r = 0 goes straight down; reachable points are untouched.
    np.testing.assert_allclose((xf[2], zf[2]), (0.0, -(l1 - l2)), atol=1e-9)
    np.testing.assert_allclose((xf[-1], zf[-1]), (0.0, -0.3), atol=1e-9)
    # Straight leg on the outer boundary, folded on the inner one.
    np.testing.assert_allclose(q2[:2], 0.0, atol=1e-6)
    np.testing.assert_allclose(q2[2:5], np.pi, atol=1e-6)


def test_clamp_equal_links_at_hip_is_finite():
    q1, q2 = inverse_kinematics(np.zeros(3), np.zeros(3), clamp=True)
    assert np.all(np.isfinite(q1)) and np.all(np.isfinite(q2))
    qt1, qt2 = inverse_kinematics(torch.zeros(3), torch.zeros(3), clamp=True)
    assert torch.isfinite(qt1).all() and torch.isfinite(qt2).all()


# ----------------------------------------------------------------------------- cylinders
@pytest.mark.parametrize("name", GEOMS)
def test_cylinder_round_trip_and_stroke(name):
    g = GEOMS[name]
    q_lo, q_hi = joint_range(g)
    q = np.linspace(q_lo, q_hi, 2001)
    length = cylinder_length(q, g)
    assert np.all(length >= g.l_min - 1e-12) and np.all(length <= g.l_max + 1e-12)
    np.testing.assert_allclose(length[[0, -1]], (g.l_min, g.l_max), atol=1e-12)
    assert np.all(np.diff(length) > 0)  # monotonic branch
    np.testing.assert_allclose(joint_angle(length, g), q, atol=1e-9)
    theta = q + g.phi0
    assert np.all((theta > 0) & (theta < np.pi))


@FAST
@given(name=st.sampled_from(list(GEOMS)), u=st.floats(0.0, 1.0))
def test_joint_angle_inverts_cylinder_length(name, u):
    g = GEOMS[name]
    length = g.l_min + u * (g.l_max - g.l_min)
    q = joint_angle(length, g)
    assert cylinder_length(q, g) == pytest.approx(length, abs=1e-12)


@pytest.mark.parametrize("name", GEOMS)
def test_moment_arm_is_dl_dq_and_large_enough(name):
    g = GEOMS[name]
    q_lo, q_hi = joint_range(g)
    q = np.linspace(q_lo, q_hi, 2001)
    h = 1e-6
    fd = (cylinder_length(q + h, g) - cylinder_length(q - h, g)) / (2 * h)
    r = moment_arm(q, g)
    np.testing.assert_allclose(r, fd, atol=1e-9)
    assert r.min() >= MIN_MOMENT_ARM
    r_min, r_max = moment_arm_range(g)
    assert r_min == pytest.approx(r.min(), abs=1e-9)
    assert r_max == pytest.approx(r.max(), abs=1e-6)
    np.testing.assert_allclose(cylinder_velocity(q, 0.5, g), 0.5 * r)


def test_joint_ranges_are_useful():
    (h_lo, h_hi), (k_lo, k_hi) = joint_limits()
    assert math.degrees(k_hi - k_lo) >= 100.0
    assert 0.0 < k_lo and k_hi < math.pi  # knee flexion, clear of the straight-knee singularity
    assert math.degrees(k_lo) >= 10.0
    assert h_lo < 0.0 < h_hi  # hip includes the leg straight down and extends both ways
    assert math.degrees(h_lo) <= -45.0 and math.degrees(h_hi) >= 40.0
    assert joint_limits(KNEE_CYLINDER, HIP_CYLINDER).hip == (k_lo, k_hi)


def test_default_geometry_numbers_are_documented():
    """The module docstring's table must match the code."""
    doc = K.__doc__
    for g in (HIP_CYLINDER, KNEE_CYLINDER):
        lo, hi = joint_range(g)
        r_lo, r_hi = moment_arm_range(g)
        for number in (f"{math.degrees(lo):+.1f}", f"{math.degrees(hi):+.1f}", f"{r_lo * 1e3:.1f}",
                       f"{r_hi * 1e3:.1f}", f"{g.a:.3f}", f"{g.b:.3f}",
                       f"{math.degrees(g.phi0):.1f}"):
            assert number in doc, number


def test_joint_angle_outside_stroke_raises_or_clamps():
    g = KNEE_CYLINDER
    with pytest.raises(ValueError, match="0.3"):
        joint_angle(0.3, g)
    with pytest.raises(ValueError, match="0.15"):
        joint_angle(np.array([0.22, 0.15]), g)
    q_lo, q_hi = joint_range(g)
    np.testing.assert_allclose(joint_angle(np.array([0.15, 0.3]), g, clamp=True), (q_lo, q_hi),
                               atol=1e-12)


def test_invalid_geometry_rejected():
    with pytest.raises(ValueError):
        CylinderGeometry(a=0.1, b=0.036, phi0=0.0)  # a + b < l_max: stroke unreachable
    with pytest.raises(ValueError):
        CylinderGeometry(a=-0.2, b=0.036, phi0=0.0)
    with pytest.raises(ValueError):
        CylinderGeometry(a=0.232, b=0.036, phi0=0.0, l_min=0.3, l_max=0.25)


# ----------------------------------------------------------------------------- types / torch
def test_float_in_float_out():
    x, z = forward_kinematics(0.1, 0.4)
    assert isinstance(x, float) and isinstance(z, float)
    q1, q2 = inverse_kinematics(x, z)
    assert isinstance(q1, float) and isinstance(q2, float)
    assert isinstance(cylinder_length(0.3, KNEE_CYLINDER), float)
    assert isinstance(joint_angle(0.23, KNEE_CYLINDER), float)
    assert isinstance(moment_arm(0.3, KNEE_CYLINDER), float)


def test_broadcasting_shapes():
    q1 = np.zeros((3, 1))
    q2 = np.linspace(0.5, 1.5, 4)
    x, z = forward_kinematics(q1, q2)
    assert x.shape == z.shape == (3, 4)
    assert jacobian(q1, q2).shape == (3, 4, 2, 2)
    q1b, q2b = inverse_kinematics(x, z)
    assert q1b.shape == (3, 4)
    assert forward_kinematics(torch.zeros(5, 1, dtype=torch.float64),
                              torch.ones(7, dtype=torch.float64))[0].shape == (5, 7)
    assert cylinder_length(np.zeros((2, 3)), HIP_CYLINDER).shape == (2, 3)


def test_torch_matches_numpy_and_keeps_dtype():
    rng = np.random.default_rng(3)
    q1 = rng.uniform(-1.0, 0.8, 64)
    q2 = rng.uniform(0.4, 2.3, 64)
    x_np, z_np = forward_kinematics(q1, q2)
    x_t, z_t = forward_kinematics(torch.tensor(q1), torch.tensor(q2))
    assert isinstance(x_t, torch.Tensor) and x_t.dtype == torch.float64
    np.testing.assert_allclose(x_t.numpy(), x_np, atol=1e-12)
    np.testing.assert_allclose(z_t.numpy(), z_np, atol=1e-12)
    q1_t, q2_t = inverse_kinematics(x_t, z_t)
    np.testing.assert_allclose(np.stack([q1_t.numpy(), q2_t.numpy()]),
                               np.stack(inverse_kinematics(x_np, z_np)), atol=1e-12)
    np.testing.assert_allclose(jacobian(torch.tensor(q1), torch.tensor(q2)).numpy(),
                               jacobian(q1, q2), atol=1e-12)
    length_t = cylinder_length(torch.tensor(q2), KNEE_CYLINDER)
    np.testing.assert_allclose(length_t.numpy(), cylinder_length(q2, KNEE_CYLINDER), atol=1e-12)
    q_t = joint_angle(length_t, KNEE_CYLINDER, clamp=True)
    np.testing.assert_allclose(q_t.numpy(),
                               joint_angle(cylinder_length(q2, KNEE_CYLINDER), KNEE_CYLINDER,
                                           clamp=True), atol=1e-12)
    # float32 in -> float32 out, mixed with python floats.
    x32, _ = forward_kinematics(torch.tensor([0.1, 0.2], dtype=torch.float32), 0.5)
    assert x32.dtype == torch.float32
    q32, _ = inverse_kinematics(torch.tensor([0.1], dtype=torch.float32), -0.5)
    assert q32.dtype == torch.float32
    assert (moment_arm(torch.tensor([0.5], dtype=torch.float32), KNEE_CYLINDER).dtype
            == torch.float32)


def test_torch_float32_straight_leg_is_not_unreachable():
    x, z = forward_kinematics(torch.tensor([0.3, -1.0], dtype=torch.float32),
                              torch.zeros(2, dtype=torch.float32))
    q1, q2 = inverse_kinematics(x, z)
    assert torch.isfinite(q1).all() and torch.isfinite(q2).all()


def test_torch_gradients_flow():
    q1 = torch.tensor([0.1, -0.4, 0.6], dtype=torch.float64, requires_grad=True)
    q2 = torch.tensor([0.9, 1.5, 0.5], dtype=torch.float64, requires_grad=True)
    x, z = forward_kinematics(q1, q2)
    # d(IK)/d(p) must be J^-1: check by differentiating IK(FK(q)) == q -> identity.
    q1b, q2b = inverse_kinematics(x, z)
    (g1,) = torch.autograd.grad(q1b.sum(), q1, retain_graph=True)
    np.testing.assert_allclose(g1.numpy(), 1.0, atol=1e-9)
    (g2,) = torch.autograd.grad(q2b.sum(), q2, retain_graph=True)
    np.testing.assert_allclose(g2.numpy(), 1.0, atol=1e-9)
    (g12,) = torch.autograd.grad(q1b.sum(), q2)
    np.testing.assert_allclose(g12.numpy(), 0.0, atol=1e-9)
    # d(length)/dq through autograd equals the moment arm (sign convention).
    q = torch.linspace(*joint_range(KNEE_CYLINDER), 11, dtype=torch.float64, requires_grad=True)
    (dl,) = torch.autograd.grad(cylinder_length(q, KNEE_CYLINDER).sum(), q)
    np.testing.assert_allclose(dl.numpy(), moment_arm(q.detach(), KNEE_CYLINDER).numpy(),
                               atol=1e-12)
    length = torch.tensor([0.21, 0.25], dtype=torch.float64, requires_grad=True)
    (dq,) = torch.autograd.grad(joint_angle(length, HIP_CYLINDER).sum(), length)
    q_at = joint_angle(length.detach(), HIP_CYLINDER)
    np.testing.assert_allclose(dq.numpy(), 1.0 / moment_arm(q_at, HIP_CYLINDER).numpy(), rtol=1e-9)
