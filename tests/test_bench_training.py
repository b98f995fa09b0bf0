"""run_training's should_stop hook, and the training race against SB3 (bench_training)."""

import json

import pytest

from hydraulic_hop.config import ConfigError
from hydraulic_hop.tools.bench_training import race_algo_config, training_race

TINY = {"collector.init_random_frames": 100, "collector.frames_per_batch": 50,
        "optim.updates_per_batch": 50, "network.hidden_sizes": [16], "eval.every_frames": 100}


def test_should_stop_ends_training_at_that_evaluation(tmp_path, train_pogo):
    from hydraulic_hop.config import LoggerConfig, TrainConfig, load_task_config, to_algo_config
    from hydraulic_hop.learn.train import run_training

    seen = []

    def stop_at_200(row):
        seen.append(row["frames"])
        return row["frames"] >= 200

    cfg = TrainConfig(task=load_task_config("pogo_single"),
                      algo=to_algo_config(overrides={**TINY, "collector.total_frames": 1000}),
                      logger=LoggerConfig(), progress=False)
    summary = run_training(cfg, tmp_path, should_stop=stop_at_200)
    assert seen == [0, 100, 200]
    assert summary["stopped_early"] and summary["frames"] == 200
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert [row["frames"] for row in saved["evaluations"]] == [0, 100, 200]
    assert (tmp_path / "pogo_single.rrd").stat().st_size > 0  # still closed and recorded

    # Without the hook (or never stopping) the run goes to total_frames as before.
    summary = train_pogo(tmp_path / "full", {**TINY, "collector.total_frames": 200})
    assert not summary["stopped_early"] and summary["frames"] == 200


def test_race_algo_config_is_td3_yaml():
    algo = race_algo_config()
    assert algo.optim.actor_lr == 3e-4 and algo.network.hidden_sizes == [256, 256]
    assert algo.loss.actor_preactivation_penalty == 0.001 and algo.eval.every_frames == 1000
    assert algo.exploration.kind == "ez_greedy" and algo.loss.action_search_samples == 16
    plain = race_algo_config(overrides={"loss.actor_preactivation_penalty": 0.0})
    assert plain.loss.actor_preactivation_penalty == 0.0
    with pytest.raises(ConfigError, match="scripted"):
        race_algo_config("scripted")


def test_training_race_runs_both_sides_with_matching_schedules():
    algo = race_algo_config(overrides=TINY)
    # unreachable: both run to 300 frames
    result = training_race(100.0, 300, 0, algo=algo, milestone_returns=[-1.0, 50.0])
    for side in ("project", "sb3"):
        r = result[side]
        assert not r["reached"] and r["frames"] == 300
        assert [c["frames"] for c in r["curve"]] == [0, 100, 200, 300]
        assert 0 <= r["eval_time_s"] <= r["wall_time_s"]
    # The same gradient-step schedule on both sides: first update at init_random_frames.
    assert ([c["updates"] for c in result["project"]["curve"]]
            == [c["updates"] for c in result["sb3"]["curve"]] == [0, 50, 150, 250])
    assert result["ratio_is_bound"] and result["ratio"] > 0
    low, high = result["milestones"]  # -1.0 at the frame-0 evaluations, 50.0 never
    assert low["project"]["frames"] == low["sb3"]["frames"] == 0 and low["ratio"] > 0
    assert high["project"] is None and high["sb3"] is None and high["ratio"] is None
    assert set(result["step_costs_ms"]) == {"torchrl_env_step_ms", "gym_adapter_step_ms",
                                            "project_update_ms", "sb3_update_ms"}
    # reached at the frame-0 evaluation
    reached = training_race(-1.0, 300, 0, algo=algo, measure_step_costs=False)
    assert reached["project"]["reached"] and reached["sb3"]["reached"]
    assert reached["project"]["frames"] == reached["sb3"]["frames"] == 0
    with pytest.raises(ConfigError, match="max_frames"):
        training_race(1.0, 50, 0, algo=algo)


def test_sb3_side_gets_the_projects_learning_rates_and_penalty_gradient():
    import torch

    from hydraulic_hop.envs.gym import HydraulicHopEnv
    from hydraulic_hop.tools.bench_training import _sb3_model

    algo = race_algo_config(overrides={"network.hidden_sizes": [8],
                                       "loss.actor_preactivation_penalty": 0.3})
    env = HydraulicHopEnv("pogo_single")
    model = _sb3_model(env, algo, seed=0, max_frames=100)
    model._update_learning_rate(None)
    assert model.actor.optimizer.param_groups[0]["lr"] == algo.optim.actor_lr
    assert model.critic.optimizer.param_groups[0]["lr"] == algo.optim.critic_lr
    obs = torch.randn(32, env.observation_space.shape[0])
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


def test_restated_race_sb3_gets_paper_b_settings_and_observation(tmp_path):
    """The issue-10 race: the project's recipe on 2 simulations against SB3 with td3_paper_b's
    hyperparameters and four-state observation, each to its own frame budget, both evaluated
    on the project's schedule; the partial file holds SB3's curve as it goes."""
    from hydraulic_hop.tools.bench_training import preset_task_overrides

    paper_b = preset_task_overrides("td3_paper_b")
    assert paper_b["observation"] == ["height", "height_velocity", "actuator_position",
                                      "actuator_velocity"]
    assert preset_task_overrides("td3") == {}
    algo = race_algo_config(overrides=TINY)
    sb3 = race_algo_config("td3_paper_b", {key: value for key, value in TINY.items()
                                           if key != "eval.every_frames"})
    assert sb3.optim.actor_lr == sb3.optim.critic_lr == 1e-3
    assert sb3.loss.tau == 0.005 and sb3.optim.batch_size == 100
    partial = tmp_path / "partial.json"
    result = training_race(100.0, 200, 0, algo=algo, sb3_algo=sb3, sb3_max_frames=300,
                           num_envs=2, task_overrides={"reward": {"kind": "efficiency"}},
                           sb3_task_overrides=paper_b, measure_step_costs=False,
                           partial_path=partial)
    assert [c["frames"] for c in result["project"]["curve"]] == [0, 100, 200]
    assert [c["frames"] for c in result["sb3"]["curve"]] == [0, 100, 200, 300]
    assert result["sb3_task_overrides"] == {"reward": {"kind": "efficiency"}, **paper_b}
    assert result["sb3_algo"]["eval"]["every_frames"] == 100  # the project's schedule
    assert result["sb3_algo"]["network"]["hidden_sizes"] == [16]
    assert result["sb3_algo"]["optim"]["actor_lr"] == 1e-3
    best = max(result["sb3"]["curve"], key=lambda c: c["eval_return"])
    assert result["sb3"]["best"]["eval_return"] == best["eval_return"]
    saved = json.loads(partial.read_text())
    assert not saved["finished"] and len(saved["sb3_curve"]) == 4


def test_race_cli_takes_its_target_from_an_optimize_json(tmp_path):
    from hydraulic_hop.tools.bench_training import _target

    args = {"target": "", "optimum": "", "fraction": "0.95", "task": ""}
    with pytest.raises(ConfigError, match="exactly one"):
        _target(args)
    assert _target({**args, "target": "2.5"}) == (2.5, "pogo_single", {})
    opt = tmp_path / "optimize.json"
    opt.write_text(json.dumps({"task": "pogo_stutter", "reward_kind": "efficiency",
                               "objective": "return", "return": 20.0}))
    target, task, overrides = _target({**args, "optimum": str(opt)})
    assert (task, overrides) == ("pogo_stutter", {"reward": {"kind": "efficiency"}})
    assert target == pytest.approx(19.0)
    with pytest.raises(ConfigError, match="fraction=1.5"):
        _target({**args, "optimum": str(opt), "fraction": "1.5"})
    with pytest.raises(ConfigError, match="is for 'pogo_stutter'"):
        _target({**args, "optimum": str(opt), "task": "pogo_single"})
    opt.write_text("{not json")
    with pytest.raises(ConfigError, match="not a readable optimize.json"):
        _target({**args, "optimum": str(opt)})


def test_milestones_time_each_level_both_sides_reach():
    from hydraulic_hop.tools.bench_training import milestones

    def curve(*points):
        return [{"frames": f, "wall_time_s": t, "eval_return": r} for f, t, r in points]

    project = curve((0, 1.0, 0.0), (1000, 10.0, 5.0), (2000, 20.0, 8.0))
    sb3 = curve((0, 2.0, 0.0), (1000, 40.0, 3.0), (2000, 80.0, 6.0), (3000, 120.0, 6.5))
    out = milestones(project, sb3, [3.0, 5.0, 7.0])
    assert [m["return"] for m in out] == [3.0, 5.0, 7.0]
    # 3.0: the project's first evaluation at or above it is 1000 frames (5.0), SB3's is 1000 (3.0)
    assert out[0]["project"] == {"frames": 1000, "wall_time_s": 10.0}
    assert out[0]["sb3"] == {"frames": 1000, "wall_time_s": 40.0}
    assert out[0]["ratio"] == pytest.approx(4.0)
    assert out[1]["sb3"] == {"frames": 2000, "wall_time_s": 80.0}
    assert out[1]["ratio"] == pytest.approx(8.0)
    # 7.0: SB3 never gets there, so there is no ratio (not a bound passed off as one)
    assert out[2]["project"] == {"frames": 2000, "wall_time_s": 20.0}
    assert out[2]["sb3"] is None and out[2]["ratio"] is None


def test_race_cli_milestones_are_fractions_below_the_target(tmp_path):
    from hydraulic_hop.tools.bench_training import _milestone_returns

    args = {"target": "", "optimum": str(tmp_path / "optimize.json"), "fraction": "0.95",
            "milestones": "0.5,0.9"}
    # With an optimum the fractions are of its return: target 9.5 at 0.95 is an optimum of 10.
    assert _milestone_returns(args, 9.5) == pytest.approx([5.0, 9.0])
    # With target= they are of the target.
    assert _milestone_returns({**args, "optimum": "", "target": "4.0"}, 4.0) == pytest.approx(
        [2.0, 3.6])
    with pytest.raises(ConfigError, match="0.97 must be in"):
        _milestone_returns({**args, "milestones": "0.5,0.97"}, 9.5)
    with pytest.raises(ConfigError, match="milestones='half'"):
        _milestone_returns({**args, "milestones": "half"}, 9.5)
