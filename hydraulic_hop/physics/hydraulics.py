"""Valve-controlled asymmetric hydraulic cylinders (docs/design.md, 1a), vectorized over a batch.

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
cylinder extends), as in docs/design.md, 1a.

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

from hydraulic_hop.config import HydraulicConfig
from hydraulic_hop.physics import hydraulics_kernel as hk

__all__ = [
    "HydraulicConfig",
    "HydraulicCylinders",
    "MassLoadResult",
    "balanced_pressures",
    "chamber_volumes",
    "hydraulic_stiffness",
    "signed_sqrt",
    "valve_flows",
    "min_stable_mass",
    "simulate_mass_load",
]

ArrayLike = Union[float, np.ndarray, Sequence[float]]



# --------------------------------------------------------------------------------------------
# Parameters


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


def chamber_volumes(cfg: HydraulicConfig, extension: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(VA, VB) [m^3] at piston extension x (clipped to [0, S])."""
    x = np.clip(np.asarray(extension, dtype=float), 0.0, cfg.stroke)
    return cfg.dead_volume_a + cfg.AA * x, cfg.dead_volume_b + cfg.AB * (cfg.stroke - x)


def hydraulic_stiffness(cfg: HydraulicConfig, extension: ArrayLike) -> np.ndarray:
    """Oil-column stiffness beta (AA^2/VA + AB^2/VB) [N/m] at extension x (closed valve)."""
    va, vb = chamber_volumes(cfg, extension)
    return cfg.bulk_modulus * (cfg.AA ** 2 / va + cfg.AB ** 2 / vb)


def balanced_pressures(cfg: HydraulicConfig, load_force: ArrayLike = 0.0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Rest pressures that produce ``load_force`` (N, extending) with pA + pB = ps + pt.

    pA + pB = ps + pt is the null condition of a zero-lapped valve whose two edges leak alike:
    at zero load both chambers sit 'mid-level' (pA = 6.10 MPa, pB = 10.00 MPa for the default
    areas; pA AA = pB AB).  Forces beyond what [pt, ps] can produce are clamped.
    """
    ps, pt, aa, ab = cfg.supply_pressure, cfg.tank_pressure, cfg.AA, cfg.AB
    f = np.asarray(load_force, dtype=float)
    pa = np.clip(((ps + pt) * ab + f) / (aa + ab), pt, ps)
    # = ps + pt - pa unless pa was clamped; then re-balance as far as [pt, ps] allows
    pb = np.clip((pa * aa - f) / ab, pt, ps)
    return pa, pb


def min_stable_mass(cfg: HydraulicConfig, dt: float) -> float:
    """Smallest reflected mass [kg] for which the explicit rigid-body coupling at step dt is stable.

    Symplectic-Euler stability of m x'' = -k x - c x' with explicit damping: h^2 k + 2 h c < 4 m,
    with k the largest oil stiffness over the stroke and c = fv + Fc/vc.
    """
    k = float(np.max(hydraulic_stiffness(cfg, np.linspace(0.0, cfg.stroke, 61))))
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


class HydraulicCylinders:
    """A batch of valve-controlled asymmetric cylinders, stepped by ``hydraulics_kernel``.

    State (arrays of ``batch_shape``): ``spool``, ``spool_velocity``, ``pressure_a``,
    ``pressure_b``.  After every ``step``: ``force`` (to apply over the coming step), and,
    averaged over the step just integrated, ``flow_a``, ``flow_b``, ``supply_flow``,
    ``return_flow``, ``pump_flow``, ``leakage_flow``, ``relief_flow``, ``hydraulic_power``;
    ``mechanical_power`` = force * velocity; ``clip_count`` (int64) counts safety-clip events per
    cylinder since its reset.  The numbers live in two float64 tables, one row per cylinder:
    ``state`` (hydraulics_kernel's state columns) and ``outputs`` (its OUTPUTS).

    Parameters, per cylinder: every row starts with ``cfg``; ``use_config`` gives some rows
    another config (domain randomization: each simulation of a batch its own valve, oil and
    friction). ``constants`` and each ``plan(dt)`` hold one row of kernel numbers per cylinder,
    so the kernels read each cylinder's own; ``cfg`` stays the construction config.
    """

    def __init__(self, cfg: Optional[HydraulicConfig] = None,
                 batch_shape: Union[int, Sequence[int]] = (1, 2)) -> None:
        self.cfg = cfg if cfg is not None else HydraulicConfig()
        if isinstance(batch_shape, (int, np.integer)):
            batch_shape = (int(batch_shape),)
        self.batch_shape = tuple(int(n) for n in batch_shape)
        size = int(np.prod(self.batch_shape))
        self.configs: list[HydraulicConfig] = [self.cfg] * size  # each row's
        self.constants = np.tile(kernel_constants(self.cfg), (size, 1))
        self._plans: dict[float, np.ndarray] = {}
        self.state = np.zeros((size, hk.SPOOL_AVERAGE + 1))
        self.outputs = np.zeros((size, len(hk.OUTPUTS)))
        self.reset(np.full(self.batch_shape, 0.5 * self.cfg.stroke))

    def _column(self, table: np.ndarray, column: int) -> np.ndarray:
        return table[:, column].reshape(self.batch_shape)

    def _rows(self, index) -> np.ndarray:
        """The flat row numbers that ``index`` (an index into ``batch_shape``: an int, a slice,
        ``...``, a boolean mask of a prefix of it) selects."""
        numbers = np.arange(len(self.configs)).reshape(self.batch_shape)
        if isinstance(index, (list, np.ndarray)) and np.asarray(index).dtype == bool:
            mask = np.asarray(index)
            while mask.ndim < len(self.batch_shape):
                mask = mask[..., None]
            return numbers[np.broadcast_to(mask, self.batch_shape)].reshape(-1)
        return np.asarray(numbers[index]).reshape(-1)

    def _groups(self, rows: np.ndarray) -> list[tuple[HydraulicConfig, np.ndarray]]:
        """``rows`` grouped by the config they run (one group when all share one)."""
        groups: dict[int, tuple[HydraulicConfig, list[int]]] = {}
        for r in rows:
            cfg = self.configs[r]
            groups.setdefault(id(cfg), (cfg, []))[1].append(int(r))
        return [(cfg, np.array(members, dtype=np.int64)) for cfg, members in groups.values()]

    def use_config(self, cfg: HydraulicConfig, index=...) -> None:
        """The cylinders that ``index`` selects (an index into ``batch_shape``: all by default,
        ``i`` both cylinders of simulation i of an (N, 2) batch) run ``cfg`` from their next
        ``step`` on; their state is kept (``reset`` them for rest pressures of ``cfg``). ``cfg``
        must give the sub-step count the batch runs at each planned dt: the state holds one
        spool average per sub-step, and callers hold the plan, updated in place."""
        rows = self._rows(index)
        if not len(rows):
            return
        plans = {dt: kernel_plan(cfg, dt) for dt in self._plans}
        for dt, plan in plans.items():
            if plan[hk.L_N] != self._plans[dt][0, hk.L_N]:
                raise ValueError(f"hydraulic config with {int(plan[hk.L_N])} sub-steps at "
                                 f"dt={dt} in a batch that runs {int(self._plans[dt][0, hk.L_N])}")
        for r in rows:
            self.configs[r] = cfg
        self.constants[rows] = kernel_constants(cfg)
        for dt, plan in plans.items():
            self._plans[dt][rows] = plan  # in place: callers may hold the plan

    # ---- state views
    @property
    def pressure_a(self) -> np.ndarray:
        return self._column(self.state, hk.PA)

    @property
    def pressure_b(self) -> np.ndarray:
        return self._column(self.state, hk.PB)

    @property
    def spool(self) -> np.ndarray:
        return self._column(self.state, hk.SPOOL)

    @property
    def spool_velocity(self) -> np.ndarray:
        return self._column(self.state, hk.SPOOL_VELOCITY)

    def __getattr__(self, name: str):
        # the step's outputs: flow_a, ..., force (``hydraulics_kernel.OUTPUTS``)
        if name in hk.OUTPUTS and "outputs" in self.__dict__:
            values = self._column(self.outputs, hk.OUTPUTS.index(name))
            return values.astype(np.int64) if name == "clip_count" else values
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def set_state(self, *, spool: Optional[ArrayLike] = None,
                  spool_velocity: Optional[ArrayLike] = None,
                  pressure_a: Optional[ArrayLike] = None,
                  pressure_b: Optional[ArrayLike] = None) -> None:
        """Overwrite parts of the state (tests, restoring snapshots).

        A given spool position is taken as held over the last step (its average), so the next
        ``step`` integrates the pressures with it.
        """
        def flat(val):
            return np.broadcast_to(np.asarray(val, dtype=float), self.batch_shape).reshape(-1)

        if pressure_a is not None:
            self.state[:, hk.PA] = flat(pressure_a)
        if pressure_b is not None:
            self.state[:, hk.PB] = flat(pressure_b)
        if spool is not None:
            self.state[:, hk.SPOOL] = flat(spool)
            self.state[:, hk.SPOOL_AVERAGE:] = flat(spool)[:, None]
        if spool_velocity is not None:
            self.state[:, hk.SPOOL_VELOCITY] = flat(spool_velocity)

    def reset(self, extension: ArrayLike, mask: Optional[ArrayLike] = None, *,
              load_force: Optional[ArrayLike] = None) -> None:
        """Reset (all, or where ``mask``) to rest: spool centred and still, pressures balanced.

        extension: piston extension x [m] (diagnostics only: the rest pressures do not depend on
            it).
        mask: boolean, ``batch_shape`` or a prefix of it (e.g. (num_envs,)).
        load_force: the force [N, extending positive] the cylinder must produce to hold the
            static load (e.g. required joint torque / moment arm); default 0.  The pressures are
            ``balanced_pressures(cfg, load_force)``: pA AA - pB AB = load_force with
            pA + pB = ps + pt (mid-level chambers).
        """
        shape = self.batch_shape
        full = lambda val: np.broadcast_to(np.asarray(val, dtype=float), shape).reshape(-1)
        rows = slice(None)
        if mask is not None:
            m = np.asarray(mask, dtype=bool)
            while m.ndim < len(shape):  # e.g. a per-env mask for (num_envs, 2)
                m = m[..., None]
            rows = np.broadcast_to(m, shape).reshape(-1)
        load = 0.0 if load_force is None else load_force
        if all(cfg is self.cfg for cfg in self.configs):
            pa, pb = balanced_pressures(self.cfg, load)
            pa, pb = full(pa), full(pb)
        else:  # each row's rest pressures from its own supply, tank and areas
            pa, pb, load = np.empty(len(self.configs)), np.empty(len(self.configs)), full(load)
            for cfg, members in self._groups(np.arange(len(self.configs))):
                pa[members], pb[members] = balanced_pressures(cfg, load[members])
        c = self.constants
        self.state[rows] = 0.0
        self.state[rows, hk.PA], self.state[rows, hk.PB] = pa[rows], pb[rows]
        self.outputs[rows] = 0.0
        self.outputs[rows, hk.EXTENSION] = full(extension)[rows]
        self.outputs[rows, hk.FORCE] = pa[rows] * c[rows, hk.C_AA] - pb[rows] * c[rows, hk.C_AB]
        self.outputs[rows, hk.LEAKAGE_FLOW] = c[rows, hk.C_LEAKAGE] * (pa[rows] - pb[rows])

    def plan(self, dt: float) -> np.ndarray:
        """The kernel's per-dt constants (hydraulics_kernel.PLAN), one row per cylinder, built
        once per distinct dt."""
        plan = self._plans.get(dt)
        if plan is None:
            if not (isinstance(dt, (float, int, np.floating)) and 0.0 < dt < math.inf):
                raise ValueError(f"dt={dt!r} must be a positive finite time step")
            rows: dict[int, np.ndarray] = {}
            for cfg in self.configs:
                if id(cfg) not in rows:
                    rows[id(cfg)] = kernel_plan(cfg, float(dt))
            if len({len(row) for row in rows.values()}) > 1:
                raise ValueError(f"hydraulic configs with different sub-step counts at dt={dt} "
                                 "in one batch")
            plan = self._plans[dt] = np.stack([rows[id(cfg)] for cfg in self.configs])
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
        plan = self.plan(dt)
        self._match_substeps(int(plan[0, hk.L_N]))
        flat = lambda val: np.ascontiguousarray(
            np.broadcast_to(np.asarray(val, dtype=float), self.batch_shape).reshape(-1))
        hk.cylinders_step(self.state, self.outputs, flat(command), flat(extension),
                          flat(velocity), self.constants, plan)
        return self.force.copy()

    def _match_substeps(self, n: int) -> None:
        """Resize the spool averages to n sub-steps; after a change of dt the next step holds
        the mean of the previous averages."""
        have = self.state.shape[1] - hk.SPOOL_AVERAGE
        if have != n:
            mean = self.state[:, hk.SPOOL_AVERAGE:].mean(axis=1, keepdims=True)
            self.state = np.concatenate([self.state[:, :hk.SPOOL_AVERAGE],
                                         np.repeat(mean, n, axis=1)], axis=1)

    def relief_flows(self, pressures: ArrayLike) -> np.ndarray:
        """Relief (+, chamber -> tank) / anti-cavitation (-) valve flows at stacked [pA, pB]."""
        p = np.asarray(pressures, dtype=float)
        c = lambda column: self.constants[:, column].reshape(self.batch_shape)  # each row's
        return (c(hk.C_RELIEF_G) * np.maximum(p - c(hk.C_RELIEF_P), 0.0)
                + c(hk.C_CAV_G) * np.minimum(p - c(hk.C_CAV_P), 0.0))


def kernel_constants(cfg: HydraulicConfig) -> np.ndarray:
    """The config's values in hydraulics_kernel.CONSTANTS' order."""
    values = {"AA": cfg.AA, "AB": cfg.AB, "stroke": cfg.stroke, "Kv": cfg.Kv,
              "supply": cfg.supply_pressure,
              "mid": 0.5 * (cfg.supply_pressure + cfg.tank_pressure),
              "half_range": 0.5 * (cfg.supply_pressure - cfg.tank_pressure),
              "laminar_sq": cfg.laminar_pressure ** 2, "leakage": cfg.leakage,
              "viscous": cfg.viscous_friction, "coulomb": cfg.coulomb_friction,
              "inv_coulomb_velocity": 1.0 / cfg.coulomb_velocity,
              "relief_pressure": cfg.relief_pressure,
              "relief_conductance": cfg.relief_conductance,
              "cavitation_pressure": cfg.anticavitation_pressure,
              "cavitation_conductance": cfg.anticavitation_conductance,
              "pressure_min": cfg.pressure_min, "pressure_max": cfg.pressure_max,
              "ros2": 1.0 if cfg.integrator == "ros2" else 0.0}
    return np.array([values[name] for name in hk.CONSTANTS], dtype=np.float64)


def kernel_plan(cfg: HydraulicConfig, dt: float) -> np.ndarray:
    """Per-dt constants (hydraulics_kernel.PLAN): n sub-steps of h = dt / n, the spool's exact
    transition over h, the implicit step's capacities and the sub-step mid-points."""
    n = max(cfg.substeps, int(math.ceil(dt / cfg.max_substep - 1e-9)))
    h = dt / n
    phi, gamma, mid = _spool_transition(cfg, h)
    gam_ros = 1.0 + 1.0 / math.sqrt(2.0) if cfg.integrator == "ros2" else 1.0
    k = 1.0 / (cfg.bulk_modulus * gam_ros * h)  # C = V / (beta gamma h) = c0 + cx x
    head = [n, phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1], gamma[0], gamma[1], mid[0], mid[1],
            mid[2], cfg.dead_volume_a * k, (cfg.dead_volume_b + cfg.AB * cfg.stroke) * k,
            cfg.AA * k, -cfg.AB * k, 1.0 / gam_ros]
    back = [dt - (i + 0.5) * h for i in range(n)]  # sub-step mid-points, back from the end
    return np.array(head + back, dtype=np.float64)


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
                       balance_load: bool = True) -> MassLoadResult:
    """Couple cylinder(s) to point mass(es):  m x'' = F + F_ext(t, x, x') - m g.

    command_fn(t, x, v) -> valve command (t float, x/v arrays of ``batch_shape``), evaluated at
    the start of every step and held (zero-order hold).
    external_force: constant or callable(t, x, v) [N, extending positive].  gravity [m/s^2]
    pulls toward x = 0.  x0 defaults to mid-stroke.  balance_load: reset the pressures so that
    the initial hydraulic force holds m g - F_ext(0).

    What the environment does: ``HydraulicCylinders.step`` at dt, the mass by semi-implicit
    Euler (like MuJoCo), hard end stops at 0 and S (velocity into a stop zeroed). The stiff
    reference the tests compare it with (scipy's Radau on the full ODE) is
    tests/hydraulics_reference.py.
    """
    batch_shape = tuple(batch_shape)
    n_steps = int(round(t_end / dt))
    S = cfg.stroke
    m = np.broadcast_to(np.asarray(mass, dtype=float), batch_shape)
    fext = _as_callable(external_force)
    x = np.broadcast_to(np.asarray(0.5 * S if x0 is None else x0, dtype=float),
                        batch_shape).copy()
    v = np.broadcast_to(np.asarray(v0, dtype=float), batch_shape).copy()
    load = m * gravity - np.broadcast_to(np.asarray(fext(0.0, x, v), dtype=float), batch_shape)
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
