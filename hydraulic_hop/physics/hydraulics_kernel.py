"""The valve-controlled cylinder's equations (hydraulics.py's model), compiled: the only copy.

``cylinder_step`` advances one cylinder over one physics step; ``HydraulicCylinders.step``
(any batch) and the leg's control step (leg_kernel.py) both call it. The equations and the
integration scheme are documented in hydraulics.py; in short, per cylinder:

    orifices:  xv >= 0: QA = Kv xv s(ps - pA),  QB = Kv xv s(pB - pt)
               xv <  0: QA = Kv xv s(pA - pt),  QB = Kv xv s(ps - pB)
    chambers:  pA' = beta / VA ( QA - AA x' - QL - QRA),  pB' = beta / VB (-QB + AB x' + QL - QRB)
    force:     F = pA AA - pB AB - fv x' - Fc tanh(x' / vc)

the pressures advanced by one linearly implicit step (ROS2 or Euler) per hydraulic sub-step,
the spool by its exact zero-order-hold transition.

State row of a cylinder (float64): [pA, pB, xv, xv', average spool position over each hydraulic
sub-step of the coming step...]; output row: the ``OUTPUTS`` below, averaged over the step.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# state columns
PA, PB, SPOOL, SPOOL_VELOCITY, SPOOL_AVERAGE = range(5)  # SPOOL_AVERAGE: first of n
# output columns
OUTPUTS = ("flow_a", "flow_b", "supply_flow", "return_flow", "pump_flow", "leakage_flow",
           "relief_flow", "hydraulic_power", "mechanical_power", "extension", "force",
           "clip_count")
(FLOW_A, FLOW_B, SUPPLY_FLOW, RETURN_FLOW, PUMP_FLOW, LEAKAGE_FLOW, RELIEF_FLOW, HYDRAULIC_POWER,
 MECHANICAL_POWER, EXTENSION, FORCE, CLIP_COUNT) = range(len(OUTPUTS))

# constants (``HydraulicCylinders.constants``, one row per cylinder): the config's values,
# derived once
CONSTANTS = ("AA", "AB", "stroke", "Kv", "supply", "mid", "half_range", "laminar_sq", "leakage",
             "viscous", "coulomb", "inv_coulomb_velocity", "relief_pressure",
             "relief_conductance", "cavitation_pressure", "cavitation_conductance",
             "pressure_min", "pressure_max", "ros2")
(C_AA, C_AB, C_STROKE, C_KV, C_SUPPLY, C_MID, C_HALF_RANGE, C_LAMINAR_SQ, C_LEAKAGE, C_VISCOUS,
 C_COULOMB, C_INV_VC, C_RELIEF_P, C_RELIEF_G, C_CAV_P, C_CAV_G, C_P_MIN, C_P_MAX,
 C_ROS2) = range(len(CONSTANTS))
# per-dt plan (``HydraulicCylinders.plan``, one row per cylinder): sub-step count n, spool
# transition, implicit-step capacities C = V / (beta gamma h) = c0 + cx x, then the n sub-step
# mid-points measured back from the end of the step
PLAN = ("n", "phi00", "phi01", "phi10", "phi11", "gamma0", "gamma1", "mid_s", "mid_v", "mid_u",
        "c0_a", "c0_b", "cx_a", "cx_b", "inv_gamma", "back0")
(L_N, L_F00, L_F01, L_F10, L_F11, L_G0, L_G1, L_M0, L_M1, L_M2, L_C0A, L_C0B, L_CXA, L_CXB,
 L_INV_GAMMA, L_BACK) = range(len(PLAN))


@numba.njit(cache=True)
def orifice(d, laminar_sq):
    """(w, r) of the signed square root s(d) = d w: w = (d^2 + dl^2)^(-1/4), r = d^2 + dl^2."""
    r = d * d + laminar_sq
    return r ** -0.25, r


@numba.njit(cache=True)
def pressure_substep(pa, pb, xm, xs, v, c, plan, gr_a, gr_b, thr_a, thr_b):
    """One implicit pressure sub-step of one cylinder; inputs held over the sub-step.

    xm: average spool position, xs: extension at the sub-step mid-point, v: piston velocity;
    gr/thr: conductance and threshold of an active relief or anti-cavitation valve per chamber
    (gr = 0: none; its flow gr (p - thr) leaves the chamber, linear in p, so the implicit step
    treats it exactly). Returns (pA, pB, QA, QB, leakage, relief): the effective flows of the
    sub-step, for which (V/beta) dp / h = net inflow holds exactly.
    """
    aa, ab, kv, cl = c[C_AA], c[C_AB], c[C_KV], c[C_LEAKAGE]
    dl2, mid, hw = c[C_LAMINAR_SQ], c[C_MID], c[C_HALF_RANGE]
    ava, avb = aa * v, ab * v
    cs = math.copysign(1.0, xm)  # spool side: +1 connects A to supply, B to tank
    kx = kv * xm
    kabs = abs(kx)
    cap_a = plan[L_C0A] + plan[L_CXA] * xs  # V / (beta gamma h)
    cap_b = plan[L_C0B] + plan[L_CXB] * xs
    # stage 1: orifice flows Q = Kv xv s(d), conductances g = Kv |xv| s'(d) at p
    d_a = hw + cs * (mid - pa)  # ps - pA (xv >= 0) or pA - pt
    d_b = hw + -cs * (mid - pb)  # pB - pt (xv >= 0) or ps - pB
    w_a, r_a = orifice(d_a, dl2)
    w_b, r_b = orifice(d_b, dl2)
    q_a = kx * (d_a * w_a)
    q_b = kx * (d_b * w_b)
    g_a = kabs * (w_a * (0.5 * (d_a * d_a) + dl2) / r_a)  # -dQA/dpA >= 0
    g_b = kabs * (w_b * (0.5 * (d_b * d_b) + dl2) / r_b)  # dQB/dpB >= 0
    leak_a = cl * (pa - pb)  # across the piston, A -> B
    leak_b = cl * (pb - pa)
    f_a = (q_a - ava) - leak_a - gr_a * (pa - thr_a)  # net inflow into each chamber
    f_b = -(q_b - avb) - leak_b - gr_b * (pb - thr_b)
    m_a = cap_a + g_a + cl + gr_a  # (C - J) diagonal
    m_b = cap_b + g_b + cl + gr_b
    det = m_a * m_b - cl * cl
    k1_a = (m_b * f_a + cl * f_b) / det
    k1_b = (m_a * f_b + cl * f_a) / det
    if c[C_ROS2] == 0.0:  # linearly implicit Euler
        relief = gr_a * (pa + k1_a - thr_a) + gr_b * (pb + k1_b - thr_b)
        return (pa + k1_a, pb + k1_b, q_a - g_a * k1_a, q_b + g_b * k1_b,
                leak_a + cl * (k1_a - k1_b), relief)
    # stage 2 (ROS2, Verwer et al. 1999): (C - J) k2 = f(p + k1/gamma) - 2 C k1
    ig = plan[L_INV_GAMMA]
    p2_a, p2_b = pa + k1_a * ig, pb + k1_b * ig
    e_a = hw + cs * (mid - p2_a)
    e_b = hw + -cs * (mid - p2_b)
    q2_a = kx * (e_a * orifice(e_a, dl2)[0])
    q2_b = kx * (e_b * orifice(e_b, dl2)[0])
    leak2_a = cl * (p2_a - p2_b)
    leak2_b = cl * (p2_b - p2_a)
    f2_a = (q2_a - ava) - leak2_a - 2.0 * cap_a * k1_a - gr_a * (p2_a - thr_a)
    f2_b = -(q2_b - avb) - leak2_b - 2.0 * cap_b * k1_b - gr_b * (p2_b - thr_b)
    k2_a = (m_b * f2_a + cl * f2_b) / det
    k2_b = (m_a * f2_b + cl * f2_a) / det
    ks_a, ks_b = k1_a + k2_a, k1_b + k2_b
    # effective flows: the mean of the two stages' linearized flows
    qe_a = 0.5 * (q_a + q2_a - g_a * ks_a)
    qe_b = 0.5 * (q_b + q2_b + g_b * ks_b)
    leak = 0.5 * (leak_a + leak2_a + cl * (ks_a - ks_b))
    relief = 0.5 * (gr_a * (pa - thr_a + p2_a - thr_a + ks_a)
                    + gr_b * (pb - thr_b + p2_b - thr_b + ks_b))
    return (pa + (k1_a + 0.5 * ks_a) * ig, pb + (k1_b + 0.5 * ks_b) * ig, qe_a, qe_b, leak,
            relief)


@numba.njit(cache=True)
def _valve_outside(p, c):
    """(conductance, threshold) of the relief (p above its setting) or anti-cavitation (below)
    valve of a chamber at pressure p; (0, 0) inside."""
    if c[C_RELIEF_G] > 0.0 and p > c[C_RELIEF_P]:
        return c[C_RELIEF_G], c[C_RELIEF_P]
    if c[C_CAV_G] > 0.0 and p < c[C_CAV_P]:
        return c[C_CAV_G], c[C_CAV_P]
    return 0.0, 0.0


@numba.njit(cache=True)
def cylinder_step(state, out, command, extension, velocity, c, plan):
    """Advance one cylinder over one physics step; return the force [N] for the coming one.

    extension x_k and velocity x'_k: the piston's state from the rigid-body simulation now
    (x'_k is the velocity it moved with over the step just simulated); command u_k: the valve
    command for the coming step. Staggered coupling (hydraulics.py): 1. the pressures are
    brought up to t_k with x'_k held and the spool path of the previous call; 2. the spool is
    advanced exactly over the coming step with u_k held; 3. the force for the coming step.
    """
    n = int(plan[L_N])
    stroke = c[C_STROKE]
    pa, pb = state[PA], state[PB]
    sums = np.zeros(6)  # QA, QB, leakage, relief, supply, pump
    for i in range(n):
        xm = state[SPOOL_AVERAGE + i]
        xs = min(max(extension - velocity * plan[L_BACK + i], 0.0), stroke)
        pa_n, pb_n, q_a, q_b, leak, relief = pressure_substep(pa, pb, xm, xs, velocity, c, plan,
                                                              0.0, 0.0, 0.0, 0.0)
        gr_a, thr_a = _valve_outside(pa_n, c)
        gr_b, thr_b = _valve_outside(pb_n, c)
        if gr_a != 0.0 or gr_b != 0.0:  # a relief or check valve opens: redo with it
            pa_n, pb_n, q_a, q_b, leak, relief = pressure_substep(pa, pb, xm, xs, velocity, c,
                                                                  plan, gr_a, gr_b, thr_a, thr_b)
        # the safety clip: a net only (the tests check it never fires)
        if pa_n > c[C_P_MAX] or pa_n < c[C_P_MIN]:
            pa_n = min(max(pa_n, c[C_P_MIN]), c[C_P_MAX])
            out[CLIP_COUNT] += 1.0
        if pb_n > c[C_P_MAX] or pb_n < c[C_P_MIN]:
            pb_n = min(max(pb_n, c[C_P_MIN]), c[C_P_MAX])
            out[CLIP_COUNT] += 1.0
        pa, pb = pa_n, pb_n
        supply = q_a if xm >= 0.0 else -q_b  # P -> A, or P -> B
        sums[0] += q_a
        sums[1] += q_b
        sums[2] += leak
        sums[3] += relief
        sums[4] += supply
        sums[5] += supply if not supply < 0.0 else 0.0  # the pump only delivers
    state[PA], state[PB] = pa, pb
    inv_n = 1.0 / n
    out[FLOW_A], out[FLOW_B] = sums[0] * inv_n, sums[1] * inv_n
    out[LEAKAGE_FLOW], out[RELIEF_FLOW] = sums[2] * inv_n, sums[3] * inv_n
    out[SUPPLY_FLOW], out[PUMP_FLOW] = sums[4] * inv_n, sums[5] * inv_n
    # spool over the coming step (exact zero-order hold), its sub-step averages kept
    u = min(max(command, -1.0), 1.0)
    sx, sv = state[SPOOL], state[SPOOL_VELOCITY]
    for i in range(n):
        average = plan[L_M0] * sx + plan[L_M1] * sv + plan[L_M2] * u
        sx, sv = (plan[L_F00] * sx + plan[L_F01] * sv + plan[L_G0] * u,
                  plan[L_F10] * sx + plan[L_F11] * sv + plan[L_G1] * u)
        if sx > 1.0 or sx < -1.0:  # the spool hits its end: stop there
            if (sx >= 1.0 and sv > 0.0) or (sx <= -1.0 and sv < 0.0):
                sv = 0.0
            sx = min(max(sx, -1.0), 1.0)
            average = min(max(average, -1.0), 1.0)
        state[SPOOL_AVERAGE + i] = average
    state[SPOOL], state[SPOOL_VELOCITY] = sx, sv
    out[RETURN_FLOW] = out[SUPPLY_FLOW] - out[FLOW_A] + out[FLOW_B]  # Qs - Qt = QA - QB
    out[HYDRAULIC_POWER] = c[C_SUPPLY] * out[PUMP_FLOW]
    out[EXTENSION] = extension
    force = (pa * c[C_AA] - pb * c[C_AB]
             - (c[C_VISCOUS] * velocity + c[C_COULOMB] * math.tanh(velocity * c[C_INV_VC])))
    out[FORCE] = force
    out[MECHANICAL_POWER] = force * velocity
    return force


@numba.njit(cache=True)
def cylinders_step(state, out, command, extension, velocity, c, plan):
    """``cylinder_step`` for every row (cylinder) of ``state`` and ``out``, each with its own row
    of ``c`` and ``plan``."""
    for j in range(state.shape[0]):
        cylinder_step(state[j], out[j], command[j], extension[j], velocity[j], c[j], plan[j])
