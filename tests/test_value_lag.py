"""The value-lag probe (analysis/value_lag.py): the return-to-go is the discounted sum of the
episode's rewards, and the critic values it reports are the checkpoint's critics, read through
TorchRL's own Q-value module."""

import json

import pytest
import torch

from hydraulic_hop.analysis import value_lag
from hydraulic_hop.validation import UserError

TINY = {"collector.total_frames": 300, "collector.init_random_frames": 200,
        "collector.frames_per_batch": 100, "optim.updates_per_batch": 5,
        "network.hidden_sizes": [16, 16], "eval.every_frames": 100}


def test_returns_to_go_is_the_discounted_tail_sum():
    g = value_lag.returns_to_go(torch.tensor([1.0, 0.0, 2.0, 0.5]), 0.9)
    # from the end: 0.5; 2 + 0.9 * 0.5; 0.9 * 2.45; 1 + 0.9 * 2.205
    assert g.tolist() == pytest.approx([2.9845, 2.205, 2.45, 0.5])


def test_probe_reads_the_checkpoints_critics_and_the_episodes_value(train_pogo, tmp_path,
                                                                     capsys):
    from hydraulic_hop.learn.rollouts import run_episode

    train_pogo(tmp_path / "a", TINY)
    train_pogo(tmp_path / "b", TINY, seed=1)
    out = value_lag.probe([tmp_path / "a", tmp_path / "b"])
    assert out["gamma"] == 0.99 and len(out["episodes"]) == 2
    label, _, env, actor, agent, gamma = value_lag.load_agent(tmp_path / "a")
    with torch.no_grad():
        episode = run_episode(env, actor)
    rewards = episode["next", "reward"].reshape(-1)
    first = out["episodes"][0]
    assert first["policy"] == label == "a/best_checkpoint.pt"  # the run's result (algo.eval.result)
    assert first["steps"] == rewards.shape[0]
    assert first["terminated"] == bool(episode["next", "terminated"][-1])
    assert first["value_start"] == pytest.approx(sum(gamma ** k * float(r)
                                                     for k, r in enumerate(rewards)))
    # Q_1 at the start through TorchRL's Q-value module with the first critic's parameters
    loss = agent.loss
    td = episode[:1].select("observation", "action").clone()
    with torch.no_grad(), loss.qvalue_network_params[0].to_module(loss.qvalue_network):
        q1 = loss.qvalue_network(td)["state_action_value"]
    assert first["critics"][label]["q1_start"] == pytest.approx(float(q1), rel=1e-5)
    assert set(first["critics"]) == {"a/best_checkpoint.pt", "b/best_checkpoint.pt"}
    assert first["critics"][label]["min_q_start"] <= first["critics"][label]["q1_start"]

    value_lag.main([str(tmp_path / "a")])
    assert json.loads(capsys.readouterr().out)["episodes"][0]["policy"] == "a/best_checkpoint.pt"
    with pytest.raises(UserError, match="at least one"):
        value_lag.probe([])
    with pytest.raises(SystemExit):
        value_lag.main([str(tmp_path / "missing")])
