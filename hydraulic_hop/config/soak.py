"""``python -m hydraulic_hop.soak``'s schema (conf/soak.yaml)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hydraulic_hop.config.task import TaskConfig
from hydraulic_hop.validation import ConfigError, check_choice, check_range


@dataclass
class SoakConfig:
    """``python -m hydraulic_hop.soak``: drive a task's batched envs with hostile actions and
    count what must never happen (tools/soak.py)."""

    task: TaskConfig = field(default_factory=TaskConfig)
    steps: int = 100_000  # env steps in all, shared equally by the action kinds
    num_envs: int = 64  # simulations stepped together
    # random: uniform each step; bang_bang: +-1 held for 1..hold_max steps; extreme: +-1 at
    # random each step (every actuator at a bound)
    kinds: list[str] = field(default_factory=lambda: ["random", "bang_bang", "extreme"])
    hold_max: int = 20
    seed: int = 0
    progress: bool = True
    debug: bool = False  # a user error shows its traceback (as HYDRA_FULL_ERROR=1 does)
    # Tolerances of the checks: the cylinder end stops are soft (MuJoCo contacts), relief valves
    # are proportional, so small excursions past the nominal bounds are physical.
    stroke_tolerance: float = 0.001  # m past 0.201 / 0.261
    pressure_tolerance: float = 1.0e6  # Pa past [0, relief pressure]
    penetration_limit: float = 0.005  # m, deepest foot penetration allowed (leg)

    def __post_init__(self) -> None:
        check_range("steps", self.steps, 1, 10**10)
        check_range("num_envs", self.num_envs, 1, 4096)
        check_range("hold_max", self.hold_max, 1, 10**6)
        check_range("seed", self.seed, 0, 2**31 - 1)
        if not self.kinds:
            raise ConfigError("kinds=[] must name at least one of random, bang_bang, extreme")
        for kind in self.kinds:
            check_choice("kinds entry", kind, ("random", "bang_bang", "extreme"))
        for name in ("stroke_tolerance", "pressure_tolerance", "penetration_limit"):
            check_range(name, getattr(self, name), 0.0)
