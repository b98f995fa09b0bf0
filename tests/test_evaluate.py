"""Tests of hydraulic_hop.learn.evaluate (the evaluate command) and hydraulic_hop.recording.plots
(learning curves)."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest
import torch
from torchrl.checkpoint import Checkpoint

from hydraulic_hop.config import (
    FLAT_ALGO_KEYS,
    AlgoConfig,
    ConfigError,
    LoggerConfig,
    NetworkConfig,
    ScriptedJumpConfig,
    TrainConfig,
    load_task_config,
    to_algo_config,
    to_task_config,
)
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.learn.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from hydraulic_hop.learn.evaluate import (
    EVAL_SEED_OFFSET,
    EvaluationError,
    evaluate,
    main,
    parse_cli,
)
from hydraulic_hop.learn.rollouts import episode_metrics, run_episode
from hydraulic_hop.recording import read_recording
from hydraulic_hop.recording.plots import load_metrics, write_learning_curve

# A few seconds of TD3 on the pogo: enough for a real checkpoint, metrics.csv and curve.
TINY = {"collector.total_frames": 300, "collector.init_random_frames": 200,
        "collector.frames_per_batch": 100, "optim.updates_per_batch": 5,
        "network.hidden_sizes": [16, 16], "eval.every_frames": 100, "eval.episodes": 1}


@pytest.fixture(scope="module")
def pogo_run(tmp_path_factory, train_pogo):
    run_dir = tmp_path_factory.mktemp("pogo_run")
    return run_dir, train_pogo(run_dir, TINY, seed=3)


def _flat(algo: dict) -> dict:
    """A grouped algo config in the flat layout of the checkpoints written before the groups."""
    flat = {key: algo[group][name] for key, (group, name) in FLAT_ALGO_KEYS.items()}
    return {"name": algo["name"], **flat, "scripted": algo["scripted"]}


@pytest.fixture(scope="module")
def leg_checkpoint(tmp_path_factory):
    """An untrained TD3 actor on leg_jump, saved as training would save it."""
    run_dir = tmp_path_factory.mktemp("leg_run")
    task = load_task_config("leg_jump")
    algo = AlgoConfig(network=NetworkConfig([16, 16]))
    torch.manual_seed(0)
    env = make_env_from_config(task, seed=0)
    dim = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(env.action_spec, dim, algo)
    save_checkpoint(run_dir / "checkpoint.pt", {
        "task": asdict(task), "algo": asdict(algo), "frames": 0, "observation_dim": dim,
        "agent": agent.state_dict()})
    return run_dir


def _actor(ckpt: dict, env) -> torch.nn.Module:
    agent = TD3Agent(env.action_spec, ckpt["observation_dim"], to_algo_config(ckpt["algo"]))
    agent.load_state_dict(ckpt["agent"])
    return agent.actor


def _same_metrics(got: dict, want: dict) -> None:
    for key, value in want.items():
        assert got[key] == pytest.approx(float(value), rel=1e-12, abs=1e-12), key


def test_pogo_evaluation_agrees_with_the_env_and_writes_its_files(pogo_run, tmp_path):
    run_dir, summary = pogo_run
    out = tmp_path / "eval"
    result = evaluate(run_dir, episodes=2, out=out, progress=False)
    assert result["seed"] == 3 + EVAL_SEED_OFFSET  # the run's seed, from metrics.json
    assert result["task"] == "pogo_single" and result["episodes"] == 2

    # The env's own statistics of the same policy on the same seed.
    ckpt = load_checkpoint(run_dir)
    env = make_env_from_config(to_task_config(ckpt["task"]), seed=result["seed"])
    actor = _actor(ckpt, env)
    for got in result["per_episode"]:
        _same_metrics(got, episode_metrics(run_episode(env, actor), env.task_config))
    for key in ("apex", "cumulative_power", "apex_per_power", "return"):
        assert result["mean"][key] == pytest.approx(
            np.mean([ep[key] for ep in result["per_episode"]]))
    # Same numbers as training's evaluation of the run's result (algo.eval.result: the same policy,
    # the same start state).
    assert result["mean"]["return"] == pytest.approx(summary["result_eval_return"], rel=1e-6)

    saved = json.loads((out / "evaluation.json").read_text())
    assert saved["per_episode"] == result["per_episode"] and saved["mean"] == result["mean"]
    rec = read_recording(out / "evaluation.rrd", "eval/signals/height")
    assert rec["has_footer"]
    assert {"eval/world/pogo/rod", "eval/world/pogo/spring"} <= set(rec["entity_paths"])
    t, height = rec["series"]["eval/signals/height"]
    steps = int(result["per_episode"][0]["steps"])
    assert t.size == 2 * steps and np.all(np.diff(t) > 0)  # two episodes, back to back
    # the run's curve stays in the run's own training.rrd, not copied into the evaluation
    assert not any(p.startswith("train/") for p in rec["entity_paths"])
    views = {v["name"] for v in rec["blueprints"][-1]["views"]}
    assert "pogo stick" in views


def test_deployed_runs_the_checkpoints_actor_or_its_polyak_average(pogo_run, tmp_path):
    run_dir, _ = pogo_run
    ckpt = load_checkpoint(run_dir)
    task = to_task_config(ckpt["task"])
    runs = {which: evaluate(run_dir, seed=5, out=tmp_path / which, progress=False,
                            deployed=which) for which in ("actor", "target")}
    assert evaluate(run_dir, seed=5, out=tmp_path / "default", progress=False)["deployed"] == \
        "actor"  # what the run deployed (algo.eval.deployed_policy's default)
    for which, result in runs.items():
        assert result["deployed"] == which
        env = make_env_from_config(task, seed=5)
        agent = TD3Agent(env.action_spec, ckpt["observation_dim"],
                         to_algo_config(ckpt["algo"], {"eval.deployed_policy": which}))
        agent.load_state_dict(ckpt["agent"])
        (got,) = result["per_episode"]
        _same_metrics(got, episode_metrics(run_episode(env, agent.deployed), task))
    obs = make_env_from_config(task, seed=5).reset().select("observation")
    acts = [agent.actor(obs.clone())["action"], agent.deployed(obs.clone())["action"]]
    assert not torch.equal(*acts)  # the trained actor has moved away from its average
    assert parse_cli([str(run_dir), "deployed=target"])["deployed"] == "target"
    with pytest.raises(EvaluationError, match="deployed='best' must be actor or target or "
                                              "average"):
        evaluate(run_dir, out=tmp_path / "bad", progress=False, deployed="best")
    with pytest.raises(EvaluationError, match="deployed=average: .* has no averaged actor .*"
                                              "deployed_policy=actor"):
        evaluate(run_dir, out=tmp_path / "bad", progress=False, deployed="average")


def test_leg_evaluation_agrees_with_the_env(leg_checkpoint, tmp_path):
    result = evaluate(leg_checkpoint / "checkpoint.pt", episodes=1, seed=5, out=tmp_path,
                      progress=False, overrides={"target": [0.6]})
    assert result["target"] == [0.6] and result["record_every"] == 2
    ckpt = load_checkpoint(leg_checkpoint)
    task = to_task_config(ckpt["task"], {"target": [0.6], "preset": None})
    env = make_env_from_config(task, seed=5)
    (got,) = result["per_episode"]
    want = episode_metrics(run_episode(env, _actor(ckpt, env)), task)  # no recorder here
    _same_metrics(got, want)
    for key in ("jumps", "hydraulic_energy_per_jump_j", "supply_volume_per_jump_l",
                "apex_error_m", "landing_x", "success", "collided"):
        assert key in got, key
    assert got["apex_error_m"] == pytest.approx(want["apex"] - 0.6)

    rec = read_recording(tmp_path / "evaluation.rrd", "eval/signals/joint_angle/hip")
    for path in ("eval/world/leg/thigh", "eval/world/leg/shank", "eval/world/leg/hip_cylinder",
                 "eval/world/leg/knee_cylinder", "eval/world/foot_path",
                 "eval/signals/pressure/knee_b", "eval/signals/reward/flow"):
        assert path in rec["entity_paths"], path
    t, _ = rec["series"]["eval/signals/joint_angle/hip"]
    assert np.median(np.diff(t)) == pytest.approx(0.001)  # every 2 physics substeps
    (bp,) = rec["blueprints"]
    assert ("3D", "leg") in {(v["class_identifier"], v["name"]) for v in bp["views"]}
    assert (tmp_path / "evaluation.rrd").stat().st_size < 2_000_000


def test_scripted_leg_run_records_the_leg(tmp_path):
    """recordings.record_episode: the leg in 3D (replayed every 1 ms), its blueprint sent last."""
    from hydraulic_hop.learn.train import run_scripted

    cfg = TrainConfig(task=load_task_config("leg_jump", {"target": [0.7]}),
                      algo=AlgoConfig(name="scripted", scripted=ScriptedJumpConfig(aim=False)),
                      logger=LoggerConfig(), progress=False)
    summary = run_scripted(cfg, tmp_path)
    rec = read_recording(summary["recording"], "eval/signals/foot/height")
    assert {"eval/world/leg/thigh", "eval/world/leg/hip_cylinder",
            "eval/world/target"} <= set(rec["entity_paths"])
    t, height = rec["series"]["eval/signals/foot/height"]
    assert t.size > 10 * summary["eval_steps"]  # substeps, not only decisions
    assert height.max() == pytest.approx(summary["eval_apex"], abs=2e-3)
    pogo_first, leg_last = rec["blueprints"]  # the logger's default, then the leg's
    assert "pogo stick" in {v["name"] for v in pogo_first["views"]}
    assert "leg" in {v["name"] for v in leg_last["views"]}


# ----------------------------------------------------------------------------------------------
# Errors


def test_bad_path_and_corrupt_checkpoint_are_clear_errors(tmp_path, capsys):
    missing = tmp_path / "no_such_run"
    with pytest.raises(CheckpointError, match="no_such_run"):
        evaluate(missing, progress=False)
    assert main([str(missing)]) == 2
    assert "no_such_run" in capsys.readouterr().err

    bad = tmp_path / "corrupt" / "checkpoint.pt"
    bad.parent.mkdir()
    bad.write_bytes(b"\x00 definitely not a checkpoint")
    assert main([str(bad.parent)]) == 2
    err = capsys.readouterr().err
    assert "checkpoint.pt" in err and "is not a checkpoint" in err
    assert len(err.strip().splitlines()) == 1 and "weights_only" not in err

    csv = tmp_path / "metrics.csv"  # a run's other files, passed by mistake
    csv.write_text("frames,eval_return\n0,0.0\n")
    assert main([str(csv)]) == 2
    assert "metrics.csv' is not a checkpoint" in capsys.readouterr().err

    save_checkpoint(bad, {"task": {"name": "pogo_single"}})  # ours, but incomplete
    with pytest.raises(CheckpointError, match="lacks"):
        evaluate(bad, progress=False)


def test_a_scripted_run_or_another_version_says_what_it_is(tmp_path, capsys):
    scripted = tmp_path / "scripted_run"
    (scripted / ".hydra").mkdir(parents=True)
    (scripted / ".hydra" / "config.yaml").write_text("algo:\n  name: scripted\n")
    (scripted / "metrics.json").write_text("{}")
    assert main([str(scripted)]) == 2
    err = capsys.readouterr().err
    assert "scripted run (algo=scripted)" in err and "metrics.json" in err

    plain = tmp_path / "plain_run"
    plain.mkdir()
    (plain / "metrics.csv").write_text("")
    with pytest.raises(CheckpointError, match=r"no checkpoint.pt in .*holds: metrics.csv"):
        evaluate(plain, progress=False)

    future = tmp_path / "future.pt"
    Checkpoint(format="archive", frames=1).save(future, metadata={"format": "hydraulic_hop/td3/9"})
    with pytest.raises(CheckpointError, match=r"another version.*td3/9.*td3/2"):
        evaluate(future, progress=False)


def test_a_checkpoint_from_another_task_is_a_clear_error(pogo_run, leg_checkpoint, capsys):
    run_dir, _ = pogo_run
    # The pogo's policy (4 observations) on a leg task (12, the apex included).
    with pytest.raises(EvaluationError, match=r"takes 6 observation values.*leg_jump.*gives 12"):
        evaluate(run_dir, task="leg_jump", progress=False)
    # A task override that changes the observation: paper A's bare state S (6 values).
    assert main([str(leg_checkpoint), "task.leg.bare_state=true", "progress=false"]) == 2
    err = capsys.readouterr().err
    assert "task.leg.bare_state=True" in err and "12" in err and "6" in err
    # leg_distance sees a 2-value target: 13 observations for a 12-input policy.
    with pytest.raises(EvaluationError, match="gives 13"):
        evaluate(leg_checkpoint, task="leg_distance", progress=False)


def test_bad_overrides_and_arguments_name_the_value(leg_checkpoint, capsys):
    with pytest.raises(ConfigError, match=r"task.target\[0\]"):
        evaluate(leg_checkpoint, overrides={"target": [9.0]}, progress=False)
    with pytest.raises(ConfigError, match="pogo_triple"):
        evaluate(leg_checkpoint, task="pogo_triple", progress=False)
    with pytest.raises(EvaluationError, match="episodes=0"):
        evaluate(leg_checkpoint, episodes=0)
    assert main([str(leg_checkpoint), "episodes=two"]) == 2
    assert "episodes='two'" in capsys.readouterr().err
    assert main([str(leg_checkpoint), "colour=red"]) == 2
    assert "unknown key 'colour'" in capsys.readouterr().err
    assert main([]) == 2 and "usage" in capsys.readouterr().err


def test_parse_cli():
    kwargs = parse_cli(["runs/a", "episodes=3", "seed=7", "progress=false", "out=x/y",
                        "task.target=[0.6,1.2]", "task.leg.k3=-1.0", "task=leg_distance",
                        "record_every=0"])
    assert kwargs == {"checkpoint": "runs/a", "episodes": 3, "seed": 7, "progress": False,
                      "out": "x/y", "task": "leg_distance", "record_every": 0,
                      "overrides": {"target": [0.6, 1.2], "leg": {"k3": -1.0}}}
    with pytest.raises(EvaluationError, match="key=value"):
        parse_cli(["runs/a", "episodes"])


def test_eval_seed_offset_is_training_s():
    from hydraulic_hop.learn import train

    assert EVAL_SEED_OFFSET == train.EVAL_SEED_OFFSET


# ----------------------------------------------------------------------------------------------
# Learning curves


def test_training_writes_a_learning_curve(pogo_run):
    run_dir, summary = pogo_run
    png = run_dir / "learning_curve.png"
    assert summary["learning_curve"] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    columns = load_metrics(run_dir)
    assert columns["frames"].tolist() == [0, 100, 200, 300]


def test_learning_curve_of_a_leg_run_and_bad_inputs(tmp_path):
    csv_path = tmp_path / "metrics.csv"
    header = ("frames,episodes,eval_return,eval_apex,eval_sum_reward_height,"
              "eval_sum_reward_distance,eval_sum_reward_flow,train_return,loss_critic,loss_actor")
    rows = [f"{1000 * i},{5 * i},{0.1 * i},{0.01 * i},{0.2 * i},0.0,{-0.05 * i},"
            + ("" if i == 0 else f"{0.1 * i - 0.05}") + f",{1.0 / (i + 1)},{-0.3 * i}"
            for i in range(5)]
    csv_path.write_text("\n".join([header, *rows]) + "\n")
    out = write_learning_curve(tmp_path, tmp_path / "curve.png", title="leg_jump test")
    assert out == tmp_path / "curve.png" and out.stat().st_size > 10_000
    assert np.isnan(load_metrics(csv_path)["train_return"][0])  # blank cell

    csv_path.write_text(header + "\n")
    with pytest.raises(ValueError, match="no rows"):
        write_learning_curve(csv_path)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        write_learning_curve(tmp_path / "nowhere")


def test_a_checkpoint_with_a_retired_key_loads_when_it_was_off(leg_checkpoint, tmp_path):
    """Checkpoints store every key of their version: a switch since retired loads when it was
    off (the same recipe) and is named when it was on; the hydraulics' old copy of the stroke
    loads when it equals the model's, the one key now. The retired switches all predate the
    algo groups: their checkpoints store the algo config flat."""
    ckpt = load_checkpoint(leg_checkpoint)
    ckpt["algo"] = _flat(ckpt["algo"])
    hydraulics = ckpt["task"]["leg"]["hydraulics"]
    cases = {
        "off": ({"lr_final_fraction": None, "random_prefix_max_steps": 20},
                {"stroke_min": 0.201, "stroke_max": 0.261, "oil_density": 800.0}, None),
        "on": ({"lr_final_fraction": 0.5}, {}, "algo.lr_final_fraction on"),
        "stroke": ({}, {"stroke_min": 0.195}, "hydraulics.stroke_min apart from"),
    }
    for name, (algo, hyd, error) in cases.items():
        task = {**ckpt["task"], "leg": {**ckpt["task"]["leg"], "hydraulics": {**hydraulics, **hyd}}}
        save_checkpoint(tmp_path / name / "checkpoint.pt",
                        {**ckpt, "task": task, "algo": {**ckpt["algo"], **algo}})
        if error is None:
            result = evaluate(tmp_path / name, out=tmp_path / f"out_{name}", progress=False)
            assert result["episodes"] == 1
        else:
            with pytest.raises(CheckpointError, match=error):
                evaluate(tmp_path / name, out=tmp_path / f"out_{name}", progress=False)


def test_a_grouped_retired_switch_loads_when_it_was_off(leg_checkpoint, tmp_path):
    """A switch retired from its group (algo.optim.lr_final_fraction, 1.0 when off) loads when
    it was off and is named when it was on."""
    ckpt = load_checkpoint(leg_checkpoint)
    for name, fraction in (("off", 1.0), ("on", 0.1)):
        algo = {**ckpt["algo"], "optim": {**ckpt["algo"]["optim"], "lr_final_fraction": fraction}}
        save_checkpoint(tmp_path / name / "checkpoint.pt", {**ckpt, "algo": algo})
    assert evaluate(tmp_path / "off", out=tmp_path / "out_off", progress=False)["episodes"] == 1
    with pytest.raises(CheckpointError, match="algo.optim.lr_final_fraction on"):
        evaluate(tmp_path / "on", out=tmp_path / "out_on", progress=False)


def test_a_checkpoint_from_before_the_algo_groups_evaluates_as_it_did(pogo_run, tmp_path):
    """A run dir whose checkpoints store the flat algo config (written before its keys were
    grouped): its result is still the best checkpoint (its flat ``result``), it deploys what
    its flat ``deployed_policy`` says, and it evaluates to the same numbers."""
    run_dir, _ = pogo_run
    for deployed, old in (("actor", tmp_path / "old"), ("target", tmp_path / "old_target")):
        old.mkdir()
        for name in ("checkpoint.pt", "best_checkpoint.pt"):
            ckpt = load_checkpoint(run_dir / name)
            flat = {**_flat(ckpt["algo"]), "deployed_policy": deployed}
            assert flat["result"] == "best"  # the pogo's default
            save_checkpoint(old / name, {**ckpt, "algo": flat})
        (old / "metrics.json").write_text((run_dir / "metrics.json").read_text())
        got = evaluate(old, out=tmp_path / f"out_{deployed}", progress=False)
        want = evaluate(run_dir, out=tmp_path / f"want_{deployed}", progress=False,
                        deployed=deployed)
        assert got["checkpoint"].endswith("best_checkpoint.pt") and got["deployed"] == deployed
        assert got["seed"] == want["seed"] and got["per_episode"] == want["per_episode"]
