"""TD3 agent: actor and twin critics, TorchRL's TD3Loss with a delayed actor, soft target update."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import MLP, AdditiveGaussianModule, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from hydraulic_hop.config import AlgoConfig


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


class TD3Agent:
    """Owns the networks, the loss, the optimizers and the update schedule of TD3."""

    def __init__(self, action_spec: TensorSpec, observation_dim: int, cfg: AlgoConfig):
        self.cfg = cfg
        action_dim = action_spec.shape[-1]
        self.actor = make_actor(observation_dim, action_dim, cfg.hidden_sizes)
        self.critic = make_critic(observation_dim, action_dim, cfg.hidden_sizes)
        self.loss = TD3Loss(self.actor, self.critic, action_spec=action_spec,
                            num_qvalue_nets=2, policy_noise=cfg.target_policy_noise,
                            noise_clip=cfg.target_noise_clip, loss_function="l2")
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.actor_optim = torch.optim.Adam(self.loss.actor_network_params.values(True, True),
                                            lr=cfg.actor_lr)
        self.critic_optim = torch.optim.Adam(self.loss.qvalue_network_params.values(True, True),
                                             lr=cfg.critic_lr)
        self.exploration = AdditiveGaussianModule(
            spec=action_spec, sigma_init=cfg.exploration_noise, sigma_end=cfg.exploration_noise,
            annealing_num_steps=1)
        self.exploration_policy = TensorDictSequential(self.actor, self.exploration)
        self.updates = 0

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One critic step; every ``policy_delay`` steps also an actor step and target update."""
        critic_loss, _ = self.loss.value_loss(batch)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optim.step()
        self.updates += 1
        out = {"loss_critic": critic_loss.item()}
        if self.updates % self.cfg.policy_delay == 0:
            actor_loss, _ = self.loss.actor_loss(batch)
            if self.cfg.actor_preactivation_penalty > 0:
                preactivation = self.actor.module[0](batch["observation"])  # before the tanh
                actor_loss = actor_loss + self.cfg.actor_preactivation_penalty * (
                    preactivation.pow(2).mean())
            self.actor_optim.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_optim.step()
            self.target_updater.step()
            out["loss_actor"] = actor_loss.item()
        return out

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "actor_optim": self.actor_optim.state_dict(),
                "critic_optim": self.critic_optim.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.actor_optim.load_state_dict(state["actor_optim"])
        self.critic_optim.load_state_dict(state["critic_optim"])
        self.updates = state["updates"]
