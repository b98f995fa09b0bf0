"""CEM-RL (algo=cemrl): the population's actors act as the actor network would, each plays its
own episode, the strategy's mean is the run's actor, and a short run learns to hop."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from test_training import random_policy_return

from hydraulic_hop.config import ConfigError, compose_train_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.actor_search import jump_measures
from hydraulic_hop.learn.agent import TD3Agent, make_actor
from hydraulic_hop.learn.population import ActorVector, PopulationCollector
from hydraulic_hop.learn.rollouts import pogo_episode_metrics, run_episode
from hydraulic_hop.learn.train import make_replay_buffer, replay_keys

POPULATION = 4


def _population(algo_overrides=(), seed=0):
    cfg = compose_train_config(["algo=cemrl", f"env.num_envs={POPULATION}",
                                "algo.population.gradient_actors=2",
                                "algo.network.hidden_sizes=[32,32]", *algo_overrides])
    torch.manual_seed(seed)
    env = make_env_from_config(cfg.task, seed=seed, num_envs=POPULATION, engine="batched",
                               training=True)
    agent = TD3Agent(env.action_spec_unbatched, env.observation_spec["observation"].shape[-1],
                     cfg.algo)
    buffer = make_replay_buffer(cfg.algo, "cpu")
    return cfg, env, agent, buffer, PopulationCollector(env, agent, buffer, cfg.algo, seed)


def test_actor_vectors_act_as_their_networks():
    torch.manual_seed(0)
    actors = [make_actor(5, 2, [16, 8]) for _ in range(3)]
    vector = ActorVector(TensorDict.from_module(actors[0]))
    assert vector.size == 5 * 16 + 16 + 16 * 8 + 8 + 8 * 2 + 2
    vectors = np.stack([vector.read(TensorDict.from_module(a)) for a in actors])
    obs = torch.randn(3, 5)
    together = ActorVector.act(vector.layers(torch.as_tensor(vectors, dtype=torch.float32)), obs)
    for i, actor in enumerate(actors):
        alone = actor(TensorDict({"observation": obs[i]}, []))["action"]
        torch.testing.assert_close(together[i], alone, rtol=1e-5, atol=1e-6)
    # written into another network, a vector is that network's parameters
    copy = make_actor(5, 2, [16, 8])
    vector.write(TensorDict.from_module(copy), vectors[2])
    np.testing.assert_array_equal(vector.read(TensorDict.from_module(copy)), vectors[2])
    with pytest.raises(ValueError, match="actor vector of 3 values"):
        vector.write(TensorDict.from_module(copy), np.zeros(3))


def test_each_actor_plays_its_own_episode_and_the_mean_is_deployed():
    cfg, env, agent, buffer, population = _population(["algo.collector.init_random_frames=0"])
    asked = population.search.ask()
    layers = population.vector.layers(torch.as_tensor(asked, dtype=torch.float32))
    data, returns, measures = population._episodes(lambda obs: ActorVector.act(layers, obs))
    assert measures.shape == (POPULATION, 2)
    # one episode per simulation, ended by its first done: nothing after it is kept
    done = data["next", "done"].reshape(-1)
    assert int(done.sum()) == POPULATION and bool(done[-1])
    # each return is that actor's deterministic episode alone, on the task's own env
    solo_env = make_env_from_config(cfg.task, seed=0)
    for i in range(POPULATION):
        population.vector.write(agent.loss.actor_network_params, asked[i])
        agent.sync_actor()
        solo = pogo_episode_metrics(run_episode(solo_env, agent.actor))
        assert returns[i] == pytest.approx(solo["return"], rel=1e-4, abs=1e-6)
    # a whole generation: the frames counted, the strategy's mean in the agent's actor
    batch = population.generation()
    assert population.frames == batch.numel() and population.search.es.countiter == 1
    np.testing.assert_allclose(population.vector.read(agent.loss.actor_network_params),
                               population.search.es.mean, rtol=1e-6, atol=1e-7)
    deployed = population.vector.read(TensorDict.from_module(agent.deployed))
    np.testing.assert_allclose(deployed, population.search.es.mean, rtol=1e-6, atol=1e-7)
    assert set(population.figures()) == {"population_best_return", "population_mean_return",
                                         "population_step_size"}


def test_the_gradient_actors_take_td3_steps_before_they_play():
    cfg, env, agent, buffer, population = _population(["algo.collector.init_random_frames=0"])
    first = population.generation()  # the buffer is empty: no steps yet
    assert agent.updates == 0
    buffer.extend(first.select(*replay_keys(cfg.algo)))
    critic, actor = population._steps()
    # TD3's updates for those frames (1 per frame): the critic's shared by the 2 gradient
    # actors, each actor as many steps as TD3's actor would take (policy_delay 2)
    assert (critic, actor) == (max(1, round(first.numel() / 2)), max(1, round(first.numel() / 2)))
    population.generation()
    assert agent.updates == 2 * critic
    losses = population.take_losses()
    assert sum("loss_critic" in row for row in losses) == 2 * critic
    assert sum("loss_actor" in row for row in losses) == 2 * actor
    assert population.take_losses() == []
    assert all(np.isfinite(v) for row in losses for v in row.values())


def test_the_warm_up_plays_random_actions_and_tells_the_search_nothing():
    cfg, env, agent, buffer, population = _population()
    start = population.vector.read(agent.loss.actor_network_params)
    data = population.generation()
    assert population.search.es.countiter == 0 and population.frames == data.numel()
    np.testing.assert_array_equal(population.vector.read(agent.loss.actor_network_params), start)
    # the actions are not the actors': they spread over the whole action range
    assert float(data["action"].min()) < -0.5 and float(data["action"].max()) > 0.5


def test_a_saved_population_asks_for_the_same_actors():
    *_, population = _population(["algo.collector.init_random_frames=0"])
    population.generation()
    state = population.state_dict()
    *_, restored = _population(seed=5)  # another seed: everything comes from the state
    restored.load_state_dict(state)
    np.testing.assert_array_equal(population.search.ask(), restored.search.ask())
    assert restored.frames == population.frames


@pytest.mark.parametrize("overrides, message", [
    (["env.num_envs=1"], "env.num_envs=1 makes no population"),
    (["algo.population.gradient_actors=11"], "gradient_actors=11 is more actors"),
    (["algo.loss.n_steps=3"], "algo.loss.n_steps=3"),
    (["algo.eval.deployed_policy=target"], "deployed_policy='target'"),
    (["algo.population.initial_std=0"], "algo.population.initial_std=0"),
])
def test_a_population_that_cannot_run_is_a_clear_error(overrides, message):
    with pytest.raises(ConfigError, match=message):
        compose_train_config(["algo=cemrl", *overrides])


@pytest.mark.slow
def test_a_short_population_run_learns_to_hop(tmp_path, train_pogo):
    # Measured (TD3's short run, but 4000 frames): the mean actor returns 3.63, 3.67, 3.71 on
    # seeds 0-2 (apex 19.3-19.8 mm; at 3000 frames seed 0 had 0.80) against a random policy's
    # 0.27; ask for 3x and a real hop, as TD3's test does.
    from test_training import SHORT_RUN

    summary = train_pogo(tmp_path, {**SHORT_RUN, "name": "cemrl", "collector.total_frames": 4000},
                         seed=0, num_envs=10)
    baseline = random_policy_return()
    assert summary["result_eval_return"] > 3 * baseline
    assert summary["result_eval_apex"] > 0.01
    assert summary["frames"] >= 4000
    assert (tmp_path / "checkpoint.pt").is_file()


def test_jump_measures_count_the_take_off_step_and_the_compressions_before_it():
    # two compressions (minima at steps 2 and 5), lift-off after step 7; then a sim that
    # never leaves the ground within its 4 steps, and one in the air after its first step
    height = torch.tensor([[-0.01, -0.02, -0.01, -0.02, -0.03, -0.01, 0.004, 0.01],
                           [-0.01, -0.02, -0.01, -0.01, 0.0, 0.0, 0.0, 0.0],
                           [0.001, 0.002, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    running = torch.tensor([[True] * 8, [True] * 4 + [False] * 4, [True] * 2 + [False] * 6])
    np.testing.assert_array_equal(jump_measures(height, running), [[7, 2], [4, 1], [1, 0]])


def test_the_archive_keeps_the_best_actor_per_jump_and_deploys_the_best():
    cfg, env, agent, buffer, population = _population(
        ["algo=pga_me", "algo.collector.init_random_frames=0"])
    search = population.search
    first = search.ask()
    assert first.shape == (POPULATION, population.vector.size)
    np.testing.assert_array_equal(first[0], first[1])  # the start actor, while it is empty
    actors = np.arange(POPULATION)[:, None] * np.ones((1, population.vector.size))
    # actors 0 and 1 jump alike (same cell): only the better stays; 2 and 3 elsewhere
    search.tell(actors, np.array([1.0, 2.0, 0.5, 3.0]),
                np.array([[9.0, 1.0], [9.5, 1.0], [22.0, 2.0], [30.0, 3.0]]))
    assert search.archive.stats.num_elites == 3
    np.testing.assert_array_equal(search.deployed, actors[3])
    # the gradient actors are elites as they are, the others their variations
    asked = search.ask()
    elites = {tuple(actors[i][:1]) for i in (1, 2, 3)}
    assert all(tuple(a[:1]) in elites for a in asked[:2])
    assert not any(np.array_equal(a, actors[i]) for a in asked[2:] for i in range(POPULATION))
    batch = population.generation()  # a whole generation through the archive
    assert batch.numel() > 0 and search.archive.stats.num_elites >= 3
    assert set(population.figures()) == {"population_best_return", "population_mean_return",
                                         "population_elites", "population_best_elite_return"}


def test_a_population_learns_on_the_leg_too():
    cfg = compose_train_config(["task=leg_jump", "algo=cemrl", "env.num_envs=4",
                                "algo.population.gradient_actors=2",
                                "algo.collector.init_random_frames=0",
                                "algo.collector.frames_per_batch=80",
                                "algo.network.hidden_sizes=[16,16]"])
    env = make_env_from_config(cfg.task, seed=0, num_envs=4, engine="batched", training=True)
    agent = TD3Agent(env.action_spec_unbatched, env.observation_spec["observation"].shape[-1],
                     cfg.algo)
    buffer = make_replay_buffer(cfg.algo, "cpu")
    population = PopulationCollector(env, agent, buffer, cfg.algo, 0)
    buffer.extend(population.generation().select(*replay_keys(cfg.algo)))
    data = population.generation()
    assert int(data["next", "done"].sum()) == 4 and agent.updates > 0
    assert np.isfinite(population.figures()["population_best_return"])


def test_pga_me_needs_the_pogo():
    with pytest.raises(ConfigError, match="algo=pga_me's archive sorts the pogo's jumps"):
        compose_train_config(["algo=pga_me", "task=leg_jump"])
