"""``python -m hydraulic_hop.robustness``: its schema (controllers on perturbed models)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from hydraulic_hop.validation import ConfigError, check_choice, check_range


@dataclass
class CeilingConfig:
    """The pogo's ceiling: the open-loop optimizer re-run on every perturbed model, started from
    the optimum controller's command (``warm_start``), at this reduced budget. The optimizer's
    own schema (config/optimize.py) says what each stage does."""

    enabled: bool = False
    # "apex" for the height reward, "return" otherwise: what the targets compare
    objective: Optional[str] = None
    random_samples: int = 256  # bang_bang.random_samples
    bang_bang_evaluations: int = 1500
    held_samples: int = 256
    free_evaluations: int = 1500
    seed: int = 0

    def __post_init__(self) -> None:
        if self.objective is not None:
            check_choice("ceiling.objective", self.objective, ("return", "apex", "efficiency"))
        for key in ("random_samples", "bang_bang_evaluations", "held_samples",
                    "free_evaluations"):
            check_range(f"ceiling.{key}", getattr(self, key), 0, 10**7)
        check_range("ceiling.random_samples", self.random_samples, 1, 10**7)


@dataclass
class RobustnessConfig:
    # the axes to sweep (config/perturb.py); empty: every axis of the task's system
    perturb: list[str] = field(default_factory=list)
    # levels per axis, {axis: [levels]}; an axis not named here sweeps its default levels.
    # With one axis in ``perturb``, ``levels=[...]`` gives that axis's.
    levels: dict[str, list[float]] = field(default_factory=dict)
    seeds: int = 5  # perturbation seeds: the noise streams every controller meets, paired
    seed: int = 0  # the first perturbation seed's env seed
    task: Optional[str] = None  # the task when no trained run names it (an optimum, scripted)
    success_fraction: float = 0.9  # pogo: a jump succeeds at this share of the model's best apex
    ceiling: CeilingConfig = field(default_factory=CeilingConfig)
    out: Optional[str] = None  # default outputs/robustness/<task>_<id>
    progress: bool = True

    def __post_init__(self) -> None:
        check_range("seeds", self.seeds, 1, 1000)
        check_range("seed", self.seed, 0, 2**31 - 1001)
        check_range("success_fraction", self.success_fraction, 0.0, 1.0, low_open=True)
        if len(set(self.perturb)) != len(self.perturb):
            raise ConfigError(f"perturb={self.perturb} names an axis twice")
