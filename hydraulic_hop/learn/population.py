"""The collector of the population learners (``algo=cemrl``, ``algo=pga_me``;
config/population.py).

``PopulationCollector`` stands where TD3's Collector stands in train.py: iterating it yields one
generation's transitions at a time. A generation asks the search (learn/actor_search.py) for one
actor per simulation, gives the first ``gradient_actors`` of them their TD3 steps on the shared
critic and replay buffer, plays each actor's episode in its own simulation of the batched engine
(all actors in one batched forward pass per step), and tells the search the actors as they
played, with their returns and how they jumped. The search's deployed actor (CMA-ES's mean, the
archive's best elite) is then written into the agent's actor, target actor and CPU copy: the
run's actor, which evaluations, checkpoints and resume points hold as they hold TD3's.
"""

from __future__ import annotations

import pickle
from typing import Any, Callable, Iterator

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torch.nn import functional as F
from torchrl.envs.utils import step_mdp

from hydraulic_hop.config import AlgoConfig
from hydraulic_hop.learn.actor_search import jump_measures, make_search
from hydraulic_hop.learn.agent import TD3Agent, linear_layers
from hydraulic_hop.learn.exploration import EzGreedyNoise
from hydraulic_hop.learn.rollouts import max_episode_steps

POPULATION_SEED_OFFSET = 30_000  # the search's draws, apart from the env and eval streams


class ActorVector:
    """The actor's parameters as one flat vector, in ``linear_layers`` order (each layer's weight,
    row-major, then its bias), and a population of such vectors acting together."""

    def __init__(self, params: TensorDictBase):
        self.shapes = [(tuple(w.shape), tuple(b.shape)) for w, b in linear_layers(params)]
        self.size = sum(int(np.prod(w)) + int(np.prod(b)) for w, b in self.shapes)

    def read(self, params: TensorDictBase) -> np.ndarray:
        return torch.cat([t.detach().reshape(-1).double().cpu()
                          for layer in linear_layers(params) for t in layer]).numpy()

    def write(self, params: TensorDictBase, vector: np.ndarray) -> None:
        flat = torch.as_tensor(np.asarray(vector, dtype=np.float64))
        if flat.numel() != self.size:
            raise ValueError(f"an actor vector of {flat.numel()} values for {self.size} "
                             "parameters")
        start = 0
        with torch.no_grad():
            for layer in linear_layers(params):
                for tensor in layer:
                    part = flat[start: start + tensor.numel()]
                    tensor.copy_(part.reshape(tensor.shape).to(tensor.dtype))
                    start += tensor.numel()

    def layers(self, vectors: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(P, size) vectors as each layer's stacked (P, out, in) weights and (P, out) biases."""
        out, start = [], 0
        for w_shape, b_shape in self.shapes:
            n_w, n_b = int(np.prod(w_shape)), int(np.prod(b_shape))
            out.append((vectors[:, start: start + n_w].reshape(-1, *w_shape),
                        vectors[:, start + n_w: start + n_w + n_b]))
            start += n_w + n_b
        return out

    @staticmethod
    def act(layers, observation: torch.Tensor) -> torch.Tensor:
        """Actor p's action on row p of ``observation`` (P, obs): make_actor's MLP (ReLU between
        layers, tanh out), every actor at once."""
        x = observation.unsqueeze(-2)  # (P, 1, obs)
        for i, (weight, bias) in enumerate(layers):
            x = torch.baddbmm(bias.unsqueeze(-2), x, weight.transpose(-1, -2))
            if i < len(layers) - 1:
                x = F.relu(x)
        return torch.tanh(x.squeeze(-2))


class PopulationCollector:
    """One generation per iteration (see the module), until ``total_frames``; the last one
    plays to its episodes' ends, past ``total_frames``."""

    def __init__(self, env, agent: TD3Agent, buffer, algo: AlgoConfig, seed: int):
        self.env, self.agent, self.buffer, self.algo = env, agent, buffer, algo
        self.size = int(env.batch_size[0])
        self.vector = ActorVector(agent.loss.actor_network_params)
        self.max_steps = max_episode_steps(env.task_config)
        self.frames = 0
        self.last_frames = 0  # the previous generation's, which its successor's updates match
        self.returns = np.full(self.size, np.nan)
        self.losses: list[dict[str, float]] = []
        self.search = make_search(algo.name, self.vector.read(agent.loss.actor_network_params),
                                  self.size, algo.population, seed + POPULATION_SEED_OFFSET)

    # -- a generation ------------------------------------------------------------------------------
    def __iter__(self) -> Iterator[TensorDictBase]:
        while self.frames < self.algo.collector.total_frames:
            yield self.generation()

    def generation(self) -> TensorDictBase:
        """Ask, step the gradient actors, play every actor's episode, tell, deploy.
        During the warm-up (``algo.collector.init_random_frames``) every simulation plays one
        episode as TD3's warm-up plays (ez-greedy's held random segments, or uniform random
        actions), and nothing is told. Returns the episodes' transitions, flat."""
        if self.frames < self.algo.collector.init_random_frames:
            data, *_ = self._episodes(self._warm_up_actions)
        else:
            actors = self.search.ask()
            if len(self.buffer):
                for i in range(self.algo.population.gradient_actors):
                    actors[i] = self._stepped(actors[i])
            layers = self.vector.layers(torch.as_tensor(actors, dtype=torch.float32))
            data, returns, measures = self._episodes(lambda obs: self._explored(
                ActorVector.act(layers, obs)))
            self.search.tell(actors, returns, measures)
            self._deploy(self.search.deployed)
            self.returns = returns
        self.last_frames = data.numel()
        self.frames += data.numel()
        if isinstance(self.agent.exploration, EzGreedyNoise):
            # its warm-up counts the frames kept, as TD3's collector counts them, not the steps
            # of simulations waiting for the others' episodes to end
            self.agent.exploration.frames = self.frames
        return data

    def _warm_up_actions(self, observation: torch.Tensor) -> torch.Tensor:
        if isinstance(self.agent.exploration, EzGreedyNoise):  # random segments only, yet
            zeros = torch.zeros(self.env.action_spec.shape, dtype=observation.dtype)
            return self.agent.exploration(TensorDict({"action": zeros}, zeros.shape[:1]))[
                "action"]
        return self.env.action_spec.rand()  # uniform, as TorchRL's collector draws them

    def _explored(self, action: torch.Tensor) -> torch.Tensor:
        """The gradient actors explore as TD3's actor does (``algo.exploration``): the data
        the critic needs, a counter-movement held now and then; the search's other actors
        play as they are, their spread their exploration, their returns clean."""
        if not self.algo.population.explore:
            return action
        noisy = self.agent.exploration(TensorDict({"action": action.clone()},
                                                  action.shape[:1]))["action"]
        rows = torch.arange(action.shape[0]) < self.algo.population.gradient_actors
        return torch.where(rows.unsqueeze(-1), noisy, action)

    def _steps(self) -> tuple[int, int]:
        """Each gradient actor's critic and actor steps, CEM-RL's split of the updates TD3
        would make for the previous generation's frames (``algo.optim.updates_per_batch`` per
        ``algo.collector.frames_per_batch``): the critic's shared out among the gradient
        actors, and each actor as many steps as TD3's one actor takes (one per
        ``algo.loss.policy_delay`` updates)."""
        optim, collect = self.algo.optim, self.algo.collector
        updates = self.last_frames * optim.updates_per_batch / collect.frames_per_batch
        critic = max(1, round(updates / self.algo.population.gradient_actors))
        return critic, max(1, round(updates / self.algo.loss.policy_delay))

    def _stepped(self, actor: np.ndarray) -> np.ndarray:
        """``actor`` after its TD3 steps: it (and its target) start there, with a fresh Adam;
        the critic first learns its value, then the actor climbs it (CEM-RL's order)."""
        agent = self.agent
        for params in (agent.loss.actor_network_params, agent.loss.target_actor_network_params):
            self.vector.write(params, actor)
        agent.actor_optim.state.clear()
        critic_steps, actor_steps = self._steps()
        for _ in range(critic_steps):
            self.losses.append({"loss_critic": agent.critic_step(self.buffer.sample())})
        for _ in range(actor_steps):
            self.losses.append({"loss_actor": agent.actor_step(self.buffer.sample())})
        return self.vector.read(agent.loss.actor_network_params)

    def _episodes(self, act: Callable[[torch.Tensor], torch.Tensor]
                  ) -> tuple[TensorDictBase, np.ndarray, np.ndarray | None]:
        """One episode in every simulation, each to its own end, simulation p's actions
        ``act(observations)[p]``: the transitions (flat), the returns and how each jumped
        (actor_search.jump_measures)."""
        dtype = self.env.action_spec.dtype
        steps, running = [], []
        alive = torch.ones(self.size, dtype=torch.bool)
        with torch.no_grad():
            td = self.env.reset()
            for _ in range(self.max_steps):
                td.set("action", act(td["observation"]).to(dtype))
                td = self.env.step(td)
                steps.append(td)
                running.append(alive.clone())
                alive &= ~td["next", "done"].reshape(-1)
                if not alive.any():
                    break
                td = step_mdp(td)
        data, mask = torch.stack(steps, dim=1), torch.stack(running, dim=1)
        returns = (data["next", "reward"].reshape(mask.shape) * mask).sum(1, dtype=torch.float64)
        measures = None  # how a pogo jumped (the archive's cells); a leg has no measures here
        if self.env.task_config.system == "pogo":
            measures = jump_measures(data["next", "height"].reshape(mask.shape), mask)
        return data[mask], returns.numpy(), measures

    def _deploy(self, actor: np.ndarray) -> None:
        """The search's deployed actor as the run's actor (and target actor, and CPU copy)."""
        for params in (self.agent.loss.actor_network_params,
                       self.agent.loss.target_actor_network_params):
            self.vector.write(params, actor)
        self.agent.sync_actor()

    # -- what train.py reads -----------------------------------------------------------------------
    def take_losses(self) -> list[dict[str, float]]:
        """The TD3 updates' losses since the last call."""
        losses, self.losses = self.losses, []
        return losses

    def figures(self) -> dict[str, float]:
        """The latest generation's best and mean return and the search's own figures: the
        metrics row's ``population_*`` columns."""
        return {"population_best_return": float(np.max(self.returns)),
                "population_mean_return": float(np.mean(self.returns)),
                **self.search.figures()}

    def shutdown(self) -> None:
        """As TorchRL's Collector: the simulations are the caller's to close."""

    # -- saving ------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"frames": self.frames, "last_frames": self.last_frames,
                "returns": self.returns.tolist(), "search": pickle.dumps(self.search)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.frames, self.last_frames = int(state["frames"]), int(state["last_frames"])
        self.returns = np.asarray(state["returns"], dtype=float)
        self.search = pickle.loads(state["search"])
