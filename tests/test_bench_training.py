"""run_training's should_stop hook, and the training race against SB3 (bench_training)."""

import json

import pytest

from hydraulic_hop.tools.bench_training import race_algo_config, training_race
from hydraulic_hop.config import ConfigError

TINY = dict(init_random_frames=100, eval_every_frames=100, frames_per_batch=50,
            updates_per_batch=50, hidden_sizes=[16])


def test_should_stop_ends_training_at_that_evaluation(tmp_path, train_pogo):
    from hydraulic_hop.config import AlgoConfig, LoggerConfig, TrainConfig, load_task_config
    from hydraulic_hop.learn.train import run_training

    seen = []

    def stop_at_200(row):
        seen.append(row["frames"])
        return row["frames"] >= 200

    cfg = TrainConfig(task=load_task_config("pogo_single"),
                      algo=AlgoConfig(total_frames=1000, **TINY),
                      logger=LoggerConfig(), progress=False)
    summary = run_training(cfg, tmp_path, should_stop=stop_at_200)
    assert seen == [0, 100, 200]
    assert summary["stopped_early"] and summary["frames"] == 200
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert [row["frames"] for row in saved["evaluations"]] == [0, 100, 200]
    assert (tmp_path / "pogo_single.rrd").stat().st_size > 0  # still closed and recorded

    # Without the hook (or never stopping) the run goes to total_frames as before.
    summary = train_pogo(tmp_path / "full", total_frames=200, **TINY)
    assert not summary["stopped_early"] and summary["frames"] == 200


def test_race_algo_config_is_td3_yaml():
    algo = race_algo_config()
    assert algo.actor_lr == 3e-4 and algo.hidden_sizes == [256, 256]
    assert algo.actor_preactivation_penalty == 0.001 and algo.eval_every_frames == 1000
    assert algo.exploration == "ez_greedy" and algo.action_search_samples == 16
    assert race_algo_config(actor_preactivation_penalty=0.0).actor_preactivation_penalty == 0.0
    with pytest.raises(ConfigError, match="scripted"):
        race_algo_config("scripted")


def test_training_race_runs_both_sides_with_matching_schedules():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("gymnasium")
    algo = race_algo_config(**TINY)
    result = training_race(100.0, 300, 0, algo=algo)  # unreachable: both run to 300 frames
    for side in ("project", "sb3"):
        r = result[side]
        assert not r["reached"] and r["frames"] == 300
        assert [c["frames"] for c in r["curve"]] == [0, 100, 200, 300]
        assert 0 <= r["eval_time_s"] <= r["wall_time_s"]
    # The same gradient-step schedule on both sides: first update at init_random_frames.
    assert ([c["updates"] for c in result["project"]["curve"]]
            == [c["updates"] for c in result["sb3"]["curve"]] == [0, 50, 150, 250])
    assert result["ratio_is_bound"] and result["ratio"] > 0
    assert set(result["step_costs_ms"]) == {"torchrl_env_step_ms", "gym_adapter_step_ms",
                                            "project_update_ms", "sb3_update_ms"}
    reached = training_race(-1.0, 300, 0, algo=algo, measure_step_costs=False)  # reached at the frame-0 evaluation
    assert reached["project"]["reached"] and reached["sb3"]["reached"]
    assert reached["project"]["frames"] == reached["sb3"]["frames"] == 0
    with pytest.raises(ConfigError, match="max_frames"):
        training_race(1.0, 50, 0, algo=algo)


def test_sb3_side_gets_the_projects_learning_rates_and_penalty_gradient():
    pytest.importorskip("stable_baselines3")
    import torch

    from hydraulic_hop.tools.bench_training import _sb3_model
    from hydraulic_hop.envs.gym import HydraulicHopEnv

    algo = race_algo_config(hidden_sizes=[8], actor_preactivation_penalty=0.3)
    model = _sb3_model(HydraulicHopEnv("pogo_single"), algo, seed=0, max_frames=100)
    model._update_learning_rate(None)
    assert model.actor.optimizer.param_groups[0]["lr"] == algo.actor_lr
    assert model.critic.optimizer.param_groups[0]["lr"] == algo.critic_lr
    obs = torch.randn(32, 4)
    model.actor.zero_grad()
    model.actor(obs).sum().backward()  # the hook adds the penalty's gradient
    hooked = [p.grad.clone() for p in model.actor.parameters()]
    for layer in model.actor.mu:
        layer._forward_hooks.clear()
    model.actor.zero_grad()
    z = model.actor.mu[:-1](obs)
    (torch.tanh(z).sum() + 0.3 * z.pow(2).mean()).backward()  # agent.TD3Agent's actor loss term
    for got, want in zip(hooked, (p.grad for p in model.actor.parameters())):
        torch.testing.assert_close(got, want)
