"""A training run's recordings: ``<task>.rrd``, the result's evaluation episode, and the
training scalars, in ``training.rrd`` (their own recording, which opens on its own ``frames``
timeline: recording/blueprint.py) or TorchRL's csv / tensorboard / wandb logger."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from hydraulic_hop.config import ConfigError, TrainConfig
from hydraulic_hop.learn.resume import RunState
from hydraulic_hop.learn.rollouts import episode_metrics, episode_target, pogo_episode_arrays
from hydraulic_hop.recording import (
    TRAINING_APPLICATION_ID,
    PogoGeometry,
    RerunLogger,
    log_pogo_episode,
    training_blueprint,
)
from hydraulic_hop.recording._util import FRAMES_TIMELINE
from hydraulic_hop.recording.blueprint import (
    CURRICULUM_SERIES,
    CURRICULUM_VIEWS,
    TRAINING_SERIES,
    design_series,
    design_views,
)

TRAINING_RECORDING = "training"  # training.rrd: the scalars, on their own timeline
# Training scalars logged at each evaluation (the recording's views, blueprint.py), by system:
# each system's own figures only. The pogo's apex in mm and its actuator energy in J (the env's
# cumulative_power, a sum of per-step mean powers, times the control timestep); the leg's
# hydraulic energy and reward terms.
LOGGED_SCALARS = {
    "pogo": ("eval_return", "train_return", "eval_apex_mm", "eval_energy_j", "loss_critic",
             "loss_actor"),
    "leg": ("eval_return", "train_return", "eval_apex", "eval_hydraulic_energy_j",
            "eval_sum_reward_height", "eval_sum_reward_distance", "eval_sum_reward_flow",
            "eval_sum_reward_goal", "loss_critic", "loss_actor"),
}
RESULT_SERIES = "result"  # train/result: the run's result evaluation, one point on the return


def training_row(row: dict[str, float], task_cfg) -> dict[str, float]:
    """An evaluation's metrics row with the recording's derived figures: the pogo's apex in mm
    (``eval_apex_mm``) and actuator energy in J (``eval_energy_j``)."""
    out = dict(row)
    if task_cfg.system == "pogo":
        if "eval_apex" in row:
            out["eval_apex_mm"] = 1e3 * float(row["eval_apex"])
        if "eval_cumulative_power" in row:
            out["eval_energy_j"] = (float(row["eval_cumulative_power"])
                                    * float(task_cfg.pogo.control_timestep))
    return out


def _curriculum(cfg: TrainConfig) -> bool:
    """Whether the run's engine moves a course curriculum (task.leg.course_levels)."""
    return cfg.task.system == "leg" and cfg.task.leg.course_levels > 0


def _design(cfg: TrainConfig) -> tuple[tuple[str, ...], str] | None:
    """(axes, physical parameter) of a run that learns its design, else None."""
    if not cfg.algo.design.learn:
        return None
    from hydraulic_hop.learn.design_search import physical_key

    return tuple(cfg.algo.design.axes), physical_key(cfg.task.system)


def design_scalars(row: dict[str, float], axes: tuple[str, ...]) -> dict[str, float]:
    """The design distribution's band from a metrics row's design columns: mean -+ std."""
    out = {}
    for axis in axes:
        mean, std = float(row[f"design_{axis}"]), float(row[f"design_{axis}_std"])
        out[f"design_{axis}_low"], out[f"design_{axis}_high"] = mean - std, mean + std
    return out


class TrainingRecordings:
    """The episode recording and the scalar logger of a training run. A resumed run records
    into new segments beside the first (``<name>.resumed_<frames>.rrd``) with the same
    recording ids: the viewer shows the files it is given of one run as one recording each."""

    def __init__(self, cfg: TrainConfig, run_dir: Path, state: RunState, resumed: bool):
        """A resumed run's recordings take their ids from ``state``; a new run's ids go into it
        (what a resume point saves)."""
        self.task_cfg = cfg.task
        self.result_kind = cfg.algo.eval.result  # "best" or "last": which evaluation is the result
        self._result: tuple[int, float] | None = None  # its (frames, evaluation return)
        self.design = _design(cfg)
        self.series = {key: TRAINING_SERIES[key] for key in LOGGED_SCALARS[cfg.task.system]}
        if self.design is not None:
            self.series.update(design_series(*self.design))
        if _curriculum(cfg):
            self.series.update(CURRICULUM_SERIES)
        suffix = f".resumed_{state.frames}" if resumed else ""
        self.episode = RerunLogger(cfg.task.name + suffix, str(run_dir),
                                   flush_every=cfg.logger.flush_every,
                                   recording_id=state.recording_id)
        self.episode.log_hparams(asdict(cfg))
        self.training = None
        if cfg.logger.kind == "rerun":
            self.training = training_recording(cfg, run_dir, TRAINING_RECORDING + suffix,
                                               state.training_recording_id)
            self.training.log_hparams(asdict(cfg))
            for key, (label, color) in self.series.items():
                self.training.log_series_style(key, label=label, color=color)
            self.scalars = self.training
        else:
            self.scalars = torchrl_logger(cfg, run_dir)
        state.recording_id = self.episode.recording_id
        if self.training is not None:
            state.training_recording_id = self.training.recording_id

    def log_scalars(self, row: dict[str, float], result: bool = False) -> None:
        """An evaluation's row, at its frame count; ``result``: this evaluation is the run's
        result so far (the best, or the last: ``algo.eval.result``), marked on closing.

        Into ``training.rrd`` a missing value (no training episode finished yet, no update yet)
        goes as NaN, a gap: every series then starts at the first evaluation, and so do its
        view's x-axis ticks (blueprint.py). TorchRL's loggers get only finite values."""
        row = training_row(row, self.task_cfg)
        if self.design is not None:
            row.update(design_scalars(row, self.design[0]))
        for key in self.series:
            value = float(row.get(key, np.nan))
            if self.training is not None or np.isfinite(value):
                self.scalars.log_scalar(key, value, step=row["frames"])
        if result:
            self._result = (int(row["frames"]), float(row["eval_return"]))

    def mark_result(self) -> None:
        """The result's evaluation as a point on the return view (``train/result``), at its
        frame count; once, as the recording closes (a point logged at each new best would stay
        in the plot)."""
        if self.training is None or self._result is None or self.training.closed:
            return
        frames, value = self._result
        label, color = TRAINING_SERIES[RESULT_SERIES]
        self.training.log_series_style(
            RESULT_SERIES, label=f"{label}: the {self.result_kind} evaluation", color=color,
            points=True, marker="diamond", size=9.0)
        self.training.log_scalar(RESULT_SERIES, value, step=frames)

    def close(self, result_episode=None, model=None) -> None:
        """Mark the result on the return view and record ``result_episode`` (if any; it ran on
        ``model``, a TaskConfig, the task's when None), then close the recordings whatever
        happened (their footers are written on closing)."""
        try:
            self.mark_result()
            if result_episode is not None:
                record_episode(self.episode, result_episode, model or self.task_cfg)
        finally:
            self.episode.close()
            if self.training is not None:
                self.training.close()

    def paths(self) -> dict[str, str]:
        paths = {"recording": str(self.episode.path)}
        if self.training is not None:
            paths["training_recording"] = str(self.training.path)
        return paths


def training_recording(cfg: TrainConfig, run_dir: Path, name: str,
                       recording_id: str | None = None) -> RerunLogger:
    """The run's training scalars: ``<run_dir>/<name>.rrd``, its own application id and layout
    (the ``frames`` timeline), so the viewer opens it beside the episode on its own timeline."""
    design = _design(cfg)
    extra = ((design_views(*design) if design is not None else ())
             + (CURRICULUM_VIEWS if _curriculum(cfg) else ()))
    return RerunLogger(name, str(run_dir), application_id=TRAINING_APPLICATION_ID,
                       blueprint=training_blueprint(
                           cfg.algo.collector.total_frames, cfg.task.system, extra),
                       recording_id=recording_id, timeline=FRAMES_TIMELINE,
                       flush_every=cfg.logger.flush_every)


def torchrl_logger(cfg: TrainConfig, run_dir: Path):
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


def record_episode(logger: RerunLogger, episode, task_cfg) -> None:
    """An evaluation episode into the recording: the pogo or the leg in 3D, its signals.

    The leg episode is replayed from its actions to record it every 1 ms (its env reports only
    every decision); the leg's blueprint (a side view framing the episode) is sent as well and
    made active: the logger started with the pogo's default."""
    metrics = episode_metrics(episode, task_cfg)  # the env's apex, landing, return...
    if task_cfg.system == "pogo":
        log_pogo_episode(logger.experiment, pogo_episode_arrays(
            episode, task_cfg.pogo.control_timestep), prefix="eval",
            geometry=PogoGeometry.from_config(task_cfg.pogo), metrics=metrics)
        return
    from hydraulic_hop.recording import (
        LegGeometry,
        default_blueprint,
        leg_episode_arrays,
        leg_view_eye,
        log_leg_episode,
        replay_leg_substeps,
    )

    geometry = LegGeometry.from_config(task_cfg.leg)
    # Replayed with a substep recorder: states every 1 ms, not only every decision.
    arrays = leg_episode_arrays(episode, task_cfg.leg.decision_period,
                                substeps=replay_leg_substeps(task_cfg, episode, every=2))
    log_leg_episode(logger.experiment, arrays, prefix="eval", geometry=geometry,
                    target=episode_target(episode, task_cfg), metrics=metrics)
    logger.experiment.send_blueprint(default_blueprint(
        "eval", system="leg", eye=leg_view_eye(arrays, geometry)))

