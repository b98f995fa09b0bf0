"""A task: which system, its physics, its target and what the policy observes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from omegaconf import MISSING

from hydraulic_hop.config.guide import ResidualConfig
from hydraulic_hop.config.leg import LegTaskConfig
from hydraulic_hop.config.perturb import AXES, RandomizeConfig, axes_of, randomized_axes
from hydraulic_hop.config.pogo import PogoConfig, RewardConfig
from hydraulic_hop.validation import ConfigError, check_choice, check_range

# Values in a leg task's target: h (leg_jump); h and d (leg_distance and leg_goal, the
# goal-conditioned leg_distance); none on the obstacle course.
LEG_TARGET_SIZES = {"leg_jump": 1, "leg_distance": 2, "leg_goal": 2}

PAPER_B_OBSERVATION = ("height", "height_velocity", "actuator_position", "actuator_velocity")
POGO_OBSERVABLE = PAPER_B_OBSERVATION + ("elapsed_time", "landings")


@dataclass
class TaskConfig:
    name: str = MISSING
    system: str = "pogo"
    jumps: int = 1  # pogo: landings that end the episode: 1 single jump, 2 stutter jump
    reward: RewardConfig = field(default_factory=RewardConfig)
    pogo: Optional[PogoConfig] = None
    # Pogo: the signals the policy sees, each divided by its observation_scale entry. Paper B's
    # four are the state; "elapsed_time" (s since the rest state) and "landings" let a policy
    # time its jump (the start is always the same, so the best jump is a function of time).
    # Paper B's own four: algo=td3_paper_b (conf/algo_task/td3_paper_b.yaml).
    observation: list[str] = field(default_factory=lambda: list(POGO_OBSERVABLE))
    # divisors: 1 cm, 0.5 m/s, half the stroke, 0.5 m/s, 2 control steps (20 ms), 1 landing
    observation_scale: list[float] = field(
        default_factory=lambda: [0.01, 0.5, 0.0125, 0.5, 0.02, 1.0])
    leg: Optional[LegTaskConfig] = None
    # Leg targets: [h] (leg_jump) or [h, d] (leg_distance, leg_goal), m; or a preset name from
    # ``presets``. leg_goal: a target given here is every episode's (evaluating the one policy
    # at one target); with none, each episode draws its own from ``target_range``.
    target: list[float] = field(default_factory=list)
    preset: Optional[str] = None
    presets: dict[str, list[float]] = field(default_factory=dict)
    # leg_goal: [[h_low, h_high], [d_low, d_high]] (m), each episode's target drawn uniformly
    # from it; evaluations run the target_grid x target_grid grid over it (endpoints included).
    target_range: list[list[float]] = field(default_factory=list)
    # leg_goal: [h_margin, d_margin] (m) by which the training episodes' draws reach past
    # target_range on each side (empty: none), so the grid's edges are not also the edges of
    # what the policy trains on; evaluations and validation stay on target_range.
    training_target_margin: list[float] = field(default_factory=list)
    target_grid: int = 5
    # leg_goal: each evaluation also runs the (target_grid - 1)^2 validation targets halfway
    # between the grid's points (none on the grid), logged as val_return and val_success; with
    # algo.eval.result=best the evaluation with the highest val_return is the run's result, so the
    # grid that scores the policy does not also pick it.
    validation_grid: bool = False
    # The world not being the model (config/perturb.py's axes "delay", "observation_noise"):
    # the env applies each action this many control steps (the leg: decisions) after the policy
    # chose it, the actuator's neutral command before the first arrives...
    action_delay: int = 0
    # The policy also observes this many of the actions it chose that the delay has not yet
    # applied (each slot: the action, and a 1 where it is still pending; zeros past the
    # episode's delay), at most the longest delay configured. Without them a delayed policy
    # cannot tell a push already on its way from none: a leg at rest before its first delayed
    # decision looks the same as at its start. A count, not a switch, so that an evaluation on
    # a longer delay keeps the observation the policy learned on.
    observed_pending_actions: int = 0
    # ... and adds Gaussian noise of this std to every entry of the policy's observation (in its
    # scaled units), drawn from the env's seeded generator.
    observation_noise: float = 0.0
    # Pogo: a flight whose apex stays below this (m) is not a jump: its landing neither counts
    # nor ends the episode. 0 is paper B's rule (every lift-off counts, however small).
    min_flight_height: float = 0.0
    # Training episodes on perturbed models (config/perturb.py): task.randomize.<axis>=[lo, hi]
    randomize: RandomizeConfig = field(default_factory=RandomizeConfig)
    # Pogo, guided (config/guide.py): the optimizer's command played, the policy correcting it
    residual: ResidualConfig = field(default_factory=ResidualConfig)

    def __post_init__(self) -> None:
        check_choice("task.system", self.system, ("pogo", "leg"))
        self._check_perturbations()
        if self.system == "pogo":
            self.pogo = self.pogo or PogoConfig()
        self._check_residual()
        if self.system == "pogo":
            check_range("task.jumps", self.jumps, 1, 10)
            for key in self.observation:
                check_choice("task.observation entry", key, POGO_OBSERVABLE)
            if not self.observation or len(set(self.observation)) != len(self.observation):
                raise ConfigError(f"task.observation={self.observation} must name distinct "
                                  f"signals of {list(POGO_OBSERVABLE)}")
            if (len(self.observation_scale) != len(self.observation)
                    or min(self.observation_scale) <= 0):
                raise ConfigError(f"task.observation_scale={self.observation_scale} must be "
                                  f"{len(self.observation)} positive numbers, one per "
                                  f"task.observation entry {self.observation}")
            return
        self.leg = self.leg or LegTaskConfig()
        if self.preset is not None:
            if self.preset not in self.presets:
                raise ConfigError(f"task.preset={self.preset!r} is not one of "
                                  f"{sorted(self.presets)}")
            self.target = list(self.presets[self.preset])
        needed = LEG_TARGET_SIZES.get(self.name, 0)
        if self.name == "leg_goal":
            if (len(self.target_range) != needed
                    or any(len(r) != 2 or not 0.0 < r[0] < r[1] <= 5.0
                           for r in self.target_range)):
                raise ConfigError(f"task.target_range={self.target_range} must be [[h_low, "
                                  "h_high], [d_low, d_high]] with 0 < low < high <= 5 m")
            check_range("task.target_grid", self.target_grid, 2, 20)
            self._check_training_target_margin()
            if self.target and len(self.target) != needed:
                raise ConfigError(f"task.target={self.target} needs {needed} values (or none: "
                                  f"targets drawn from task.target_range) for {self.name}")
        elif self.target_range or self.training_target_margin:
            key, value = (("target_range", self.target_range) if self.target_range
                          else ("training_target_margin", self.training_target_margin))
            raise ConfigError(f"task.{key}={value} applies to leg_goal, not to {self.name}")
        elif self.validation_grid:
            raise ConfigError(f"task.validation_grid=true validates over leg_goal's target "
                              f"range, which {self.name} does not have")
        elif len(self.target) < needed:
            raise ConfigError(f"task.target={self.target} needs {needed} value(s) for {self.name}")
        for i, value in enumerate(self.target):
            check_range(f"task.target[{i}]", value, 0.0, 5.0, low_open=True)
        if self.leg.course != "fixed" and self.name != "leg_obstacles":
            raise ConfigError(f"task.leg.course={self.leg.course} draws obstacle courses, which "
                              f"{self.name} does not have (leg_obstacles)")
        if self.leg.course_view != "next" and self.name != "leg_obstacles":
            raise ConfigError(f"task.leg.course_view={self.leg.course_view} is what a policy "
                              f"sees of an obstacle course, which {self.name} does not have")
        if self.leg.landing_weight and self.name != "leg_jump":
            raise ConfigError(f"task.leg.landing_weight={self.leg.landing_weight} prices a jump "
                              f"in place (leg_jump), not {self.name}'s landing")
        self._check_target_jitter()

    def _check_residual(self) -> None:
        self.residual.check_task(self.name, self.system,
                                 self.pogo.max_steps if self.pogo else None)

    @property
    def delay_limit(self) -> int:
        """The longest delay (control steps) an episode may take: task.action_delay plus the
        most task.randomize.delay draws."""
        return self.action_delay + int(max(self.randomize.delay, default=0))

    def _check_perturbations(self) -> None:
        AXES["delay"].check(self.action_delay, "task.action_delay")
        AXES["observation_noise"].check(self.observation_noise, "task.observation_noise")
        if not 0 <= self.observed_pending_actions <= self.delay_limit:
            raise ConfigError(f"task.observed_pending_actions={self.observed_pending_actions} "
                              f"must be in [0, {self.delay_limit}], the longest delay "
                              "task.action_delay and task.randomize.delay configure")
        check_range("task.min_flight_height", self.min_flight_height, 0.0, 1.0)
        if self.min_flight_height and self.system != "pogo":
            raise ConfigError(f"task.min_flight_height={self.min_flight_height} applies to the "
                              "pogo's jumps, not to the leg's")
        for name in randomized_axes(self.randomize):
            if name not in axes_of(self.system):
                raise ConfigError(f"task.randomize.{name}={getattr(self.randomize, name)}: "
                                  f"{name} is not an axis of the {self.system} (its axes: "
                                  f"{', '.join(axes_of(self.system))})")

    def _check_training_target_margin(self) -> None:
        margin = self.training_target_margin
        if not margin:
            return
        if len(margin) != len(self.target_range) or min(margin) < 0:
            raise ConfigError(f"task.training_target_margin={margin} must be [h_margin, "
                              "d_margin], each >= 0 m")
        wide = self.training_range
        if any(not (0.0 < low and high <= 5.0) for low, high in wide):
            raise ConfigError(f"task.training_target_margin={margin} widens task.target_range="
                              f"{self.target_range} to {wide}, outside 0 < low and high <= 5 m")

    def _check_target_jitter(self) -> None:
        jitter = self.leg.target_jitter
        check_range("task.leg.target_jitter", jitter, 0.0, 1.0)
        if jitter and self.name not in ("leg_jump", "leg_distance"):
            raise ConfigError(f"task.leg.target_jitter={jitter} draws targets around a task's "
                              f"one target (leg_jump, leg_distance), not on {self.name}")
        if jitter and self.leg.bare_state:
            raise ConfigError(f"task.leg.target_jitter={jitter} needs the target in the "
                              "observation: task.leg.bare_state=true leaves it out")
        if jitter and min(self.target) <= jitter:
            raise ConfigError(f"task.leg.target_jitter={jitter} would draw targets at or "
                              f"below 0 around task.target={self.target}")

    @property
    def samples_targets(self) -> bool:
        """Each episode draws its target from ``target_range`` (leg_goal without a target)."""
        return bool(self.target_range) and not self.target

    @property
    def training_range(self) -> list[list[float]]:
        """The range training episodes draw their targets from (leg_goal): target_range
        widened by training_target_margin on each side."""
        margins = self.training_target_margin or [0.0] * len(self.target_range)
        # rounded so that 0.4 - 0.05 is 0.35, the range a user would write, not 0.35000000000000003
        return [[round(low - m, 9), round(high + m, 9)]
                for (low, high), m in zip(self.target_range, margins)]

    def target_grid_points(self) -> list[list[float]]:
        """The evaluation grid over ``target_range``: every (h, d), h major."""
        axes = [np.linspace(lo, hi, self.target_grid) for lo, hi in self.target_range]
        return [[float(h), float(d)] for h in axes[0] for d in axes[1]]

    def validation_points(self) -> list[list[float]]:
        """The validation targets: the middle of each cell of the evaluation grid, h major."""
        axes = [np.linspace(lo, hi, self.target_grid) for lo, hi in self.target_range]
        mids = [(a[1:] + a[:-1]) / 2 for a in axes]
        return [[float(h), float(d)] for h in mids[0] for d in mids[1]]
