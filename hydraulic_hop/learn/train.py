"""Train TD3 on a task: ``python -m hydraulic_hop.train [task=...] [algo.total_frames=...]``.

Every run writes into its Hydra output directory (outputs/<date>/<time>/ by default):
  <task>.rrd          Rerun recording of the result's deterministic evaluation episode (timeline
                      "sim_time"): the last evaluation's, or with algo.result=best the best's
  training.rrd        Rerun recording of the training scalars (timeline "frames"), a recording
                      of its own so that it opens on its own timeline (recording/blueprint.py)
  checkpoint.pt       actor, critics, target networks and optimizers, task and algo config: a
                      TorchRL Checkpoint archive (checkpoint.py), rewritten at every eval
  best_checkpoint.pt  the same, from the evaluation with the highest return so far (leg_goal
                      with task.validation_grid: the highest validation return)
  metrics.csv         one row per evaluation, appended and flushed as training goes
  metrics.json        summary (first/last/best evaluation, wall time), rewritten at every eval
  learning_curve.png  return, apex/power and losses against frames (plots.py), at the end
  goal_grid.json      leg_goal: the result evaluation's episode at each target of its grid (the
                      latest, or with algo.result=best the best so far)
Interrupting a run (Ctrl-C) keeps everything written so far and still closes the recording.
"""

from __future__ import annotations

import itertools
import json
import logging
import shutil
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.postprocs import MultiStep

from hydraulic_hop.config import CONF_DIR, AlgoConfig, ConfigError, TrainConfig, register_configs
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.files import GOAL_GRID_FILE, atomic_write_text
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.learn.checkpoint import save_checkpoint
from hydraulic_hop.learn.metrics import MetricsWriter, TrainingMeans, run_summary
from hydraulic_hop.learn.progress import ProgressBar
from hydraulic_hop.learn.recordings import (
    TRAINING_RECORDING,
    TrainingRecordings,
    record_episode,
    training_recording,
)
from hydraulic_hop.learn.resume import ResumePoint, RunState, latest
from hydraulic_hop.learn.rollouts import (
    episode_metrics,
    evaluation_episodes,
    mean_metrics,
    target_episodes,
)
from hydraulic_hop.recording import RerunLogger
from hydraulic_hop.validation import check_known_keys, exit_on_unknown_choice, exit_on_user_error

EVAL_SEED_OFFSET = 10_000  # evaluation envs get their own seed stream
VALIDATION_COLUMNS = ("return", "success")  # what metrics.csv keeps of a validation (val_*)
# What TD3Loss reads from a transition; the buffer stores only these (the env's ~30 physical
# signals stay in the collected batch for logging), which makes sampling about 3x cheaper.
REPLAY_KEYS = ("observation", "action", ("next", "observation"), ("next", "reward"),
               ("next", "done"), ("next", "terminated"))


def _seed(cfg: TrainConfig) -> None:
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)


def make_envs(cfg: TrainConfig) -> tuple:
    """The env that collects training data (``env.num_envs`` simulations) and the evaluation
    env, on a seed stream of its own."""
    env = make_env_from_config(cfg.task, seed=cfg.seed, num_envs=cfg.env.num_envs,
                               engine=cfg.env.engine, training=True)
    return env, make_env_from_config(cfg.task, seed=cfg.seed + EVAL_SEED_OFFSET)


def make_collector(env, policy, algo: AlgoConfig) -> Collector:
    """Batches of ``frames_per_batch`` steps, uniform random actions for the first
    ``init_random_frames`` (drawn by the exploration module itself with ``exploration=ez_greedy``).
    n-step targets (``algo.n_steps > 1``): each batch goes through TorchRL's MultiStep, which sums
    its rewards over up to n steps and stores gamma^k ("gamma") for the bootstrap; a trajectory
    cut by the end of a batch gets fewer steps there."""
    random_frames = 0 if algo.exploration == "ez_greedy" else algo.init_random_frames
    multi_step = MultiStep(algo.gamma, algo.n_steps) if algo.n_steps > 1 else None
    return Collector(env, policy, frames_per_batch=algo.frames_per_batch,
                     total_frames=algo.total_frames, init_random_frames=random_frames,
                     postproc=multi_step, auto_register_policy_transforms=False)


def make_replay_buffer(algo: AlgoConfig, device: str) -> TensorDictReplayBuffer:
    """Uniform replay held on ``device``, so sampled batches are already where the updates run;
    never larger than the run."""
    storage = LazyTensorStorage(min(algo.buffer_size, algo.total_frames), device=device)
    return TensorDictReplayBuffer(storage=storage, batch_size=algo.batch_size)


def replay_keys(algo: AlgoConfig) -> tuple:
    """What the buffer stores of each transition: n-step targets add MultiStep's discount."""
    return REPLAY_KEYS + (("gamma",) if algo.n_steps > 1 else ())


def _evaluate(env, policy, episodes: int) -> tuple[dict[str, float], list[dict], Any]:
    """The evaluation's mean metrics, each episode's, and the episode to record (leg_goal's
    grid: its middle point, the last episode otherwise). tools/bench_training times a run's
    evaluations by wrapping this function in this module."""
    rollouts = evaluation_episodes(env, policy, episodes)
    metrics = [episode_metrics(ep, env.task_config) for ep in rollouts]
    shown = len(rollouts) // 2 if env.task_config.samples_targets else -1
    return mean_metrics(metrics), metrics, rollouts[shown]


def _validate(env, policy) -> dict[str, float]:
    """leg_goal's validation evaluation (task.validation_grid): val_return and val_success,
    the means over one episode at each validation target."""
    task_cfg = env.task_config
    metrics = [episode_metrics(ep, task_cfg)
               for ep in target_episodes(env, policy, task_cfg.validation_points())]
    means = mean_metrics(metrics)
    return {f"val_{key}": means[key] for key in VALIDATION_COLUMNS}


def _validates(task_cfg) -> bool:
    """leg_goal with task.validation_grid: the best evaluation is the best on its targets."""
    return bool(task_cfg.validation_grid and task_cfg.samples_targets)


def _scores(env, policy, cfg: TrainConfig) -> tuple[dict[str, float], list[dict], Any]:
    """An evaluation's row entries (eval_*, and val_* where it validates), each episode's
    metrics, and the episode to record."""
    result, per_episode, episode = _evaluate(env, policy, cfg.algo.eval_episodes)
    scores = {f"eval_{k}": float(v) for k, v in result.items()}
    if _validates(cfg.task):
        scores.update(_validate(env, policy))
    return scores, per_episode, episode


def _write_goal_grid(run_dir: Path, task_cfg, episodes: list[dict], frames: int) -> None:
    """goal_grid.json: the latest evaluation's episode at every grid target (leg_goal)."""
    rows = [{"target": target, **{k: float(v) for k, v in ep.items()}}
            for target, ep in zip(task_cfg.target_grid_points(), episodes, strict=True)]
    atomic_write_text(run_dir / GOAL_GRID_FILE, json.dumps(
        {"frames": frames, "target_range": task_cfg.target_range,
         "success_tolerance": task_cfg.leg.success_tolerance, "episodes": rows}, indent=1))


def _save_checkpoints(run_dir: Path, cfg: TrainConfig, agent: TD3Agent, observation_dim: int,
                      frames: int, best: bool) -> None:
    """checkpoint.pt, and best_checkpoint.pt when this evaluation is the best so far (TD3's
    evaluations swing, the leg's especially: the best policy is kept too)."""
    state = {"task": asdict(cfg.task), "algo": asdict(cfg.algo), "frames": frames,
             "observation_dim": observation_dim, "agent": agent.state_dict()}
    save_checkpoint(run_dir / "checkpoint.pt", state)
    if best:
        save_checkpoint(run_dir / "best_checkpoint.pt", state)


def _summary_header(cfg: TrainConfig) -> dict[str, Any]:
    header = {"task": cfg.task.name, "seed": cfg.seed, "total_frames": cfg.algo.total_frames,
              "result": cfg.algo.result}
    if cfg.task.system == "pogo":  # the leg's reward terms are fixed by task.leg
        header["reward"] = cfg.task.reward.kind
    return header


def run_scripted(cfg: TrainConfig, run_dir: str | Path) -> dict[str, Any]:
    """``algo=scripted``: evaluate paper A's scripted jump on a leg task, no learning."""
    from hydraulic_hop.learn.scripted import scripted_policy_for, scripted_task_config

    if cfg.task.system != "leg":
        raise ConfigError(f"algo=scripted needs a leg task, not task={cfg.task.name!r}")
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    task = scripted_task_config(cfg.task, cfg.algo.scripted)
    env = make_env_from_config(task, seed=cfg.seed)
    policy = scripted_policy_for(env, cfg.algo.scripted)
    start = time.perf_counter()
    result, _, episode = _evaluate(env, policy, cfg.algo.eval_episodes)
    summary = {"task": cfg.task.name, "algo": "scripted", "target": list(cfg.task.target),
               "decision_period": task.leg.decision_period,  # the jump's, not the task's
               **{f"eval_{k}": v for k, v in result.items()},
               "last_eval_return": result["return"], "first_eval_return": result["return"],
               "result_eval_return": result["return"], "last_eval_apex": result["apex"],
               "wall_time_s": time.perf_counter() - start}
    with RerunLogger(cfg.task.name, str(run_dir), flush_every=cfg.logger.flush_every) as logger, \
            training_recording(cfg, run_dir, TRAINING_RECORDING) as training:
        logger.log_hparams(asdict(cfg))
        training.log_hparams(asdict(cfg))
        for key, value in result.items():
            training.log_scalar(f"eval_{key}", value, step=0)
        record_episode(logger, episode, task)
        metrics = MetricsWriter(run_dir)
        row = {"frames": 0, **summary}
        metrics.add(row)
        metrics.write_summary(summary, [row])
        metrics.close()
    summary["recording"] = str(logger.path)
    summary["training_recording"] = str(training.path)
    return summary


def run_training(cfg: TrainConfig, run_dir: str | Path, *,
                 should_stop: Callable[[dict[str, float]], bool] | None = None,
                 resume: bool = False) -> dict[str, Any]:
    """Train TD3 as configured; returns the summary that is also written to metrics.json.

    The untrained policy is evaluated first, then every ``eval_every_frames`` and at the end.
    ``should_stop(row)``, if given, is called with each evaluation's metrics row (frames,
    wall_time_s, eval_return, ...; the one metrics.csv gets) right after it is written; True
    ends training there (``summary["stopped_early"]``), e.g. at a target return
    (hydraulic_hop.tools.bench_training). ``resume``: continue the run in ``run_dir`` from its
    last resume point (learn/resume.py), exactly where it was saved."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    algo = cfg.algo
    _seed(cfg)

    env, eval_env = make_envs(cfg)
    observation_dim = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(env.action_spec_unbatched, observation_dim, algo,  # per-env spec
                     device=cfg.device, seed=cfg.seed)
    collector = make_collector(env, agent.exploration_policy, algo)
    buffer = make_replay_buffer(algo, cfg.device)
    resume_point = ResumePoint(run_dir, agent=agent, env=env, eval_env=eval_env,
                               collector=collector, buffer=buffer, every=algo.resume_every_evals)
    state = resume_point.restore() if resume else RunState()  # nothing below draws numbers
    recordings = TrainingRecordings(cfg, run_dir, state, resumed=resume)
    metrics = MetricsWriter(run_dir, state.rows)
    bar = ProgressBar(cfg, state.frames, state.rows[-1] if resume else None)
    means = TrainingMeans()
    header, keys = _summary_header(cfg), replay_keys(algo)
    selected_by = "val_return" if _validates(cfg.task) else "eval_return"
    start = time.perf_counter() - state.wall_time_s  # a resumed run's goes on from its last
    stopped = False
    # None: the untrained policy's evaluation; a resumed run goes on with its next batch
    batches = collector if resume else itertools.chain([None], collector)
    try:
        for data in batches:
            if data is not None:
                done = data["next", "done"].squeeze(-1)
                state.episodes += int(done.sum())
                means.add_returns(data["next", "episode_reward"][done])
                data = data.reshape(-1)
                buffer.extend(data.select(*keys).to(agent.device))
                state.frames += data.numel()
                if state.frames >= algo.init_random_frames:
                    for _ in range(algo.updates_per_batch):
                        means.add_losses(agent.update(buffer.sample()))
                bar.update(state.frames)
            if state.frames < state.next_eval and state.frames < algo.total_frames:
                continue  # evaluate on schedule, and last
            state.next_eval += algo.eval_every_frames

            scores, per_episode, episode = _scores(eval_env, agent.deployed, cfg)
            # the best so far (the first of equals): by the validation targets' return if any
            best = all(scores[selected_by] > row[selected_by] for row in state.rows)
            if algo.result == "last" or best:
                state.result_episode = episode
                if cfg.task.samples_targets:
                    _write_goal_grid(run_dir, cfg.task, per_episode, state.frames)
            row = {"frames": state.frames, "episodes": state.episodes, "updates": agent.updates,
                   "wall_time_s": time.perf_counter() - start, **scores, **means.pop()}
            recordings.log_scalars(row, result=algo.result == "last" or best)
            # the checkpoint first: a metrics row on disk always has its policy saved
            _save_checkpoints(run_dir, cfg, agent, observation_dim, state.frames, best)
            state.rows.append(row)
            metrics.add(row)
            metrics.write_summary(run_summary(header, state.rows, selected_by), state.rows)
            resume_point.evaluated(state)
            bar.evaluated(row)
            if should_stop is not None and should_stop(row):
                stopped = True
                break
        summary = {**run_summary(header, state.rows, selected_by), "stopped_early": stopped}
        metrics.write_summary(summary, state.rows)
    finally:
        bar.close()
        collector.shutdown()
        metrics.close()
        recordings.close(state.result_episode)
    from hydraulic_hop.recording.plots import write_learning_curve
    return {**summary, **recordings.paths(),
            "learning_curve": str(write_learning_curve(run_dir / "metrics.csv"))}


# What may be given beside resume=: everything else comes from the run being resumed.
_RESUME_OVERRIDES = ("resume", "progress", "debug")


def _resume(cfg: DictConfig) -> dict[str, Any]:
    """``resume=RUN_DIR``: RUN_DIR's own config, continued in RUN_DIR; the directory Hydra made
    for this invocation is removed."""
    run_dir = Path(cfg.resume)
    given = [o.split("=")[0].lstrip("+~") for o in HydraConfig.get().overrides.task]
    extra = [o for o in given if o not in _RESUME_OVERRIDES]
    if extra:
        raise ConfigError(f"resume={str(run_dir)!r} continues that run with its own config; "
                          f"drop {extra} (only {list(_RESUME_OVERRIDES[1:])} may change)")
    latest(run_dir)  # ResumeError, naming what is missing
    saved = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
    saved.resume, saved.progress, saved.debug = None, cfg.progress, cfg.debug
    check_known_keys(saved, TrainConfig)
    train_cfg: TrainConfig = OmegaConf.to_object(
        OmegaConf.merge(OmegaConf.structured(TrainConfig), saved))
    summary = run_training(train_cfg, run_dir, resume=True)
    own = Path(HydraConfig.get().runtime.output_dir)
    if own.resolve() != run_dir.resolve() and {p.name for p in own.iterdir()} <= {".hydra"}:
        shutil.rmtree(own)
    return summary


register_configs()
# torchrl announces its buffers at INFO level, with raw colour codes, on stdout
logging.getLogger("torchrl").setLevel(logging.WARNING)


# An absolute path: relative ones resolve against the calling module, which differs
# between ``python -m hydraulic_hop.train`` and ``python -m hydraulic_hop.learn.train``.
@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
@exit_on_user_error  # one line, exit status 2, no run directory left behind
def _main(cfg: DictConfig) -> float:
    check_known_keys(cfg, TrainConfig)
    if cfg.resume is not None:
        summary = _resume(cfg)
    else:
        train_cfg: TrainConfig = OmegaConf.to_object(cfg)
        run = run_scripted if train_cfg.algo.name == "scripted" else run_training
        summary = run(train_cfg, HydraConfig.get().runtime.output_dir)
    print(json.dumps({k: summary[k] for k in ("task", "first_eval_return", "last_eval_return",
                                              "last_eval_apex", "wall_time_s", "recording")},
                     indent=2))
    # the delivered policy's return (algo.result): what Hydra sweepers (tune_pogo) optimise
    return summary["result_eval_return"]


def main() -> None:
    """``python -m hydraulic_hop.train``: an unknown group choice (``task=pogo_jump``) stops in
    one line before Hydra composes; then Hydra runs ``_main``."""
    exit_on_unknown_choice(CONF_DIR)
    _main()


if __name__ == "__main__":
    main()
