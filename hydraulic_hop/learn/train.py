"""Train TD3: ``python -m hydraulic_hop.train [task=...] [algo.collector.total_frames=...]``.

Every run writes into its Hydra output directory (outputs/<date>/<time>/ by default):
  <task>.rrd          Rerun recording of the result's deterministic evaluation episode (timeline
                      "sim_time"): the last evaluation's, or with algo.eval.result=best the best's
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
                      latest, or with algo.eval.result=best the best so far)
Interrupting a run (Ctrl-C, SIGTERM) stops it at the end of its batch with a resume point there
(learn/interrupt.py): it prints the command that continues it and exits with 130 / 143.
"""

from __future__ import annotations

import functools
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
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.postprocs import MultiStep

from hydraulic_hop.config import (
    CONF_DIR,
    POPULATION_LEARNERS,
    AlgoConfig,
    ConfigError,
    TrainConfig,
    check_moved_algo_keys,
    register_configs,
    regroup_flat_algo,
)
from hydraulic_hop.config.guide import GUIDES
from hydraulic_hop.config.perturb import perturbed_task
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.files import GOAL_GRID_FILE, atomic_write_text
from hydraulic_hop.learn import interrupt
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.learn.checkpoint import save_checkpoint
from hydraulic_hop.learn.demonstrations import DemonstrationMix, demonstration_episode
from hydraulic_hop.learn.design_search import DesignSearch
from hydraulic_hop.learn.jump_start import JumpStart
from hydraulic_hop.learn.metrics import MetricsWriter, result_row, run_summary
from hydraulic_hop.learn.population import PopulationCollector
from hydraulic_hop.learn.progress import ProgressBar
from hydraulic_hop.learn.recordings import (
    TRAINING_RECORDING,
    TrainingRecordings,
    record_episode,
    training_recording,
)
from hydraulic_hop.learn.resume import LATEST, ResumePoint, RunState, latest
from hydraulic_hop.learn.rollouts import (
    episode_metrics,
    evaluation_episodes,
    mean_metrics,
    target_episodes,
)
from hydraulic_hop.learn.terminal import result_lines
from hydraulic_hop.recording import RerunLogger
from hydraulic_hop.validation import (
    check_known_keys,
    exit_on_bad_command_line,
    exit_on_user_error,
)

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
    env, on a seed stream of its own: the dm task, or with learned co-design the batched
    engine (the same values), whose levels pin each design it scores."""
    env = make_env_from_config(cfg.task, seed=cfg.seed, num_envs=cfg.env.num_envs,
                               engine=cfg.env.engine, training=True)
    engine = "batched" if cfg.algo.design.learn else "auto"
    return env, make_env_from_config(cfg.task, seed=cfg.seed + EVAL_SEED_OFFSET, engine=engine)


def make_collector(env, policy, algo: AlgoConfig) -> Collector:
    """Batches of ``algo.collector.frames_per_batch`` steps, uniform random actions for the
    first ``init_random_frames`` (drawn by the exploration module itself with
    ``algo.exploration.kind=ez_greedy``). n-step targets (``algo.loss.n_steps > 1``): each batch
    goes through TorchRL's MultiStep, which sums its rewards over up to n steps and stores
    gamma^k ("gamma") for the bootstrap; a trajectory cut by the end of a batch gets fewer steps
    there."""
    collect, loss = algo.collector, algo.loss
    random_frames = 0 if algo.exploration.kind == "ez_greedy" else collect.init_random_frames
    multi_step = MultiStep(loss.gamma, loss.n_steps) if loss.n_steps > 1 else None
    return Collector(env, policy, frames_per_batch=collect.frames_per_batch,
                     total_frames=collect.total_frames, init_random_frames=random_frames,
                     postproc=multi_step, auto_register_policy_transforms=False)


def make_replay_buffer(algo: AlgoConfig, device: str) -> TensorDictReplayBuffer:
    """Uniform replay held on ``device``, so sampled batches are already where the updates run;
    never larger than the run."""
    storage = LazyTensorStorage(min(algo.replay_buffer.size, algo.collector.total_frames),
                                device=device)
    return TensorDictReplayBuffer(storage=storage, batch_size=algo.optim.batch_size)


def replay_keys(algo: AlgoConfig) -> tuple:
    """What the buffer stores of each transition: n-step targets add MultiStep's discount."""
    return REPLAY_KEYS + (("gamma",) if algo.loss.n_steps > 1 else ())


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
    result, per_episode, episode = _evaluate(env, policy, cfg.algo.eval.episodes)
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
                      frames: int, best: bool, design: dict[str, float] | None = None) -> None:
    """checkpoint.pt, and best_checkpoint.pt when this evaluation is the best so far (TD3's
    evaluations swing, the leg's especially: the best policy is kept too). ``design``: the
    levels of the learned design this evaluation ran on, which evaluate runs the policy on."""
    state = {"task": asdict(cfg.task), "algo": asdict(cfg.algo), "frames": frames,
             "observation_dim": observation_dim, "agent": agent.state_dict()}
    if design is not None:
        state["design"] = design
    save_checkpoint(run_dir / "checkpoint.pt", state)
    if best:
        save_checkpoint(run_dir / "best_checkpoint.pt", state)


def _summary_header(cfg: TrainConfig) -> dict[str, Any]:
    header = {"task": cfg.task.name, "seed": cfg.seed,
              "total_frames": cfg.algo.collector.total_frames, "result": cfg.algo.eval.result}
    if cfg.task.system == "pogo":  # the leg's reward terms are fixed by task.leg
        header["reward"] = cfg.task.reward.kind
    elif cfg.task.samples_targets:
        header["target_range"] = cfg.task.target_range
    else:
        header["target"] = list(cfg.task.target)
    return header


def run_scripted(cfg: TrainConfig, run_dir: str | Path) -> dict[str, Any]:
    """``algo=scripted``: evaluate paper A's scripted jump on a leg task, no learning; aimed
    at the task's target first (``algo.scripted.aim``) where it has a fixed one."""
    from hydraulic_hop.learn.scripted import (
        aim_scripted_jump,
        aim_target,
        scripted_policy_for,
        scripted_task_config,
    )

    if cfg.task.system != "leg":
        raise ConfigError(f"algo=scripted needs a leg task, not task={cfg.task.name!r}")
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    task = scripted_task_config(cfg.task, cfg.algo.scripted)
    env = make_env_from_config(task, seed=cfg.seed)
    start = time.perf_counter()
    jump, aim_summary = cfg.algo.scripted, {}
    target = aim_target(task)
    if cfg.algo.scripted.aim and target is not None:
        print(f"aiming the scripted jump at apex {target[0]:.2f} m, landing {target[1]:+.2f} m: "
              "searching algo.scripted.push_depth and push_x in the simulator", flush=True)
        aim = aim_scripted_jump(env, cfg.algo.scripted, target)
        jump = aim.jump
        print(f"aimed: push_depth {jump.push_depth:.3f} m, push_x {jump.push_x:+.3f} m "
              f"({aim.jumps} simulated jumps)", flush=True)
        aim_summary = {"aim_push_depth": jump.push_depth, "aim_push_x": jump.push_x,
                       "aim_jumps": aim.jumps}
    policy = scripted_policy_for(env, jump)
    result, _, episode = _evaluate(env, policy, cfg.algo.eval.episodes)
    summary = {**_summary_header(cfg), "algo": "scripted",
               "decision_period": task.leg.decision_period,  # the jump's, not the task's
               **aim_summary, **{f"eval_{k}": v for k, v in result.items()},
               "last_eval_return": result["return"], "first_eval_return": result["return"],
               "result_eval_return": result["return"], "last_eval_apex": result["apex"],
               "result_eval_apex": result["apex"], "result_eval_success": result["success"],
               "result_eval_landing_x": result["landing_x"], "result_eval_frames": 0,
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


def _learn_from(data, state: RunState, means, buffer, agent: TD3Agent, algo: AlgoConfig,
                collector) -> None:
    """One collected batch: its episodes counted, its transitions stored, and once the warm-up
    is over the gradient steps it pays for (CEM-RL's population took them as it collected).
    ``buffer``: the run's replay, or with demonstrations its DemonstrationMix."""
    done = data["next", "done"].squeeze(-1)
    state.episodes += int(done.sum())
    means.add_returns(data["next", "episode_reward"][done])
    data = data.reshape(-1)
    buffer.extend(data.select(*replay_keys(algo)).to(agent.device))
    state.frames += data.numel()
    if isinstance(collector, PopulationCollector):
        for losses in collector.take_losses():
            means.add_losses(losses)
    elif state.frames >= algo.collector.init_random_frames:
        for _ in range(algo.optim.updates_per_batch):
            means.add_losses(agent.update(buffer.sample()))


def _evaluation(cfg: TrainConfig, eval_env, agent: TD3Agent, state: RunState, run_dir: Path,
                selected_by: str) -> tuple[dict[str, float], bool]:
    """The deployed policy evaluated now: its metrics row so far (frames, episodes, updates,
    scores) and whether it is the best yet (the first of equals; by the validation targets'
    return if any). The result's episode (and leg_goal's grid file) follow algo.eval.result."""
    scores, per_episode, episode = _scores(eval_env, agent.deployed, cfg)
    best = all(scores[selected_by] > row[selected_by] for row in state.rows)
    if cfg.algo.eval.result == "last" or best:
        state.result_episode = episode
        if cfg.task.samples_targets:
            _write_goal_grid(run_dir, cfg.task, per_episode, state.frames)
    row = {"frames": state.frames, "episodes": state.episodes, "updates": agent.updates,
           "wall_time_s": 0.0, **scores}  # wall time: the caller's clock
    return row, best


def _use_design(design: DesignSearch, env, eval_env) -> None:
    """The training draws follow the design distribution; evaluations run its mean."""
    env.base_env.set_level_distribution(design.distribution)
    eval_env.base_env.pin_levels(design.design)


def _design_generation(design: DesignSearch, cfg: TrainConfig, env, eval_env, agent: TD3Agent,
                       row: dict[str, float]) -> dict[str, float]:
    """After an evaluation: its row gets the design it ran on, then one CEM step of the design
    (from algo.design.start_frames on, each candidate scored by the deployed policy's
    evaluation return on it) and its figures; the engines go on with the new distribution.
    Returns the evaluated design's levels, which its checkpoint delivers."""
    def score(levels: dict[str, float]) -> float:
        eval_env.base_env.pin_levels(levels)
        return _evaluate(eval_env, agent.deployed, cfg.algo.eval.episodes)[0]["return"]

    delivered = design.design
    row.update(design.row())
    row.update(design.step(row["frames"], score))
    _use_design(design, env, eval_env)
    return delivered


def _result_model(cfg: TrainConfig, rows: list[dict[str, float]], selected_by: str):
    """The model the result's episode ran on: the task's, or the learned design's at the
    result evaluation (its row's design levels; the rule of run_summary and best_checkpoint)."""
    if not cfg.algo.design.learn or not rows:
        return cfg.task
    row = result_row(rows, cfg.algo.eval.result, selected_by)
    return perturbed_task(cfg.task, {a: row[f"design_{a}"] for a in cfg.algo.design.axes})


def _stop_if_asked(resume_point: ResumePoint, state: RunState, start: float) -> None:
    """A signal came (learn/interrupt.py): a resume point where the run stands, and stop."""
    if (signum := interrupt.requested()) is not None:
        state.wall_time_s = time.perf_counter() - start
        resume_point.stopped(state)
        interrupt.acknowledge()
        raise interrupt.Interrupted(signum)


def _make_collection(cfg: TrainConfig, env, agent: TD3Agent, buffer) -> tuple[Any, Any]:
    """What collects the training data, and the jump-start hand-over that guides it (None
    unless algo.jump_start): TorchRL's Collector with the exploring actor, or a population
    learner's own collector (learn/population.py), which also takes its TD3 steps."""
    algo = cfg.algo
    if cfg.task.residual.enabled:  # a correction starts at none: the command as it is
        agent.start_at_zero()
    if algo.name in POPULATION_LEARNERS:
        return PopulationCollector(env, agent, buffer, algo, cfg.seed), None
    policy, jump_start = agent.exploration_policy, None
    if algo.jump_start.enabled:  # guided collection: the command plays the first steps
        jump_start = JumpStart(algo.jump_start.command)
        policy = TensorDictSequential(policy, jump_start)
    return make_collector(env, policy, algo), jump_start


def _collection_figures(env, collector) -> dict[str, float]:
    """An evaluation row's figures of the training's collection: the batched engine's (a
    course curriculum's levels) and a population's."""
    figures = {}
    if hasattr(env.base_env, "training_figures"):
        figures.update(env.base_env.training_figures())
    if isinstance(collector, PopulationCollector):
        figures.update(collector.figures())
    return figures


def run_training(cfg: TrainConfig, run_dir: str | Path, *,
                 should_stop: Callable[[dict[str, float]], bool] | None = None,
                 resume: bool = False) -> dict[str, Any]:
    """Train TD3 as configured; returns the summary that is also written to metrics.json.

    The untrained policy is evaluated first, then every ``algo.eval.every_frames`` and at the
    end.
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
    buffer = make_replay_buffer(algo, cfg.device)
    collector, jump_start = _make_collection(cfg, env, agent, buffer)
    replay = buffer  # what the updates sample: with demonstrations, mixed with the command's
    if algo.demonstrations.enabled:
        replay = DemonstrationMix(buffer, demonstration_episode(cfg.task, algo, cfg.seed), algo,
                                  replay_keys(algo), cfg.device)
    design = DesignSearch(algo.design, cfg.task, cfg.seed) if algo.design.learn else None
    resume_point = ResumePoint(run_dir, agent=agent, env=env, eval_env=eval_env,
                               collector=collector, buffer=buffer,
                               every=algo.eval.resume_every_evals, design=design)
    state = resume_point.restore() if resume else RunState()  # nothing below draws numbers
    if design is not None:
        _use_design(design, env, eval_env)
    if jump_start is not None:
        jump_start.steps = algo.jump_start.guided_steps(state.frames, algo.collector.total_frames)
    recordings = TrainingRecordings(cfg, run_dir, state, resumed=resume)
    metrics = MetricsWriter(run_dir, state.rows)
    bar = ProgressBar(cfg, state.frames, state.rows[-1] if resume else None)
    means = state.means  # a run stopped between evaluations resumes with its row's so far
    header = _summary_header(cfg)
    selected_by = "val_return" if _validates(cfg.task) else "eval_return"
    start = time.perf_counter() - state.wall_time_s  # a resumed run's goes on from its last

    stopped = False
    # None: the untrained policy's evaluation, or the one a run stopped by a signal had due;
    # a run resumed at an evaluation goes on with its next batch
    due = not state.rows or state.rows[-1]["frames"] < state.frames
    batches = itertools.chain([None] if due else [], collector)
    try:
        for data in batches:
            if data is not None:
                _learn_from(data, state, means, replay, agent, algo, collector)
                bar.update(state.frames)
                if jump_start is not None:  # the next batch's: a function of the frames so far
                    jump_start.steps = algo.jump_start.guided_steps(
                        state.frames, algo.collector.total_frames)
            _stop_if_asked(resume_point, state, start)
            if state.frames < state.next_eval and state.frames < algo.collector.total_frames:
                continue  # evaluate on schedule, and last
            state.next_eval += algo.eval.every_frames

            row, best = _evaluation(cfg, eval_env, agent, state, run_dir, selected_by)
            delivered = (None if design is None
                         else _design_generation(design, cfg, env, eval_env, agent, row))
            row.update(wall_time_s=time.perf_counter() - start, **means.pop())
            row.update(_collection_figures(env, collector))
            state.wall_time_s = row["wall_time_s"]
            recordings.log_scalars(row, result=algo.eval.result == "last" or best)
            # the checkpoint first: a metrics row on disk always has its policy saved
            _save_checkpoints(run_dir, cfg, agent, observation_dim, state.frames, best,
                              delivered)
            state.rows.append(row)
            metrics.add(row)
            metrics.write_summary(run_summary(header, state.rows, selected_by), state.rows)
            resume_point.evaluated(state)
            bar.evaluated(row)
            if should_stop is not None and should_stop(row):
                stopped = True
                break
            if state.frames < algo.collector.total_frames:
                _stop_if_asked(resume_point, state, start)
        interrupt.acknowledge()  # trained: a signal from here on lets it finish
        summary = {**run_summary(header, state.rows, selected_by), "stopped_early": stopped}
        metrics.write_summary(summary, state.rows)
    except interrupt.Interrupted as stop:
        stop.frames, stop.run_dir = state.frames, run_dir
        stop.total_frames = algo.collector.total_frames
        raise
    finally:
        bar.close()
        collector.shutdown()
        metrics.close()
        recordings.close(state.result_episode, _result_model(cfg, state.rows, selected_by))
    from hydraulic_hop.recording.plots import write_learning_curve
    return {**summary, **recordings.paths(),
            "learning_curve": str(write_learning_curve(run_dir / "metrics.csv"))}


# What may be given beside resume=: everything else comes from the run being resumed.
_RESUME_OVERRIDES = ("resume", "progress", "debug")


def finished_summary(run_dir: Path) -> dict[str, Any] | None:
    """The summary of the run in ``run_dir`` if it has made all its frames (its last
    evaluation, at total_frames, is in metrics.json), else None."""
    try:
        summary = json.loads((Path(run_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    done = summary.get("frames", -1) >= summary.get("total_frames", float("inf"))
    return summary if done else None


def _resume(cfg: DictConfig) -> dict[str, Any] | None:
    """``resume=RUN_DIR``: RUN_DIR's own config, continued in RUN_DIR; the directory Hydra made
    for this invocation is removed. A run that has finished is left as it is (None)."""
    run_dir = Path(cfg.resume)
    given = [o.split("=")[0].lstrip("+~") for o in HydraConfig.get().overrides.task]
    extra = [o for o in given if o not in _RESUME_OVERRIDES]
    if extra:
        raise ConfigError(f"resume={str(run_dir)!r} continues that run with its own config; "
                          f"drop {extra} (only {list(_RESUME_OVERRIDES[1:])} may change)")
    if run_dir.is_dir() and (done := finished_summary(run_dir)) is not None:
        print(f"{run_dir} already finished at {done['frames']}/{done['total_frames']} frames; "
              "nothing to resume")
        summary = None
    else:
        latest(run_dir)  # ResumeError, naming what is missing
        saved = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
        if "algo" in saved:  # a run from before the algo groups keeps its algo config flat
            saved.algo = OmegaConf.create(regroup_flat_algo(OmegaConf.to_container(saved.algo)))
        saved.resume, saved.progress, saved.debug = None, cfg.progress, cfg.debug
        check_known_keys(saved, TrainConfig)
        train_cfg: TrainConfig = OmegaConf.to_object(
            OmegaConf.merge(OmegaConf.structured(TrainConfig), saved))
        summary = run_training(train_cfg, run_dir, resume=True)
    own = Path(HydraConfig.get().runtime.output_dir)
    if own.resolve() != run_dir.resolve() and {p.name for p in own.iterdir()} <= {".hydra"}:
        shutil.rmtree(own)
    return summary


def _requeued(run_dir: Path) -> bool:
    """A submitit job (hydra/launcher=slurm) run again, requeued after its time limit or a
    preemption: its directory holds its previous attempt's resume point, which it continues.
    (Any other run starts afresh: its directory is new, ``${run_id:}``.)"""
    return bool(os.environ.get("SUBMITIT_EXECUTOR")) and (run_dir / "resume" / LATEST).is_file()


def _keep_commands(cfg: TrainConfig, run_dir: Path) -> None:
    """The optimizer's commands that guide the run (config/guide.py), read from their files,
    go into the run's saved config: resume and the report rebuild the run without the files."""
    path = run_dir / ".hydra" / "config.yaml"
    used = {key: guide for key in GUIDES.values()
            if (guide := functools.reduce(getattr, key.split("."), cfg)).enabled}
    if not used or not path.is_file():
        return
    saved = OmegaConf.load(path)
    for key, guide in used.items():
        OmegaConf.update(saved, f"{key}.command", list(guide.command), force_add=True)
        OmegaConf.update(saved, f"{key}.source_task", guide.source_task, force_add=True)
    atomic_write_text(path, OmegaConf.to_yaml(saved))


def _train(train_cfg: TrainConfig, run_dir: Path) -> dict[str, Any]:
    """A new run in ``run_dir``, or the continuation of a requeued job's."""
    if train_cfg.algo.name == "scripted":
        return run_scripted(train_cfg, run_dir)
    if not _requeued(run_dir):
        _keep_commands(train_cfg, run_dir)
        return run_training(train_cfg, run_dir)
    if (done := finished_summary(run_dir)) is not None:
        print(f"{run_dir}: its previous attempt finished; nothing to resume")
        return done
    print(f"{run_dir}: continuing its previous attempt from its resume point at "
          f"{interrupt.resume_frames(run_dir)} frames (a requeued submitit job)")
    return run_training(train_cfg, run_dir, resume=True)


register_configs()
# torchrl announces its buffers at INFO level, with raw colour codes, on stdout
logging.getLogger("torchrl").setLevel(logging.WARNING)


# An absolute path: relative ones resolve against the calling module, which differs
# between ``python -m hydraulic_hop.train`` and ``python -m hydraulic_hop.learn.train``.
@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
@exit_on_user_error  # one line, exit status 2, no run directory left behind
@interrupt.exit_on_interrupt  # SIGINT / SIGTERM: a resume point, one line, exit status 130 / 143
def _main(cfg: DictConfig) -> float | None:
    check_known_keys(cfg, TrainConfig)
    run_dir = Path(cfg.resume or HydraConfig.get().runtime.output_dir)
    try:
        if cfg.resume is not None:
            summary = _resume(cfg)
            if summary is None:  # finished already
                return None
        else:
            summary = _train(OmegaConf.to_object(cfg), run_dir)
    except interrupt.Interrupted as stop:  # stopped before run_training said where
        stop.run_dir = stop.run_dir or run_dir
        raise
    print("\n".join(result_lines(summary, run_dir)))
    # the delivered policy's return (algo.eval.result): what Hydra sweepers (tune_pogo) optimise
    return summary["result_eval_return"]


def main() -> None:
    """``python -m hydraulic_hop.train``: a bad command line (``task=pogo_jump``, ``seed=abc``, a
    flat algo key from before the groups: ``algo.total_frames=...``) stops in one line before
    Hydra composes; then Hydra runs ``_main``. SIGINT and SIGTERM to this process stop its runs
    (learn/interrupt.py), a sweep's in its worker processes too."""
    exit_on_bad_command_line(CONF_DIR, "config", TrainConfig, checks=(check_moved_algo_keys,))
    interrupt.stop_workers_on_signals()
    _main()


if __name__ == "__main__":
    main()
