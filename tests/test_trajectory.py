"""Tests for hydraulic_hop.physics.trajectory (quintic segments, paper A's swing and stance;
docs/design.md, 3)."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from hydraulic_hop.physics.trajectory import (
    QuinticSegment,
    minimum_jerk_blend,
    segment_from_state,
    stance_reference,
    stance_velocity,
    swing_reference,
    swing_velocity,
)

FAST = settings(max_examples=150, deadline=None)
TOL = 1e-9

pos = st.floats(-2.0, 2.0)
vel = st.floats(-5.0, 5.0)
acc = st.floats(-50.0, 50.0)
dur = st.floats(0.05, 2.0)
vec2 = lambda elem: st.tuples(elem, elem).map(np.array)  # noqa: E731


def blend(s):
    return 6 * s**5 - 15 * s**4 + 10 * s**3


def blend_dot(s):
    return 30 * s**4 - 60 * s**3 + 30 * s**2


# ----------------------------------------------------------------------------- blend
def test_minimum_jerk_blend_values_and_derivatives():
    s = np.linspace(-0.2, 1.2, 57)
    np.testing.assert_allclose(minimum_jerk_blend(s), blend(s), atol=1e-12)
    assert minimum_jerk_blend(0.0) == 0.0 and minimum_jerk_blend(1.0) == 1.0
    assert minimum_jerk_blend(0.5) == pytest.approx(0.5)
    h = 1e-6
    for order in (1, 2, 3):
        fd = (minimum_jerk_blend(s + h, order - 1) - minimum_jerk_blend(s - h, order - 1)) / (2 * h)
        np.testing.assert_allclose(minimum_jerk_blend(s, order), fd, atol=1e-5)
    for order in (1, 2):  # zero velocity and acceleration at both ends
        assert (minimum_jerk_blend(0.0, order) == 0.0
                and minimum_jerk_blend(1.0, order) == pytest.approx(0.0, abs=1e-12))
    with pytest.raises(ValueError):
        minimum_jerk_blend(0.5, 4)


# ----------------------------------------------------------------------------- quintic segment
@FAST
@given(p0=vec2(pos), v0=vec2(vel), a0=vec2(acc), p1=vec2(pos), v1=vec2(vel), a1=vec2(acc), T=dur)
def test_segment_boundary_conditions(p0, v0, a0, p1, v1, a1, T):
    seg = QuinticSegment(p0, v0, a0, p1, v1, a1, T)
    for t, (p, v, a) in ((0.0, (p0, v0, a0)), (T, (p1, v1, a1))):
        pe, ve, ae = seg.evaluate(t)
        np.testing.assert_allclose(pe, p, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(ve, v, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(ae, a, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(seg.position(t), pe)
        np.testing.assert_allclose(seg.velocity(t), ve)
        np.testing.assert_allclose(seg.acceleration(t), ae)


def test_segment_boundary_conditions_batched_durations():
    rng = np.random.default_rng(0)
    n = 200
    p0, p1 = rng.uniform(-2, 2, (2, n, 2))
    v0, v1 = rng.uniform(-5, 5, (2, n, 2))
    a0, a1 = rng.uniform(-50, 50, (2, n, 2))
    T = rng.uniform(0.05, 2.0, n)
    seg = QuinticSegment(p0, v0, a0, p1, v1, a1, T)
    assert seg.batch_shape == (n,) and seg.dim == 2
    for t, want in ((np.zeros(n), (p0, v0, a0)), (T, (p1, v1, a1))):
        for got, exp in zip(seg.evaluate(t), want):
            np.testing.assert_allclose(got, exp, rtol=TOL, atol=TOL)


@FAST
@given(p0=vec2(pos), p1=vec2(pos), T=dur, u=st.floats(0.0, 1.0))
def test_segment_rest_to_rest_is_paper_blend(p0, p1, T, u):
    seg = QuinticSegment(p0, 0.0, 0.0, p1, 0.0, 0.0, T)
    t = u * T
    np.testing.assert_allclose(seg.position(t), p0 + (p1 - p0) * blend(u), atol=1e-12)
    np.testing.assert_allclose(seg.velocity(t), (p1 - p0) * blend_dot(u) / T, atol=1e-9)


def test_segment_derivatives_are_consistent():
    rng = np.random.default_rng(1)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 4, 2))
    T = np.array([0.3, 0.7, 1.0, 1.9])
    seg = QuinticSegment(p0, v0, a0, p1, v1, a1, T, out_of_range="extrapolate")
    t = 0.37 * T
    h = 1e-6
    np.testing.assert_allclose(seg.velocity(t),
                               (seg.position(t + h) - seg.position(t - h)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(seg.acceleration(t),
                               (seg.velocity(t + h) - seg.velocity(t - h)) / (2 * h), atol=1e-5)


def test_sample_many_times_matches_pointwise():
    rng = np.random.default_rng(2)
    p0, v0, a0, p1, v1 = rng.normal(size=(5, 3, 2))
    T = np.array([0.2, 0.5, 1.0])
    seg = segment_from_state(p0, v0, a0, p1, v1, T)
    times = np.linspace(0.0, 0.2, 9)
    P, V, A = seg.sample(times)
    assert P.shape == V.shape == A.shape == (3, 9, 2)
    for i, t in enumerate(times):
        np.testing.assert_allclose(P[:, i], seg.position(t), atol=1e-14)
        np.testing.assert_allclose(V[:, i], seg.velocity(t), atol=1e-12)
        np.testing.assert_allclose(A[:, i], seg.acceleration(t), atol=1e-10)
    # Per-segment time grids (..., N): each segment sampled over its own [0, T].
    grids = T[:, None] * np.linspace(0.0, 1.0, 5)
    P, V, A = seg.sample(grids)
    np.testing.assert_allclose(P[:, -1], p1, atol=TOL)
    np.testing.assert_allclose(V[:, -1], v1, atol=TOL)
    np.testing.assert_allclose(A[:, -1], 0.0, atol=1e-8)  # a_end defaults to zero
    np.testing.assert_allclose(P[:, 0], p0, atol=TOL)
    np.testing.assert_allclose(A[:, 0], a0, atol=TOL)


def test_out_of_range_policies():
    p0, v0, a0 = np.array([0.0, 0.0]), np.array([1.0, -1.0]), np.array([0.0, 2.0])
    p1, v1, a1 = np.array([1.0, 2.0]), np.array([0.5, 0.5]), np.array([-1.0, 0.0])
    clip = QuinticSegment(p0, v0, a0, p1, v1, a1, 0.5)
    for t, want in ((-0.1, (p0, v0, a0)), (0.9, (p1, v1, a1))):  # boundary state held
        for got, exp in zip(clip.evaluate(t), want):
            np.testing.assert_allclose(got, exp, atol=TOL)
    strict = QuinticSegment(p0, v0, a0, p1, v1, a1, 0.5, out_of_range="raise")
    strict.position(0.5 * (1 + 1e-12))  # rounding slack is accepted
    with pytest.raises(ValueError, match="0.9"):
        strict.position(0.9)
    with pytest.raises(ValueError, match="-0.1"):
        strict.sample(np.array([0.0, -0.1]))
    extra = QuinticSegment(p0, v0, a0, p1, v1, a1, 0.5, out_of_range="extrapolate")
    assert not np.allclose(extra.position(0.9), p1)
    with pytest.raises(ValueError):
        QuinticSegment(p0, v0, a0, p1, v1, a1, 0.5, out_of_range="wrap")


@pytest.mark.parametrize("bad", [0.0, -0.25, float("nan"), np.array([0.5, 0.0])])
def test_nonpositive_duration_raises(bad):
    p = np.zeros((2, 2))
    with pytest.raises(ValueError, match="> 0"):
        QuinticSegment(p, p, p, p + 1, p, p, bad)
    with pytest.raises(ValueError, match="T_sw"):
        swing_reference(0.1, bad, 0.0, -0.6, 0.1, -0.6, -0.4)
    with pytest.raises(ValueError, match="T_st"):
        stance_reference(0.1, bad, 0.1, -0.1, -0.6)


def test_nonpositive_duration_message_names_value():
    with pytest.raises(ValueError, match=r"-0\.25"):
        QuinticSegment(0.0 * np.ones(2), 0.0, 0.0, np.ones(2), 0.0, 0.0, -0.25)
    with pytest.raises(ValueError, match=r"-1\.5"):
        swing_reference(0.1, -1.5, 0.0, -0.6, 0.1, -0.6, -0.4)


def test_torch_segment_matches_numpy_and_differentiates():
    rng = np.random.default_rng(3)
    vals = rng.normal(size=(6, 5, 2))
    T = rng.uniform(0.1, 1.0, 5)
    seg_np = QuinticSegment(*vals, T)
    tv = [torch.tensor(v) for v in vals]
    tv[3].requires_grad_(True)  # p1
    seg_t = QuinticSegment(*tv, torch.tensor(T))
    times = np.linspace(0.0, 0.1, 7)
    for got, exp in zip(seg_t.sample(torch.tensor(times)), seg_np.sample(times)):
        assert isinstance(got, torch.Tensor) and got.dtype == torch.float64
        np.testing.assert_allclose(got.detach().numpy(), exp, atol=1e-12)
    t_mid = torch.tensor(0.5 * T)
    p_mid = seg_t.position(t_mid)
    (grad,) = torch.autograd.grad(p_mid.sum(), tv[3])
    # d p(s) / d p1 = B(s) for every coefficient set (the p1 terms are 10, -15, 6 s^k).
    np.testing.assert_allclose(grad.numpy(), blend(0.5), atol=1e-12)
    # float32 kept; python-float time works with a torch segment.
    seg32 = QuinticSegment(torch.zeros(2), torch.zeros(2), torch.zeros(2), torch.ones(2),
                           torch.zeros(2), torch.zeros(2), 1.0)
    assert seg32.position(0.5).dtype == torch.float32


# --------------------------------------------------------------------------- paper A swing / stance
swing_args = st.tuples(dur, pos, pos, pos, pos, st.floats(-1.0, 1.0))


@FAST
@given(args=swing_args)
def test_swing_apex_endpoints_and_continuity(args):
    T, x0, z0, xf, zf, zp = args
    x, z = swing_reference(0.5 * T, T, x0, z0, xf, zf, zp)
    assert z == pytest.approx(zp, abs=1e-12)
    assert x == pytest.approx(0.5 * (x0 + xf), abs=1e-12)
    vx, vz = swing_velocity(0.5 * T, T, x0, z0, xf, zf, zp)
    assert vz == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(swing_reference(0.0, T, x0, z0, xf, zf, zp), (x0, z0), atol=1e-12)
    np.testing.assert_allclose(swing_reference(T, T, x0, z0, xf, zf, zp), (xf, zf), atol=1e-12)
    np.testing.assert_allclose(swing_velocity(np.array([0.0, T]), T, x0, z0, xf, zf, zp), 0.0,
                               atol=1e-12)
    # Continuity of value and velocity across s = 0.5 (left and right limits).
    eps = 1e-10 * T  # |dx| <= max|v| * 2 eps stays far below the tolerance
    left = swing_reference(0.5 * T - eps, T, x0, z0, xf, zf, zp)
    right = swing_reference(0.5 * T + eps, T, x0, z0, xf, zf, zp)
    np.testing.assert_allclose(left, right, atol=1e-8)
    vleft = swing_velocity(0.5 * T - eps, T, x0, z0, xf, zf, zp)
    vright = swing_velocity(0.5 * T + eps, T, x0, z0, xf, zf, zp)
    np.testing.assert_allclose(vleft, vright, atol=1e-6)


@FAST
@given(args=swing_args)
def test_swing_matches_general_segments(args):
    T, x0, z0, xf, zf, zp = args
    t = np.linspace(0.0, T, 41)
    x, z = swing_reference(t, T, x0, z0, xf, zf, zp)
    vx, vz = swing_velocity(t, T, x0, z0, xf, zf, zp)
    ax, az = swing_reference(t, T, x0, z0, xf, zf, zp, derivative=2)
    seg_x = QuinticSegment(np.array([x0]), 0.0, 0.0, np.array([xf]), 0.0, 0.0, T)
    px, pvx, pax = seg_x.sample(t)
    np.testing.assert_allclose(x, px[:, 0], atol=1e-12)
    np.testing.assert_allclose(vx, pvx[:, 0], atol=1e-9)
    np.testing.assert_allclose(ax, pax[:, 0], atol=1e-7)
    # z: two rest-to-rest segments of T/2 each, through the peak z_p.
    up = QuinticSegment(np.array([z0]), 0.0, 0.0, np.array([zp]), 0.0, 0.0, 0.5 * T)
    down = QuinticSegment(np.array([zp]), 0.0, 0.0, np.array([zf]), 0.0, 0.0, 0.5 * T)
    first = t < 0.5 * T
    pu, vu, au = up.sample(t)
    pd, vd, ad = down.sample(t - 0.5 * T)
    np.testing.assert_allclose(z, np.where(first, pu[:, 0], pd[:, 0]), atol=1e-12)
    np.testing.assert_allclose(vz, np.where(first, vu[:, 0], vd[:, 0]), atol=1e-9)
    np.testing.assert_allclose(az, np.where(first, au[:, 0], ad[:, 0]), atol=1e-7)


def test_swing_velocity_is_derivative_of_position():
    T, x0, z0, xf, zf, zp = 0.4, -0.1, -0.6, 0.2, -0.55, -0.35
    t = np.linspace(0.01, 0.39, 50)
    h = 1e-7
    xp, zp_ = swing_reference(t + h, T, x0, z0, xf, zf, zp)
    xm, zm = swing_reference(t - h, T, x0, z0, xf, zf, zp)
    vx, vz = swing_velocity(t, T, x0, z0, xf, zf, zp)
    np.testing.assert_allclose(vx, (xp - xm) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(vz, (zp_ - zm) / (2 * h), atol=1e-6)
    # Outside the phase the end states are held.
    np.testing.assert_allclose(swing_reference(np.array([-0.1, 0.5]), T, x0, z0, xf, zf, zp),
                               [[x0, xf], [z0, zf]])
    np.testing.assert_allclose(swing_velocity(np.array([-0.1, 0.5]), T, x0, z0, xf, zf, zp), 0.0)


@FAST
@given(T=dur, x0=pos, xf=pos, zf=pos, u=st.floats(0.0, 1.0))
def test_stance_as_written_in_paper(T, x0, xf, zf, u):
    t = u * T
    x, z = stance_reference(t, T, x0, xf, zf)
    assert z == zf
    assert x == pytest.approx(blend(u) * (x0 - xf) + xf, abs=1e-12)
    vx, vz = stance_velocity(t, T, x0, xf, zf)
    assert vz == 0.0
    assert vx == pytest.approx(blend_dot(u) * (x0 - xf) / T, abs=1e-9)
    # Runs from xf at t = 0 to x0 at t = T (paper A's stance, as written).
    assert stance_reference(0.0, T, x0, xf, zf)[0] == pytest.approx(xf, abs=1e-12)
    assert stance_reference(T, T, x0, xf, zf)[0] == pytest.approx(x0, abs=1e-12)
    seg = QuinticSegment(np.array([xf]), 0.0, 0.0, np.array([x0]), 0.0, 0.0, T)
    assert x == pytest.approx(float(seg.position(t)[0]), abs=1e-12)


def test_swing_and_stance_torch_matches_numpy():
    T, x0, z0, xf, zf, zp = 0.3, -0.05, -0.62, 0.15, -0.6, -0.4
    t = np.linspace(-0.05, 0.35, 33)
    tt = torch.tensor(t, requires_grad=True)
    for d in (0, 1, 2):
        got = swing_reference(tt, T, x0, z0, xf, zf, zp, derivative=d)
        exp = swing_reference(t, T, x0, z0, xf, zf, zp, derivative=d)
        for g, e in zip(got, exp):
            assert isinstance(g, torch.Tensor)
            np.testing.assert_allclose(g.detach().numpy(), e, atol=1e-12)
        got = stance_reference(tt, T, x0, xf, zf, derivative=d)
        exp = stance_reference(t, T, x0, xf, zf, derivative=d)
        for g, e in zip(got, exp):
            np.testing.assert_allclose(g.detach().numpy(), e, atol=1e-12)
    x, z = swing_reference(tt, T, x0, z0, xf, zf, zp)
    (dzdt,) = torch.autograd.grad(z.sum(), tt)
    np.testing.assert_allclose(dzdt.numpy(), swing_velocity(t, T, x0, z0, xf, zf, zp)[1], atol=1e-9)


def test_swing_batched_broadcasting():
    t = np.linspace(0.0, 0.4, 5)[:, None]  # (5, 1) times
    zp = np.array([-0.45, -0.35, -0.25])  # (3,) peak heights
    x, z = swing_reference(t, 0.4, 0.0, -0.6, 0.1, -0.6, zp)
    assert x.shape == z.shape == (5, 3)
    np.testing.assert_allclose(z[2], zp, atol=1e-12)
    assert math.isclose(float(x[2, 0]), 0.05, abs_tol=1e-12)
