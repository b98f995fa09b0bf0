"""Hindsight goals on leg_goal: a relabelled copy is the episode the env runs for that target."""

import pytest
import torch

from hydraulic_hop import make_env
from hydraulic_hop.config import AlgoConfig, ConfigError, TrainConfig, load_task_config
from hydraulic_hop.envs.make import pin_targets
from hydraulic_hop.learn.hindsight import HindsightGoals
from hydraulic_hop.learn.train import REPLAY_KEYS, _hindsight

# A range wide enough that random segments land inside it: every landing gets a copy (no
# training margin: it would reach below 0 m).
WIDE = {"target_range": [[0.01, 3.0], [0.01, 5.0]], "training_target_margin": [],
        "leg": {"max_decisions": 6}}


def _random_rollout(env, steps: int, seed: int):
    torch.manual_seed(seed)
    return env.rollout(steps, break_when_any_done=False)  # random actions, auto-reset


def _episodes(flat):
    """Split flat transitions at their done flags."""
    ends = torch.nonzero(flat["next", "done"].squeeze(-1)).flatten().tolist()
    starts = [0] + [e + 1 for e in ends[:-1]]
    return [flat[s:e + 1] for s, e in zip(starts, ends)]


def test_a_relabelled_episode_is_the_episode_run_for_the_target_it_reached():
    cfg = TrainConfig(task=load_task_config("leg_goal", WIDE),
                      algo=AlgoConfig(hindsight_goals=True))
    env = make_env("leg_goal", num_envs=3, seed=2, **WIDE)
    relabel = _hindsight(cfg, env, REPLAY_KEYS)
    data = _random_rollout(env, 24, seed=0)  # (3, 24)
    copies = relabel(data[:, :11])  # episodes cross the batches: pending steps carry over
    rest = relabel(data[:, 11:])
    copies = torch.cat([c for c in (copies, rest) if c is not None])
    episodes = _episodes(copies)
    assert len(episodes) == relabel.relabelled >= 3
    replay = make_env("leg_goal", seed=0, engine="dm", **WIDE)
    for episode in episodes:
        context = episode["observation"][0, 6:8] * cfg.task.leg.position_scale
        pin_targets(replay, context.double().numpy())
        td = replay.reset()
        for t in range(episode.shape[0]):
            torch.testing.assert_close(td["observation"], episode["observation"][t],
                                       rtol=0, atol=1e-6)
            td["action"] = episode["action"][t]
            td = replay.step(td)
            nxt = td["next"]
            torch.testing.assert_close(nxt["observation"], episode["next", "observation"][t],
                                       rtol=0, atol=1e-6)
            torch.testing.assert_close(nxt["reward"], episode["next", "reward"][t], rtol=0,
                                       atol=1e-5)
            assert bool(nxt["done"]) == bool(episode["next", "done"][t])
            td = nxt
        # it hit the target it was given: the goal term paid nothing
        assert nxt["reward_goal"].item() == pytest.approx(0.0, abs=1e-6)


def test_only_landings_inside_the_training_range_are_copied():
    task = load_task_config("leg_goal", {"leg": {"max_decisions": 6}})
    env = make_env("leg_goal", num_envs=3, seed=2, leg={"max_decisions": 6})
    relabel = _hindsight(TrainConfig(task=task, algo=AlgoConfig(hindsight_goals=True)), env,
                         REPLAY_KEYS)
    data = _random_rollout(env, 24, seed=0)
    copies = relabel(data)
    reached = [] if copies is None else [
        e["observation"][0, 6:8] * task.leg.position_scale for e in _episodes(copies)]
    (h_low, h_high), (d_low, d_high) = task.training_range  # the goals training asks for
    for h, d in reached:
        assert h_low <= h <= h_high and d_low <= d <= d_high
    wide = HindsightGoals(load_task_config("leg_goal", WIDE), 3, slice(6, 8),
                          task.leg.position_scale, REPLAY_KEYS)
    assert len(_episodes(wide(data))) > len(reached)  # random hops mostly miss the range
    # one simulation's (T,) batch (the dm engine) gives what its row of the (N, T) batch gives
    alone = HindsightGoals(load_task_config("leg_goal", WIDE), 1, slice(6, 8),
                           task.leg.position_scale, REPLAY_KEYS)
    row = HindsightGoals(load_task_config("leg_goal", WIDE), 1, slice(6, 8),
                         task.leg.position_scale, REPLAY_KEYS)
    assert (alone(data[0]) == row(data[:1])).all()


@pytest.mark.parametrize("task,overrides,algo,match", [
    ("leg_distance", {}, {}, r"task=leg_distance"),
    ("pogo_single", {}, {}, r"task=pogo_single"),
    ("leg_goal", {"leg": {"overshoot_reset": True}}, {}, r"overshoot_reset=false"),
    ("leg_goal", {}, {"n_steps": 3}, r"algo\.n_steps=3"),
    ("leg_goal", {"leg": {"bare_state": True}}, {}, r"bare_state=true"),
])
def test_hindsight_goals_name_what_they_cannot_work_with(task, overrides, algo, match):
    with pytest.raises(ConfigError, match=match):
        TrainConfig(task=load_task_config(task, overrides),
                    algo=AlgoConfig(hindsight_goals=True, **algo))
