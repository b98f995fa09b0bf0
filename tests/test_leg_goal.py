"""leg_goal: one policy for every target. Each episode draws its target from the task's range;
the physics, the reward and the metrics all use that episode's own target."""

import json

import numpy as np
import pytest
import torch

from hydraulic_hop import make_env
from hydraulic_hop.config import (AlgoConfig, ConfigError, EnvConfig, LoggerConfig,
                                  ScriptedJumpConfig, TrainConfig, load_task_config)
from hydraulic_hop.envs.make import make_env_from_config, pin_targets
from hydraulic_hop.learn.rollouts import (episode_target, evaluation_episodes,
                                          evaluation_targets, leg_episode_metrics, run_episode)
from hydraulic_hop.learn.scripted import scripted_policy_for, scripted_task_config

FAR_JUMP = ScriptedJumpConfig(push_x=-0.4, push_time=0.3, landing_x=0.4)  # apex 0.88, d 1.93


def test_leg_goal_config_has_the_issues_range_and_rejects_bad_ranges():
    cfg = load_task_config("leg_goal")
    assert cfg.target_range == [[0.4, 0.8], [0.8, 1.6]] and cfg.samples_targets
    grid = cfg.target_grid_points()
    assert len(grid) == 25 and grid[0] == [0.4, 0.8] and grid[-1] == [0.8, 1.6]
    for paper_target in ([0.5, 1.0], [0.6, 1.2], [0.7, 1.4]):
        assert any(np.allclose(point, paper_target) for point in grid)
    assert not load_task_config("leg_goal", {"target": [0.6, 1.2]}).samples_targets
    for bad in ([[0.4, 0.8]], [[0.8, 0.4], [0.8, 1.6]], [[0.4, 0.8], [0.0, 1.6]]):
        with pytest.raises(ConfigError, match="task.target_range"):
            load_task_config("leg_goal", {"target_range": bad})
    with pytest.raises(ConfigError, match="task.target_range"):
        load_task_config("leg_jump", {"target_range": [[0.4, 0.8]]})
    with pytest.raises(ConfigError, match="task.target_grid"):
        load_task_config("leg_goal", {"target_grid": 1})
    with pytest.raises(ConfigError, match=r"task.target=\[0.6\]"):
        load_task_config("leg_goal", {"target": [0.6]})


@pytest.mark.parametrize("engine", ["dm", "batched"])
def test_each_episode_draws_its_own_target_in_range_and_observes_it(engine):
    env = make_env("leg_goal", seed=4, engine=engine)
    cfg = env.task_config
    targets = []
    for _ in range(12):
        td = env.reset()
        context = td["context"].reshape(-1)
        targets.append(context.tolist())
        # the policy sees it: the observation holds context / position_scale after S
        torch.testing.assert_close(td["observation"].reshape(-1)[6:8],
                                   context / cfg.leg.position_scale)
    targets = np.array(targets)
    for axis, (low, high) in enumerate(cfg.target_range):
        assert (targets[:, axis] >= low).all() and (targets[:, axis] <= high).all()
    assert len(np.unique(targets[:, 0])) == 12  # a new draw every episode
    # same seed, same draws: the two engines draw with the same per-env RNG
    again = make_env("leg_goal", seed=4, engine="dm" if engine == "batched" else "batched")
    assert np.allclose([again.reset()["context"].reshape(-1).tolist() for _ in range(12)],
                       targets)


def test_pinned_target_is_every_episodes_until_unpinned():
    env = make_env("leg_goal", seed=0, num_envs=3)
    pin_targets(env, [[0.4, 0.8], [0.5, 1.0], [0.6, 1.2]])
    for _ in range(2):
        torch.testing.assert_close(env.reset()["context"], torch.tensor(
            [[0.4, 0.8], [0.5, 1.0], [0.6, 1.2]]))
    pin_targets(env, [0.7, 1.4])  # one row: every simulation
    assert torch.allclose(env.reset()["context"], torch.tensor([0.7, 1.4]))
    pin_targets(env, None)
    assert len(set(env.reset()["context"][:, 0].tolist())) == 3
    with pytest.raises(ValueError, match="2 targets for 3 simulations"):
        pin_targets(env, [[0.4, 0.8], [0.5, 1.0]])


@pytest.mark.parametrize("target", [[0.85, 1.9], [0.6, 1.2]])
def test_goal_term_pays_the_miss_of_the_episodes_own_target(target):
    # The same far jump (apex 0.88 m, landing 1.93 m) under two pinned targets: the goal term
    # is goal_weight x the miss against the target of its episode.
    cfg = scripted_task_config(load_task_config("leg_goal"), ScriptedJumpConfig())
    env = make_env_from_config(cfg, seed=0)
    pin_targets(env, target)
    td = env.rollout(40, scripted_policy_for(env, FAR_JUMP))
    nxt, leg = td["next"], cfg.leg
    assert bool(nxt["done"][-1]) and episode_target(td, cfg) == pytest.approx(target)
    metrics = leg_episode_metrics(td, cfg)
    miss = abs(metrics["apex"] - target[0]) + abs(nxt["foot_position"][-1, 0].item() - target[1])
    assert nxt["reward_goal"][-1].item() == pytest.approx(leg.goal_weight * miss, rel=1e-4)
    assert metrics["success"] == float(target == [0.85, 1.9])


def test_evaluation_runs_one_episode_per_grid_target():
    env = make_env("leg_goal", seed=0, target_grid=2, leg={"max_decisions": 2})
    grid = evaluation_targets(env.task_config)
    assert grid == [[0.4, 0.8], [0.4, 1.6], [0.8, 0.8], [0.8, 1.6]]
    rollouts = evaluation_episodes(env, None, episodes=1)
    assert [episode_target(ep, env.task_config) for ep in rollouts] == [pytest.approx(g)
                                                                         for g in grid]
    assert env.base_env._env.task.targets.pinned is None  # training draws again afterwards
    assert evaluation_targets(load_task_config("leg_distance")) is None


def test_training_on_leg_goal_writes_the_grid_result(tmp_path):
    from hydraulic_hop.files import GOAL_GRID_FILE
    from hydraulic_hop.learn.train import run_training

    task = load_task_config("leg_goal", {"target_grid": 2, "leg": {"max_decisions": 3}})
    algo = AlgoConfig(total_frames=48, frames_per_batch=24, init_random_frames=24,
                      updates_per_batch=2, batch_size=16, eval_every_frames=24)
    cfg = TrainConfig(task=task, algo=algo, logger=LoggerConfig(kind="csv"),
                      env=EnvConfig(num_envs=4), seed=0, progress=False)
    run_training(cfg, tmp_path)
    grid = json.loads((tmp_path / GOAL_GRID_FILE).read_text())
    assert grid["frames"] == 48 and grid["target_range"] == task.target_range
    episodes = grid["episodes"]
    assert [row["target"] for row in episodes] == task.target_grid_points()
    # the metrics row of that evaluation is the mean over the grid
    last = json.loads((tmp_path / "metrics.json").read_text())["evaluations"][-1]
    assert last["eval_apex"] == pytest.approx(np.mean([row["apex"] for row in episodes]))
    assert last["eval_success"] == pytest.approx(np.mean([row["success"] for row in episodes]))
