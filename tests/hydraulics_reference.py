"""Test oracle: the cylinder-and-mass ODE solved by scipy's stiff Radau integrator.

The same equations as hydraulics.py documents (spool, both chambers, piston), integrated
continuously with tight tolerances, as the reference ``simulate_mass_load`` (the project's own
discrete scheme) is checked against. End stops are stiff penalty springs here.
"""

import math

import numpy as np

from hydraulic_hop.physics.hydraulics import (
    _RECORDED,
    HydraulicConfig,
    HydraulicCylinders,
    MassLoadResult,
    _as_callable,
    balanced_pressures,
    valve_flows,
)


def simulate_mass_load_radau(cfg: HydraulicConfig, mass: float, command_fn, t_end: float,
                             dt: float, *, gravity: float = 0.0, external_force=0.0, x0=None,
                             v0: float = 0.0, end_stops: bool = True, balance_load: bool = True,
                             rtol: float = 1e-8, stop_stiffness: float = 1e8) -> MassLoadResult:
    """``simulate_mass_load`` for one cylinder by Radau, sampled every dt."""
    m = np.asarray(float(mass))
    fext = _as_callable(external_force)
    x = np.asarray(0.5 * cfg.stroke if x0 is None else x0, dtype=float)
    v = np.asarray(v0, dtype=float)
    load = m * gravity - float(fext(0.0, x, v))
    return _simulate_radau(cfg, m, command_fn, int(round(t_end / dt)), dt, gravity, fext, x, v,
                           load if balance_load else 0.0, end_stops, rtol, stop_stiffness)


def _simulate_radau(cfg, m, command_fn, n_steps, dt, gravity, fext, x0, v0, load, end_stops,
                    rtol, k_stop) -> MassLoadResult:
    from scipy.integrate import solve_ivp

    if m.shape != ():
        raise ValueError("method='radau' simulates one cylinder: use batch_shape=()")
    mass = float(m)
    S, aa, ab = cfg.stroke, cfg.AA, cfg.AB
    ps, cl, beta = cfg.supply_pressure, cfg.leakage, cfg.bulk_modulus
    w, z = cfg.spool_omega, cfg.spool_damping
    c_stop = 2.0 * math.sqrt(k_stop * mass)
    pa0, pb0 = balanced_pressures(cfg, load)
    probe = HydraulicCylinders(cfg, ())

    def relief(p):
        return probe.relief_flows(p)

    def parts(y, t):
        xv, vv, pa, pb, x, v = y
        u = float(np.clip(command_fn(t, np.asarray(x), np.asarray(v)), -1.0, 1.0))
        qa, qb = valve_flows(cfg, xv, pa, pb)
        qa, qb = float(qa), float(qb)
        leak = cl * (pa - pb)
        qr = relief(np.array([pa, pb]))
        fric = cfg.viscous_friction * v + cfg.coulomb_friction * math.tanh(v / cfg.coulomb_velocity)
        force = pa * aa - pb * ab - fric
        return u, qa, qb, leak, qr, force

    def rhs(t, y):
        xv, vv, pa, pb, x, v = y
        u, qa, qb, leak, qr, force = parts(y, t)
        xc = min(max(x, 0.0), S)  # the chambers' own law, not the model's function
        va, vb = cfg.dead_volume_a + aa * xc, cfg.dead_volume_b + ab * (S - xc)
        dpa = beta / float(va) * (qa - aa * v - leak - qr[0])
        dpb = beta / float(vb) * (-qb + ab * v + leak - qr[1])
        stop = 0.0
        if end_stops:
            if x < 0.0:
                stop = -k_stop * x - c_stop * min(v, 0.0)
            elif x > S:
                stop = -k_stop * (x - S) - c_stop * max(v, 0.0)
        a = (force + float(fext(t, np.asarray(x), np.asarray(v))) + stop) / mass - gravity
        return [vv, w * w * (u - xv) - 2.0 * z * w * vv, dpa, dpb, v, a]

    t_eval = np.arange(n_steps + 1) * dt
    y0 = [0.0, 0.0, float(pa0), float(pb0), float(x0), float(v0)]
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method="Radau", t_eval=t_eval, rtol=rtol,
                    atol=[1e-9, 1e-6, 1.0, 1.0, 1e-10, 1e-8], max_step=dt)
    if not sol.success:
        raise RuntimeError(f"radau reference failed: {sol.message}")
    rec = {name: np.zeros(n_steps + 1) for name in ("x", "v", "command") + _RECORDED}
    for k in range(n_steps + 1):
        y = sol.y[:, k]
        u, qa, qb, leak, qr, force = parts(y, t_eval[k])
        xv, vv, pa, pb, x, v = y
        supply = qa if xv >= 0.0 else -qb
        vals = dict(x=x, v=v, command=u, force=force, pressure_a=pa, pressure_b=pb, spool=xv,
                    flow_a=qa, flow_b=qb, supply_flow=supply, return_flow=supply - qa + qb,
                    pump_flow=max(supply, 0.0), leakage_flow=leak, relief_flow=qr.sum(),
                    hydraulic_power=ps * max(supply, 0.0), mechanical_power=force * v)
        for name, val in vals.items():
            rec[name][k] = val
    return MassLoadResult(t=t_eval, clip_count=0, method="radau", dt=dt,
                          extra={"nfev": sol.nfev}, **rec)
