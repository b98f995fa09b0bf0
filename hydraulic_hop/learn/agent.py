"""TD3 agent: actor and twin critics, TD3's losses with a delayed actor, soft target update.

The parameters, target networks and soft update are TorchRL's (TD3Loss, SoftUpdate); the losses
are TD3Loss's maths written as plain tensor operations on those parameters, the twin critics as
one batched matmul per layer: 1.3-1.6x more updates per second on a CPU than TD3Loss.value_loss /
actor_loss, whose per-call TensorDict work is a large share of the cost
(``python -m hydraulic_hop.bench``). tests/test_agent.py checks them against TD3Loss.
torch.compile made TD3Loss's update slower here (10.8 vs 9.3 ms, after 24 s of compiling).

The networks, optimizers and updates run on ``device``; ``actor`` (and ``exploration_policy``) is
a CPU copy, refreshed after every actor step, for collection and evaluation: the simulations are
CPU code stepped one action at a time, where a GPU would only add transfers.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torch.nn import functional as F
from torchrl.data import TensorSpec
from torchrl.modules import MLP, AdditiveGaussianModule, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from hydraulic_hop.config import AlgoConfig
from hydraulic_hop.learn.exploration import EzGreedyNoise


def make_actor(observation_dim: int, action_dim: int, hidden_sizes: list[int]) -> TensorDictModule:
    """Deterministic policy: observation -> action in [-1, 1] (tanh output)."""
    net = nn.Sequential(MLP(in_features=observation_dim, out_features=action_dim,
                            num_cells=list(hidden_sizes), activation_class=nn.ReLU), nn.Tanh())
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def make_critic(observation_dim: int, action_dim: int, hidden_sizes: list[int]) -> ValueOperator:
    """Q(s, a); torchrl's MLP concatenates its two inputs."""
    net = MLP(in_features=observation_dim + action_dim, out_features=1,
              num_cells=list(hidden_sizes), activation_class=nn.ReLU)
    return ValueOperator(net, in_keys=["observation", "action"])


def linear_layers(params: TensorDictBase) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(weight, bias) of each Linear of an MLP's parameter TensorDict, in layer order."""
    weights = sorted((k for k in params.keys(True, True) if k[-1] == "weight"),
                     key=lambda k: [int(p) for p in k[:-1] if p.isdigit()])
    return [(params.get(k), params.get((*k[:-1], "bias"))) for k in weights]


def _actor_preactivation(layers, obs: torch.Tensor) -> torch.Tensor:
    """The actor's MLP before its tanh (ReLU between layers, as make_actor builds it)."""
    for weight, bias in layers[:-1]:
        obs = torch.relu(F.linear(obs, weight, bias))
    return F.linear(obs, *layers[-1])


def _twin_q(layers, obs_action: torch.Tensor) -> torch.Tensor:
    """Both critics at once, (2, B, 1): their parameters are stacked (2, out, in) by TD3Loss."""
    x = obs_action.expand(layers[0][0].shape[0], *obs_action.shape)
    for i, (weight, bias) in enumerate(layers):
        x = torch.baddbmm(bias.unsqueeze(-2), x, weight.transpose(-1, -2))
        if i < len(layers) - 1:
            x = torch.relu(x)
    return x


class FusedTD3Update:
    """TD3Loss's critic and actor losses computed directly on its parameters (see module doc).

    Critic: y = r + gamma (1 - terminated) min_i Q'_i(s', clip(pi'(s') + clip(noise))),
    loss = mean over the batch of sum_i (Q_i(s, a) - y)^2, TD3Loss's "l2" reduction. Actor:
    -mean Q_1(s, pi(s)) with the critic's parameters detached. The noise is drawn first, as
    TD3Loss draws it, so both consume the random stream alike.
    """

    def __init__(self, loss: TD3Loss, gamma: float):
        self.loss, self.gamma = loss, gamma
        self.refresh()

    def refresh(self) -> None:
        """Re-read the parameter tensors (after load_state_dict)."""
        loss = self.loss
        self.actor = linear_layers(loss.actor_network_params)
        self.target_actor = linear_layers(loss.target_actor_network_params)
        self.critics = linear_layers(loss.qvalue_network_params)
        self.target_critics = linear_layers(loss.target_qvalue_network_params)

    def critic_loss(self, batch: TensorDictBase) -> torch.Tensor:
        loss = self.loss
        action = batch["action"]
        noise = (torch.randn_like(action) * loss.policy_noise).clamp(-loss.noise_clip,
                                                                      loss.noise_clip)
        with torch.no_grad():
            next_obs = batch["next", "observation"]
            next_action = (torch.tanh(_actor_preactivation(self.target_actor, next_obs))
                           + noise).clamp(loss.min_action, loss.max_action)
            next_value = _twin_q(self.target_critics,
                                 torch.cat([next_obs, next_action], -1)).min(0).values
            alive = (~batch["next", "terminated"]).to(next_value.dtype)
            # n-step batches carry gamma^k of their own k steps (train.py, MultiStep)
            gamma = batch.get("gamma", None)
            gamma = self.gamma if gamma is None else gamma
            target = batch["next", "reward"] + gamma * alive * next_value
        q = _twin_q(self.critics, torch.cat([batch["observation"], action], -1))
        return (q - target).pow(2).sum(0).mean()

    def actor_loss(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """(-mean Q_1(s, pi(s)), the actor's pre-tanh activations)."""
        obs = batch["observation"]
        preactivation = _actor_preactivation(self.actor, obs)
        critic_1 = [(w[:1].detach(), b[:1].detach()) for w, b in self.critics]
        q = _twin_q(critic_1, torch.cat([obs, torch.tanh(preactivation)], -1))
        return -q.mean(), preactivation

    def searched_actions(self, obs: torch.Tensor, action: torch.Tensor, samples: int
                         ) -> tuple[torch.Tensor, torch.Tensor]:
        """For each state, the best of ``samples`` uniform random actions under Q_1, and whether
        it beats the actor's own ``action`` there under Q_1: (best (B, A), better (B, 1))."""
        low, high = self.loss.min_action, self.loss.max_action
        critics = [(w[:1], bias[:1]) for w, bias in self.critics]

        def value(obs_action: torch.Tensor) -> torch.Tensor:
            return _twin_q(critics, obs_action).min(0).values[:, 0]

        with torch.no_grad():
            b, a = action.shape
            candidates = torch.rand(b, samples, a, dtype=action.dtype) * (high - low) + low
            tiled = obs.unsqueeze(1).expand(b, samples, obs.shape[-1])
            q = value(torch.cat([tiled, candidates], -1).reshape(b * samples, -1))
            q = q.reshape(b, samples)
            best = q.argmax(-1)
            q_actor = value(torch.cat([obs, action], -1))
            better = (q.gather(-1, best[:, None])[:, 0] > q_actor).unsqueeze(-1)
            return candidates[torch.arange(b), best], better


class TD3Agent:
    """Owns the networks, the loss, the optimizers and the update schedule of TD3."""

    def __init__(self, action_spec: TensorSpec, observation_dim: int, cfg: AlgoConfig,
                 device: str | torch.device = "cpu", seed: int = 0):
        self.cfg = cfg
        self.device = torch.device(device)
        action_dim = action_spec.shape[-1]
        self.actor = make_actor(observation_dim, action_dim, cfg.network.hidden_sizes)
        critic = make_critic(observation_dim, action_dim, cfg.network.hidden_sizes)
        self.loss = TD3Loss(copy.deepcopy(self.actor).to(self.device), critic.to(self.device),
                            action_spec=action_spec.to(self.device), num_qvalue_nets=2,
                            policy_noise=cfg.loss.target_policy_noise,
                            noise_clip=cfg.loss.target_noise_clip, loss_function="l2")
        self.loss.make_value_estimator(gamma=cfg.loss.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=cfg.loss.tau)
        self.actor_optim = torch.optim.Adam(self.loss.actor_network_params.values(True, True),
                                            lr=cfg.optim.actor_lr)
        self.critic_optim = torch.optim.Adam(self.loss.qvalue_network_params.values(True, True),
                                             lr=cfg.optim.critic_lr)
        self.losses = FusedTD3Update(self.loss, cfg.loss.gamma)
        self._policy_params = TensorDict.from_module(self.actor)  # the CPU actor's own tensors
        # What evaluation runs and a checkpoint deploys: the acting actor, or a CPU copy of the
        # target actor or of a slower average of the actor (algo.eval.deployed_policy)
        self.deployed = self.actor
        if cfg.eval.deployed_policy != "actor":
            self.deployed = copy.deepcopy(self.actor)
            self._deployed_params = TensorDict.from_module(self.deployed)
        low, high = action_spec.space.low, action_spec.space.high
        explore = cfg.exploration
        if explore.kind == "ez_greedy":  # it also draws the warm-up's random actions
            self.exploration = EzGreedyNoise(low, high, explore.noise, explore.hold_max,
                                             explore.random_segment_probability,
                                             cfg.collector.init_random_frames, seed)
        else:
            self.exploration = AdditiveGaussianModule(
                spec=action_spec, sigma_init=explore.noise, sigma_end=explore.noise,
                annealing_num_steps=1)
        self.exploration_policy = TensorDictSequential(self.actor, self.exploration)
        self.updates = 0

    def start_at_zero(self) -> None:
        """The actor's last layer zeroed, so every copy of the policy acts 0 until trained: a
        residual policy (envs/residual.py) then starts as the command it corrects."""
        with torch.no_grad():
            for params in (self.loss.actor_network_params,
                           self.loss.target_actor_network_params):
                for tensor in linear_layers(params)[-1]:
                    tensor.zero_()
            self.sync_actor()
            if self.deployed is not self.actor:
                self._deployed_params.update_(self._policy_params)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One critic step on ``batch`` (on ``device``); every ``policy_delay`` steps also an
        actor step, the target update and the CPU actor's refresh."""
        out = {"loss_critic": self.critic_step(batch)}
        if self.updates % self.cfg.loss.policy_delay == 0:
            out["loss_actor"] = self.actor_step(batch)
        return out

    def critic_step(self, batch: TensorDictBase) -> float:
        """One gradient step of the twin critics (counted in ``updates``); returns its loss."""
        critic_loss = self.losses.critic_loss(batch)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optim.step()
        self.updates += 1
        return critic_loss.item()

    def actor_step(self, batch: TensorDictBase) -> float:
        """One gradient step of the actor, the target networks' soft update and the CPU actor's
        refresh; returns the actor's loss."""
        actor_loss, preactivation = self.losses.actor_loss(batch)
        if self.cfg.loss.action_search_samples > 0:
            # A deterministic actor climbs Q's gradient: it cannot cross a valley of Q(s, .)
            # to a better action elsewhere (the pogo's counter-movement). Where a sampled
            # action scores higher under Q_1, pull the actor toward it.
            action = torch.tanh(preactivation)
            best, better = self.losses.searched_actions(
                batch["observation"], action.detach(), self.cfg.loss.action_search_samples)
            actor_loss = actor_loss + self.cfg.loss.action_search_weight * (
                (better * (action - best).pow(2)).sum(-1).mean())
        if self.cfg.loss.actor_preactivation_penalty > 0:
            actor_loss = actor_loss + self.cfg.loss.actor_preactivation_penalty * (
                preactivation.pow(2).mean())
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optim.step()
        self.target_updater.step()
        self.sync_actor()
        if self.cfg.eval.deployed_policy == "average":
            with torch.no_grad():
                self._deployed_params.lerp_(self._policy_params,
                                            self.cfg.eval.deployed_average_tau)
        return actor_loss.item()

    def sync_actor(self) -> None:
        """Copy the trained actor's parameters into ``actor``, the CPU copy that acts (and the
        target actor's into ``deployed`` when that is what is deployed)."""
        with torch.no_grad():
            self._policy_params.update_(self.loss.actor_network_params.data)
            if self.cfg.eval.deployed_policy == "target":
                self._deployed_params.update_(self.loss.target_actor_network_params.data)

    def state_dict(self) -> dict:
        state = {"loss": self.loss.state_dict(), "actor_optim": self.actor_optim.state_dict(),
                 "critic_optim": self.critic_optim.state_dict(), "updates": self.updates}
        if self.cfg.eval.deployed_policy == "average":  # not derivable from the networks
            state["deployed_average"] = self._deployed_params.to_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        """Raises KeyError when ``deployed_policy=average`` and ``state`` has no average."""
        self.loss.load_state_dict(state["loss"])
        self.actor_optim.load_state_dict(state["actor_optim"])
        self.critic_optim.load_state_dict(state["critic_optim"])
        self.updates = state["updates"]
        self.losses.refresh()
        self.sync_actor()
        if self.cfg.eval.deployed_policy == "average":
            if "deployed_average" not in state:
                raise KeyError("deployed_average: the run did not average its actor "
                               "(trained without algo.eval.deployed_policy=average)")
            with torch.no_grad():
                self._deployed_params.update_(TensorDict(state["deployed_average"]))
