"""The searches over actor parameters of the population learners (config/population.py): where
each generation's actors come from, and which actor the run deploys.

- ``CMASearch`` (``algo=cemrl``): a Gaussian kept by the ``cma`` package's separable CMA-ES; it
  deploys its mean.
- ``EliteArchive`` (``algo=pga_me``): a MAP-Elites grid (the ``ribs`` package's GridArchive) over
  two measures of an episode, the control step of its first lift-off and the spring's
  compressions before it, each cell keeping the highest-return actor that jumped that way; new
  actors are its elites, some as they are (for TD3's steps), the others varied by ribs'
  iso-line operator (Vassiliades and Mouret 2018). It deploys its best elite. Why those
  measures: the optimal single jump pumps the spring twice and lifts off at step 22, TD3's
  agents pump once and lift off at step 9-10; a cell per take-off keeps the late jump while it
  is still worse than the early one, so that it can be refined instead of forgotten.
"""

from __future__ import annotations

import numpy as np
import torch

from hydraulic_hop.config.population import PopulationConfig


def jump_measures(height: torch.Tensor, running: torch.Tensor) -> np.ndarray:
    """(P, 2): each episode's take-off step (the first control step with the foot off the
    ground, x > 0; its length if it never leaves) and its spring compressions before it (the
    local minima of the height up to then, from the start at rest). ``height`` and ``running``
    (P, T): the foot's height after each step, and whether the step is the episode's."""
    h = torch.where(running, height, torch.inf).double().numpy()
    steps = running.sum(1).numpy()
    out = np.zeros((h.shape[0], 2))
    for p, (row, n) in enumerate(zip(h, steps, strict=True)):
        airborne = np.flatnonzero(row[:n] > 0.0)
        takeoff = int(airborne[0]) + 1 if airborne.size else int(n)
        path = np.concatenate([[0.0], row[:takeoff]])
        minima = (path[1:-1] < path[:-2]) & (path[1:-1] <= path[2:])
        out[p] = takeoff, int(minima.sum())
    return out


class CMASearch:
    """sep-CMA-ES over the actor's parameters (see the module); ``mean`` is deployed."""

    def __init__(self, x0: np.ndarray, size: int, cfg: PopulationConfig, seed: int):
        import cma

        rng = np.random.RandomState(seed)
        # CSA step sizes, not the two-point rule cma picks in high dimension, whose mirrored
        # pairs the TD3-stepped actors would break; the search's own random stream, saved with
        # it (a bound method pickles with its RandomState), not numpy's global one
        options = {"popsize": size, "CMA_diagonal": True, "seed": np.nan,
                   "AdaptSigma": cma.sigma_adaptation.CMAAdaptSigmaCSA, "randn": rng.randn,
                   "verbose": -9, "maxiter": np.inf, "tolfun": 0, "tolx": 0,
                   "tolstagnation": np.inf, "tolflatfitness": np.inf}
        self.es = cma.CMAEvolutionStrategy(x0, cfg.initial_std, options)

    def ask(self) -> np.ndarray:
        return np.array(self.es.ask())

    def tell(self, actors: np.ndarray, returns: np.ndarray,
             measures: np.ndarray | None) -> None:
        """CMA-ES clips the TD3-stepped actors, which it did not ask for, to the lengths of its
        own samples (``tell``'s check), so a long gradient step moves the mean its way without
        tearing the distribution."""
        self.es.tell(list(actors), list(-np.asarray(returns)))  # cma minimizes

    @property
    def deployed(self) -> np.ndarray:
        return np.asarray(self.es.mean)

    def figures(self) -> dict[str, float]:
        return {"population_step_size": float(self.es.sigma)}


class EliteArchive:
    """MAP-Elites over how the pogo jumps (see the module); its best elite is deployed."""

    def __init__(self, x0: np.ndarray, size: int, cfg: PopulationConfig, seed: int):
        from ribs.archives import GridArchive
        from ribs.emitters import IsoLineEmitter

        self.x0, self.size, self.cfg = np.asarray(x0, dtype=np.float32), size, cfg
        self.archive = GridArchive(
            solution_dim=self.x0.size, dims=[cfg.takeoff_bins, cfg.compression_bins],
            ranges=[tuple(cfg.takeoff_steps), (0, cfg.compression_bins)], seed=seed,
            solution_dtype=np.float32)
        varied = size - cfg.gradient_actors
        self.emitter = None if varied == 0 else IsoLineEmitter(
            self.archive, iso_sigma=cfg.iso_sigma, line_sigma=cfg.line_sigma, x0=self.x0,
            batch_size=varied, seed=seed + 1)

    def ask(self) -> np.ndarray:
        """The first ``gradient_actors``: elites drawn uniformly (the start actor while the
        archive is empty), for TD3's steps; the rest: iso-line variations of elites."""
        k = self.cfg.gradient_actors
        parents = (np.repeat(self.x0[None], k, axis=0) if self.archive.empty
                   else self.archive.sample_elites(k)["solution"])
        varied = self.emitter.ask() if self.emitter is not None else np.empty((0, self.x0.size))
        return np.concatenate([parents, varied]).astype(np.float64)

    def tell(self, actors: np.ndarray, returns: np.ndarray, measures: np.ndarray) -> None:
        info = self.archive.add(actors, returns, measures)
        if self.emitter is not None:
            k = self.cfg.gradient_actors
            self.emitter.tell(actors[k:], returns[k:], measures[k:],
                              {key: value[k:] for key, value in info.items()})

    @property
    def deployed(self) -> np.ndarray:
        if self.archive.empty:
            return self.x0.astype(np.float64)
        return np.asarray(self.archive.best_elite["solution"], dtype=np.float64)

    def figures(self) -> dict[str, float]:
        stats = self.archive.stats
        return {"population_elites": float(stats.num_elites),
                "population_best_elite_return": float(stats.obj_max
                                                      if stats.obj_max is not None else np.nan)}


def make_search(name: str, x0: np.ndarray, size: int, cfg: PopulationConfig, seed: int):
    """The search of population learner ``name`` ("cemrl" or "pga_me")."""
    return {"cemrl": CMASearch, "pga_me": EliteArchive}[name](x0, size, cfg, seed)
