"""Valve-controlled asymmetric hydraulic cylinders (DESIGN 1a), vectorized over a batch.

One servo valve + one single-rod cylinder per joint (HyQ class).  Per cylinder:

    spool:     xv'' + 2 zeta wn xv' + wn^2 xv = wn^2 u,         u = clip(command, -1, 1)
    orifices:  xv >= 0: QA = Kv xv s(ps - pA),  QB = Kv xv s(pB - pt)
               xv <  0: QA = Kv xv s(pA - pt),  QB = Kv xv s(ps - pB)
    chambers:  pA' = beta / (V0A + AA x)       ( QA - AA x' - QL - QRA)
               pB' = beta / (V0B + AB (S - x)) (-QB + AB x' + QL - QRB)
    leakage:   QL = Cl (pA - pB)                 (across the piston, A -> B)
    force:     F = pA AA - pB AB - fv x' - Fc tanh(x' / vc)     (positive = extending)

x is the piston extension from fully retracted (x = length - stroke_min, in [0, S]) and x' its
rate; both come from the rigid-body simulation, x' is held over one physics step.  QA is the
valve flow *into* chamber A, QB the valve flow *out of* chamber B (so both are positive when the
cylinder extends), as in DESIGN 1a.

Modelling choices (all numbers are ``HydraulicConfig`` fields, defaults below):

* Areas: AA = pi/4 bore^2 = 2.011e-4 m^2 (bore 16 mm), AB = pi/4 (bore^2 - rod^2) = 1.225e-4 m^2
  (rod 10 mm); stroke S = 0.261 - 0.201 = 0.060 m (``kinematics.STROKE_MIN/MAX``).
* Valve coefficient Kv.  Servo valves are rated at a *total* valve pressure drop (Moog: "rated flow
  at 70 bar / 1000 psi valve drop", valve drop = the sum of the drops across the two metering
  lands), i.e. 35 bar per metering edge for a symmetric valve driving a no-load actuator.  With
  Q = Kv xv sqrt(dp_edge) the rating Qn = 7.5 L/min = 1.25e-4 m^3/s at xv = 1 gives
      Kv = Qn / sqrt(dp_rated / 2) = 1.25e-4 / sqrt(3.5e6) = 6.682e-8 m^3 / (s Pa^0.5)
  (``rated_drop_convention="per_edge"`` uses the whole rated drop on one edge instead).  At the
  16 MPa supply this valve's no-load flow is Kv sqrt((ps - pt)/2) = 11.3 L/min; the no-load
  extension speed of the 16/10 mm cylinder is about 1.05 m/s (with friction).
* Signed square root s(d) = d / (d^2 + dl^2)^(1/4) with dl = ``laminar_pressure`` (0.2 bar): equal
  to sign(d) sqrt(|d|) to a relative 0.25 (dl/d)^2 (< 1e-5 above 35 bar drop, < 1e-3 above 3 bar),
  linear (laminar) with finite slope 1/sqrt(dl) around d = 0, so the Jacobian stays finite and the
  flow is smooth through zero pressure drop.
* Dead volumes V0A = V0B = 2.0 cm^3: end-cap clearance (~1.5 mm x AA = 0.3 cm^3) + the
  valve-manifold passages and the short drilled/hosed lines of a valve mounted on the cylinder
  (HyQ style, ~1.5 cm^3).  The swept volumes are AA S = 12.1 cm^3 and AB S = 7.4 cm^3.  At
  mid-stroke the oil stiffness is beta (AA^2/VA + AB^2/VB) = 1.07e7 N/m (233 Hz with 5 kg).
* Friction: viscous fv = 700 N s/m plus Coulomb Fc = 20 N (seal friction of a 16 mm HyQ-class
  cylinder is some tens of N), smoothed as Fc tanh(x'/vc) with vc = 0.01 m/s so it is smooth and
  integrable; its slope Fc/vc = 2000 N s/m enters the explicit rigid-body coupling limit below.
* Leakage Cl = 1.7e-13 m^3/(s Pa) across the piston (0.16 L/min at 16 MPa).
* Port relief valves (chamber -> tank above ``relief_pressure`` = 21 MPa, linear conductance
  1.25e-10 m^3/(s Pa): rated flow at 1 MPa over the setting) and anti-cavitation check valves
  (tank -> chamber below ``anticavitation_pressure`` = 0.05 MPa, i.e. 0.5 bar under the tank
  line, conductance 1e-8 m^3/(s Pa)).  They pass exactly zero flow while 0.05 MPa <= p <= 21 MPa
  (normal operation) and keep the pressures physically bounded during impacts (landing), end-stop
  hits and valve reversals with a heavy load.  Conductance 0 removes them.  Their flow is
  ``relief_flow`` (out of the chambers to tank, both chambers summed; negative while refilling).
* Safety clip: after every sub-step the pressures are clipped to [pressure_min, pressure_max]
  = [0, 24 MPa = 1.5 ps]; ``clip_count`` counts how often that fired per cylinder.  It is a
  net only: the tests check it never fires (also not for random commands and loads).

Integration (``HydraulicCylinders.step``), n = max(substeps, ceil(dt / max_substep)) sub-steps of
length h per physics step (default: one sub-step up to dt = 0.5 ms, two at 1 ms):

* spool: advanced *exactly* (zero-order hold on u: the 2x2 state transition exp(A h) and its
  time average, computed once per h), then clipped to [-1, 1] (outward velocity zeroed);
* pressures: the chamber equations are stiff -- the orifice pressure-flow time constant
  V/(beta dQ/dp) is ~0.3 ms at a 35 bar edge drop and ~1 us in the laminar region near dp = 0,
  so an explicit scheme would need hundreds to thousands of sub-steps per ms.  Each sub-step is
  one L-stable linearly-implicit Rosenbrock step, ``integrator="ros2"`` (default; Verwer et al.
  1999, two stages, 2nd order, gamma = 1 + 1/sqrt 2) or ``"euler"`` (linearly-implicit Euler,
  1st order):  (V/(beta gamma h) I - J) k = f,  J = df/dp the symmetric 2x2 flow Jacobian
  (orifice conductances, leakage, active relief valves), with the spool at its sub-step average
  and the volumes at the sub-step mid-point.  Unconditionally stable, one 2x2 solve per stage.
  Measured (tests): pressure error vs a Radau reference with the spool and piston motion
  prescribed: ROS2 20 kPa at h = 0.5 ms, rates 1.6 -> 1.8 on halving h; Euler 40 kPa, rate ~1.2.
* the flows reported are the (stage-averaged) linearized flows the update used, so
  (V/beta) dp = (QA - AA x' - QL - QRA) h (and the B-side equivalent) holds *exactly* per
  sub-step: the integrated flows close the oil bookkeeping to round-off.

Rigid-body coupling (see ``step``): staggered like MuJoCo's semi-implicit Euler -- the call at
t_k brings the pressures up to t_k using x'_k (the velocity the piston moved with over the last
step), then advances the spool over the coming step, and returns the force for the coming step.
That is stable when the reflected mass m on the cylinder satisfies
    dt^2 k + 2 dt c < 4 m,   k = beta (AA^2/VA + AB^2/VB) (max over the stroke), c = fv + Fc/vc
(``min_stable_mass``: 2.6 kg at dt = 0.5 ms, 9.0 kg at 1 ms for the default set; the leg's
reflected masses through 20-36 mm moment arms are much larger).  Convergence of the coupled
system (tests; 5 kg or 20 kg under gravity, open-loop valve steps, no end-stop contact): the
dt = 0.5 ms and 0.05 ms runs agree within 0.07-0.17 % of the motion range in position and
0.9-1.6 % of (ps - pt) in pressure; dt = 0.05 ms agrees with a stiff Radau solution of the full
ODE (``simulate_mass_load(..., method="radau")``) within 0.005 % / 0.13 %.

Supply flow and power (paper A penalizes the actuators' flows q1, q2):

* ``supply_flow`` Qs: flow from the supply (pump/accumulator) into the valve's P port, signed:
  Qs = QA (P -> A) when xv >= 0, Qs = -QB (P -> B) when xv < 0; negative only while a chamber is
  pushed above supply pressure (back-flow into the accumulator).
* ``return_flow`` Qt: valve T-port flow to tank: Qt = QB (B -> T) when xv >= 0, -QA (A -> T) when
  xv < 0.  Always Qs - Qt = QA - QB.
* ``pump_flow`` = max(Qs, 0): what the pump must deliver (back-flow is not credited).  This is the
  quantity to use as paper A's q_i.  ``hydraulic_power`` = ps * pump_flow (W) and
  ``mechanical_power`` = F x' (W, positive when the cylinder does work on the load).
* All reported flows are averages over the physics step (m^3/s), so sum(flow) * dt is the exact
  volume moved in the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence, Union

import numpy as np

from hydraulic_hop.validation import ConfigError, check_choice, check_range
from hydraulic_hop.physics.kinematics import STROKE_MAX, STROKE_MIN

__all__ = [
    "HydraulicConfig",
    "HydraulicCylinders",
    "MassLoadResult",
    "signed_sqrt",
    "valve_flows",
    "min_stable_mass",
    "simulate_mass_load",
]

ArrayLike = Union[float, np.ndarray, Sequence[float]]

# np.clip's python wrapper costs ~3 us per call on small arrays; the ufunc itself ~0.7 us
_uclip = getattr(getattr(np, "_core", None), "umath", None)
_uclip = getattr(_uclip, "clip", None) or np.clip


# --------------------------------------------------------------------------------------------
# Parameters


@dataclass
class HydraulicConfig:
    """HyQ-class valve + cylinder parameters (DESIGN 1a). SI units throughout."""

    bore: float = 0.016  # m, piston diameter
    rod: float = 0.010  # m, rod diameter
    stroke_min: float = STROKE_MIN  # m, cylinder length fully retracted
    stroke_max: float = STROKE_MAX  # m, cylinder length fully extended
    supply_pressure: float = 16.0e6  # Pa, ps
    tank_pressure: float = 0.1e6  # Pa, pt
    bulk_modulus: float = 1.4e9  # Pa, beta
    oil_density: float = 800.0  # kg/m^3 (only for the equivalent orifice area)
    dead_volume_a: float = 2.0e-6  # m^3, V0A: clearance + manifold passages + line, A side
    dead_volume_b: float = 2.0e-6  # m^3, V0B, B (rod) side
    rated_flow: float = 7.5 / 60000.0  # m^3/s (7.5 L/min) at full spool opening
    rated_pressure_drop: float = 7.0e6  # Pa, at which rated_flow is specified
    rated_drop_convention: str = "total"  # "total": both lands (35 bar/edge); "per_edge"
    spool_frequency_hz: float = 100.0  # spool natural frequency
    spool_damping: float = 0.7  # spool damping ratio
    viscous_friction: float = 700.0  # N s/m, fv
    coulomb_friction: float = 20.0  # N, Fc
    coulomb_velocity: float = 0.01  # m/s, vc: Fc tanh(x'/vc) smoothing band
    leakage: float = 1.7e-13  # m^3/(s Pa), Cl, across the piston
    laminar_pressure: float = 2.0e4  # Pa, dl: laminar region of the signed square root
    relief_pressure: float = 21.0e6  # Pa, port relief valves open above this
    relief_conductance: float = 1.25e-10  # m^3/(s Pa); 0 disables the relief valves
    anticavitation_conductance: float = 1.0e-8  # m^3/(s Pa); 0 disables the check valves
    anticavitation_pressure: float = 0.05e6  # Pa, check valves (tank -> chamber) open below
    pressure_min: float = 0.0  # Pa, safety clip (vapour pressure of the oil ~ 0)
    pressure_max: float = 24.0e6  # Pa, safety clip (1.5 ps)
    integrator: str = "ros2"  # pressure sub-step: "ros2" (2nd order) or "euler" (1st order)
    substeps: int = 1  # minimum number of hydraulic sub-steps per physics step
    max_substep: float = 5.0e-4  # s; more sub-steps are used when dt exceeds this

    def __post_init__(self) -> None:
        p = "hydraulics."
        check_range(p + "bore", self.bore, 1e-3, 0.5)
        check_range(p + "rod", self.rod, 0.0, self.bore, low_open=True, high_open=True)
        check_range(p + "stroke_min", self.stroke_min, 0.0, 10.0, low_open=True)
        check_range(p + "stroke_max", self.stroke_max, self.stroke_min, 10.0, low_open=True)
        check_range(p + "tank_pressure", self.tank_pressure, 0.0, 1e8)
        check_range(p + "supply_pressure", self.supply_pressure, self.tank_pressure, 1e8,
                    low_open=True)
        check_range(p + "bulk_modulus", self.bulk_modulus, 1e7, 1e11)
        check_range(p + "oil_density", self.oil_density, 100.0, 5000.0)
        check_range(p + "dead_volume_a", self.dead_volume_a, 1e-9, 1e-2)
        check_range(p + "dead_volume_b", self.dead_volume_b, 1e-9, 1e-2)
        check_range(p + "rated_flow", self.rated_flow, 0.0, 1.0, low_open=True)
        check_range(p + "rated_pressure_drop", self.rated_pressure_drop, 1e4, 1e8)
        check_choice(p + "rated_drop_convention", self.rated_drop_convention,
                     ("total", "per_edge"))
        check_range(p + "spool_frequency_hz", self.spool_frequency_hz, 0.1, 1e4)
        check_range(p + "spool_damping", self.spool_damping, 0.0, 5.0, low_open=True)
        check_range(p + "viscous_friction", self.viscous_friction, 0.0, 1e6)
        check_range(p + "coulomb_friction", self.coulomb_friction, 0.0, 1e5)
        check_range(p + "coulomb_velocity", self.coulomb_velocity, 1e-6, 10.0)
        check_range(p + "leakage", self.leakage, 0.0, 1e-9)
        check_range(p + "laminar_pressure", self.laminar_pressure, 1.0,
                    0.01 * self.rated_pressure_drop)
        check_range(p + "relief_pressure", self.relief_pressure, self.supply_pressure, 1e9)
        check_range(p + "relief_conductance", self.relief_conductance, 0.0, 1e-6)
        check_range(p + "anticavitation_conductance", self.anticavitation_conductance, 0.0, 1e-6)
        check_range(p + "pressure_min", self.pressure_min, 0.0, self.tank_pressure)
        check_range(p + "pressure_max", self.pressure_max, self.supply_pressure, 1e9,
                    low_open=True)
        check_range(p + "anticavitation_pressure", self.anticavitation_pressure,
                    self.pressure_min, self.tank_pressure)
        check_choice(p + "integrator", self.integrator, ("ros2", "euler"))
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int):
            raise ConfigError(f"{p}substeps={self.substeps!r} must be an integer")
        check_range(p + "substeps", self.substeps, 1, 10000)
        check_range(p + "max_substep", self.max_substep, 1e-7, 0.1)

    # ---- derived quantities
    @property
    def stroke(self) -> float:
        """S = stroke_max - stroke_min [m]."""
        return self.stroke_max - self.stroke_min

    @property
    def AA(self) -> float:
        """Piston (cap side) area [m^2]."""
        return 0.25 * math.pi * self.bore ** 2

    @property
    def AB(self) -> float:
        """Annulus (rod side) area [m^2]."""
        return 0.25 * math.pi * (self.bore ** 2 - self.rod ** 2)

    @property
    def edge_rated_drop(self) -> float:
        """Pressure drop per metering edge at which rated_flow passes [Pa]."""
        if self.rated_drop_convention == "total":
            return 0.5 * self.rated_pressure_drop
        return self.rated_pressure_drop

    @property
    def Kv(self) -> float:
        """Valve coefficient [m^3/(s Pa^0.5)]: Q = Kv xv sqrt(dp_edge)."""
        return self.rated_flow / math.sqrt(self.edge_rated_drop)

    @property
    def orifice_area(self) -> float:
        """Equivalent full-open metering area per edge with Cd = 0.61 [m^2] (information)."""
        return self.Kv / (0.61 * math.sqrt(2.0 / self.oil_density))

    @property
    def spool_omega(self) -> float:
        return 2.0 * math.pi * self.spool_frequency_hz

    def extension(self, length: ArrayLike) -> np.ndarray:
        """Piston extension x = length - stroke_min."""
        return np.asarray(length, dtype=float) - self.stroke_min

    def chamber_volumes(self, extension: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(VA, VB) [m^3] at extension x (clipped to [0, S])."""
        x = np.clip(np.asarray(extension, dtype=float), 0.0, self.stroke)
        return self.dead_volume_a + self.AA * x, self.dead_volume_b + self.AB * (self.stroke - x)

    def hydraulic_stiffness(self, extension: ArrayLike) -> np.ndarray:
        """Oil-column stiffness beta (AA^2/VA + AB^2/VB) [N/m] (closed valve)."""
        va, vb = self.chamber_volumes(extension)
        return self.bulk_modulus * (self.AA ** 2 / va + self.AB ** 2 / vb)

    def balanced_pressures(self, load_force: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Rest pressures that produce ``load_force`` (N, extending) with pA + pB = ps + pt.

        pA + pB = ps + pt is the null condition of a zero-lapped valve whose two edges leak alike:
        at zero load both chambers sit 'mid-level' (pA = 6.10 MPa, pB = 10.00 MPa for the default
        areas; pA AA = pB AB).  Forces beyond what [pt, ps] can produce are clamped.
        """
        ps, pt, aa, ab = self.supply_pressure, self.tank_pressure, self.AA, self.AB
        f = np.asarray(load_force, dtype=float)
        pa = np.clip(((ps + pt) * ab + f) / (aa + ab), pt, ps)
        # = ps + pt - pa unless pa was clamped; then re-balance as far as [pt, ps] allows
        pb = np.clip((pa * aa - f) / ab, pt, ps)
        return pa, pb


# --------------------------------------------------------------------------------------------
# Orifice and helpers


def signed_sqrt(d: ArrayLike, laminar_pressure: float) -> np.ndarray:
    """Regularized sign(d) sqrt(|d|) = d / (d^2 + dl^2)^(1/4)."""
    d = np.asarray(d, dtype=float)
    return d / np.sqrt(np.sqrt(d * d + laminar_pressure ** 2))


def valve_flows(cfg: HydraulicConfig, spool: ArrayLike, pressure_a: ArrayLike,
                pressure_b: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Valve flows (QA into chamber A, QB out of chamber B) [m^3/s] for spool position(s)."""
    xv = np.clip(np.asarray(spool, dtype=float), -1.0, 1.0)
    pa = np.asarray(pressure_a, dtype=float)
    pb = np.asarray(pressure_b, dtype=float)
    ps, pt, dl = cfg.supply_pressure, cfg.tank_pressure, cfg.laminar_pressure
    pos = xv >= 0.0
    qa = cfg.Kv * xv * signed_sqrt(np.where(pos, ps - pa, pa - pt), dl)
    qb = cfg.Kv * xv * signed_sqrt(np.where(pos, pb - pt, ps - pb), dl)
    return qa, qb


def min_stable_mass(cfg: HydraulicConfig, dt: float) -> float:
    """Smallest reflected mass [kg] for which the explicit rigid-body coupling at step dt is stable.

    Symplectic-Euler stability of m x'' = -k x - c x' with explicit damping: h^2 k + 2 h c < 4 m,
    with k the largest oil stiffness over the stroke and c = fv + Fc/vc.
    """
    k = float(np.max(cfg.hydraulic_stiffness(np.linspace(0.0, cfg.stroke, 61))))
    c = cfg.viscous_friction + cfg.coulomb_friction / cfg.coulomb_velocity
    return (dt * dt * k + 2.0 * dt * c) / 4.0


def _spool_transition(cfg: HydraulicConfig, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of the spool over h.

    Returns (Phi, Gamma, Mid): state s = [xv, xv'] -> Phi s + Gamma u after h; Mid = [m_s, m_u] so
    that the *average* spool position over the step is m_s . s + m_u u.
    Computed with scaling-and-squaring Taylor exp of the 4x4 augmented matrix (no scipy needed).
    """
    w, z = cfg.spool_omega, cfg.spool_damping
    m = np.zeros((4, 4))
    m[0, 1] = 1.0
    m[1, 0] = -w * w
    m[1, 1] = -2.0 * z * w
    m[1, 2] = w * w
    m[3, 0] = 1.0  # running integral of xv
    m *= h
    norm = np.abs(m).sum(axis=1).max()
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    a = m / (2.0 ** squarings)
    e = np.eye(4)
    term = np.eye(4)
    for k in range(1, 20):
        term = term @ a / k
        e = e + term
    for _ in range(squarings):
        e = e @ e
    phi = e[:2, :2].copy()
    gamma = e[:2, 2].copy()
    mid = np.array([e[3, 0], e[3, 1], e[3, 2]]) / h  # average = (int_0^h xv dt) / h
    return phi, gamma, mid


# --------------------------------------------------------------------------------------------
# The batched cylinders


class _Plan:
    """Per-dt constants of ``HydraulicCylinders.step`` (built once per distinct dt).

    Everything is pre-broadcast to the stacked shape (2,) + batch_shape, or a 0-d array:
    numpy's binary ops on equal shapes are ~3x cheaper than broadcasting ones on tiny arrays.
    """

    __slots__ = ("n", "h", "back", "f00", "f01", "f10", "f11", "g0", "g1", "m0", "m1", "m2",
                 "c0", "cx", "inv_gamma")

    def __init__(self, cyl: "HydraulicCylinders", dt: float) -> None:
        cfg = cyl.cfg
        n = max(cfg.substeps, int(math.ceil(dt / cfg.max_substep - 1e-9)))
        h = dt / n
        self.n, self.h = n, h
        # sub-step mid-points, measured back from the end of the step
        self.back = [np.array(dt - (i + 0.5) * h) for i in range(n)]
        phi, gamma, mid = _spool_transition(cfg, h)
        self.f00, self.f01 = np.array(phi[0, 0]), np.array(phi[0, 1])
        self.f10, self.f11 = np.array(phi[1, 0]), np.array(phi[1, 1])
        self.g0, self.g1 = np.array(gamma[0]), np.array(gamma[1])
        self.m0, self.m1, self.m2 = (np.array(v) for v in mid)
        # C = V / (beta gamma h) = c0 + cx * x   (gamma = 1 for "euler")
        gam_ros = 1.0 + 1.0 / math.sqrt(2.0) if cfg.integrator == "ros2" else 1.0
        k = 1.0 / (cfg.bulk_modulus * gam_ros * h)
        self.c0 = cyl._stacked(cfg.dead_volume_a * k, (cfg.dead_volume_b + cfg.AB * cfg.stroke) * k)
        self.cx = cyl._stacked(cfg.AA * k, -cfg.AB * k)
        self.inv_gamma = np.array(1.0 / gam_ros)


class HydraulicCylinders:
    """A batch of valve-controlled asymmetric cylinders (numpy float64 state).

    State (arrays of ``batch_shape``): ``spool``, ``spool_velocity``, ``pressure_a``,
    ``pressure_b``.  After every ``step``: ``force`` (to apply over the coming step), and,
    averaged over the step just integrated, ``flow_a``, ``flow_b``, ``supply_flow``,
    ``return_flow``, ``pump_flow``, ``leakage_flow``, ``relief_flow``, ``hydraulic_power``;
    ``mechanical_power`` = force * velocity; ``clip_count`` (int64) counts safety-clip events per
    cylinder since its reset.
    """

    def __init__(self, cfg: Optional[HydraulicConfig] = None,
                 batch_shape: Union[int, Sequence[int]] = (1, 2)) -> None:
        self.cfg = cfg if cfg is not None else HydraulicConfig()
        if isinstance(batch_shape, (int, np.integer)):
            batch_shape = (int(batch_shape),)
        self.batch_shape = tuple(int(n) for n in batch_shape)
        c = self.cfg
        a = np.array  # 0-d arrays: cheaper than python floats in numpy binary ops

        self._ros2 = c.integrator == "ros2"
        self._psa = a(c.supply_pressure)
        self._aa, self._ab, self._S = a(c.AA), a(c.AB), a(c.stroke)
        self._zero, self._one, self._half, self._two = a(0.0), a(1.0), a(0.5), a(2.0)
        self._kv, self._cl = a(c.Kv), a(c.leakage)
        self._cl2 = a(c.leakage ** 2)
        self._dl2 = a(c.laminar_pressure ** 2)
        self._mid = a(0.5 * (c.supply_pressure + c.tank_pressure))
        self._hw = a(0.5 * (c.supply_pressure - c.tank_pressure))
        self._fv, self._fc = a(c.viscous_friction), a(c.coulomb_friction)
        self._inv_vc = a(1.0 / c.coulomb_velocity)
        self._ones2 = self._stacked(1.0, 1.0)
        self._areas = self._stacked(c.AA, c.AB)
        self._sig = self._stacked(1.0, -1.0)  # orifice-argument and chamber-balance signs
        self._sig_q = self._stacked(-1.0, 1.0)  # dQ/dp = sig_q * g
        self._prel, self._krel = float(c.relief_pressure), float(c.relief_conductance)
        self._pcav = float(c.anticavitation_pressure)
        self._kcav = float(c.anticavitation_conductance)
        self._pmin, self._pmax = float(c.pressure_min), float(c.pressure_max)
        # sub-steps whose new pressures stay inside [lo, hi] need no relief / clip work
        self._fast_hi = min(self._prel if self._krel > 0.0 else math.inf, self._pmax)
        self._fast_lo = max(self._pcav if self._kcav > 0.0 else -math.inf, self._pmin)
        self._plans: dict[float, _Plan] = {}
        self._zeros = np.zeros(self.batch_shape)
        self._zeros.flags.writeable = False
        self.reset(np.full(self.batch_shape, 0.5 * c.stroke))

    def _stacked(self, a_value: float, b_value: float) -> np.ndarray:
        """Array of shape (2,) + batch_shape holding a_value in [0] and b_value in [1]."""
        out = np.empty((2,) + self.batch_shape)
        out[0], out[1] = a_value, b_value
        return out

    # ---- state views
    @property
    def pressure_a(self) -> np.ndarray:
        return self._p[0]

    @property
    def pressure_b(self) -> np.ndarray:
        return self._p[1]

    @property
    def spool(self) -> np.ndarray:
        return self._sx[0]

    @property
    def spool_velocity(self) -> np.ndarray:
        return self._sv[0]

    def set_state(self, *, spool: Optional[ArrayLike] = None,
                  spool_velocity: Optional[ArrayLike] = None,
                  pressure_a: Optional[ArrayLike] = None,
                  pressure_b: Optional[ArrayLike] = None) -> None:
        """Overwrite parts of the state (tests, restoring snapshots).

        A given spool position is taken as held over the last step (its average), so the next
        ``step`` integrates the pressures with it.
        """
        def full(val):
            return np.broadcast_to(np.asarray(val, dtype=float), self.batch_shape)

        p = self._p.copy()
        if pressure_a is not None:
            p[0] = full(pressure_a)
        if pressure_b is not None:
            p[1] = full(pressure_b)
        self._p = p
        if spool is not None:
            self._sx = self._ones2 * full(spool)
            self._spool_avg = (self._sx.copy(),)
        if spool_velocity is not None:
            self._sv = self._ones2 * full(spool_velocity)

    def _expand_mask(self, mask: Optional[ArrayLike]) -> Optional[np.ndarray]:
        if mask is None:
            return None
        m = np.asarray(mask, dtype=bool)
        while m.ndim < len(self.batch_shape):  # e.g. a per-env mask for (num_envs, 2)
            m = m[..., None]
        return np.broadcast_to(m, self.batch_shape)

    _OUTPUTS = ("flow_a", "flow_b", "supply_flow", "return_flow", "pump_flow", "relief_flow",
                "hydraulic_power", "mechanical_power")

    def reset(self, extension: ArrayLike, mask: Optional[ArrayLike] = None, *,
              load_force: Optional[ArrayLike] = None) -> None:
        """Reset (all, or where ``mask``) to rest: spool centred and still, pressures balanced.

        extension: piston extension x [m] (diagnostics only: the rest pressures do not depend on
            it).
        mask: boolean, ``batch_shape`` or a prefix of it (e.g. (num_envs,)).
        load_force: the force [N, extending positive] the cylinder must produce to hold the
            static load (e.g. required joint torque / moment arm); default 0.  The pressures are
            ``HydraulicConfig.balanced_pressures(load_force)``: pA AA - pB AB = load_force with
            pA + pB = ps + pt (mid-level chambers).
        """
        shape = self.batch_shape
        x = np.broadcast_to(np.asarray(extension, dtype=float), shape)
        pa, pb = self.cfg.balanced_pressures(0.0 if load_force is None else load_force)
        new_p = np.stack([np.broadcast_to(pa, shape), np.broadcast_to(pb, shape)]).astype(float)
        force = new_p[0] * self._aa - new_p[1] * self._ab
        leak = self._cl * (new_p[0] - new_p[1])
        m = self._expand_mask(mask)
        if m is None or not hasattr(self, "_p"):
            self._p = new_p
            self._sx = np.zeros((2,) + shape)
            self._sv = np.zeros((2,) + shape)
            self._spool_avg = (np.zeros((2,) + shape),)
            self.extension = np.array(x)
            self.force = np.array(force)
            self.leakage_flow = np.array(leak)
            for name in self._OUTPUTS:
                setattr(self, name, np.zeros(shape))
            self.clip_count = np.zeros(shape, dtype=np.int64)
            return
        self._p = np.where(m, new_p, self._p)
        self._sx = np.where(m, 0.0, self._sx)
        self._sv = np.where(m, 0.0, self._sv)
        self._spool_avg = tuple(np.where(m, 0.0, a) for a in self._spool_avg)
        self.extension = np.where(m, x, self.extension)
        self.force = np.where(m, force, self.force)
        self.leakage_flow = np.where(m, leak, self.leakage_flow)
        for name in self._OUTPUTS:
            setattr(self, name, np.where(m, 0.0, getattr(self, name)))
        self.clip_count = np.where(m, 0, self.clip_count)

    def _plan(self, dt: float) -> _Plan:
        plan = self._plans.get(dt)
        if plan is None:
            if not (isinstance(dt, (float, int, np.floating)) and 0.0 < dt < math.inf):
                raise ValueError(f"dt={dt!r} must be a positive finite time step")
            plan = self._plans[dt] = _Plan(self, float(dt))
        return plan

    def step(self, command: ArrayLike, extension: ArrayLike, velocity: ArrayLike,
             dt: float) -> np.ndarray:
        """Advance the hydraulics by one physics step dt; return the force [N] for the next one.

        extension x_k [m] and velocity x'_k [m/s]: the pistons' state from the rigid-body sim now;
        command u_k: valve command for the coming step (clipped to [-1, 1]).  All broadcast to
        ``batch_shape``.

        Staggered (leapfrog) coupling, matched to MuJoCo's semi-implicit Euler, where x'_k is the
        velocity with which the piston moved over the step just simulated (x_k = x_{k-1} + dt
        x'_k):
          1. the pressures are brought up to t_k over that step, with x' = x'_k held, the volumes
             along x_k - x'_k (t_k - t), and the spool trajectory of the previous call;
          2. the spool is advanced exactly over the coming step [t_k, t_k + dt] with u_k held;
          3. the returned force F_k = pA AA - pB AB - fv x'_k - Fc tanh(x'_k / vc) is the force
             to apply over the coming step.
        So the command acts on the pressures from the next call on (the causal timing: the
        spool needs time to move), the flows reported are averages over the step just done, and
        their volumes match the piston's displacement x_k - x_{k-1} exactly.
        """
        plan = self._plans.get(dt)
        if plan is None:
            plan = self._plan(dt)
        n = plan.n
        v = np.asarray(velocity, dtype=float)
        x = np.asarray(extension, dtype=float)
        ones2 = self._ones2
        x2 = ones2 * x  # stacked duplicates: no broadcasting below
        v2 = ones2 * v
        spool_avg = self._spool_avg
        if len(spool_avg) != n:  # dt changed since the spool was advanced: use its mean
            spool_avg = (sum(spool_avg) / len(spool_avg),) * n
        av = self._areas * v2  # [AA x', AB x']
        p = self._p
        # ---- 1. pressures over the step just simulated
        for i in range(n):
            xm = spool_avg[i]
            xs = _uclip(x2 - v2 * plan.back[i], self._zero, self._S)
            p_new, q, leak, relief = self._substep(p, xm, xs, av, plan, None)
            if p_new.max() > self._fast_hi or p_new.min() < self._fast_lo:
                p_new, q, leak, relief = self._outside(p, p_new, xm, xs, av, plan)
            p = p_new
            qa, qb = q[0], q[1]
            supply = np.where(xm[0] >= 0.0, qa, -qb)
            if n == 1:
                self.flow_a, self.flow_b, self.leakage_flow = qa, qb, leak
                self.relief_flow = self._zeros if relief is None else relief
                self.supply_flow = supply
                self.pump_flow = np.maximum(supply, self._zero)
            else:
                if i == 0:
                    acc = [np.zeros(self.batch_shape) for _ in range(6)]
                acc[0] += qa
                acc[1] += qb
                acc[2] += leak
                if relief is not None:
                    acc[3] += relief
                acc[4] += supply
                acc[5] += np.maximum(supply, self._zero)
        if n > 1:
            (self.flow_a, self.flow_b, self.leakage_flow, self.relief_flow, self.supply_flow,
             self.pump_flow) = (s_ * (1.0 / n) for s_ in acc)
        self._p = p
        # ---- 2. spool over the coming step (exact ZOH), remembering its sub-step averages
        u2 = ones2 * _uclip(np.asarray(command, dtype=float), -1.0, 1.0)
        sx, sv = self._sx, self._sv
        avgs = []
        for i in range(n):
            avgs.append(plan.m0 * sx + plan.m1 * sv + plan.m2 * u2)
            sx, sv = (plan.f00 * sx + plan.f01 * sv + plan.g0 * u2,
                      plan.f10 * sx + plan.f11 * sv + plan.g1 * u2)
            if sx.max() > 1.0 or sx.min() < -1.0:
                sv = np.where(((sx >= 1.0) & (sv > 0.0)) | ((sx <= -1.0) & (sv < 0.0)), 0.0, sv)
                sx = np.clip(sx, -1.0, 1.0)
                avgs[-1] = np.clip(avgs[-1], -1.0, 1.0)
        self._sx, self._sv = sx, sv
        self._spool_avg = avgs
        # ---- 3. outputs
        self.return_flow = self.supply_flow - self.flow_a + self.flow_b  # Qs - Qt = QA - QB
        self.hydraulic_power = self._psa * self.pump_flow
        self.extension = x
        force = (p[0] * self._aa - p[1] * self._ab
                 - (self._fv * v + self._fc * np.tanh(v * self._inv_vc)))
        self.force = force
        self.mechanical_power = force * v
        return force

    def _substep(self, p, xm, xs, av, plan, active):
        """One pressure sub-step (ROS2 or linearly-implicit Euler), inputs held per sub-step.

        All arguments stacked (2,) + batch: p = [pA, pB]; xm: average spool position (both
        rows); xs: extension at the sub-step mid-point; av = [AA x', AB x']; active: None or
        (gr, thr) for the relief / anti-cavitation valves of the chambers in the active set
        (flow gr (p - thr) out of the chamber, linear in p).
        Returns (p_new, q, leak, relief): the effective flows of the sub-step q = [QA, QB],
        leakage and relief (summed over both chambers; None if no valve active), for which
        (V/beta) (p_new - p) / h = sig (q - A x' - [leak, -leak]) - relief holds exactly.
        """
        cl, dl2, half, sig = self._cl, self._dl2, self._half, self._sig
        sgs = np.copysign(self._one, xm) * sig
        kx = self._kv * xm
        kabs = np.abs(kx)
        C = plan.c0 + plan.cx * xs  # V / (beta gamma h)
        # stage 1: orifice flows Q = Kv xv s(d) and conductances g = Kv |xv| s'(d) at p
        d = self._hw + sgs * (self._mid - p)  # [ps - pA, pB - pt] or [pA - pt, ps - pB]
        d2 = d * d
        r = d2 + dl2
        w = r ** -0.25
        q = kx * (d * w)  # [QA, QB]
        g = kabs * (w * (half * d2 + dl2) / r)  # [-dQA/dpA, dQB/dpB] >= 0
        lk = cl * (p - p[::-1])  # [leak, -leak]
        f = sig * (q - av) - lk  # net inflow into each chamber
        a = C + g + cl
        if active is not None:
            gr, thr = active
            f = f - gr * (p - thr)
            a = a + gr
        ar = a[::-1]
        det = a * ar - self._cl2
        k1 = (ar * f + cl * f[::-1]) / det
        if not self._ros2:
            q_eff = q + self._sig_q * g * k1
            leak = lk[0] + cl * (k1[0] - k1[1])
            relief = None
            if active is not None:
                rel = gr * (p + k1 - thr)
                relief = rel[0] + rel[1]
            return p + k1, q_eff, leak, relief
        # stage 2 (ROS2, Verwer et al. 1999): (C - J) k2 = f(p + k1/gamma) - 2 C k1
        ig = plan.inv_gamma
        p2 = p + k1 * ig
        d = self._hw + sgs * (self._mid - p2)
        q2 = kx * (d * (d * d + dl2) ** -0.25)
        lk2 = cl * (p2 - p2[::-1])
        f2 = sig * (q2 - av) - lk2 - self._two * C * k1
        if active is not None:
            f2 = f2 - gr * (p2 - thr)
        k2 = (ar * f2 + cl * f2[::-1]) / det
        ks = k1 + k2
        dp = (k1 + half * ks) * ig  # (1.5 k1 + 0.5 k2) / gamma
        # effective flows = mean of the two stages' linearized flows
        q_eff = half * (q + q2 + self._sig_q * g * ks)
        leak = half * (lk[0] + lk2[0] + cl * (ks[0] - ks[1]))
        relief = None
        if active is not None:
            rel = half * gr * (p - thr + p2 - thr + ks)
            relief = rel[0] + rel[1]
        return p + dp, q_eff, leak, relief

    # ---- rarely used branches (kept out of the hot path)
    def _outside(self, p, p_new, xm, xs, av, plan):
        """The new pressures left [anti-cavitation, relief] (or the clip range).

        Redo the sub-step with the relief / anti-cavitation valves of the chambers predicted
        outside (active set; their flow is linear in p, so the implicit step treats it exactly),
        then apply the safety clip (counted in ``clip_count``).
        """
        over = (p_new > self._prel) if self._krel > 0.0 else np.zeros(p.shape, dtype=bool)
        under = (p_new < self._pcav) if self._kcav > 0.0 else np.zeros(p.shape, dtype=bool)
        if over.any() or under.any():
            gr = self._krel * over + self._kcav * under
            thr = np.where(over, self._prel, self._pcav)
            p_new, q, leak, relief = self._substep(p, xm, xs, av, plan, (gr, thr))
        else:
            p_new, q, leak, relief = self._substep(p, xm, xs, av, plan, None)
        if p_new.max() > self._pmax or p_new.min() < self._pmin:
            outside = (p_new > self._pmax) | (p_new < self._pmin)
            self.clip_count = self.clip_count + outside.sum(axis=0)
            p_new = np.clip(p_new, self._pmin, self._pmax)
        return p_new, q, leak, relief

    def relief_flows(self, pressures: ArrayLike) -> np.ndarray:
        """Relief (+, chamber -> tank) / anti-cavitation (-) valve flows at stacked [pA, pB]."""
        p = np.asarray(pressures, dtype=float)
        return (self._krel * np.maximum(p - self._prel, 0.0)
                + self._kcav * np.minimum(p - self._pcav, 0.0))


# --------------------------------------------------------------------------------------------
# A cylinder driving a point mass (tests, tuning, users)


@dataclass
class MassLoadResult:
    """Trajectory of ``simulate_mass_load``: arrays of shape (N + 1,) + batch_shape.

    Index k is time t_k = k dt (index 0 the initial state).  For method "step", entry k holds the
    state (x, v, pressures, spool) at t_k, the flows and hydraulic power averaged over
    [t_{k-1}, t_k] (so ``flow[1:].sum(0) * dt`` is the exact volume over [0, t_end]), and the force
    / command / mechanical power applied over [t_k, t_{k+1}]; for method "radau" all entries are
    instantaneous values at t_k.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    command: np.ndarray
    force: np.ndarray
    pressure_a: np.ndarray
    pressure_b: np.ndarray
    spool: np.ndarray
    flow_a: np.ndarray
    flow_b: np.ndarray
    supply_flow: np.ndarray
    return_flow: np.ndarray
    pump_flow: np.ndarray
    leakage_flow: np.ndarray
    relief_flow: np.ndarray
    hydraulic_power: np.ndarray
    mechanical_power: np.ndarray
    clip_count: int = 0
    method: str = "step"
    dt: float = 0.0
    extra: dict = field(default_factory=dict)


_RECORDED = ("force", "pressure_a", "pressure_b", "spool", "flow_a", "flow_b", "supply_flow",
             "return_flow", "pump_flow", "leakage_flow", "relief_flow", "hydraulic_power",
             "mechanical_power")


_RECORDED_STEP = tuple(name for name in _RECORDED if name != "spool")


def _as_callable(value) -> Callable:
    if callable(value):
        return value
    const = np.asarray(value, dtype=float)
    return lambda t, x, v: const


def simulate_mass_load(cfg: HydraulicConfig, mass: ArrayLike, command_fn: Callable, t_end: float,
                       dt: float, *, gravity: float = 0.0, external_force=0.0,
                       x0: Optional[ArrayLike] = None, v0: ArrayLike = 0.0,
                       batch_shape: Sequence[int] = (), end_stops: bool = True,
                       balance_load: bool = True, method: str = "step",
                       rtol: float = 1e-8, stop_stiffness: float = 1e8) -> MassLoadResult:
    """Couple cylinder(s) to point mass(es):  m x'' = F + F_ext(t, x, x') - m g.

    command_fn(t, x, v) -> valve command (t float, x/v arrays of ``batch_shape``); for "step" it
    is evaluated at the start of every step and held (zero-order hold), for "radau" continuously.
    external_force: constant or callable(t, x, v) [N, extending positive].  gravity [m/s^2]
    pulls toward x = 0.  x0 defaults to mid-stroke.  balance_load: reset the pressures so that
    the initial hydraulic force holds m g - F_ext(0).

    method="step": what the environment does -- ``HydraulicCylinders.step`` at dt, the mass by
    semi-implicit Euler (like MuJoCo), hard end stops at 0 and S (velocity into a stop zeroed).
    method="radau": stiff reference for a single cylinder (batch_shape ()), the full ODE
    (spool, pA, pB, x, x') by scipy's Radau at ``rtol``; end stops are stiff penalty springs
    (``stop_stiffness``); sampled every dt.  Needs scipy.
    """
    check_choice("method", method, ("step", "radau"))
    batch_shape = tuple(batch_shape)
    n_steps = int(round(t_end / dt))
    S = cfg.stroke
    m = np.broadcast_to(np.asarray(mass, dtype=float), batch_shape)
    fext = _as_callable(external_force)
    x = np.broadcast_to(np.asarray(0.5 * S if x0 is None else x0, dtype=float),
                        batch_shape).copy()
    v = np.broadcast_to(np.asarray(v0, dtype=float), batch_shape).copy()
    load = m * gravity - np.broadcast_to(np.asarray(fext(0.0, x, v), dtype=float), batch_shape)
    if method == "radau":
        return _simulate_radau(cfg, m, command_fn, n_steps, dt, gravity, fext, x, v,
                               load if balance_load else np.zeros(batch_shape), end_stops, rtol,
                               stop_stiffness)
    cyl = HydraulicCylinders(cfg, batch_shape)
    cyl.reset(x, load_force=load if balance_load else None)
    rec = {name: np.zeros((n_steps + 1,) + batch_shape) for name in
           ("x", "v", "command") + _RECORDED}
    for k in range(n_steps + 1):
        t = k * dt
        u = np.broadcast_to(np.asarray(command_fn(t, x, v), dtype=float), batch_shape)
        rec["spool"][k] = cyl.spool  # at t_k (step advances it over the coming step)
        force = cyl.step(u, x, v, dt)  # pressures now at t_k; force for [t_k, t_k+1]
        rec["x"][k], rec["v"][k], rec["command"][k] = x, v, u
        for name in _RECORDED_STEP:
            rec[name][k] = getattr(cyl, name)
        if k == n_steps:
            break
        acc = (force + fext(t, x, v)) / m - gravity
        v = v + dt * acc
        x = x + dt * v
        if end_stops:
            low, high = x <= 0.0, x >= S
            x = np.clip(x, 0.0, S)
            v = np.where((low & (v < 0.0)) | (high & (v > 0.0)), 0.0, v)
    return MassLoadResult(t=np.arange(n_steps + 1) * dt, clip_count=int(cyl.clip_count.sum()),
                          method="step", dt=dt, **rec)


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
    pa0, pb0 = cfg.balanced_pressures(load)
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
        va, vb = cfg.chamber_volumes(x)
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


# --------------------------------------------------------------------------------------------
# Two cylinders in Python floats (one simulation: the batched leg engine at N = 1)


def _nan_max(a: float, b: float) -> float:
    """np.maximum of two floats (NaN propagates, ties keep a)."""
    return b if (b > a or b != b) else a


class ScalarPair:
    """``HydraulicCylinders.step`` of a (1, 2) or (2,) batch in Python floats, for one simulation.

    At one simulation numpy's per-call cost (~1 us) is most of a cylinder step, so this runs the
    hot path of ``step`` (ROS2, one pressure sub-step per step, relief / anti-cavitation and the
    safety clip inactive) as Python float arithmetic: the same operations on the same operands in
    the same order, row by row of the stacked arrays, so every IEEE result is the same. The
    transcendental functions whose numpy loops round differently from libm (``**`` -0.25, tanh)
    are numpy calls on the four chambers / two cylinders at once. A step that needs anything
    else (a chamber outside the fast pressure range, another integrator or sub-step count)
    returns None and the caller runs ``HydraulicCylinders.step`` itself (``store`` / ``load``
    move the state between the two). tests/test_hydraulics.py checks equality against ``step``.

    State: the floats in ``state`` [pA0, pB0, pA1, pB1, sx0, sv0, sx1, sv1, avg0, avg1].
    """

    def __init__(self, cyl: HydraulicCylinders, dt: float):
        self.cyl = cyl
        plan = cyl._plan(dt)
        self.supported = cyl._ros2 and plan.n == 1 and cyl.batch_shape in ((1, 2), (2,))
        f = float
        self._k = (f(plan.back[0]), f(cyl._S), f(cyl._kv), f(cyl._hw), f(cyl._mid), f(cyl._dl2),
                   f(cyl._half), f(cyl._cl), f(cyl._cl2), f(plan.inv_gamma), f(cyl._two),
                   f(cyl._aa), f(cyl._ab), f(cyl._fv), f(cyl._fc), f(cyl._inv_vc),
                   f(cyl._psa), cyl._fast_hi, cyl._fast_lo)
        self._spool = tuple(f(getattr(plan, k)) for k in ("m0", "m1", "m2", "f00", "f01", "g0",
                                                          "f10", "f11", "g1"))
        c0, cx = plan.c0.reshape(2, -1), plan.cx.reshape(2, -1)
        # per cylinder j: (c0A, cxA, c0B, cxB) (identical across the batch: config constants)
        self._c = [(f(c0[0, j]), f(cx[0, j]), f(c0[1, j]), f(cx[1, j])) for j in range(2)]
        self.state = [0.0] * 10
        self.outputs = None
        self._four = np.empty(4)
        self._two_buf = np.empty(2)

    def load(self) -> None:
        """state <- the HydraulicCylinders' arrays."""
        cyl = self.cyl
        p = cyl._p.reshape(2, 2)
        avg = cyl._spool_avg
        if len(avg) != 1:  # dt changed since: HydraulicCylinders.step takes the mean
            avg = (sum(avg) / len(avg),)
        sx, sv, m = cyl._sx.reshape(2, 2), cyl._sv.reshape(2, 2), avg[0].reshape(2, 2)
        self.state = [float(p[0, 0]), float(p[1, 0]), float(p[0, 1]), float(p[1, 1]),
                      float(sx[0, 0]), float(sv[0, 0]), float(sx[0, 1]), float(sv[0, 1]),
                      float(m[0, 0]), float(m[0, 1])]

    def store(self) -> None:
        """The HydraulicCylinders' arrays <- state and the last step's outputs."""
        cyl, s, shape = self.cyl, self.state, self.cyl.batch_shape
        pa0, pb0, pa1, pb1, sx0, sv0, sx1, sv1, m0, m1 = s
        cyl._p = np.array([[pa0, pa1], [pb0, pb1]]).reshape((2,) + shape)
        cyl._sx = np.array([[sx0, sx1], [sx0, sx1]]).reshape((2,) + shape)
        cyl._sv = np.array([[sv0, sv1], [sv0, sv1]]).reshape((2,) + shape)
        cyl._spool_avg = (np.array([[m0, m1], [m0, m1]]).reshape((2,) + shape),)
        if self.outputs is not None:
            for name, pair in self.outputs.items():
                setattr(cyl, name, np.array(pair).reshape(shape))
            cyl.relief_flow = cyl._zeros
            self.outputs = None

    def step(self, u0: float, u1: float, x0: float, x1: float, v0: float, v1: float):
        """One ``HydraulicCylinders.step`` (commands u, extensions x, velocities v of the two
        cylinders): (force0, force1), or None where the fast path does not apply (state
        untouched)."""
        (back, S, kv, hw, mid, dl2, half, cl, cl2, ig, two, aa, ab, fv, fc, inv_vc, psa,
         fast_hi, fast_lo) = self._k
        s = self.state
        pa0, pb0, pa1, pb1, sx0, sv0, sx1, sv1, xm0, xm1 = s
        # ---- 1. pressures: _substep, per cylinder, the stacked rows [A, B] written out
        res = []
        for (pa, pb, xm, x, v, (c0a, cxa, c0b, cxb)) in (
                (pa0, pb0, xm0, x0, v0, self._c[0]), (pa1, pb1, xm1, x1, v1, self._c[1])):
            xs = min(max(x - v * back, 0.0), S)
            ava, avb = aa * v, ab * v
            cs = math.copysign(1.0, xm)
            kx = kv * xm
            kabs = abs(kx)
            Ca, Cb = c0a + cxa * xs, c0b + cxb * xs
            da = hw + cs * (mid - pa)
            db = hw + -cs * (mid - pb)
            res.append((pa, pb, xm, v, ava, avb, kx, kabs, Ca, Cb, da, db))
        four = self._four
        d2 = [res[0][10] * res[0][10], res[0][11] * res[0][11],
              res[1][10] * res[1][10], res[1][11] * res[1][11]]
        r4 = [d2[0] + dl2, d2[1] + dl2, d2[2] + dl2, d2[3] + dl2]
        four[:] = r4
        w4 = (four ** -0.25).tolist()
        stage = []
        for j, (pa, pb, xm, v, ava, avb, kx, kabs, Ca, Cb, da, db) in enumerate(res):
            wa, wb = w4[2 * j], w4[2 * j + 1]
            d2a, d2b, ra, rb = d2[2 * j], d2[2 * j + 1], r4[2 * j], r4[2 * j + 1]
            qa = kx * (da * wa)
            qb = kx * (db * wb)
            ga = kabs * (wa * (half * d2a + dl2) / ra)
            gb = kabs * (wb * (half * d2b + dl2) / rb)
            lka, lkb = cl * (pa - pb), cl * (pb - pa)
            fa = (qa - ava) - lka
            fb = -(qb - avb) - lkb
            a_a, a_b = Ca + ga + cl, Cb + gb + cl
            det_a, det_b = a_a * a_b - cl2, a_b * a_a - cl2
            k1a = (a_b * fa + cl * fb) / det_a
            k1b = (a_a * fb + cl * fa) / det_b
            p2a, p2b = pa + k1a * ig, pb + k1b * ig
            cs = math.copysign(1.0, xm)
            d2_a = hw + cs * (mid - p2a)
            d2_b = hw + -cs * (mid - p2b)
            stage.append((qa, qb, ga, gb, lka, lkb, a_a, a_b, det_a, det_b, k1a, k1b, p2a, p2b,
                          d2_a, d2_b))
        four[:] = [stage[0][14] * stage[0][14] + dl2, stage[0][15] * stage[0][15] + dl2,
                   stage[1][14] * stage[1][14] + dl2, stage[1][15] * stage[1][15] + dl2]
        w4 = (four ** -0.25).tolist()
        new = []
        for j, ((pa, pb, xm, v, ava, avb, kx, kabs, Ca, Cb, da, db),
                (qa, qb, ga, gb, lka, lkb, a_a, a_b, det_a, det_b, k1a, k1b, p2a, p2b,
                 e_a, e_b)) in enumerate(zip(res, stage)):
            q2a = kx * (e_a * w4[2 * j])
            q2b = kx * (e_b * w4[2 * j + 1])
            lk2a, lk2b = cl * (p2a - p2b), cl * (p2b - p2a)
            f2a = (q2a - ava) - lk2a - two * Ca * k1a
            f2b = -(q2b - avb) - lk2b - two * Cb * k1b
            k2a = (a_b * f2a + cl * f2b) / det_a
            k2b = (a_a * f2b + cl * f2a) / det_b
            ksa, ksb = k1a + k2a, k1b + k2b
            dpa, dpb = (k1a + half * ksa) * ig, (k1b + half * ksb) * ig
            qea = half * (qa + q2a + -ga * ksa)
            qeb = half * (qb + q2b + gb * ksb)
            leak = half * (lka + lk2a + cl * (ksa - ksb))
            new.append((pa + dpa, pb + dpb, qea, qeb, leak))
        pn = (new[0][0], new[0][1], new[1][0], new[1][1])
        if not (pn[0] != pn[0] or pn[1] != pn[1] or pn[2] != pn[2] or pn[3] != pn[3]):
            if max(pn) > fast_hi or min(pn) < fast_lo:
                return None  # relief / anti-cavitation / clip: HydraulicCylinders._outside
        # ---- 2. the spool over the coming step
        m0, m1, m2, f00, f01, g0, f10, f11, g1 = self._spool
        u0 = min(max(u0, -1.0), 1.0)
        u1 = min(max(u1, -1.0), 1.0)
        avg0 = m0 * sx0 + m1 * sv0 + m2 * u0
        avg1 = m0 * sx1 + m1 * sv1 + m2 * u1
        sx0, sv0 = f00 * sx0 + f01 * sv0 + g0 * u0, f10 * sx0 + f11 * sv0 + g1 * u0
        sx1, sv1 = f00 * sx1 + f01 * sv1 + g0 * u1, f10 * sx1 + f11 * sv1 + g1 * u1
        if not (sx0 != sx0 or sx1 != sx1) and (max(sx0, sx1) > 1.0 or min(sx0, sx1) < -1.0):
            if (sx0 >= 1.0 and sv0 > 0.0) or (sx0 <= -1.0 and sv0 < 0.0):
                sv0 = 0.0
            if (sx1 >= 1.0 and sv1 > 0.0) or (sx1 <= -1.0 and sv1 < 0.0):
                sv1 = 0.0
            sx0, sx1 = min(max(sx0, -1.0), 1.0), min(max(sx1, -1.0), 1.0)
            avg0, avg1 = min(max(avg0, -1.0), 1.0), min(max(avg1, -1.0), 1.0)
        # ---- 3. outputs
        tb = self._two_buf
        tb[0], tb[1] = v0 * inv_vc, v1 * inv_vc
        t0, t1 = np.tanh(tb).tolist()
        out = {}
        forces = []
        for j, (v, t, (pa_n, pb_n, qa, qb, leak), xm, x) in enumerate(
                ((v0, t0, new[0], xm0, x0), (v1, t1, new[1], xm1, x1))):
            supply = qa if xm >= 0.0 else -qb
            pump = _nan_max(supply, 0.0)
            force = pa_n * aa - pb_n * ab - (fv * v + fc * t)
            forces.append(force)
            for name, val in (("flow_a", qa), ("flow_b", qb), ("leakage_flow", leak),
                              ("supply_flow", supply), ("pump_flow", pump),
                              ("return_flow", supply - qa + qb), ("hydraulic_power", psa * pump),
                              ("extension", x), ("force", force),
                              ("mechanical_power", force * v)):
                out.setdefault(name, []).append(val)
        self.state = [pn[0], pn[1], pn[2], pn[3], sx0, sv0, sx1, sv1, avg0, avg1]
        self.outputs = out
        return forces[0], forces[1]
