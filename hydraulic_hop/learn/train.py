"""Train TD3 on a task: ``python -m hydraulic_hop.train [task=...] [algo.total_frames=...]``.

Every run writes into its Hydra output directory (outputs/<date>/<time>/ by default):
  <task>.rrd          Rerun recording of the result's deterministic evaluation episode (timeline
                      "sim_time"): the last evaluation's, or with algo.result=best the best's
  training.rrd        Rerun recording of the training scalars (timeline "step"), a recording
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

import csv
import itertools
import json
import logging
import os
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
from tqdm.auto import tqdm

from hydraulic_hop.envs.batched import BatchedEnv
from hydraulic_hop.files import GOAL_GRID_FILE, atomic_write_text
from hydraulic_hop.learn import resume as resume_points
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.learn.checkpoint import save_checkpoint
from hydraulic_hop.validation import (check_known_keys, exit_on_unknown_choice,
                                     exit_on_user_error)
from hydraulic_hop.config import (CONF_DIR, AlgoConfig, ConfigError, TrainConfig,
                                  register_configs)
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.recording import (TRAINING_APPLICATION_ID, PogoGeometry, RerunLogger,
                                     log_pogo_episode, training_blueprint)
from hydraulic_hop.learn.rollouts import (episode_metrics, episode_target, evaluation_episodes,
                                          mean_metrics, pogo_episode_arrays, target_episodes)

EVAL_SEED_OFFSET = 10_000  # evaluation envs get their own seed stream
VALIDATION_COLUMNS = ("return", "success")  # what metrics.csv keeps of a validation (val_*)
TRAINING_RECORDING = "training"  # training.rrd: the scalars, on their own timeline
# Training scalars logged at each evaluation (the recording's training tab, blueprint.py);
# power for the pogo, energy for the leg
LOGGED_SCALARS = ("eval_return", "eval_apex", "eval_cumulative_power", "eval_hydraulic_energy_j",
                  "train_return", "loss_critic", "loss_actor")
# What TD3Loss reads from a transition; the buffer stores only these (the env's ~30 physical
# signals stay in the collected batch for logging), which makes sampling about 3x cheaper.
REPLAY_KEYS = ("observation", "action", ("next", "observation"), ("next", "reward"),
               ("next", "done"), ("next", "terminated"))


class MetricsWriter:
    """metrics.csv grows one flushed row per evaluation (columns from the first row);
    metrics.json (a summary and every row) is replaced atomically."""

    def __init__(self, run_dir: Path, rows: list[dict[str, float]] | None = None):
        """``rows``: a resumed run's rows so far; metrics.csv is rewritten with exactly them
        (a row the killed run wrote after its last resume point is dropped: it comes again)."""
        self.csv_path = run_dir / "metrics.csv"
        self.json_path = run_dir / "metrics.json"
        self.rows: list[dict[str, float]] = []
        tmp = self.csv_path.with_name(".metrics.csv.tmp")
        self._file = open(tmp, "w", newline="")
        self._writer: csv.DictWriter | None = None
        for row in rows or []:
            self._write_row(row)
        os.replace(tmp, self.csv_path)  # the file stays open: appends go on in metrics.csv

    def _write_row(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        if self._writer is None:
            self._writer = csv.DictWriter(self._file, fieldnames=list(row))
            self._writer.writeheader()
        self._writer.writerow({k: row.get(k, "") for k in self._writer.fieldnames})
        self._file.flush()

    def add(self, row: dict[str, float], summary: dict[str, Any]) -> None:
        self._write_row(row)
        self.write_summary(summary)

    def write_summary(self, summary: dict[str, Any]) -> None:
        atomic_write_text(self.json_path, json.dumps({**summary, "evaluations": self.rows},
                                                     indent=2))

    def close(self) -> None:
        self._file.close()


def _evaluate(env, policy, episodes: int) -> tuple[dict[str, float], list[dict], Any]:
    """The evaluation's mean metrics, each episode's, and the episode to record (leg_goal's
    grid: its middle point, the last episode otherwise)."""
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


def _write_goal_grid(run_dir: Path, task_cfg, episodes: list[dict], frames: int) -> None:
    """goal_grid.json: the latest evaluation's episode at every grid target (leg_goal)."""
    rows = [{"target": target, **{k: float(v) for k, v in ep.items()}}
            for target, ep in zip(task_cfg.target_grid_points(), episodes, strict=True)]
    atomic_write_text(run_dir / GOAL_GRID_FILE, json.dumps(
        {"frames": frames, "target_range": task_cfg.target_range,
         "success_tolerance": task_cfg.leg.success_tolerance, "episodes": rows}, indent=1))


def _record_episode(logger: RerunLogger, episode, task_cfg) -> None:
    """The final evaluation episode into the recording: the pogo or the leg in 3D, its signals.

    The leg episode is replayed from its actions to record it every 1 ms (its env reports only
    every decision); the leg's blueprint (a side view framing the episode) is sent as well and
    made active: the logger started with the pogo's default."""
    if task_cfg.system == "pogo":
        log_pogo_episode(logger.experiment, pogo_episode_arrays(
            episode, task_cfg.pogo.control_timestep), prefix="eval",
            geometry=PogoGeometry.from_config(task_cfg.pogo))
    else:
        from hydraulic_hop.recording import (LegGeometry, default_blueprint, leg_episode_arrays,
                                             leg_view_eye, log_leg_episode, replay_leg_substeps)

        geometry = LegGeometry.from_config(task_cfg.leg)
        # Replayed with a substep recorder: states every 1 ms, not only every decision.
        arrays = leg_episode_arrays(episode, task_cfg.leg.decision_period,
                                    substeps=replay_leg_substeps(task_cfg, episode, every=2))
        log_leg_episode(logger.experiment, arrays, prefix="eval", geometry=geometry,
                        target=episode_target(episode, task_cfg))
        logger.experiment.send_blueprint(default_blueprint(
            "eval", system="leg", eye=leg_view_eye(arrays, geometry)))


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
            _training_recording(cfg, run_dir, TRAINING_RECORDING) as training:
        logger.log_hparams(asdict(cfg))
        training.log_hparams(asdict(cfg))
        for key, value in result.items():
            training.log_scalar(f"eval_{key}", value, step=0)
        _record_episode(logger, episode, task)
        metrics = MetricsWriter(run_dir)
        metrics.add({"frames": 0, **summary}, summary)
        metrics.close()
    summary["recording"] = str(logger.path)
    summary["training_recording"] = str(training.path)
    return summary


def _training_recording(cfg: TrainConfig, run_dir: Path, name: str,
                        recording_id: str | None = None) -> RerunLogger:
    """The run's training scalars: ``<run_dir>/<name>.rrd``, its own application id and layout
    (the ``step`` timeline), so the viewer opens it beside the episode on its own timeline."""
    return RerunLogger(name, str(run_dir), application_id=TRAINING_APPLICATION_ID,
                       blueprint=training_blueprint(cfg.algo.total_frames),
                       recording_id=recording_id,
                       flush_every=cfg.logger.flush_every)


def make_collector(env, policy, algo: AlgoConfig) -> Collector:
    """Batches of ``frames_per_batch`` steps, uniform random actions for the first
    ``init_random_frames`` (drawn by the exploration module itself with ``exploration=ez_greedy``)."""
    random_frames = 0 if algo.exploration == "ez_greedy" else algo.init_random_frames
    return Collector(env, policy, frames_per_batch=algo.frames_per_batch,
                     total_frames=algo.total_frames, init_random_frames=random_frames,
                     auto_register_policy_transforms=False)


def make_replay_buffer(algo: AlgoConfig, device: str) -> TensorDictReplayBuffer:
    """Uniform replay held on ``device``, so sampled batches are already where the updates run;
    never larger than the run."""
    storage = LazyTensorStorage(min(algo.buffer_size, algo.total_frames), device=device)
    return TensorDictReplayBuffer(storage=storage, batch_size=algo.batch_size)


class _ProgressBar:
    """Two phases, one bar each: the random warm-up (fast: no updates), then learning, whose ETA
    counts learning frames only (one bar over both would promise the warm-up's pace). The
    postfix is the latest evaluation's return and apex ("ground": it never left it)."""

    def __init__(self, cfg: TrainConfig):
        self.cfg, self.algo = cfg, cfg.algo
        self.warmup = self.algo.init_random_frames > 0
        self.bar = self._open(0)
        self.postfix: dict[str, str] = {}

    def _open(self, frames: int):
        algo, name = self.algo, self.cfg.task.name
        if self.warmup:
            total, desc = algo.init_random_frames, f"warm-up {name} (random actions)"
        else:
            total, desc = algo.total_frames, f"TD3 {name}"
        return tqdm(total=total, initial=min(frames, total), desc=desc, unit="frame",
                    disable=not self.cfg.progress, dynamic_ncols=True)

    def update(self, frames: int) -> None:
        if self.warmup and frames >= self.algo.init_random_frames:
            self.bar.update(self.bar.total - self.bar.n)
            self.bar.close()
            self.warmup = False
            self.bar = self._open(frames)
            self.bar.set_postfix(self.postfix)
            return
        self.bar.update(min(frames, self.bar.total) - self.bar.n)

    def evaluated(self, row: dict[str, float]) -> None:
        apex = row["eval_apex"]
        self.postfix = {"eval_return": f"{row['eval_return']:.3f}",
                        "apex_mm": f"{1e3 * apex:.1f}" if apex > 0 else "ground"}
        self.bar.set_postfix(self.postfix)

    def close(self) -> None:
        self.bar.close()


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def _summary(header: dict[str, Any], rows: list[dict[str, float]],
             selected_by: str) -> dict[str, Any]:
    """The run so far: ``header``, the first, last and best (first highest) evaluation, and the
    return of the result's (``header["result"]``; best by ``selected_by``, as
    best_checkpoint.pt)."""
    best = max(rows, key=lambda r: r["eval_return"])
    last = rows[-1]
    result = max(rows, key=lambda r: r[selected_by]) if header["result"] == "best" else last
    return {**header, "first_eval_return": rows[0]["eval_return"],
            "result_eval_return": result["eval_return"],
            "last_eval_return": last["eval_return"], "last_eval_apex": last["eval_apex"],
            "frames": last["frames"], "episodes": last["episodes"],
            "wall_time_s": last["wall_time_s"], "best_eval_return": best["eval_return"],
            "best_eval_frames": best["frames"]}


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
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)

    env = make_env_from_config(cfg.task, seed=cfg.seed, num_envs=cfg.env.num_envs,
                               engine=cfg.env.engine, training=True)
    eval_env = make_env_from_config(cfg.task, seed=cfg.seed + EVAL_SEED_OFFSET)
    observation_dim = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(env.action_spec_unbatched, observation_dim, algo,  # per-env spec
                     device=cfg.device, seed=cfg.seed)
    collector = make_collector(env, agent.exploration_policy, algo)
    # n-step targets (algo.n_steps > 1): TorchRL's MultiStep sums each batch's rewards over up
    # to n steps and stores gamma^k ("gamma") for the bootstrap; a trajectory cut by the end of
    # a batch gets fewer steps there.
    multi_step = MultiStep(algo.gamma, algo.n_steps) if algo.n_steps > 1 else None
    replay_keys = REPLAY_KEYS + (("gamma",) if multi_step is not None else ())
    buffer = make_replay_buffer(algo, cfg.device)
    saved = None
    if resume:
        saved, buffer_dir = resume_points.load(run_dir)
        buffer.loads(buffer_dir)
    saves = isinstance(env.base_env, BatchedEnv)  # dm engine: no runtime state to save
    # A resumed run records into new segments beside the first, with the same recording ids:
    # the viewer shows the files it is given of one run as one recording each.
    suffix = "" if saved is None else f".resumed_{saved['frames']}"
    recording = RerunLogger(cfg.task.name + suffix, str(run_dir),
                            flush_every=cfg.logger.flush_every,
                            recording_id=None if saved is None else saved["recording_id"])
    recording.log_hparams(asdict(cfg))
    training = None
    if cfg.logger.kind == "rerun":
        training = _training_recording(cfg, run_dir, TRAINING_RECORDING + suffix,
                                       None if saved is None else saved.get("training_recording_id"))
        training.log_hparams(asdict(cfg))
    scalar_logger = training if training is not None else _torchrl_logger(cfg, run_dir)
    metrics = MetricsWriter(run_dir, rows=None if saved is None else saved["rows"])
    bar = _ProgressBar(cfg)
    header: dict[str, Any] = {"task": cfg.task.name, "seed": cfg.seed,
                              "total_frames": algo.total_frames, "result": algo.result}
    if cfg.task.system == "pogo":  # the leg's reward terms are fixed by task.leg
        header["reward"] = cfg.task.reward.kind

    validating = cfg.task.validation_grid and cfg.task.samples_targets
    selected_by = "val_return" if validating else "eval_return"
    start = time.perf_counter()
    frames = episodes = next_eval = 0
    train_returns: list[float] = []
    losses: dict[str, list[float]] = {"loss_critic": [], "loss_actor": []}
    episode = None  # the result evaluation's episode (algo.result), recorded at the end
    stopped = False
    batches = itertools.chain([None], collector)  # None: the untrained policy's evaluation
    if saved is not None:
        frames, episodes, next_eval = saved["frames"], saved["episodes"], saved["next_eval"]
        episode = saved.get("result_episode")
        bar.update(frames)
        bar.evaluated(saved["rows"][-1])
        start -= saved["rows"][-1]["wall_time_s"]  # wall time goes on from the killed run's
        _restore(saved, agent, env, eval_env, collector)
        batches = iter(collector)
    try:
        for data in batches:
            if data is not None:
                done = data["next", "done"].squeeze(-1)
                episodes += int(done.sum())
                train_returns.extend(data["next", "episode_reward"][done].reshape(-1).tolist())
                if multi_step is not None:  # (N, T): each env's steps in order
                    data = multi_step(data)
                data = data.reshape(-1)
                buffer.extend(data.select(*replay_keys).to(agent.device))
                frames += data.numel()
                if frames >= algo.init_random_frames:
                    for _ in range(algo.updates_per_batch):
                        for key, value in agent.update(buffer.sample()).items():
                            losses[key].append(value)
                bar.update(frames)
                resume_points.fault_point("batch")
            if frames < next_eval and frames < algo.total_frames:  # evaluate on schedule, and last
                continue
            next_eval += algo.eval_every_frames

            result, per_episode, evaluated = _evaluate(eval_env, agent.deployed,
                                                       algo.eval_episodes)
            scores = {f"eval_{k}": float(v) for k, v in result.items()}
            if validating:
                scores.update(_validate(eval_env, agent.deployed))
            # the best so far: by the validation targets' return where there are some
            best = all(scores[selected_by] > r[selected_by] for r in metrics.rows)
            is_result = algo.result == "last" or best
            if is_result:
                episode = evaluated
            if cfg.task.samples_targets and is_result:
                _write_goal_grid(run_dir, cfg.task, per_episode, frames)
            row = {"frames": frames, "episodes": episodes, "updates": agent.updates,
                   "wall_time_s": time.perf_counter() - start, **scores,
                   "train_return": _mean(train_returns),
                   **{k: _mean(v) for k, v in losses.items()}}
            train_returns.clear()
            for v in losses.values():
                v.clear()
            for key in LOGGED_SCALARS:
                if key in row and np.isfinite(row[key]):
                    scalar_logger.log_scalar(key, row[key], step=frames)
            # the checkpoint first: a metrics row on disk always has its policy saved
            state = {"task": asdict(cfg.task), "algo": asdict(algo), "frames": frames,
                     "observation_dim": observation_dim, "agent": agent.state_dict()}
            save_checkpoint(run_dir / "checkpoint.pt", state)
            if best:  # TD3's evaluations swing (the leg's especially): keep the best policy too
                save_checkpoint(run_dir / "best_checkpoint.pt", state)
            metrics.add(row, _summary(header, metrics.rows + [row], selected_by))
            evaluation = len(metrics.rows) - 1  # 0: the untrained policy's, nothing to continue
            every = algo.resume_every_evals
            if saves and evaluation > 0 and every > 0 and evaluation % every == 0:
                resume_points.save(run_dir, frames, {
                    "frames": frames, "episodes": episodes, "next_eval": next_eval,
                    "rows": list(metrics.rows), "recording_id": recording.recording_id,
                    "result_episode": episode,
                    "training_recording_id": None if training is None else training.recording_id,
                    **_runtime_state(agent, env, collector)}, buffer)
            resume_points.fault_point("evaluation")
            bar.evaluated(row)
            if should_stop is not None and should_stop(row):
                stopped = True
                break
        summary = {**_summary(header, metrics.rows, selected_by), "stopped_early": stopped}
        metrics.write_summary(summary)
    finally:
        bar.close()
        collector.shutdown()
        metrics.close()
        try:
            if episode is not None:
                _record_episode(recording, episode, cfg.task)
        finally:
            recording.close()  # writes the recordings' footers, whatever happened above
            if training is not None:
                training.close()
    summary["recording"] = str(recording.path)
    if training is not None:
        summary["training_recording"] = str(training.path)
    from hydraulic_hop.recording.plots import write_learning_curve
    summary["learning_curve"] = str(write_learning_curve(run_dir / "metrics.csv"))
    return summary


def _runtime_state(agent: TD3Agent, env, collector: Collector) -> dict[str, Any]:
    """What continuing needs beyond the counters: the agent, the RNGs, the simulations, and the
    collector's carried tensordict (the current observation, step counts, episode returns)."""
    return {"agent": agent.state_dict(), "rng": resume_points.rng_states(),
            "env": env.base_env.runtime_state(),
            "exploration": getattr(agent.exploration, "noise_state", dict)(),
            "collector": {"frames": collector._frames, "iter": collector._iter,
                          "carrier": collector._carrier.clone()}}


def _restore(saved: dict[str, Any], agent: TD3Agent, env, eval_env, collector: Collector
             ) -> None:
    agent.load_state_dict(saved["agent"])
    env.base_env.set_runtime_state(saved["env"])
    if saved["exploration"]:
        agent.exploration.set_noise_state(saved["exploration"])
    state = saved["collector"]
    collector._frames, collector._iter = state["frames"], state["iter"]
    collector._carrier.update(state["carrier"])
    eval_env.reset()  # past its first episode, as in the killed run (the leg's first differs)
    resume_points.set_rng_states(saved["rng"])  # last: everything above may draw numbers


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
    resume_points.latest(run_dir)  # ResumeError, naming what is missing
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


def _torchrl_logger(cfg: TrainConfig, run_dir: Path):
    """TorchRL's own csv / tensorboard / wandb logger for the scalars (episodes stay in the .rrd);
    wandb runs offline: this project never talks to a server."""
    from torchrl.record.loggers import get_logger

    kwargs = {}
    if cfg.logger.kind == "wandb":
        kwargs["wandb_kwargs"] = {"mode": "offline", "dir": str(run_dir)}
    try:
        return get_logger(cfg.logger.kind, str(run_dir), cfg.task.name, **kwargs)
    except ImportError as err:
        raise ConfigError(f"logger.kind={cfg.logger.kind!r} needs a package that is not "
                          f"installed ({err}); pip install it or use logger=rerun") from err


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
