"""Population learners around TD3 (``algo=cemrl``, ``algo=pga_me``; learn/population.py): a
population of actors searched over their parameters, some of them also stepped by TD3's shared
critic. Both are unguided: nothing of the optimizer's command reaches them.

Each generation takes one actor per training simulation (``env.num_envs`` of them) from the
search (learn/actor_search.py). The first ``gradient_actors`` of them each take TD3 steps on the
shared replay buffer from a fresh actor optimizer: the critic's share of the updates TD3 would
make for the previous generation's frames (``algo.optim.updates_per_batch`` per
``algo.collector.frames_per_batch``), then as many actor steps as TD3's one actor would take
(CEM-RL's split). Then every actor plays one episode, all in the batched engine at once; its
transitions go to the buffer, and its return (and how it jumped) to the search.

- ``cemrl`` (Pourchot and Sigaud 2019): the search is a Gaussian over the parameters kept by
  separable CMA-ES (the ``cma`` package; a diagonal covariance, the actor having tens of
  thousands of parameters); the run deploys its mean.
- ``pga_me`` (PGA-MAP-Elites, Nilsson and Cully 2021): the search is a MAP-Elites archive (the
  ``ribs`` package) over the take-off step and the spring's compressions before it; the
  gradient actors are elites drawn from it, the others elites varied by the iso-line operator;
  the run deploys its best elite.

``algo.collector.init_random_frames`` is TD3's warm-up, played in every simulation before the
first generation (ez-greedy's random segments, or uniform random actions).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydraulic_hop.validation import ConfigError, check_range


@dataclass
class PopulationConfig:
    # Of each generation's actors, how many TD3 steps before they play (CEM-RL: half of 10)
    gradient_actors: int = 5
    # The gradient actors play with TD3's exploration (algo.exploration), so that the buffer
    # holds what TD3's would (the pogo's counter-movement, from ez-greedy's held segments); the
    # other actors play as they are. false: every actor plays as it is (PGA-ME's archive
    # needs each actor's own return and jump, not a noisy episode's)
    explore: bool = True
    # cemrl: the initial step size on every parameter; CEM-RL's initial variance 1e-3 is this
    # standard deviation, about half a weight of the actor's initial layers
    initial_std: float = 0.0316
    # pga_me: the iso-line operator's isotropic and line spreads (PGA-ME's 0.005 and 0.05)
    iso_sigma: float = 0.005
    line_sigma: float = 0.05
    # pga_me: the archive's cells, take-off steps over takeoff_steps=[low, high] in takeoff_bins
    # (later ones in the last), and 0 .. compression_bins - 1 compressions before it (more in
    # the last): the optimal single jump lifts off at step 22 after two compressions
    takeoff_steps: list[int] = field(default_factory=lambda: [0, 40])
    takeoff_bins: int = 20
    compression_bins: int = 4

    def __post_init__(self) -> None:
        check_range("algo.population.gradient_actors", self.gradient_actors, 0, 4096)
        check_range("algo.population.initial_std", self.initial_std, 0.0, 10.0, low_open=True)
        for name in ("iso_sigma", "line_sigma"):
            check_range(f"algo.population.{name}", getattr(self, name), 0.0, 10.0)
        steps = list(self.takeoff_steps)
        if len(steps) != 2 or not 0 <= steps[0] < steps[1]:
            raise ConfigError(f"algo.population.takeoff_steps={steps} must be [low, high] with "
                              "0 <= low < high")
        check_range("algo.population.takeoff_bins", self.takeoff_bins, 1, 10_000)
        check_range("algo.population.compression_bins", self.compression_bins, 1, 100)
