"""A guided pogo: the env plays the optimizer's command plus the policy's scaled correction
(task.residual, envs/residual.py), the command plays the first steps of training episodes
(algo.jump_start), or its episode feeds every update (algo.demonstrations); each config reads
and checks the command."""

import json

import pytest
import torch

from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.rollouts import run_episode
from hydraulic_hop.tools.open_loop import replay

# a jump: pump down, push up, hold (the shape of the optimum)
COMMAND = [-1.0] * 6 + [1.0] * 10 + [0.3] * 4


@pytest.fixture
def optimum(tmp_path):
    path = tmp_path / "optimize.json"
    path.write_text(json.dumps({"task": "pogo_single", "command": COMMAND}))
    return path


def _guided(optimum, **residual):
    return load_task_config("pogo_single", {"residual": {"source": str(optimum), **residual}})


def _constant(value):
    return lambda td: td.set("action", torch.full((*td.batch_size, 1), value))


@pytest.mark.parametrize("engine", ["dm", "batched"])
def test_a_zero_correction_replays_the_command(optimum, engine):
    task = _guided(optimum)
    guided = run_episode(make_env_from_config(task, seed=0, engine=engine), _constant(0.0))
    plain = replay(load_task_config("pogo_single"), COMMAND, engine=engine)
    assert guided.shape == plain.shape
    assert torch.equal(guided["next", "height"], plain["next", "height"])
    assert torch.equal(guided["next", "reward"], plain["next", "reward"])


def test_the_correction_is_scaled_and_the_sum_clipped(optimum):
    task = _guided(optimum, scale=0.25)
    env = make_env_from_config(task, seed=0, engine="batched", num_envs=2)
    td = env.reset()
    td.set("action", torch.tensor([[1.0], [-1.0]]))
    residual = env.transform[-2]  # the last before ActionGuard
    applied = residual.inv(td.clone())["action"]
    assert applied[:, 0].tolist() == [-0.75, -1.0]  # -1 + 0.25 and -1 - 0.25 clipped
    td.set("step_count", torch.tensor([[7], [len(COMMAND) + 3]]))
    applied = residual.inv(td.clone())["action"]
    assert applied[:, 0].tolist() == [1.0, -0.25]  # 1 + 0.25 clipped; 0 after the command


def test_the_config_reads_the_command_once_and_checks_it(optimum, tmp_path):
    task = _guided(optimum)
    assert task.residual.command == COMMAND and task.residual.source_task == "pogo_single"
    assert task.residual.enabled and not load_task_config("pogo_single").residual.enabled
    with pytest.raises(ConfigError, match="holds a command for pogo_single, not for pogo_stutter"):
        load_task_config("pogo_stutter", {"residual": {"source": str(optimum)}})
    with pytest.raises(ConfigError, match=r"task.residual.source: '.*missing.json' is not a "
                                          "readable optimizer result"):
        load_task_config("pogo_single", {"residual": {"source": str(tmp_path / "missing.json")}})
    (tmp_path / "other.json").write_text(json.dumps({"task": "pogo_single"}))
    with pytest.raises(ConfigError, match="is not an optimizer result"):
        load_task_config("pogo_single", {"residual": {"source": str(tmp_path / "other.json")}})
    with pytest.raises(ConfigError, match=r"task.residual.scale=0"):
        _guided(optimum, scale=0.0)
    with pytest.raises(ConfigError, match=r"task.residual.command\[1\]=1.5"):
        load_task_config("pogo_single", {"residual": {"command": [0.0, 1.5]}})
    with pytest.raises(ConfigError, match="leg_jump has none"):
        load_task_config("leg_jump", {"residual": {"command": [0.0]}})
    with pytest.raises(ConfigError, match="more than an episode's 10"):
        load_task_config("pogo_single", {"residual": {"command": [0.0] * 11},
                                         "pogo": {"max_steps": 10}})


def test_a_residual_run_starts_as_the_command(optimum, tmp_path):
    """The actor's last layer starts at zero (TD3Agent.start_at_zero): the untrained policy's
    evaluation, at frame 0, is the command's own episode."""
    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_training

    cfg = compose_train_config([
        f"task.residual.source={optimum}", "progress=false", "env.num_envs=1",
        "algo.collector.total_frames=200", "algo.collector.init_random_frames=100",
        "algo.collector.frames_per_batch=100", "algo.optim.updates_per_batch=5",
        "algo.network.hidden_sizes=[16,16]", "algo.eval.every_frames=100"])
    run_training(cfg, tmp_path / "run")
    header, untrained = (line.split(",") for line in
                         (tmp_path / "run" / "metrics.csv").read_text().splitlines()[:2])
    row = dict(zip(header, untrained))
    plain = replay(load_task_config("pogo_single"), COMMAND)
    assert float(row["frames"]) == 0
    assert float(row["eval_return"]) == pytest.approx(float(plain["next", "reward"].sum()),
                                                      abs=1e-6)
    assert float(row["eval_apex"]) == float(plain["next", "apex"][-1])


def test_jump_start_plays_the_command_for_the_guided_steps_then_the_policy():
    from tensordict import TensorDict

    from hydraulic_hop.learn.jump_start import JumpStart

    hand_over = JumpStart(COMMAND)
    td = TensorDict({"action": torch.full((3, 1), 0.5),
                     "step_count": torch.tensor([[0], [6], [12]])}, [3])
    hand_over.steps = 7
    assert hand_over(td.clone())["action"][:, 0].tolist() == [-1.0, 1.0, 0.5]
    hand_over.steps = 0
    assert hand_over(td.clone())["action"][:, 0].tolist() == [0.5, 0.5, 0.5]


def test_jump_start_steps_fall_to_zero_and_are_checked(optimum):
    from hydraulic_hop.config import compose_train_config

    cfg = compose_train_config([f"algo.jump_start.source={optimum}", "algo.jump_start.until=0.5",
                                "algo.collector.total_frames=1000"])
    js = cfg.algo.jump_start
    assert [js.guided_steps(f, 1000) for f in (0, 250, 499, 500, 900)] == [20, 10, 1, 0, 0]
    with pytest.raises(ConfigError, match="holds a command for pogo_single, not for pogo_stutter"):
        compose_train_config(["task=pogo_stutter", f"algo.jump_start.source={optimum}"])
    with pytest.raises(ConfigError, match=r"algo.jump_start.until=0"):
        compose_train_config([f"algo.jump_start.source={optimum}", "algo.jump_start.until=0"])


def test_a_jump_start_run_collects_the_command(optimum, tmp_path):
    """The first batch's episodes play the command's first steps: what the buffer stores."""
    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn import train

    seen = []
    real = train._learn_from

    def spy(data, *args):
        seen.append(data.clone())
        return real(data, *args)

    cfg = compose_train_config([
        f"algo.jump_start.source={optimum}", "progress=false", "env.num_envs=1",
        "algo.collector.total_frames=200", "algo.collector.init_random_frames=100",
        "algo.collector.frames_per_batch=100", "algo.optim.updates_per_batch=5",
        "algo.network.hidden_sizes=[16,16]", "algo.eval.every_frames=100"])
    train._learn_from = spy
    try:
        train.run_training(cfg, tmp_path / "run")
    finally:
        train._learn_from = real
    first = seen[0].reshape(-1)
    steps = first["step_count"].reshape(-1)
    guided = steps < len(COMMAND)
    expected = torch.tensor(COMMAND)[steps[guided]]
    assert guided.any() and torch.equal(first["action"].reshape(-1)[guided], expected)


def _demonstration_config(optimum, *more):
    from hydraulic_hop.config import compose_train_config

    return compose_train_config([f"algo.demonstrations.source={optimum}", *more])


def test_the_demonstration_is_the_commands_episode_with_the_replays_keys(optimum):
    from hydraulic_hop.learn.demonstrations import demonstration_episode

    cfg = _demonstration_config(optimum)
    episode = demonstration_episode(cfg.task, cfg.algo, cfg.seed)
    plain = replay(cfg.task, COMMAND)
    assert torch.equal(episode["action"], plain["action"])
    assert float(episode["next", "reward"].sum()) == float(plain["next", "reward"].sum())
    assert bool(episode["next", "done"][-1]) and not episode["next", "done"][:-1].any()
    n_step = _demonstration_config(optimum, "algo.loss.n_steps=3")
    stepped = demonstration_episode(n_step.task, n_step.algo, n_step.seed)
    gamma = n_step.algo.loss.gamma
    rewards = plain["next", "reward"].reshape(-1)
    assert float(stepped["next", "reward"][0]) == pytest.approx(
        float(rewards[0] + gamma * rewards[1] + gamma**2 * rewards[2]), rel=1e-5)
    assert float(stepped["gamma"][0]) == pytest.approx(gamma**3)


def test_every_batch_draws_its_share_from_the_demonstration(optimum):
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from hydraulic_hop.learn.demonstrations import DemonstrationMix, demonstration_episode
    from hydraulic_hop.learn.train import replay_keys

    cfg = _demonstration_config(optimum, "algo.demonstrations.share=0.25",
                                "algo.optim.batch_size=64")
    episode = demonstration_episode(cfg.task, cfg.algo, cfg.seed)
    own = TensorDictReplayBuffer(storage=LazyTensorStorage(500), batch_size=64)
    mix = DemonstrationMix(own, episode, cfg.algo, replay_keys(cfg.algo), "cpu")
    collected = episode.select(*replay_keys(cfg.algo)).clone()
    collected["action"] = torch.full_like(collected["action"], 0.123)  # marks the run's own
    mix.extend(collected)
    assert len(own) == episode.numel()  # the run's replay holds what the run collected only
    batch = mix.sample()
    assert batch.batch_size == (64,)
    ours = batch["action"].reshape(-1) == 0.123
    assert ours[16:].all() and not ours[:16].any()  # 16 of 64 from the command's episode
    commanded = torch.tensor(COMMAND + [0.0])
    assert all(any(a == c for c in commanded) for a in batch["action"][:16].reshape(-1))


def test_demonstrations_are_checked(optimum):
    from hydraulic_hop.config import compose_train_config

    with pytest.raises(ConfigError, match=r"algo.demonstrations.share=1.0 is out of range"):
        _demonstration_config(optimum, "algo.demonstrations.share=1.0")
    with pytest.raises(ConfigError, match="holds a command for pogo_single, not for pogo_stutter"):
        _demonstration_config(optimum, "task=pogo_stutter")
    with pytest.raises(ConfigError, match="algo.demonstrations with task.residual"):
        _demonstration_config(optimum, f"task.residual.source={optimum}")
    with pytest.raises(ConfigError, match="algo.demonstrations works on TD3's one actor"):
        _demonstration_config(optimum, "algo=cemrl")
    with pytest.raises(ConfigError, match="guides the pogo"):
        compose_train_config(["task=leg_jump", f"algo.demonstrations.source={optimum}"])
    cfg = _demonstration_config(optimum, "algo.optim.batch_size=2",
                                "algo.demonstrations.share=0.9")
    assert cfg.algo.demonstrations.batch_split(2) == (1, 1)


def test_one_source_pattern_guides_every_cell_of_a_sweep(tmp_path):
    """``${task.name}_${task.reward.kind}`` in a source picks each run's own optimizer result,
    so that one multirun over tasks and rewards (experiment=paper_b) is guided cell by cell."""
    for task, steps in (("pogo_single", 5), ("pogo_stutter", 7)):
        (tmp_path / f"{task}_efficiency").mkdir()
        (tmp_path / f"{task}_efficiency" / "optimize.json").write_text(
            json.dumps({"task": task, "command": [0.5] * steps}))
    for task, steps in (("pogo_single", 5), ("pogo_stutter", 7)):
        cfg = _demonstration_config(tmp_path / "${task.name}_${task.reward.kind}", f"task={task}",
                                    "task.reward.kind=efficiency")
        assert cfg.algo.demonstrations.command == [0.5] * steps
        assert cfg.algo.demonstrations.source_task == task
