"""The fused TD3 update does what TorchRL's TD3Loss does, on the same parameters; the agent's
networks and updates sit on its device, the acting actor is a CPU copy kept in step."""

import copy

import pytest
import torch
from tensordict import TensorDict

from hydraulic_hop import make_env
from hydraulic_hop.config import AlgoConfig, EvalConfig, LossConfig, NetworkConfig
from hydraulic_hop.learn.agent import FusedTD3Update, TD3Agent

BATCH = 64


class TD3LossReference(FusedTD3Update):
    """TorchRL's TD3Loss.value_loss / actor_loss in place of the fused maths: the reference."""

    def critic_loss(self, batch):
        return self.loss.value_loss(batch)[0]

    def actor_loss(self, batch):
        loss = self.loss
        actor_loss, _ = loss.actor_loss(batch)
        with loss.actor_network_params.to_module(loss.actor_network):
            preactivation = loss.actor_network.module[0](batch["observation"])  # before the tanh
        return actor_loss, preactivation


def _batch(obs_dim: int, act_dim: int, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    terminated = torch.rand(BATCH, 1, generator=g) < 0.2  # some transitions end the episode
    return TensorDict({
        "observation": torch.randn(BATCH, obs_dim, generator=g),
        "action": torch.rand(BATCH, act_dim, generator=g) * 2 - 1,
        "next": TensorDict({"observation": torch.randn(BATCH, obs_dim, generator=g),
                            "reward": torch.randn(BATCH, 1, generator=g),
                            "terminated": terminated, "done": terminated.clone()}, [BATCH]),
    }, [BATCH])


def _agents(task: str, penalty: float):
    env = make_env(task, seed=0)
    obs_dim = env.observation_spec["observation"].shape[-1]
    cfg = AlgoConfig(network=NetworkConfig([32, 24]),
                     loss=LossConfig(actor_preactivation_penalty=penalty))
    torch.manual_seed(0)
    reference = TD3Agent(env.action_spec, obs_dim, cfg)
    reference.losses = TD3LossReference(reference.loss, cfg.loss.gamma)
    fused = TD3Agent(env.action_spec, obs_dim, cfg)
    fused.load_state_dict(copy.deepcopy(reference.state_dict()))  # identical starting point
    return reference, fused, obs_dim, env.action_spec.shape[-1]


@pytest.mark.parametrize("task,penalty", [("pogo_single", 0.01), ("leg_distance", 0.0)])
def test_fused_update_matches_td3loss(task, penalty):
    reference, fused, obs_dim, act_dim = _agents(task, penalty)
    for step in range(4):  # two critic-only steps, two with actor and target updates
        batch = _batch(obs_dim, act_dim, seed=step)
        torch.manual_seed(100 + step)  # the same target-policy noise for both
        out_ref = reference.update(batch.clone())
        torch.manual_seed(100 + step)
        out_fused = fused.update(batch.clone())
        assert out_fused.keys() == out_ref.keys()
        for key in out_ref:
            assert out_fused[key] == pytest.approx(out_ref[key], rel=1e-5, abs=1e-6), key
    ref_state, fused_state = reference.loss.state_dict(), fused.loss.state_dict()
    assert ref_state.keys() == fused_state.keys()
    moved = 0
    for key, value in ref_state.items():
        torch.testing.assert_close(fused_state[key], value, rtol=1e-5, atol=1e-6, msg=key)
        moved += 1
    assert moved > 10
    # ...and the updates did change the networks (targets included), so the comparison bites.
    start = _agents(task, penalty)[0].loss.state_dict()
    changed = [k for k, v in start.items() if not torch.allclose(v, ref_state[k])]
    assert any("target" in k for k in changed) and any("qvalue" in k for k in changed)


def test_fused_update_follows_loaded_parameters():
    reference, fused, obs_dim, act_dim = _agents("pogo_single", 0.0)
    batch = _batch(obs_dim, act_dim)
    for _ in range(2):
        reference.update(batch)
    fused.load_state_dict(copy.deepcopy(reference.state_dict()))  # replaces tensors in place?
    torch.manual_seed(7)
    a = reference.update(batch.clone())
    torch.manual_seed(7)
    b = fused.update(batch.clone())
    assert b["loss_critic"] == pytest.approx(a["loss_critic"], rel=1e-5)


def _trained_actions(agent: TD3Agent, obs: torch.Tensor) -> torch.Tensor:
    """The actor TD3's updates train (the loss's parameters), on ``obs``."""
    with torch.no_grad():
        return agent.loss.actor_network(TensorDict({"observation": obs}, [len(obs)]))["action"]


def test_acting_actor_follows_the_trained_one():
    _, agent, obs_dim, act_dim = _agents("pogo_single", 0.01)
    obs = torch.randn(8, obs_dim)
    before = agent.actor(TensorDict({"observation": obs}, [8]))["action"].detach()
    for step in range(2):  # the second step moves the actor
        agent.update(_batch(obs_dim, act_dim, seed=step))
    acted = agent.actor(TensorDict({"observation": obs}, [8]))["action"].detach()
    assert not torch.equal(acted, before)
    torch.testing.assert_close(acted, _trained_actions(agent, obs), rtol=0, atol=0)
    # A loaded state reaches the acting actor too (evaluate.py runs it from a checkpoint).
    fresh = TD3Agent(make_env("pogo_single", seed=0).action_spec, obs_dim, agent.cfg)
    fresh.load_state_dict(copy.deepcopy(agent.state_dict()))
    torch.testing.assert_close(fresh.actor(TensorDict({"observation": obs}, [8]))["action"],
                               acted, rtol=0, atol=0)


def _target_actions(agent: TD3Agent, obs: torch.Tensor) -> torch.Tensor:
    loss = agent.loss
    with loss.target_actor_network_params.to_module(loss.actor_network):
        return loss.actor_network(TensorDict({"observation": obs}, [len(obs)]))["action"].detach()


@pytest.mark.parametrize("deployed", ["actor", "target"])
def test_the_deployed_policy_is_the_chosen_actor(deployed):
    env = make_env("pogo_single", seed=0)
    obs_dim, act_dim = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    cfg = AlgoConfig(network=NetworkConfig([32, 24]), loss=LossConfig(tau=0.1),
                     eval=EvalConfig(deployed_policy=deployed))
    torch.manual_seed(0)
    agent = TD3Agent(env.action_spec, obs_dim, cfg)
    obs = torch.randn(8, obs_dim)
    for step in range(6):  # three actor steps and target updates
        agent.update(_batch(obs_dim, act_dim, seed=step))
    run = agent.deployed(TensorDict({"observation": obs}, [8]))["action"].detach()
    acting = agent.actor(TensorDict({"observation": obs}, [8]))["action"].detach()
    average = _target_actions(agent, obs)
    assert not torch.equal(acting, average)  # the Polyak average lags the actor
    torch.testing.assert_close(run, acting if deployed == "actor" else average, rtol=0, atol=0)
    # a checkpoint's agent deploys the same policy (evaluate.py)
    fresh = TD3Agent(env.action_spec, obs_dim, cfg)
    fresh.load_state_dict(copy.deepcopy(agent.state_dict()))
    torch.testing.assert_close(fresh.deployed(TensorDict({"observation": obs}, [8]))["action"],
                               run, rtol=0, atol=0)


def test_the_averaged_deployed_actor_is_the_polyak_average_of_the_acting_actors():
    env = make_env("pogo_single", seed=0)
    obs_dim, act_dim = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    tau = 0.3
    cfg = AlgoConfig(network=NetworkConfig([32, 24]),
                     eval=EvalConfig(deployed_policy="average", deployed_average_tau=tau))
    torch.manual_seed(0)
    agent = TD3Agent(env.action_spec, obs_dim, cfg)
    expected = TensorDict.from_module(agent.actor).clone()
    for step in range(6):  # three actor steps
        agent.update(_batch(obs_dim, act_dim, seed=step))
        if agent.updates % cfg.loss.policy_delay == 0:  # average <- (1 - tau) average + tau actor
            acting = TensorDict.from_module(agent.actor)
            expected = expected.apply(lambda e, a: (1 - tau) * e + tau * a, acting)
    got = TensorDict.from_module(agent.deployed)
    for key, value in expected.items(True, True):
        torch.testing.assert_close(got[key], value, rtol=1e-6, atol=1e-7)
    # the checkpoint keeps the average: it cannot be rebuilt from the networks
    fresh = TD3Agent(env.action_spec, obs_dim, cfg)
    fresh.load_state_dict(copy.deepcopy(agent.state_dict()))
    obs = TensorDict({"observation": torch.randn(8, obs_dim)}, [8])
    torch.testing.assert_close(fresh.deployed(obs.clone())["action"],
                               agent.deployed(obs.clone())["action"], rtol=0, atol=0)
    plain = TD3Agent(env.action_spec, obs_dim, AlgoConfig(network=NetworkConfig([32, 24])))
    with pytest.raises(KeyError, match="deployed_average"):
        fresh.load_state_dict(plain.state_dict())


def test_networks_and_updates_sit_on_the_agent_device():
    env = make_env("pogo_single", seed=0)
    obs_dim = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(env.action_spec, obs_dim, AlgoConfig(network=NetworkConfig([16])),
                     device=torch.device("cpu"))
    agent.update(_batch(obs_dim, env.action_spec.shape[-1]))
    agent.update(_batch(obs_dim, env.action_spec.shape[-1], seed=1))  # the optimizers' state too
    state = agent.state_dict()
    tensors = [*state["loss"].values(),
               *(t for opt in ("actor_optim", "critic_optim")
                 for s in state[opt]["state"].values() for t in s.values())]
    assert len(tensors) > 20 and {t.device for t in tensors} == {agent.device}
    # The acting actor is a CPU copy, not the trained parameters themselves.
    acting = {p.data_ptr() for p in agent.actor.parameters()}
    assert {p.device.type for p in agent.actor.parameters()} == {"cpu"}
    trained = agent.loss.actor_network_params.values(True, True)
    assert acting.isdisjoint(p.data_ptr() for p in trained)


def test_action_search_finds_the_best_sampled_action_under_q1():
    from hydraulic_hop.learn.agent import _twin_q

    torch.manual_seed(0)
    env = make_env("pogo_single", seed=0)
    dim = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(env.action_spec, dim, AlgoConfig(network=NetworkConfig([16, 16]),
                                                      loss=LossConfig(action_search_samples=8)))
    obs, action = torch.randn(5, dim), torch.zeros(5, 1)
    torch.manual_seed(1)
    best, better = agent.losses.searched_actions(obs, action, 64)
    torch.manual_seed(1)
    candidates = torch.rand(5, 64, 1) * 2 - 1  # the same draws
    critic_1 = [(w[:1], b[:1]) for w, b in agent.losses.critics]
    q = torch.stack([_twin_q(critic_1, torch.cat([obs, candidates[:, k]], -1))[0, :, 0]
                     for k in range(64)], -1)
    torch.testing.assert_close(best[:, 0], candidates[torch.arange(5), q.argmax(-1), 0])
    q_zero = _twin_q(critic_1, torch.cat([obs, action], -1))[0, :, 0]
    assert better[:, 0].tolist() == (q.max(-1).values > q_zero).tolist()
    # and the update runs with it (the pull is added to the actor's loss)
    batch = env.rollout(40).reshape(-1)
    for _ in range(4):
        agent.update(batch.select("observation", "action", ("next", "observation"),
                                  ("next", "reward"), ("next", "terminated")))
    assert agent.updates == 4


def test_ez_greedy_takes_bang_bang_segments_and_otherwise_the_noisy_actor():
    from tensordict import TensorDict

    from hydraulic_hop.learn.exploration import EzGreedyNoise

    low, high = torch.tensor([-1.0]), torch.tensor([1.0])
    actor = lambda: TensorDict({"action": torch.full((4, 1), 0.3)}, batch_size=[4])  # noqa: E731
    warm = EzGreedyNoise(low, high, sigma=0.1, hold_max=4, epsilon=0.0, random_frames=4 * 50,
                         seed=0)
    segments = torch.stack([warm(actor())["action"] for _ in range(50)])
    assert set(segments.unique().tolist()) == {-1.0, 1.0}  # the warm-up: corners only
    after = torch.stack([warm(actor())["action"] for _ in range(200)])[4:]  # epsilon 0
    assert abs(float(after.mean()) - 0.3) < 0.02 and abs(float(after.std()) - 0.1) < 0.02
    greedy = EzGreedyNoise(low, high, 0.1, 4, epsilon=1.0, random_frames=0, seed=1)
    always = torch.stack([greedy(actor())["action"] for _ in range(100)])
    assert set(always.unique().tolist()) == {-1.0, 1.0}
    runs = (always[1:] == always[:-1]).float().mean()  # held 1..4 steps: mean 2.5
    assert 0.4 < runs < 0.8
    state = greedy.noise_state()
    nxt = greedy(actor())["action"]
    greedy.set_noise_state(state)
    assert torch.equal(greedy(actor())["action"], nxt)  # resume continues the same stream
