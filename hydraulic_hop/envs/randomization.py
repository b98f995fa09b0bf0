"""Each simulation's perturbation levels (task.randomize), drawn per episode or pinned.

The batched engines (pogo_engine.py, leg_engine.py) run every simulation's episode on the model
of ``perturbed_task(task, levels)`` (config/perturb.py); ``EpisodeLevels`` is what decides those
levels and remembers them, so both engines draw, pin, observe and save them by one rule:

  * a training engine draws, at each simulation's episode reset, every randomized axis's level
    with that simulation's RNG (BatchedEnv's, seeded ``seed + i``): uniform in [low, high], the
    delay a uniform whole number of steps, in config/perturb.py's AXES order; an axis given a
    ``distribution`` (learned co-design, learn/design_search.py) draws from that Gaussian
    truncated to its range instead;
  * ``pin`` makes every later episode of every simulation run the same levels instead (an
    evaluation of one perturbed model, in training or evaluation); unpinned, an evaluation
    engine's episodes are nominal;
  * ``episode_levels`` holds the current episodes' level per simulation of every randomized (or
    pinned) axis, 0 where a simulation runs the nominal model: the action-delay and observation-
    noise transforms (disturbances.py) read "delay" and "observation_noise" there, as levels
    added to the configured ones, so those two axes change nothing in the engines' physics;
  * with task.randomize.observe the observation's "randomized_levels" entry (LEVELS_KEY) holds
    each randomized axis's level over the largest magnitude of its range (O(1) inputs for the
    networks); zeros in nominal episodes, so training and evaluation observations have one size.

What a level does to the model stays the engine's: it builds the model of the physical levels
(``physical``) its own way.
"""

from __future__ import annotations

import numpy as np

from hydraulic_hop.config import ConfigError, TaskConfig
from hydraulic_hop.config.perturb import AXES, axis, randomized_axes, replaced
from hydraulic_hop.tasks.pogo import LEVELS_KEY

__all__ = ["LEVELS_KEY", "TRANSFORM_AXES", "EpisodeLevels", "physical", "truncated_normal"]

# Axes applied by transforms on the policy's side, not by the simulation's model.
TRANSFORM_AXES = ("delay", "observation_noise")


def truncated_normal(rng: np.random.RandomState, mean: float, std: float, low: float,
                     high: float) -> float:
    """A draw of N(mean, std^2) conditioned on [low, high], by rejection with ``rng`` (a
    reproducible stream: the same RNG state gives the same draw). With the mean inside the
    range, each try lands in it with probability >= 1/2 of the mass inside."""
    for _ in range(1000):
        value = rng.normal(mean, std)
        if low <= value <= high:
            return float(value)
    return float(np.clip(mean, low, high))  # a range holding none of the mass


def physical(levels: dict[str, float]) -> dict[str, float]:
    """The levels a simulation's model takes: ``levels`` without the transforms' axes."""
    return {a: v for a, v in levels.items() if a not in TRANSFORM_AXES}


class EpisodeLevels:
    """The perturbation levels of N simulations of ``task`` (see the module's docstring).

    Args:
        task: the engine's nominal TaskConfig; its ``randomize`` says which axes are drawn,
            over which ranges, and whether they are observed.
        num_envs: N.
        training: the engine that collects training data; only it draws.
    """

    def __init__(self, task: TaskConfig, num_envs: int, training: bool):
        randomize = task.randomize
        self.task, self.num_envs = task, num_envs
        self.randomized = randomized_axes(randomize)
        self.drawn = self.randomized if training else []
        self.observed = self.randomized if randomize.observe else []
        self._observe_scale = np.array([max(abs(b) for b in getattr(randomize, a)) or 1.0
                                        for a in self.observed])
        self.levels = {a: np.zeros(num_envs) for a in self.randomized}
        self.observed_levels = np.zeros((num_envs, len(self.observed)))
        self.pinned: dict[str, float] | None = None
        # axis -> (mean, std) of the Gaussian that axis's draws come from (set_distribution)
        self.distribution: dict[str, tuple[float, float]] = {}
        if self.drawn:
            self._check_ranges()

    @property
    def episode_levels(self) -> dict[str, np.ndarray]:
        """The current episodes' level per simulation of every randomized (or pinned) axis,
        in config/perturb.py's AXES order; 0 where a simulation runs the nominal model."""
        return {a: v.copy() for a, v in self.levels.items()}

    def chooses(self, draw: bool) -> bool:
        """Whether the next episode's levels come from this rule (pinned, or drawn when
        ``draw``) rather than from whatever model the simulation was given."""
        return self.pinned is not None or (draw and bool(self.drawn))

    # -- pinning -----------------------------------------------------------------------------------
    def checked(self, levels: dict[str, float]) -> dict[str, float]:
        """``levels`` ({axis: level}) checked against the task's system and the axes' ranges,
        as floats in AXES order (ConfigError naming the axis otherwise)."""
        for name, level in levels.items():
            axis(name, self.task.system).check(level, f"pinned {name} level")
        return {a: float(levels[a]) for a in AXES if a in levels}

    def pin(self, levels: dict[str, float] | None) -> None:
        """Every later episode runs ``levels`` (``checked``'s) instead of the draws; None goes
        back to the draws (training) or the nominal model. The observed levels are then the
        pinned ones: an observed axis left out of ``levels`` reads 0, a pinned axis outside
        task.randomize has no slot; ``episode_levels`` gains the pinned axes."""
        if levels is None:
            self.pinned = None
            keys = self.randomized
        else:
            self.pinned = self.checked(levels)
            keys = [a for a in AXES if a in self.randomized or a in self.pinned]
        self.levels = {a: self.levels.get(a, np.zeros(self.num_envs)) for a in keys}

    def set_distribution(self, distribution: dict[str, tuple[float, float]]) -> None:
        """Later draws of each axis in ``distribution`` ({axis: (mean, std)}, drawn axes
        only) come from that Gaussian truncated to the axis's task.randomize range; the other
        axes stay uniform. {} goes back to uniform draws."""
        for name, (_, std) in distribution.items():
            if name not in self.drawn or AXES[name].integer:
                raise ValueError(f"set_distribution: {name!r} is not a drawn continuous axis "
                                 f"({self.drawn})")
            if not std > 0:
                raise ValueError(f"set_distribution: {name} std={std} must be positive")
        self.distribution = {a: (float(m), float(s)) for a, (m, s) in distribution.items()}

    # -- episodes ----------------------------------------------------------------------------------
    def next(self, i: int, rng: np.random.RandomState, draw: bool) -> dict[str, float]:
        """Simulation i's levels for the episode it starts now, recorded: the pinned ones, a
        draw with ``rng`` (training, when ``draw``) or none (nominal)."""
        if self.pinned is not None:
            levels = self.pinned
        elif draw and self.drawn:
            levels = self._draw(rng)
        else:
            levels = {}
        self.record(i, levels)
        return levels

    def _draw(self, rng: np.random.RandomState) -> dict[str, float]:
        levels = {}
        for name in self.drawn:
            low, high = getattr(self.task.randomize, name)
            if name in self.distribution:
                levels[name] = truncated_normal(rng, *self.distribution[name], low, high)
            elif AXES[name].integer:
                levels[name] = float(rng.randint(int(low), int(high) + 1))
            else:
                levels[name] = float(rng.uniform(low, high))
        return levels

    def record(self, i: int, levels: dict[str, float]) -> None:
        """Simulation i's episode runs ``levels`` (axes left out: 0)."""
        for name, values in self.levels.items():
            values[i] = levels.get(name, 0.0)
        for j, name in enumerate(self.observed):
            self.observed_levels[i, j] = levels.get(name, 0.0) / self._observe_scale[j]

    def _check_ranges(self) -> None:
        """Each drawn axis at both ends of its range, so that a range the config cannot take
        (a pogo start offset past the stroke, a leg posture past the joint range) stops at the
        engine's construction rather than at some episode's reset, with the schema's
        ConfigError. The axis's own overrides go into the dataclasses, whose checks run
        (perturb.replaced)."""
        for name in self.drawn:
            if name not in TRANSFORM_AXES:
                bounds = getattr(self.task.randomize, name)
                for end in bounds:
                    try:
                        replaced(self.task, AXES[name].overrides(self.task, end))
                    except ConfigError as err:
                        raise ConfigError(f"task.randomize.{name}={list(bounds)}: at {end}, "
                                          f"{err}") from err

    # -- resume points -----------------------------------------------------------------------------
    def runtime_state(self) -> dict:
        """The current episodes' levels and observed levels (what a resumed run's transforms
        and observations continue from); the pin is the caller's, not saved."""
        return {"levels": self.episode_levels, "observed_levels": self.observed_levels.copy()}

    def set_runtime_state(self, saved: dict) -> None:
        self.levels = {a: np.array(v) for a, v in saved["levels"].items()}
        self.observed_levels[:] = saved["observed_levels"]
