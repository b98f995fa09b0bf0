"""End to end: a short TD3 run learns, and leaves a recording, a checkpoint and metrics."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from torchrl.checkpoint import Checkpoint

from hydraulic_hop import make_env
from hydraulic_hop.config import (
    AlgoConfig,
    ConfigError,
    EnvConfig,
    NetworkConfig,
    TrainConfig,
    load_task_config,
    to_algo_config,
)
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.learn.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from hydraulic_hop.learn.rollouts import pogo_episode_metrics, run_episode
from hydraulic_hop.recording import TRAINING_VIEWS, read_recording

REPO = Path(__file__).resolve().parent.parent

# Short enough for CI (about 30 s here), long enough to learn a hop: the random phase alone
# already finds hops, TD3 turns them into a consistent one.
SHORT_RUN = {"collector.total_frames": 3000, "collector.init_random_frames": 1000,
             "network.hidden_sizes": [64, 64], "eval.every_frames": 1000, "eval.episodes": 1}


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, train_pogo):
    run_dir = tmp_path_factory.mktemp("run")
    return run_dir, train_pogo(run_dir, SHORT_RUN, seed=0)


def random_policy_return(episodes: int = 20, seed: int = 0) -> float:
    env = make_env("pogo_single", seed=seed)
    torch.manual_seed(seed)
    return float(np.mean([pogo_episode_metrics(run_episode(env))["return"]
                          for _ in range(episodes)]))


@pytest.mark.slow
def test_td3_beats_random_policy(short_run):
    _, summary = short_run
    baseline = random_policy_return()
    # Measured: random 0.21 (20 episodes), the short run (the default recipe for 3000 frames)
    # about 3.4 (seed 0); ask for 3x and +0.3.
    assert summary["last_eval_return"] > 3 * baseline
    assert summary["last_eval_return"] > baseline + 0.3
    assert summary["last_eval_apex"] > 0.003  # a real hop (m), not sitting on the spring


@pytest.mark.slow
def test_td3_learns_from_batched_envs(tmp_path, train_pogo):
    # The same short run, its 3000 frames collected from 2 simulations stepped together.
    summary = train_pogo(tmp_path, SHORT_RUN, seed=0, num_envs=2)
    assert summary["frames"] == 3000
    baseline = random_policy_return()
    assert summary["last_eval_return"] > 3 * baseline
    assert summary["last_eval_apex"] > 0.003


def test_replay_buffer_keeps_only_what_the_loss_reads():
    from hydraulic_hop.learn.train import REPLAY_KEYS
    env = make_env("pogo_single", seed=0)
    data = env.rollout(3)
    lean = data.select(*REPLAY_KEYS)
    assert set(lean.keys(True, True)) == set(REPLAY_KEYS)  # every key the loss reads exists
    agent_cfg = AlgoConfig(network=NetworkConfig([16, 16]))
    agent = TD3Agent(env.action_spec, env.observation_spec["observation"].shape[-1], agent_cfg)
    agent.update(lean.expand(2, 3).reshape(-1).clone())  # and TD3Loss needs nothing else


def test_replay_buffer_sits_on_the_training_device():
    from hydraulic_hop.learn.train import REPLAY_KEYS, make_replay_buffer
    env = make_env("pogo_single", seed=0)
    buffer = make_replay_buffer(to_algo_config(overrides={"optim.batch_size": 4}), "cpu")
    buffer.extend(env.rollout(5).select(*REPLAY_KEYS))
    assert buffer.sample().device == torch.device("cpu")


def test_n_step_targets_come_from_the_collector():
    """algo.loss.n_steps > 1: each collected batch holds n-step targets (TorchRL's MultiStep as the
    collector's postproc), with the discount the buffer keeps for the bootstrap."""
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.train import make_collector, replay_keys

    algo = to_algo_config(overrides={"loss.n_steps": 3, "loss.gamma": 0.9,
                                     "collector.frames_per_batch": 20,
                                     "collector.total_frames": 20})
    env = make_env_from_config(load_task_config("pogo_single"), seed=0, engine="batched",
                               training=True)
    # the collector's random actions come from torch's generator: seeded, because most draws
    # hop and land within 20 steps (23 of seeds 0-39); this one stays in its first episode and
    # leaves the ground, so the n-step sums below add real rewards
    torch.manual_seed(2)
    batch = next(iter(make_collector(env, None, algo))).reshape(-1)
    assert "gamma" in replay_keys(algo) and "gamma" not in replay_keys(AlgoConfig())
    assert not batch["next", "done"].any()  # one episode under way: every step looks 3 ahead
    gamma = batch["gamma"].reshape(-1)
    torch.testing.assert_close(gamma[:-2], torch.full((18,), 0.9 ** 3))
    torch.testing.assert_close(gamma[-2:], torch.tensor([0.9 ** 2, 0.9]))  # cut by the batch
    reward = batch["next", "original_reward"].reshape(-1)
    assert (reward != 0).any()
    torch.testing.assert_close(batch["next", "reward"].reshape(-1)[:-2],
                               reward[:-2] + 0.9 * reward[1:-1] + 0.81 * reward[2:])
    torch.testing.assert_close(batch["next", "observation"][:-3], batch["observation"][3:])


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_cuda_without_a_gpu_is_a_clear_error():
    with pytest.raises(ConfigError, match=r"device='cuda' but no CUDA device is available"):
        TrainConfig(task=load_task_config("pogo_single"), device="cuda")


@pytest.mark.parametrize("device", ["tpu", "mps"])
def test_unknown_device_is_named(device):
    with pytest.raises(ConfigError, match=f"device='{device}'"):
        TrainConfig(task=load_task_config("pogo_single"), device=device)


def test_num_envs_must_divide_the_batch():
    with pytest.raises(ConfigError, match=r"env\.num_envs=3"):
        TrainConfig(task=load_task_config("pogo_single"), env=EnvConfig(num_envs=3))


def test_run_writes_recording_checkpoint_and_metrics(short_run):
    run_dir, summary = short_run
    rec = read_recording(run_dir / "pogo_single.rrd", entity="eval/signals/height")
    assert rec["has_footer"]
    for path in ("eval/world/pogo/rod", "eval/world/pogo/actuator", "eval/world/pogo/spring",
                 "eval/signals/height", "eval/signals/power", "eval/signals/energy"):
        assert path in rec["entity_paths"], path
    assert "sim_time" in rec["timelines"] and "step" not in rec["timelines"]
    (episode_layout,) = rec["blueprints"]
    # the training scalars: a recording of their own, on their own timeline and layout
    training = read_recording(run_dir / "training.rrd",
                              entity=["train/eval_return", "train/result"])
    assert training["has_footer"] and summary["training_recording"] == str(
        run_dir / "training.rrd")
    for path in ("train/eval_return", "train/loss_critic", "train/eval_energy_j",
                 "train/result"):
        assert path in training["entity_paths"], path
    assert "train/eval_hydraulic_energy_j" not in training["entity_paths"]  # the leg's
    assert "frames" in training["timelines"] and "sim_time" not in training["timelines"]
    steps, returns = training["series"]["train/eval_return"]
    assert len(returns) == 4 and steps[-1] == 3000  # evaluations at 0, 1000, 2000, 3000 frames
    assert returns[-1] == pytest.approx(summary["last_eval_return"])
    # the result's evaluation, marked at its frame on the return view
    (at,), (value,) = training["series"]["train/result"]
    assert value == pytest.approx(summary["result_eval_return"])
    assert returns[list(steps).index(at)] == value
    (layout,) = training["blueprints"]
    assert layout["application_id"] == "hydraulic_hop_training" != episode_layout[
        "application_id"]
    assert layout["timeline"] == "frames" and episode_layout["timeline"] == "sim_time"
    assert {v["name"] for v in layout["views"]} == {
        name for row in TRAINING_VIEWS["pogo"] for name, _ in row}

    rows = (run_dir / "metrics.csv").read_text().strip().splitlines()
    assert rows[0].startswith("frames,") and len(rows) == 5
    saved = json.loads((run_dir / "metrics.json").read_text())
    assert saved["last_eval_return"] == pytest.approx(summary["last_eval_return"])
    assert summary["result_eval_return"] == summary["last_eval_return"]  # algo.eval.result=last

    ckpt = load_checkpoint(run_dir)
    assert ckpt["task"]["name"] == "pogo_single" and ckpt["frames"] == 3000


@pytest.mark.parametrize("name,which", [("checkpoint.pt", "last"), ("best_checkpoint.pt", "best")])
def test_checkpoint_policy_reproduces_evaluation(short_run, name, which):
    run_dir, summary = short_run
    from hydraulic_hop.config import to_task_config

    ckpt = load_checkpoint(run_dir / name)
    env = make_env("pogo_single", seed=0)
    agent = TD3Agent(env.action_spec, ckpt["observation_dim"], to_algo_config(ckpt["algo"]))
    agent.load_state_dict(ckpt["agent"])
    metrics = pogo_episode_metrics(run_episode(env, agent.actor))
    # Start state is deterministic, so the saved policy repeats its evaluation exactly.
    assert metrics["return"] == pytest.approx(summary[f"{which}_eval_return"], rel=1e-5)
    assert to_task_config(ckpt["task"]).name == "pogo_single"
    if which == "best":
        assert ckpt["frames"] == summary["best_eval_frames"]


def test_corrupt_or_missing_checkpoint_is_a_clear_error(tmp_path):
    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"definitely not a checkpoint")
    with pytest.raises(CheckpointError, match="checkpoint.pt"):
        load_checkpoint(bad)
    with pytest.raises(CheckpointError, match="nowhere"):
        load_checkpoint(tmp_path / "nowhere.pt")
    torch.save({"weights": torch.zeros(1)}, bad)
    with pytest.raises(CheckpointError, match="not a hydraulic_hop/td3 checkpoint"):
        load_checkpoint(bad)
    Checkpoint(format="archive", weights={"w": 1}).save(bad)  # TorchRL's, but not ours
    with pytest.raises(CheckpointError, match="TorchRL checkpoint, but not a hydraulic_hop one"):
        load_checkpoint(bad)


def test_checkpoint_roundtrip_and_torch_save_checkpoints_still_load(tmp_path):
    agent = TD3Agent(make_env("pogo_single", seed=0).action_spec, 4,
                     AlgoConfig(network=NetworkConfig([8])))
    payload = {"task": {"name": "pogo_single"}, "frames": 7, "agent": agent.state_dict()}
    back = load_checkpoint(save_checkpoint(tmp_path / "checkpoint.pt", payload))
    assert back["task"] == payload["task"] and back["frames"] == 7
    torch.testing.assert_close(back["agent"]["loss"], payload["agent"]["loss"])
    # What runs wrote before TorchRL's format, with the algo.update key it had then.
    old = tmp_path / "old.pt"
    torch.save({"format": "hydraulic_hop/td3/1", "algo": {"update": "fused", "tau": 0.01},
                "frames": 3}, old)
    assert load_checkpoint(old) == {"format": "hydraulic_hop/td3/1", "algo": {"tau": 0.01},
                                    "frames": 3}


def _cli(*overrides: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    return subprocess.run([sys.executable, "-m", "hydraulic_hop.train", *overrides],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_cli_names_an_unknown_task_in_one_line(tmp_path):
    """Hydra's own message for `task=pogo_triple` was a dozen lines with its search path; a
    sweep's comma list is checked option by option."""
    out = _cli("-m", "task=pogo_single,pogo_stuter", cwd=tmp_path)
    assert out.returncode == 2 and not (tmp_path / "outputs").exists()
    assert out.stderr.strip() == (
        "error: unknown task 'pogo_stuter' (did you mean pogo_stutter?); known: leg_distance, "
        "leg_goal, leg_jump, leg_obstacles, pogo_single, pogo_stutter")


def test_cli_rejects_out_of_range_value_in_one_line_and_leaves_no_directory(tmp_path):
    run_dir = tmp_path / "run"
    out = _cli("algo.loss.gamma=1.5", f"hydra.run.dir={run_dir}", cwd=REPO)
    assert out.returncode == 2
    assert out.stderr.strip() == "error: algo.loss.gamma=1.5 is out of range [0.0, 1.0)"
    assert "Traceback" not in out.stdout + out.stderr
    assert not run_dir.exists()
    # debug=true (or HYDRA_FULL_ERROR=1) shows where it came from
    out = _cli("algo.loss.gamma=1.5", "debug=true", f"hydra.run.dir={run_dir}", cwd=REPO)
    assert out.returncode != 0 and "Traceback" in out.stderr


def test_cli_short_run(tmp_path):
    out = _cli("algo.collector.total_frames=300", "algo.collector.init_random_frames=200",
               "algo.eval.every_frames=100", "algo.network.hidden_sizes=[32,32]", "progress=false",
               f"hydra.run.dir={tmp_path}", cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "pogo_single.rrd").stat().st_size > 0
    assert (tmp_path / "checkpoint.pt").is_file() and (tmp_path / "metrics.json").is_file()
    resolved = OmegaConf.load(tmp_path / ".hydra" / "config.yaml")
    assert resolved.task.name == "pogo_single" and resolved.algo.collector.total_frames == 300
    # the last lines: task, the result and which evaluation it is, apex, wall time, run dir
    summary = json.loads((tmp_path / "metrics.json").read_text())
    last = out.stdout.strip().splitlines()[-5:]
    assert last[0] == "task       pogo_single"
    assert last[1] == (f"result     return {summary['result_eval_return']:.4g} (best evaluation, "
                       f"at {summary['result_eval_frames']} of 300 frames)")
    assert last[2].startswith("apex       ") and last[3].startswith("wall time  ")
    assert last[4] == f"run dir    {tmp_path.resolve()}"


def test_interrupted_run_keeps_what_it_wrote(tmp_path):
    """Ctrl-C (SIGINT) in the middle of training: metrics, checkpoint and recording survive."""
    import signal
    import time

    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "hydraulic_hop.train", "algo.collector.total_frames=200000",
         "algo.replay_buffer.size=5000",  # each evaluation's resume point dumps the whole buffer
         "algo.collector.init_random_frames=100", "algo.eval.every_frames=100",
         "algo.network.hidden_sizes=[16]", "progress=false", f"hydra.run.dir={tmp_path}"],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        # a shell's background job inherits SIGINT ignored, and Python then keeps it ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    metrics = tmp_path / "metrics.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if metrics.exists() and len(metrics.read_text().splitlines()) >= 4:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    rows = metrics.read_text().strip().splitlines()
    assert len(rows) >= 4  # header + at least three evaluations, none lost
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert len(saved["evaluations"]) >= 3
    # the latest checkpoint (a run dir's load_checkpoint is its result's: with the pogo's
    # algo.eval.result=best maybe the untrained policy's, if nothing beat it yet)
    assert load_checkpoint(tmp_path / "checkpoint.pt")["frames"] >= 200
    rec = read_recording(tmp_path / "training.rrd", entity="train/eval_return")
    assert rec["has_footer"]  # closed properly on the way out
    assert len(rec["series"]["train/eval_return"][1]) >= 3
    assert read_recording(tmp_path / "pogo_single.rrd")["has_footer"]


def test_csv_logger_writes_torchrl_scalars(tmp_path, train_pogo):
    summary = train_pogo(tmp_path, {"collector.total_frames": 200,
                                    "collector.init_random_frames": 100,
                                    "eval.every_frames": 100, "network.hidden_sizes": [16]},
                         logger="csv")
    rows = (tmp_path / "pogo_single" / "scalars" / "eval_return.csv").read_text().splitlines()
    assert len(rows) == 3  # evaluations at 0, 100 and 200 frames
    assert float(rows[-1].split(",")[-1]) == pytest.approx(summary["last_eval_return"])
    assert (tmp_path / "pogo_single.rrd").is_file()  # the episode still goes to the recording
    assert not (tmp_path / "training.rrd").exists()  # the scalars went to TorchRL's logger


def test_runs_started_together_never_share_a_directory(tmp_path):
    """Two runs launched in the same second (the usual way to start seeds by hand): each gets
    its own directory (conf/config.yaml's ${run_id:}) with its own metrics and checkpoint."""
    env = {k: v for k, v in os.environ.items() if k != "HYDRAULIC_HOP_RUN_ID"}
    env["HYDRA_FULL_ERROR"] = "0"
    procs = [subprocess.Popen([sys.executable, "-m", "hydraulic_hop.train", "task=leg_jump",
                               "algo=scripted", "progress=false", f"seed={seed}"],
                              cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for seed in (1, 2)]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    runs = sorted(p.parent for p in tmp_path.glob("outputs/*/*/metrics.json"))
    assert len(runs) == 2, runs
    seeds = {next(line for line in (run / ".hydra" / "overrides.yaml").read_text().splitlines()
                  if "seed=" in line).split("=")[1] for run in runs}
    assert seeds == {"1", "2"}
    assert all((run / "leg_jump.rrd").exists() for run in runs)


def test_cli_rejects_a_misspelled_key_with_the_closest_names(tmp_path):
    """`+algo.loss.gama=0.9` used to run with gamma unchanged and the typo saved beside it."""
    out = _cli("+algo.loss.gama=0.9", f"hydra.run.dir={tmp_path}", cwd=REPO)
    assert out.returncode != 0
    assert out.stderr.strip() == ("error: unknown config key 'algo.loss.gama' (did you mean "
                                  "algo.loss.gamma?)")
    assert not tmp_path.exists()
    # a key from before the algo groups: its grouped name, before Hydra composes
    out = _cli("algo.total_frames=300", f"hydra.run.dir={tmp_path}", cwd=REPO)
    assert out.returncode == 2 and not tmp_path.exists()
    assert out.stderr.strip().startswith("error: algo.total_frames is algo.collector.total_frames")


def test_group_choice_check_leaves_hydra_groups_and_sweep_functions_to_hydra():
    from hydraulic_hop.config import CONF_DIR
    from hydraulic_hop.validation import check_group_choices

    check_group_choices(["task=pogo_single,pogo_stutter", "hydra/launcher=joblib",
                         "paper_a_task=glob(*)", "experiment=null", "seed=1",
                         "algo.loss.gamma=0.9",
                         "+experiment=paper_a"], CONF_DIR)
    with pytest.raises(ConfigError, match="unknown paper_a_task 'jump_h0.8'"):
        check_group_choices(["paper_a_task=jump_h0.8"], CONF_DIR)
    with pytest.raises(ConfigError, match="unknown experiment 'paper_c'"):
        check_group_choices(["+experiment=paper_c"], CONF_DIR)


def test_known_keys_check_walks_nested_schemas():
    from omegaconf import OmegaConf

    from hydraulic_hop.config import TrainConfig
    from hydraulic_hop.validation import check_known_keys

    check_known_keys(OmegaConf.structured(TrainConfig), TrainConfig)  # the schema itself passes
    bad = OmegaConf.create({"task": {"pogo": {"stifness": 1.0}}})
    with pytest.raises(ConfigError, match=r"task\.pogo\.stifness"):
        check_known_keys(bad, TrainConfig)


def test_result_best_is_the_runs_recording_report_row_and_evaluated_policy(tmp_path, train_pogo):
    from hydraulic_hop.analysis.runs import Run
    from hydraulic_hop.learn.evaluate import evaluate
    from hydraulic_hop.recording.plots import load_metrics

    summary = train_pogo(tmp_path, {**SHORT_RUN, "eval.result": "best", "eval.every_frames": 500},
                         seed=0)
    # measured: this seed's best of 7 evaluations is at 2500 frames, return 3.477 against the
    # last's 3.448 (the test needs a best that is not the last)
    assert summary["best_eval_frames"] < summary["frames"] == 3000
    assert summary["best_eval_return"] > summary["last_eval_return"]
    assert summary["result"] == "best"
    # the value `python -m hydraulic_hop.train` returns to a sweeper (tune_pogo) is the result's
    assert summary["result_eval_return"] == summary["best_eval_return"]
    # evaluate on the run dir loads best_checkpoint.pt, and its policy repeats that evaluation
    evaluated = evaluate(tmp_path, out=tmp_path / "eval", progress=False)
    assert Path(evaluated["checkpoint"]).name == "best_checkpoint.pt"
    assert evaluated["trained_frames"] == summary["best_eval_frames"]
    assert evaluated["mean"]["return"] == pytest.approx(summary["best_eval_return"], rel=1e-5)
    # the run's recording holds that episode, not the last evaluation's
    height = "eval/signals/height"
    recorded = read_recording(tmp_path / "pogo_single.rrd", entity=height)["series"][height][1]
    replayed = read_recording(tmp_path / "eval" / "evaluation.rrd",
                              entity=height)["series"][height][1]
    np.testing.assert_allclose(recorded, replayed, atol=1e-7)
    # the report's row is the best evaluation's
    run = Run(path=tmp_path, config={"algo": {"eval": {"result": "best"}}},
              metrics=load_metrics(tmp_path / "metrics.csv"))
    assert run.final("eval_return") == pytest.approx(summary["best_eval_return"])
    assert run.final("frames") == summary["best_eval_frames"]
    assert Run(path=tmp_path, metrics=run.metrics).final("frames") == 3000  # result=last
    with pytest.raises(ConfigError, match="algo.eval.result"):
        to_algo_config(overrides={"eval.result": "first"})
