"""Learned co-design (``algo.design``): the design trained together with its policy.

With ``algo.design.learn=true`` each training episode's design (the levels of ``axes``, model
axes of config/perturb.py that task.randomize draws and the policy observes) comes from a
Gaussian truncated to task.randomize's range instead of a uniform draw, and that Gaussian moves
toward better designs by the cross-entropy method (learn/design_search.py): at every evaluation
from ``start_frames`` on, ``candidates`` designs drawn from it (``scouts`` of them uniformly over
the range) are each scored by one deterministic episode of the deployed policy on that design
(the evaluation env, levels pinned), and its mean and spread move ``smoothing`` of the way to
the ``elites`` best. The run's
evaluations (and its result) are the policy on the mean design, which the run delivers with its
policy (checkpoint.pt, metrics.json; evaluate runs the policy on it).

Why CEM over the policy's own episodes, not over the critic's value of each design's start state
(Luck et al. 2019): a deterministic episode from the task's fixed start is the design's exact
score for this policy, at a few hundred control steps per generation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydraulic_hop.validation import ConfigError, check_range


@dataclass
class CoDesignConfig:
    learn: bool = False
    # The design's parameters: config/perturb.py axes of the model (not the start state, the
    # delay or the observation noise), each a range in task.randomize that the policy observes
    axes: list[str] = field(default_factory=lambda: ["stiffness"])
    # The distribution stays where it starts until the policy has learned to jump at all: the
    # untrained policy's scores are noise, and CEM would walk the design after them
    start_frames: int = 6_000
    candidates: int = 8  # designs scored per evaluation (one deterministic episode each)
    # Of them, drawn uniformly over the whole range instead of from the distribution: once the
    # spread has shrunk, only these can find a better design far from the mean (a policy
    # conditioned on its design may jump well on one it was never drawn near)
    scouts: int = 0
    elites: int = 2  # the best of them, which the distribution moves toward
    smoothing: float = 0.5  # the fraction of the way it moves per evaluation
    # The spread, as a fraction of each axis's range: it starts at initial_std (about uniform
    # over the range) and never falls below min_std, so that the policy keeps training on the
    # designs around the mean that the search still compares it against
    initial_std: float = 0.5
    min_std: float = 0.05

    def __post_init__(self) -> None:
        if not self.axes:
            raise ConfigError("algo.design.axes=[] names no design parameter")
        if len(set(self.axes)) != len(self.axes):
            raise ConfigError(f"algo.design.axes={self.axes} names an axis twice")
        check_range("algo.design.start_frames", self.start_frames, 0, 10**9)
        check_range("algo.design.candidates", self.candidates, 1, 10**4)
        check_range("algo.design.elites", self.elites, 1, self.candidates)
        check_range("algo.design.scouts", self.scouts, 0, self.candidates)
        check_range("algo.design.smoothing", self.smoothing, 0.0, 1.0, low_open=True)
        check_range("algo.design.initial_std", self.initial_std, 0.0, 10.0, low_open=True)
        check_range("algo.design.min_std", self.min_std, 0.0, self.initial_std)

    def check_task(self, task) -> None:
        """The axes against the task: each one of the system's model axes, randomized over a
        range of positive width, and observed (a policy conditioned on its design)."""
        if not self.learn:
            return
        from hydraulic_hop.config.perturb import axis

        randomize = task.randomize
        for name in self.axes:
            axis(name, task.system)  # an unknown axis: a one-line error naming it
            if name.startswith("start_") or name in ("delay", "observation_noise"):
                raise ConfigError(f"algo.design.axes: {name!r} is not a design parameter of "
                                  "the model (the start state, the delay and the observation "
                                  "noise are not designed)")
            bounds = list(getattr(randomize, name))
            if len(bounds) != 2 or not bounds[0] < bounds[1]:
                raise ConfigError(f"algo.design.axes: {name!r} needs a range to search, "
                                  f"task.randomize.{name}=[low, high] with low < high (it is "
                                  f"{bounds})")
        if not randomize.observe:
            raise ConfigError("algo.design.learn=true trains one policy for every design it "
                              "tries: set task.randomize.observe=true so that it sees the design")
