"""leg_goal: one policy for every target. Each episode draws its target from the task's range;
the physics, the reward and the metrics all use that episode's own target."""

import json

import numpy as np
import pytest
import torch

from hydraulic_hop import make_env
from hydraulic_hop.config import (
    AlgoConfig,
    ConfigError,
    EnvConfig,
    EvalConfig,
    LoggerConfig,
    ScriptedJumpConfig,
    TrainConfig,
    load_task_config,
    to_algo_config,
)
from hydraulic_hop.envs.make import make_env_from_config, pin_targets
from hydraulic_hop.learn.rollouts import (
    episode_target,
    evaluation_episodes,
    evaluation_targets,
    leg_episode_metrics,
)
from hydraulic_hop.learn.scripted import scripted_policy_for, scripted_task_config

FAR_JUMP = ScriptedJumpConfig(push_x=-0.4, push_time=0.3, landing_x=0.4)  # apex 0.88, d 1.93
# a few updates on 4 simulations, an evaluation at every batch
TINY_GOAL_RUN = {"collector.frames_per_batch": 24, "collector.init_random_frames": 24,
                 "optim.updates_per_batch": 2, "optim.batch_size": 16, "eval.every_frames": 24}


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
    algo = to_algo_config(overrides={**TINY_GOAL_RUN, "collector.total_frames": 48})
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


def test_validation_targets_are_the_grid_cells_middles_none_on_the_grid():
    cfg = load_task_config("leg_goal")
    points = np.array(cfg.validation_points())
    assert points.shape == (16, 2)  # (5 - 1)^2
    assert np.allclose(np.unique(points[:, 0]), [0.45, 0.55, 0.65, 0.75])
    assert np.allclose(np.unique(points[:, 1]), [0.9, 1.1, 1.3, 1.5])
    grid = np.array(cfg.target_grid_points())
    assert np.abs(points[:, None] - grid[None]).max(-1).min() > 0.04  # no validation target on it
    with pytest.raises(ConfigError, match="task.validation_grid=true .* leg_distance"):
        load_task_config("leg_distance", {"validation_grid": True})


def _tiny_goal_training(tmp_path, validation: bool):
    from hydraulic_hop.learn.train import run_training

    task = load_task_config("leg_goal", {"target_grid": 3, "validation_grid": validation,
                                         "leg": {"max_decisions": 3}})
    algo = to_algo_config(overrides={**TINY_GOAL_RUN, "collector.total_frames": 72,
                                     "eval.result": "best" if validation else "last"})
    cfg = TrainConfig(task=task, algo=algo, logger=LoggerConfig(kind="csv"),
                      env=EnvConfig(num_envs=4), seed=0, progress=False)
    run_training(cfg, tmp_path)
    return task, json.loads((tmp_path / "metrics.json").read_text())["evaluations"]


def test_validation_picks_the_result_without_changing_training_or_the_grid(tmp_path):
    import hydraulic_hop.learn.checkpoint as checkpoint
    from hydraulic_hop.files import GOAL_GRID_FILE

    _, plain = _tiny_goal_training(tmp_path / "plain", validation=False)
    _, validated = _tiny_goal_training(tmp_path / "validated", validation=True)
    # the validation episodes run in the evaluation env only: training and the grid's scores
    # are the same, row for row
    assert len(plain) == len(validated) == 4
    for a, b in zip(plain, validated):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {
            k: v for k, v in b.items() if k != "wall_time_s" and not k.startswith("val_")}
        assert "val_return" not in a and {"val_return", "val_success"} <= set(b)
        # a mean over the 4 validation targets between the 3 x 3 grid's points
        assert b["val_success"] * 4 == pytest.approx(round(b["val_success"] * 4))
    # the result is the evaluation with the highest validation return (the first of equals)
    picked = int(np.argmax([row["val_return"] for row in validated]))
    run = tmp_path / "validated"
    assert json.loads((run / GOAL_GRID_FILE).read_text())["frames"] == validated[picked]["frames"]
    assert checkpoint.load_checkpoint(run / "best_checkpoint.pt")["frames"] == (
        validated[picked]["frames"])
    # the report takes the same row, and its leg_goal table shows the last evaluation beside it
    from hydraulic_hop.analysis import goal_report, leg_report
    from hydraulic_hop.analysis.runs import Run
    from hydraulic_hop.analysis.stats import t_interval
    from hydraulic_hop.recording.plots import load_metrics

    result = Run(path=run, task="leg_goal", system="leg", seed=0,
                 config={"algo": {"eval": {"result": "best"}}},
                 metrics=load_metrics(run / "metrics.csv"))
    assert result.final("frames") == validated[picked]["frames"]
    summary = goal_report.goal_rows([result], t_interval, [])
    hits = round(validated[picked]["eval_success"] * 9)
    last = round(validated[-1]["eval_success"] * 9)
    assert summary["seeds"][0]["hits"] == hits and summary["seeds"][0]["last_hits"] == last
    md = goal_report.goal_markdown(summary, leg_report._cm)
    assert "highest return over the validation targets" in " ".join(md)
    assert f"| 0 | {validated[picked]['frames']} | {hits} of 9 " in "\n".join(md)
    assert f"| {last} of 9 |" in "\n".join(md)


def test_best_result_on_leg_goal_needs_validation_targets():
    task = load_task_config("leg_goal", {"validation_grid": False})
    best = AlgoConfig(eval=EvalConfig(result="best"))
    with pytest.raises(ConfigError, match="algo.eval.result=best on leg_goal .*"
                       "task.validation_grid=true.* or algo.eval.result=last"):
        TrainConfig(task=task, algo=best)
    assert load_task_config("leg_goal").validation_grid  # the default, with result=best
    TrainConfig(task=load_task_config("leg_goal"), algo=best)


@pytest.mark.parametrize("engine", ["dm", "batched"])
def test_training_draws_from_the_wider_training_range_evaluation_from_the_grids(engine):
    wide = [[0.35, 0.85], [0.7, 1.7]]  # target_range [[0.4, 0.8], [0.8, 1.6]], widened
    cfg = load_task_config("leg_goal", {"training_target_margin": [0.05, 0.1]})
    assert cfg.training_range == wide and cfg.target_grid_points()[0] == [0.4, 0.8]
    training = make_env_from_config(cfg, seed=3, engine=engine, training=True)
    drawn = np.array([training.reset()["context"].reshape(-1).tolist() for _ in range(60)])
    for axis, ((low, high), (inner_low, inner_high)) in enumerate(zip(wide, cfg.target_range)):
        assert (drawn[:, axis] >= low).all() and (drawn[:, axis] <= high).all()
        # about a fifth of the 60 draws lie outside the evaluation range on each axis
        outside = (drawn[:, axis] < inner_low) | (drawn[:, axis] > inner_high)
        assert 3 <= outside.sum() <= 25
    evaluation = make_env_from_config(cfg, seed=3, engine=engine)
    drawn = np.array([evaluation.reset()["context"].reshape(-1).tolist() for _ in range(30)])
    for axis, (low, high) in enumerate(cfg.target_range):
        assert (drawn[:, axis] >= low).all() and (drawn[:, axis] <= high).all()
    # without it, training draws from target_range as before
    bare = load_task_config("leg_goal", {"training_target_margin": []})
    assert bare.training_range == bare.target_range


def test_the_training_margin_follows_the_target_range():
    narrow = {"target_range": [[0.5, 0.6], [1.0, 1.2]], "training_target_margin": [0.05, 0.1]}
    assert load_task_config("leg_goal", narrow).training_range == [[0.45, 0.65], [0.9, 1.3]]


def test_training_target_margin_must_be_two_margins_inside_the_physical_range():
    for bad in ([0.05], [0.05, 0.1, 0.1], [-0.01, 0.1]):
        with pytest.raises(ConfigError, match=r"task.training_target_margin=.*each >= 0 m"):
            load_task_config("leg_goal", {"training_target_margin": bad})
    for bad in ([0.4, 0.1], [0.05, 3.5]):  # h down to 0 m; d up to 5.1 m
        with pytest.raises(ConfigError, match=r"task.training_target_margin=.* widens .* to "):
            load_task_config("leg_goal", {"training_target_margin": bad})
    with pytest.raises(ConfigError, match="task.training_target_margin=.* leg_distance"):
        load_task_config("leg_distance", {"training_target_margin": [0.05, 0.1]})
