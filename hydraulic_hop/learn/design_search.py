"""Learned co-design (``algo.design.learn=true``, config/codesign.py): the cross-entropy method
over the design, with the policy that is learning it as the judge.

The design distribution is a Gaussian per design axis (levels of config/perturb.py's axes, in
task.randomize's units), truncated to the axis's task.randomize range. The training engine draws
each episode's design from it (randomization.EpisodeLevels.set_distribution), so the policy,
which observes its design, trains on the designs the search is considering. At each evaluation
from ``start_frames`` on, ``candidates`` designs drawn from it (``scouts`` of them uniformly over
the range) are scored by the deployed policy's deterministic episode on each (the evaluation env
with the design's levels pinned), and the mean and spread move ``smoothing`` of the way toward
the ``elites`` best (the spread never below ``min_std``). The design the run delivers is the
mean: its evaluations run on it.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from hydraulic_hop.config.codesign import CoDesignConfig
from hydraulic_hop.config.perturb import perturbed_task
from hydraulic_hop.envs.randomization import truncated_normal

DESIGN_SEED_OFFSET = 20_000  # the candidates' stream, apart from the env and evaluation seeds
# A generation's figures in the metrics row: its best candidate's return and their mean
CANDIDATE_COLUMNS = ("design_best_candidate_return", "design_mean_candidate_return")

__all__ = ["CANDIDATE_COLUMNS", "DESIGN_SEED_OFFSET", "SWEPT_COLUMNS", "DesignSearch",
           "design_parameters", "physical_key"]


# The metrics row's column (design_<key>) of each pogo design parameter a co-design sweep
# (config/optimize.py's DESIGN_PARAMETERS) varies: where the report reads a learned design
SWEPT_COLUMNS = {"natural_frequency_hz": "design_natural_frequency_hz",
                 "damping_ratio": "design_damping_ratio",
                 "actuator_mass": "design_actuator_mass_kg", "stroke": "design_stroke_m"}


def design_parameters(task, levels: dict[str, float]) -> dict[str, float]:
    """The physical design of ``task`` at ``levels``: what a user builds (the pogo's spring,
    masses and stroke; the leg's supply pressure and valve flow)."""
    model = perturbed_task(task, levels)
    if model.system == "pogo":
        p = model.pogo
        return {"natural_frequency_hz": p.natural_frequency_hz, "stiffness_n_per_m": p.stiffness,
                "damping_ratio": p.damping_ratio, "actuator_mass_kg": p.actuator_mass,
                "rod_mass_kg": p.rod_mass, "stroke_m": p.stroke}
    h = model.leg.hydraulics
    return {"supply_pressure_mpa": h.supply_pressure / 1e6, "rated_flow": h.rated_flow}


def physical_key(system: str) -> str:
    """The design parameter the training recording plots for ``system``."""
    return "natural_frequency_hz" if system == "pogo" else "supply_pressure_mpa"


class DesignSearch:
    """The design distribution of a training run and its CEM updates (see the module)."""

    def __init__(self, cfg: CoDesignConfig, task, seed: int):
        self.cfg, self.task, self.axes = cfg, task, list(cfg.axes)
        bounds = np.array([getattr(task.randomize, a) for a in self.axes], dtype=float)
        self.low, self.high = bounds[:, 0], bounds[:, 1]
        width = self.high - self.low
        self.mean = (self.low + self.high) / 2.0
        self.std = cfg.initial_std * width
        self.min_std = cfg.min_std * width
        self.generations = 0
        self.rng = np.random.RandomState(seed + DESIGN_SEED_OFFSET)

    # -- the distribution --------------------------------------------------------------------------
    @property
    def design(self) -> dict[str, float]:
        """The design the run delivers now: the distribution's mean, {axis: level}."""
        return {a: float(m) for a, m in zip(self.axes, self.mean, strict=True)}

    @property
    def distribution(self) -> dict[str, tuple[float, float]]:
        return {a: (float(m), float(s))
                for a, m, s in zip(self.axes, self.mean, self.std, strict=True)}

    def sample(self, n: int, scouts: int = 0) -> list[dict[str, float]]:
        """``n`` designs with the search's own RNG: the first ``n - scouts`` from the truncated
        Gaussian, the last ``scouts`` uniform over the range."""
        bounds = list(zip(self.axes, self.mean, self.std, self.low, self.high, strict=True))
        drawn = [{a: truncated_normal(self.rng, m, s, lo, hi) for a, m, s, lo, hi in bounds}
                 for _ in range(n - scouts)]
        return drawn + [{a: float(self.rng.uniform(lo, hi)) for a, _, _, lo, hi in bounds}
                        for _ in range(scouts)]

    def update(self, designs: list[dict[str, float]], scores: list[float]) -> None:
        """One CEM step: mean and spread ``smoothing`` of the way to the elites' (the first of
        equal scores wins); the spread kept at ``min_std`` or more, the mean in the range."""
        order = np.argsort(-np.asarray(scores, dtype=float), kind="stable")[:self.cfg.elites]
        elites = np.array([[designs[i][a] for a in self.axes] for i in order])
        alpha = self.cfg.smoothing
        self.mean = np.clip((1 - alpha) * self.mean + alpha * elites.mean(axis=0),
                            self.low, self.high)
        self.std = np.maximum((1 - alpha) * self.std + alpha * elites.std(axis=0), self.min_std)
        self.generations += 1

    def step(self, frames: int, score: Callable[[dict[str, float]], float]) -> dict[str, float]:
        """At an evaluation: from ``start_frames`` on, score ``candidates`` designs with
        ``score(levels)`` (the policy's return on that design) and update. Returns the
        generation's figures for the metrics row ({} before the search starts)."""
        if frames < self.cfg.start_frames:  # NaN: the columns exist from the first row on
            return dict.fromkeys(CANDIDATE_COLUMNS, float("nan"))
        designs = self.sample(self.cfg.candidates, self.cfg.scouts)
        scores = [float(score(d)) for d in designs]
        self.update(designs, scores)
        return dict(zip(CANDIDATE_COLUMNS, (max(scores), float(np.mean(scores))), strict=True))

    def row(self) -> dict[str, float]:
        """The metrics row's design columns: each axis's mean level and spread, and the mean
        design's physical parameters."""
        row = {}
        for a, m, s in zip(self.axes, self.mean, self.std, strict=True):
            row[f"design_{a}"], row[f"design_{a}_std"] = float(m), float(s)
        row.update({f"design_{k}": v for k, v in design_parameters(self.task, self.design).items()})
        return row

    # -- saving ------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"axes": list(self.axes), "mean": self.mean.tolist(), "std": self.std.tolist(),
                "generations": self.generations, "rng": self.rng.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if list(state["axes"]) != self.axes:
            raise ValueError(f"a design search over {state['axes']} cannot continue one over "
                             f"{self.axes}")
        self.mean, self.std = np.array(state["mean"]), np.array(state["std"])
        self.generations = int(state["generations"])
        self.rng.set_state(state["rng"])
