"""Valve-controlled asymmetric cylinder model (hydraulic_hop.physics.hydraulics; docs/design.md,
1a)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydraulics_reference import simulate_mass_load_radau
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq, fsolve

from hydraulic_hop.physics.hydraulics import (
    HydraulicConfig,
    HydraulicCylinders,
    balanced_pressures,
    chamber_volumes,
    hydraulic_stiffness,
    min_stable_mass,
    signed_sqrt,
    simulate_mass_load,
    valve_flows,
)
from hydraulic_hop.physics.kinematics import STROKE_MAX, STROKE_MIN
from hydraulic_hop.validation import ConfigError

CFG = HydraulicConfig()
DT = 5e-4  # s, the physics step the environment uses
G = 9.81


def _cmp(coarse, fine, cfg=CFG):
    """Max position error / motion range and max pressure error / (ps - pt) on the coarse grid."""
    stride = int(round(coarse.dt / fine.dt))
    motion = fine.x.max() - fine.x.min()
    ex = np.abs(coarse.x - fine.x[::stride]).max() / motion
    ep = max(np.abs(coarse.pressure_a - fine.pressure_a[::stride]).max(),
             np.abs(coarse.pressure_b - fine.pressure_b[::stride]).max())
    return ex, ep / (cfg.supply_pressure - cfg.tank_pressure)


# --------------------------------------------------------------------------------- parameters


def test_defaults_are_the_hyq_class_set():
    assert CFG.stroke_min == STROKE_MIN and CFG.stroke_max == STROKE_MAX
    assert CFG.stroke == pytest.approx(0.060)
    assert CFG.AA == pytest.approx(math.pi / 4 * 0.016 ** 2, rel=1e-12)  # 2.011e-4 m^2
    assert CFG.AB == pytest.approx(math.pi / 4 * (0.016 ** 2 - 0.010 ** 2), rel=1e-12)
    assert CFG.AA == pytest.approx(2.0106e-4, rel=1e-4)
    assert CFG.AB == pytest.approx(1.2252e-4, rel=1e-4)
    # rated 7.5 L/min at 70 bar *total* valve drop = 35 bar per metering edge
    assert CFG.Kv == pytest.approx(7.5 / 60000 / math.sqrt(3.5e6), rel=1e-12)
    assert CFG.Kv == pytest.approx(6.6815e-8, rel=1e-4)


def test_kv_reproduces_rated_flow_at_rated_drop():
    # Rating test of a 4-way servo valve: ports A and B short-circuited (no load), full
    # opening, 70 bar between P and T.  Both edges then see 35 bar and pass the rated flow.
    cfg = HydraulicConfig(supply_pressure=7.1e6, tank_pressure=0.1e6)
    p_mid = 0.5 * (cfg.supply_pressure + cfg.tank_pressure)
    qa, qb = valve_flows(cfg, 1.0, p_mid, p_mid)
    assert float(qa) == pytest.approx(7.5 / 60000, rel=1e-4)
    assert float(qb) == pytest.approx(7.5 / 60000, rel=1e-4)
    # the short-circuit pressure really is where the two edges pass the same flow
    p_eq = brentq(lambda p: float(np.subtract(*valve_flows(cfg, 1.0, p, p))), 0.2e6, 7.0e6)
    assert p_eq == pytest.approx(p_mid, rel=1e-9)
    # reversed spool: same magnitude, opposite sign (P -> B, A -> T)
    qa_n, qb_n = valve_flows(cfg, -1.0, p_mid, p_mid)
    assert float(qa_n) == pytest.approx(-7.5 / 60000, rel=1e-4)
    assert float(qb_n) == pytest.approx(-7.5 / 60000, rel=1e-4)
    # half opening: half the flow
    assert float(valve_flows(cfg, 0.5, p_mid, p_mid)[0]) == pytest.approx(7.5 / 120000, rel=1e-4)
    # "per_edge" convention puts the whole rated drop on one edge
    per_edge = HydraulicConfig(rated_drop_convention="per_edge")
    assert per_edge.Kv * math.sqrt(7e6) == pytest.approx(7.5 / 60000, rel=1e-12)
    # at 16 MPa supply the no-load flow is 11.3 L/min
    qa16, _ = valve_flows(CFG, 1.0, 8.05e6, 8.05e6)
    assert float(qa16) * 60000 == pytest.approx(7.5 * math.sqrt(7.95 / 3.5), rel=1e-4)


def test_signed_sqrt_is_regularized_only_near_zero():
    dl = CFG.laminar_pressure
    d = np.array([-3.5e6, -1e5, 1e5, 3.5e6])
    assert np.allclose(signed_sqrt(d, dl), np.sign(d) * np.sqrt(np.abs(d)), rtol=0.01)
    assert np.allclose(signed_sqrt(d[[0, 3]], dl), np.sign(d[[0, 3]]) * np.sqrt(3.5e6),
                       rtol=1e-5)
    # finite slope 1/sqrt(dl) through zero instead of an infinite one
    eps = 1e-3
    slope = (signed_sqrt(eps, dl) - signed_sqrt(-eps, dl)) / (2 * eps)
    assert slope == pytest.approx(1 / math.sqrt(dl), rel=1e-6)


def test_balanced_reset_pressures():
    pa, pb = balanced_pressures(CFG, 0.0)
    assert float(pa + pb) == pytest.approx(CFG.supply_pressure + CFG.tank_pressure)
    assert float(pa * CFG.AA - pb * CFG.AB) == pytest.approx(0.0, abs=1e-6)
    assert CFG.tank_pressure < pa < pb < CFG.supply_pressure  # 6.10 / 10.00 MPa
    cyl = HydraulicCylinders(CFG, (3, 2))
    load = np.array([[200.0, -300.0], [0.0, 1000.0], [-50.0, 10.0]])
    cyl.reset(np.full((3, 2), 0.03), load_force=load)
    assert np.allclose(cyl.force, load, atol=1e-6)
    assert np.all(cyl.spool == 0.0) and np.all(cyl.spool_velocity == 0.0)
    # masked reset (per-env mask) touches only env 1
    cyl.set_state(pressure_a=1e6, pressure_b=2e6, spool=0.3)
    cyl.reset(np.full((3, 2), 0.03), mask=[False, True, False], load_force=load)
    assert np.allclose(cyl.pressure_a[[0, 2]], 1e6) and np.allclose(cyl.spool[[0, 2]], 0.3)
    assert np.allclose(cyl.force[1], load[1], atol=1e-6) and np.all(cyl.spool[1] == 0.0)
    # a load beyond what the areas can hold is clamped to the pressure range
    pa, pb = balanced_pressures(CFG, 1e5)
    assert float(pa) == CFG.supply_pressure and float(pb) == CFG.tank_pressure


# --------------------------------------------------------------------------------------- spool


@pytest.mark.parametrize("dt", [5e-4, 1e-3])
def test_spool_step_response_matches_second_order(dt):
    u = np.array([0.5, -0.3, 0.9, 0.0])
    cyl = HydraulicCylinders(CFG, (4,))
    wn = 2 * math.pi * CFG.spool_frequency_hz
    z = CFG.spool_damping
    wd = wn * math.sqrt(1 - z * z)
    n = int(round(0.05 / dt))
    err = 0.0
    peak = np.zeros(4)
    for k in range(n):
        cyl.step(u, np.full(4, 0.03), np.zeros(4), dt)
        t = (k + 1) * dt  # step() advances the spool over the coming step
        ref = u * (1 - math.exp(-z * wn * t) * (math.cos(wd * t)
                                                + z / math.sqrt(1 - z * z) * math.sin(wd * t)))
        err = max(err, float(np.max(np.abs(cyl.spool - ref)[:3] / np.abs(u[:3]))))
        peak = np.maximum(peak, np.abs(cyl.spool))
    assert err < 0.01
    # 4.6 % overshoot of a zeta = 0.7 second-order system; spool settled at the command
    assert peak[:3] / np.abs(u[:3]) == pytest.approx(
        [1 + math.exp(-math.pi * z / math.sqrt(1 - z * z))] * 3, rel=2e-3)
    assert np.allclose(cyl.spool, u, atol=1e-4)


def test_spool_is_clipped_to_full_opening():
    cyl = HydraulicCylinders(CFG, (2,))
    top = []
    for _ in range(100):
        cyl.step(np.array([5.0, -1.0]), np.full(2, 0.03), np.zeros(2), DT)  # 5 -> clipped to 1
        top.append(cyl.spool.copy())
    top = np.array(top)
    assert top[:, 0].max() == 1.0 and top[:, 1].min() == -1.0
    assert np.all(np.abs(top) <= 1.0)


# ---------------------------------------------------------------------------------- steady flow


def _blocked_steady(cfg, xv):
    """Exact steady pressures of a blocked piston (x' = 0) at spool xv: QA = leak = QB."""
    def res(p):
        qa, qb = valve_flows(cfg, xv, p[0], p[1])
        leak = cfg.leakage * (p[0] - p[1])
        return [float(qa) - leak, float(qb) - leak]
    return fsolve(res, [0.5 * cfg.supply_pressure] * 2, xtol=1e-13)


def test_blocked_piston_pressures_settle_to_supply_and_tank():
    cyl = HydraulicCylinders(CFG, (2,))
    x = np.full(2, 0.03)
    for _ in range(int(0.05 / DT)):
        cyl.step(np.array([1.0, -1.0]), x, np.zeros(2), DT)
    ps, pt = CFG.supply_pressure, CFG.tank_pressure
    # spool +1: A at supply, B at tank (less the tiny drops that pass the piston leakage)
    tol = 1e-3 * (ps - pt)
    assert cyl.pressure_a[0] == pytest.approx(ps, abs=tol)
    assert cyl.pressure_b[0] == pytest.approx(pt, abs=tol)
    assert cyl.pressure_a[1] == pytest.approx(pt, abs=tol)
    assert cyl.pressure_b[1] == pytest.approx(ps, abs=tol)
    for i, xv in enumerate((1.0, -1.0)):
        pa, pb = _blocked_steady(CFG, xv)
        assert cyl.pressure_a[i] == pytest.approx(pa, abs=10.0)
        assert cyl.pressure_b[i] == pytest.approx(pb, abs=10.0)
    # the only flow left is the leakage across the piston, delivered by the pump
    assert cyl.supply_flow[0] == pytest.approx(CFG.leakage * (ps - pt), rel=1e-2)
    assert cyl.force[0] == pytest.approx(cyl.pressure_a[0] * CFG.AA - cyl.pressure_b[0] * CFG.AB)


def _steady_velocity(cfg, xv, f_ext):
    """Analytic steady state of a piston moving against a constant external force."""
    def res(z):
        v, pa, pb = z[0], z[1] * 1e6, z[2] * 1e6
        qa, qb = valve_flows(cfg, xv, pa, pb)
        leak = cfg.leakage * (pa - pb)
        force = (pa * cfg.AA - pb * cfg.AB - cfg.viscous_friction * v
                 - cfg.coulomb_friction * math.tanh(v / cfg.coulomb_velocity))
        return [(float(qa) - cfg.AA * v - leak) * 1e4, (float(qb) - cfg.AB * v - leak) * 1e4,
                (force + f_ext) / 1e3]
    v, pa, pb = fsolve(res, [0.5 * np.sign(xv), 8.0, 8.0], xtol=1e-13)
    return v, pa * 1e6, pb * 1e6


@pytest.mark.parametrize("xv,f_ext", [(1.0, 0.0), (1.0, -1500.0), (0.5, -800.0), (-1.0, 500.0)])
def test_free_light_piston_reaches_orifice_steady_velocity(xv, f_ext):
    v_ref, pa_ref, pb_ref = _steady_velocity(CFG, xv, f_ext)
    # Q/A with the load pressure drop: the same velocity from the orifice equation alone
    assert abs(v_ref) == pytest.approx(
        (CFG.Kv * abs(xv) * math.sqrt(CFG.supply_pressure - pa_ref if xv > 0
                                      else pa_ref - CFG.tank_pressure)
         - CFG.leakage * (pa_ref - pb_ref) * np.sign(xv)) / CFG.AA, rel=1e-3)
    x0 = 0.002 if xv > 0 else CFG.stroke - 0.002
    res = simulate_mass_load(CFG, 0.5, lambda t, x, v: xv, 0.1, 1e-4, external_force=f_ext,
                             x0=x0)
    # velocity when the piston passes mid-stroke
    k = int(np.argmax(res.x >= 0.03) if xv > 0 else np.argmax(res.x <= 0.03))
    assert k > 0
    assert res.v[k] == pytest.approx(v_ref, rel=0.02)
    assert res.pressure_a[k] == pytest.approx(pa_ref, rel=0.02, abs=0.02 * CFG.supply_pressure)
    assert res.pressure_b[k] == pytest.approx(pb_ref, rel=0.02, abs=0.02 * CFG.supply_pressure)
    assert res.clip_count == 0


# --------------------------------------------------------------------------------------- holding


def test_closed_loop_position_hold_keeps_pressures_in_range():
    mass, x_ref = 20.0, 0.03
    disturbance = lambda t, x, v: np.where(t > 0.3, 400.0, 0.0)  # noqa: E731
    res = simulate_mass_load(CFG, mass, lambda t, x, v: np.clip(60.0 * (x_ref - x), -1, 1),
                             0.8, DT, gravity=G, external_force=disturbance, x0=x_ref)
    pt, ps = CFG.tank_pressure, CFG.supply_pressure
    for p in (res.pressure_a, res.pressure_b):
        assert p.min() >= pt and p.max() <= ps
    assert np.abs(res.x - x_ref).max() < 1e-3
    assert abs(res.x[-1] - x_ref) < 2e-4  # P loop with a stiff valve: small static error
    assert res.clip_count == 0 and np.all(res.relief_flow == 0.0)
    # holding the load: pA AA - pB AB balances m g (plus the disturbance at the end)
    f_end = res.pressure_a[-1] * CFG.AA - res.pressure_b[-1] * CFG.AB
    assert f_end == pytest.approx(mass * G - 400.0, abs=5.0)


def test_closed_valve_with_leakage_equalizes_pressures():
    mass = 20.0
    res = simulate_mass_load(CFG, mass, lambda t, x, v: 0.0, 2.5, DT, gravity=G, x0=0.03)
    pt, ps = CFG.tank_pressure, CFG.supply_pressure
    for p in (res.pressure_a, res.pressure_b):
        assert p.min() >= pt and p.max() <= ps
    # leakage across the piston equalizes the chambers; then p (AA - AB) carries the weight
    p_hold = mass * G / (CFG.AA - CFG.AB)
    assert res.pressure_a[-1] == pytest.approx(p_hold, rel=0.01)
    assert res.pressure_b[-1] == pytest.approx(p_hold, rel=0.01)
    # the oil that decompresses pushes the piston out: dx (AA - AB) = sum V dp / beta
    va, vb = chamber_volumes(CFG, 0.03)
    dv = (va * (res.pressure_a[0] - p_hold) + vb * (res.pressure_b[0] - p_hold)) / CFG.bulk_modulus
    assert res.x[-1] - res.x[0] == pytest.approx(dv / (CFG.AA - CFG.AB), rel=0.03)
    assert res.clip_count == 0


# ------------------------------------------------------------------------------------ convergence


@pytest.mark.parametrize("mass,command,x0", [(5.0, 0.5, 0.005), (20.0, 0.5, 0.005),
                                             (5.0, -0.7, 0.055)])
def test_step_response_converges_with_dt(mass, command, x0):
    run = lambda dt: simulate_mass_load(CFG, mass, lambda t, x, v: command, 0.06, dt,  # noqa
                                        gravity=G, x0=x0)
    coarse, fine = run(DT), run(DT / 10)
    assert fine.x.max() - fine.x.min() > 0.025  # a real motion, clear of the end stops
    assert 0.0 < fine.x.min() and fine.x.max() < CFG.stroke
    ex, ep = _cmp(coarse, fine)
    assert ex < 0.02 and ep < 0.02, (ex, ep)
    assert coarse.clip_count == fine.clip_count == 0


def _pressure_reference(cfg, xv, v, x0, p0, t_end):
    """Pressures of a piston driven at constant velocity, spool fixed: scipy Radau, tight."""
    from scipy.integrate import solve_ivp

    def rhs(t, p):
        x = x0 + v * t
        qa, qb = valve_flows(cfg, xv, p[0], p[1])
        leak = cfg.leakage * (p[0] - p[1])
        va, vb = chamber_volumes(cfg, x)
        return [cfg.bulk_modulus / va * (qa - cfg.AA * v - leak),
                cfg.bulk_modulus / vb * (-qb + cfg.AB * v + leak)]
    sol = solve_ivp(rhs, (0.0, t_end), p0, method="Radau", rtol=1e-11, atol=1e-3)
    return sol.y[:, -1]


def test_pressure_integrators_converge_at_their_order():
    # kinematic motion, spool held: the only error left is the pressure integrator's
    xv, v, x0, t_end = 0.3, 0.1, 0.01, 4e-3
    p0 = [float(p) for p in balanced_pressures(CFG, 0.0)]
    ref = _pressure_reference(CFG, xv, v, x0, p0, t_end)
    errors = {}
    for integrator in ("ros2", "euler"):
        cfg = HydraulicConfig(integrator=integrator)
        errors[integrator] = []
        for dt in (5e-4, 2.5e-4, 1.25e-4, 6.25e-5):
            cyl = HydraulicCylinders(cfg, ())
            cyl.set_state(pressure_a=p0[0], pressure_b=p0[1], spool=xv)
            for k in range(1, int(round(t_end / dt)) + 1):  # step k brings p to t_k
                cyl.step(xv, x0 + v * k * dt, v, dt)
            errors[integrator].append(max(abs(cyl.pressure_a - ref[0]),
                                          abs(cyl.pressure_b - ref[1])))
    rate = {k: np.log2(np.array(e[:-1]) / np.array(e[1:])) for k, e in errors.items()}
    # ROS2: second order (1.6 -> 1.7 -> 1.8 here, pre-asymptotic); Euler: first order
    assert np.all(rate["ros2"] > 1.5) and np.all(np.diff(rate["ros2"]) > 0), rate
    assert np.all((rate["euler"] > 0.9) & (rate["euler"] < 1.4)), rate
    assert np.all(np.array(errors["ros2"]) < 0.6 * np.array(errors["euler"]))
    assert errors["ros2"][0] < 2e-3 * CFG.supply_pressure  # 20 kPa at dt = 0.5 ms


def test_fine_step_matches_stiff_reference_solution():
    # the scheme converges to the solution of the ODE itself (scipy Radau at rtol 1e-8)
    cmd = lambda t, x, v: 0.5  # noqa: E731
    fine = simulate_mass_load(CFG, 5.0, cmd, 0.04, 5e-5, gravity=G, x0=0.005)
    ref = simulate_mass_load_radau(CFG, 5.0, cmd, 0.04, 5e-5, gravity=G, x0=0.005)
    ex, ep = _cmp(fine, ref)
    assert ex < 2e-3 and ep < 5e-3, (ex, ep)
    coarse = simulate_mass_load(CFG, 5.0, cmd, 0.04, DT, gravity=G, x0=0.005)
    ex_c, ep_c = _cmp(coarse, ref)
    assert ex_c < 0.02 and ep_c < 0.02
    assert ex < ex_c / 5 and ep < ep_c / 3  # and it does converge


# ---------------------------------------------------------------------------- flow bookkeeping


def _compressibility(res, chamber):
    """sum V(x_mid)/beta dp over the steps (the volume the oil's compression took up)."""
    x_mid = 0.5 * (res.x[1:] + res.x[:-1])
    va, vb = chamber_volumes(CFG, x_mid)
    p = res.pressure_a if chamber == "a" else res.pressure_b
    return float(np.sum((va if chamber == "a" else vb) * np.diff(p)) / CFG.bulk_modulus)


def test_chamber_flow_bookkeeping_over_a_tracked_motion():
    # closed-loop tracking of a sine (extend and retract, spool changes sign), 20 kg, gravity
    ref = lambda t: 0.03 + 0.015 * math.sin(2 * math.pi * 4 * t)  # noqa: E731
    res = simulate_mass_load(CFG, 20.0, lambda t, x, v: np.clip(40 * (ref(t) - x), -1, 1),
                             0.3, DT, gravity=G, x0=0.03)
    assert res.spool.min() < -0.1 and res.spool.max() > 0.1
    dt = res.dt
    vol_a = res.flow_a[1:].sum() * dt  # into A through the valve
    vol_b = res.flow_b[1:].sum() * dt  # out of B through the valve
    leak = res.leakage_flow[1:].sum() * dt
    dx = res.x[-1] - res.x[0]
    comp_a, comp_b = _compressibility(res, "a"), _compressibility(res, "b")
    scale = np.abs(res.flow_a).sum() * dt  # total volume moved through port A
    assert abs(vol_a - (CFG.AA * dx + leak + comp_a)) < 0.02 * scale
    assert abs(vol_b - (CFG.AB * dx + leak - comp_b)) < 0.02 * scale
    # the balance is in fact exact to round-off (the reported flows are those the update used)
    assert abs(vol_a - (CFG.AA * dx + leak + comp_a)) < 1e-6 * scale
    # ... and the leakage / compressibility terms are far above that tolerance
    assert abs(leak) > 1e-3 * scale and abs(comp_a) > 1e-4 * scale


def test_supply_flow_bookkeeping_for_an_extending_stroke():
    mass = 5.0
    # open the valve to 0.6 and stop the clock while still moving, short of the end stop
    res = simulate_mass_load(CFG, mass, lambda t, x, v: 0.6, 0.068, DT, gravity=G, x0=0.003)
    assert res.spool.min() >= 0.0 and res.x.max() < CFG.stroke  # P -> A, B -> T throughout
    assert np.all(res.relief_flow == 0.0)
    dt = res.dt
    dx = res.x[-1] - res.x[0]
    assert dx > 0.04
    supply = res.supply_flow[1:].sum() * dt
    ret = res.return_flow[1:].sum() * dt
    leak = res.leakage_flow[1:].sum() * dt
    comp_a, comp_b = _compressibility(res, "a"), _compressibility(res, "b")
    # pump -> A: piston area x displacement + leakage + compression of the A oil
    assert supply == pytest.approx(CFG.AA * dx + leak + comp_a, rel=0.02)
    assert supply == pytest.approx(CFG.AA * dx + leak + comp_a, rel=1e-6)
    # B -> tank: annulus x displacement + leakage - compression of the B oil
    assert ret == pytest.approx(CFG.AB * dx + leak - comp_b, rel=0.02)
    # the leakage alone is ~1 % here: leaving it out would break the tight balance
    assert abs(leak) > 1e-3 * supply
    assert np.all(res.pump_flow >= 0.0) and np.allclose(res.pump_flow, res.supply_flow)
    # energy: the pump delivers at least the mechanical work (valve throttling losses)
    e_hyd = res.hydraulic_power[1:].sum() * dt
    e_mech = res.mechanical_power[:-1].sum() * dt
    assert 0.0 < e_mech < e_hyd
    assert e_mech > mass * G * dx  # lifted the load and accelerated it


def test_supply_flow_bookkeeping_for_a_retracting_stroke():
    # spool < 0: the pump feeds the rod side (P -> B), the cap side drains (A -> T)
    res = simulate_mass_load(CFG, 5.0, lambda t, x, v: -0.6, 0.07, DT, gravity=G, x0=0.057)
    assert res.spool.max() <= 0.0 and res.x.min() > 0.0
    assert np.all(res.relief_flow == 0.0)
    dt = res.dt
    dx = res.x[-1] - res.x[0]
    assert dx < -0.03
    supply = res.supply_flow[1:].sum() * dt
    ret = res.return_flow[1:].sum() * dt
    leak = res.leakage_flow[1:].sum() * dt
    comp_a, comp_b = _compressibility(res, "a"), _compressibility(res, "b")
    assert supply == pytest.approx(-CFG.AB * dx - leak + comp_b, rel=0.02)
    assert supply == pytest.approx(-CFG.AB * dx - leak + comp_b, rel=1e-6)
    assert ret == pytest.approx(-CFG.AA * dx - leak - comp_a, rel=0.02)
    # the flow that reaches the pump is the rod-side one: much less than the cap side's
    assert supply < 0.7 * ret
    # mechanical power F x' (signed): its integral is the work done on the mass,
    # m dv/dt = F - m g  =>  int F x' dt = dKE + m g dx  (gravity does most of the work here)
    np.testing.assert_allclose(res.mechanical_power, res.force * res.v)
    # (F_k x'_k sampled at the step start: first order in dt, hence the 10 %)
    work = res.mechanical_power[:-1].sum() * dt
    assert work == pytest.approx(0.5 * 5.0 * res.v[-1] ** 2 + 5.0 * G * dx, rel=0.1)
    assert work < 0.0  # the cylinder brakes the falling load


# -------------------------------------------------------------------------------- vectorization


def _kinematic_run(cyl, commands, x_fn, v_fn, n, dt):
    out = []
    for k in range(n):
        t = k * dt
        f = cyl.step(commands[k], x_fn(t), v_fn(t), dt)
        out.append(np.stack([f, cyl.pressure_a, cyl.pressure_b, cyl.spool, cyl.flow_a,
                             cyl.flow_b, cyl.supply_flow, cyl.return_flow, cyl.leakage_flow,
                             cyl.relief_flow, cyl.hydraulic_power]))
    return np.array(out)


@pytest.mark.parametrize("integrator,dt", [("ros2", 5e-4), ("euler", 5e-4), ("ros2", 1e-3)])
def test_batch_equals_independent_cylinders(integrator, dt):
    cfg = HydraulicConfig(integrator=integrator)
    rng = np.random.default_rng(1)
    n = 300
    cmds = np.repeat(rng.uniform(-1.2, 1.2, (n // 20, 4, 2)), 20, axis=0)
    amp = rng.uniform(0.0, 0.02, (4, 2))
    freq = rng.uniform(1.0, 5.0, (4, 2))
    amp[3, 1] = 0.025  # this one is driven hard against its valve: relief / check valves act
    freq[3, 1] = 12.0
    x_fn = lambda t: 0.03 + amp * np.sin(2 * np.pi * freq * t)  # noqa: E731
    v_fn = lambda t: amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t)  # noqa: E731
    batch = HydraulicCylinders(cfg, (4, 2))
    loads = rng.uniform(-500, 500, (4, 2))
    batch.reset(x_fn(0.0), load_force=loads)
    got = _kinematic_run(batch, cmds, x_fn, v_fn, n, dt)
    assert np.any(got[:, 9, 3, 1] != 0.0)  # relief_flow
    for i in range(4):
        for j in range(2):
            single = HydraulicCylinders(cfg, ())
            single.reset(x_fn(0.0)[i, j], load_force=loads[i, j])
            ref = _kinematic_run(single, cmds[:, i, j], lambda t, i=i, j=j: x_fn(t)[i, j],
                                 lambda t, i=i, j=j: v_fn(t)[i, j], n, dt)
            np.testing.assert_array_equal(got[:, :, i, j], ref)
    assert batch.clip_count.sum() == 0


# ---------------------------------------------------------------------------------- robustness


def test_random_commands_and_loads_stay_finite_and_bounded():
    rng = np.random.default_rng(7)
    shape = (32,)
    mass = rng.uniform(1.5 * min_stable_mass(CFG, DT), 60.0, shape)
    hold = rng.integers(10, 80, shape)  # steps each random command is held
    cmd_table = rng.uniform(-1.0, 1.0, (401,) + shape)
    force_table = rng.uniform(-800.0, 800.0, (200,) + shape)

    def command(t, x, v):
        k = int(round(t / DT))
        return cmd_table[k // hold, np.arange(32)]

    def ext(t, x, v):
        k = int(round(t / DT))
        return force_table[(k // 400) % 200]

    res = simulate_mass_load(CFG, mass, command, 2.0, DT, gravity=G, external_force=ext,
                             batch_shape=shape)
    for name in ("x", "v", "force", "pressure_a", "pressure_b", "flow_a", "supply_flow"):
        assert np.all(np.isfinite(getattr(res, name))), name
    assert res.clip_count == 0  # the pressures stayed in [0, 1.5 ps] without the safety clip
    assert np.abs(res.v).max() < 2.0  # bounded by the valve (no-load speed ~1.05 m/s)


def test_heavy_load_valve_reversal_is_caught_by_relief_and_check_valves():
    # 60 kg at full speed, valve slammed shut / reversed: without relief and anti-cavitation
    # valves the pressures would leave [0, 1.5 ps]; with them they stay bounded, no clipping.
    res = simulate_mass_load(CFG, 60.0, lambda t, x, v: 1.0 if t < 0.03 else -1.0, 0.08, DT,
                             x0=0.002)
    assert res.clip_count == 0  # bounded by the valves, not by the safety clip
    assert np.any(res.relief_flow != 0.0)
    # the oil balance still closes, relief / check-valve flows included
    dt = res.dt
    x_mid = 0.5 * (res.x[1:] + res.x[:-1])
    va, vb = chamber_volumes(CFG, x_mid)
    net_in = (res.flow_a[1:] - res.flow_b[1:] - res.relief_flow[1:]).sum() * dt
    stored = ((CFG.AA - CFG.AB) * (res.x[-1] - res.x[0])
              + ((va * np.diff(res.pressure_a)).sum() + (vb * np.diff(res.pressure_b)).sum())
              / CFG.bulk_modulus)
    assert net_in == pytest.approx(stored, rel=1e-6)
    bare = HydraulicConfig(relief_conductance=0.0, anticavitation_conductance=0.0)
    res_bare = simulate_mass_load(bare, 60.0, lambda t, x, v: 1.0 if t < 0.03 else -1.0, 0.08,
                                  DT, x0=0.002)
    assert res_bare.clip_count > 0  # the safety clip is a real net, and counted


@settings(max_examples=60, deadline=None)
@given(pa=st.floats(0.0, 24e6), pb=st.floats(0.0, 24e6), spool=st.floats(-1.0, 1.0),
       x=st.floats(-0.005, 0.065), v=st.floats(-1.5, 1.5), u=st.floats(-3.0, 3.0),
       dt=st.sampled_from([1e-4, 5e-4, 1e-3, 2e-3]))
def test_single_steps_from_any_state_are_finite(pa, pb, spool, x, v, u, dt):
    # (the pressures and the spool stay in range by their clips: only finiteness is a finding)
    cyl = HydraulicCylinders(CFG, (1,))
    cyl.set_state(pressure_a=pa, pressure_b=pb, spool=spool)
    for _ in range(5):
        f = cyl.step(u, x, v, dt)
        assert np.all(np.isfinite(f))
        assert np.isfinite([cyl.pressure_a[0], cyl.pressure_b[0], cyl.spool[0]]).all()


# -------------------------------------------------------------------------------------- config


@pytest.mark.parametrize("field,value", [
    ("bore", -0.016), ("rod", 0.02), ("supply_pressure", 0.05e6),
    ("tank_pressure", -1.0), ("bulk_modulus", 0.0), ("dead_volume_a", 0.0),
    ("dead_volume_b", -1e-6), ("rated_flow", 0.0), ("rated_drop_convention", "both"),
    ("spool_frequency_hz", 0.0), ("spool_damping", 0.0), ("viscous_friction", -1.0),
    ("coulomb_velocity", 0.0), ("leakage", -1e-13), ("laminar_pressure", 0.0),
    ("relief_pressure", 10e6), ("pressure_max", 15e6), ("integrator", "rk4"),
    ("substeps", 0), ("substeps", 1.5), ("max_substep", 0.0), ("anticavitation_pressure", 0.2e6),
    ("spool_damping", float("nan")),
])
def test_bad_config_values_raise_naming_them(field, value):
    with pytest.raises(ConfigError, match=f"hydraulics.{field}"):
        HydraulicConfig(**{field: value})


def test_bad_step_arguments():
    cyl = HydraulicCylinders(CFG, (1, 2))
    with pytest.raises(ValueError, match="dt"):
        cyl.step(0.0, 0.03, 0.0, 0.0)
    with pytest.raises(ValueError):
        cyl.step(np.zeros(3), 0.03, 0.0, DT)  # wrong batch shape


def test_min_stable_mass_and_stiffness():
    k_mid = float(hydraulic_stiffness(CFG, 0.03))
    assert k_mid == pytest.approx(1.075e7, rel=0.01)
    f_5kg = math.sqrt(k_mid / 5.0) / (2 * math.pi)
    assert 200.0 < f_5kg < 300.0  # "a few hundred Hz"
    assert min_stable_mass(CFG, DT) < 5.0 < min_stable_mass(CFG, 1e-3)
    assert min_stable_mass(CFG, 1e-3) > min_stable_mass(CFG, DT)


def test_config_is_a_valid_structured_config_schema():
    from omegaconf import OmegaConf

    schema = OmegaConf.structured(HydraulicConfig)
    cfg = OmegaConf.to_object(OmegaConf.merge(schema, {"bore": 0.02, "integrator": "euler"}))
    assert isinstance(cfg, HydraulicConfig) and cfg.AA == pytest.approx(math.pi * 1e-4)
    with pytest.raises(ConfigError, match="hydraulics.rod"):
        OmegaConf.to_object(OmegaConf.merge(schema, {"rod": 0.03}))


# ------------------------------------------------------------------- the Python-float pair
