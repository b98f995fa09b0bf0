"""Rerun recording: a TorchRL logger that writes ``.rrd`` files, pogo and leg episodes, read-back.

Checked against rerun-sdk 0.41 and torchrl 0.15.

What goes where
---------------
* :class:`RerunLogger` (a ``torchrl.record.loggers.Logger``) owns a private ``rr.RecordingStream``
  (never the global one; no viewer is spawned and nothing is sent over the network) whose only
  sink is the file ``<log_dir>/<exp_name>.rrd``:

  - ``log_scalar``: ``rr.Scalars`` at ``train/<name>``, sequence timeline ``step``;
  - ``log_histogram``: ``rr.BarChart`` at ``train/hist/<name>``, timeline ``step``;
  - ``log_str``: ``rr.TextLog`` at ``train/text/<name>``, timeline ``step``;
  - ``log_video``: ``rr.Image`` frames at ``video/<name>``, ``step`` plus sequence ``video_frame``;
  - ``log_hparams``: ``rr.TextDocument`` (markdown with a YAML block) at ``config``, static.

  Rerun also adds its ``log_time`` (wall clock) timeline to rows logged with ``rec.log``, and a
  static ``__properties`` entity (the recording's start time and name).

* :func:`log_pogo_episode` draws an episode under ``<prefix>/world/...`` (3D) and plots its signals
  under ``<prefix>/signals/...``, all on the duration timeline ``sim_time``. Everything is sent
  with ``send_columns``: the stream's own time cursor (``set_time``) is neither used nor changed,
  so the ``step`` a training loop left set is not stamped on the episode and ``sim_time`` does not
  leak into later training scalars.

* :func:`log_leg_episode` does the same for the hydraulic leg (rig, thigh, shank, foot, both
  cylinders coloured by force, obstacles, ground, planned reference and foot path; cylinder,
  pressure, valve, flow and reward-term series), from the arrays :func:`leg_episode_arrays`
  takes out of a rollout. The leg env reports its signals once per decision (50 ms by default);
  :class:`LegSubstepRecorder` samples its physics between decisions (every 1 ms by default)
  without changing the episode, and :func:`replay_leg_substeps` does so for an episode that has
  already run, by replaying its actions.

* The blueprint (:func:`default_blueprint`) travels in the same ``.rrd`` file but in a *separate
  store*: ``RrdReader(path).blueprints()`` lists it as a ``StoreEntry`` of kind ``"blueprint"``
  with the recording's ``application_id`` and a random recording id of its own, while
  ``RrdReader(path).recordings()`` lists the data. :func:`read_recording` reports both.

Interrupt safety
----------------
``rr.RecordingStream`` batches rows in a background thread and hands the batches to the file sink
every 200 ms (``RERUN_FLUSH_TICK_SECS``) or 1 MiB. :meth:`RerunLogger.flush` calls the stream's
blocking ``flush()``, which returns once everything logged so far has been written to the file
descriptor (about 1 ms); ``log_scalar`` calls it after every ``flush_every`` scalars, and on the
first scalar that comes ``flush_secs`` or more after the last flush. Whatever was flushed survives a crash or a ``kill -9`` of the process
(not a power loss: there is no fsync). Such a file has no footer: ``RrdReader(path).stream()``
still reads every chunk in it (with a ``RerunWarning``), ``RrdReader(path).store()`` refuses it,
and ``rerun rrd optimize`` can add the footer afterwards. :meth:`RerunLogger.close` flushes and
disconnects the sink, which writes the footer (chunk manifest).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from torchrl.record.loggers import Logger

__all__ = [
    "EPISODE_KEYS",
    "LEG_REWARD_KEYS",
    "LEG_STATE_KEYS",
    "LegGeometry",
    "LegSubstepRecorder",
    "PogoGeometry",
    "RerunLogger",
    "default_blueprint",
    "leg_episode_arrays",
    "leg_view_eye",
    "log_leg_episode",
    "log_pogo_episode",
    "read_recording",
    "replay_leg_substeps",
]

#: Keys ``log_pogo_episode`` requires, in the order they are checked (``time`` first).
EPISODE_KEYS: tuple[str, ...] = (
    "time",
    "height",
    "actuator_position",
    "actuator_velocity",
    "actuator_acceleration",
    "power",
    "cumulative_power",
    "reward",
)
#: Signals plotted under ``<prefix>/signals/<key>``, with the unit shown in the series name.
SIGNAL_UNITS: dict[str, str] = {
    "height": "m",
    "actuator_position": "m",
    "actuator_velocity": "m/s",
    "actuator_acceleration": "m/s²",
    "power": "W",
    "cumulative_power": "W",
    "reward": "",
}

STEP_TIMELINE = "step"
SIM_TIMELINE = "sim_time"
VIDEO_FRAME_TIMELINE = "video_frame"

_SCALAR_COLUMN = "Scalars:scalars"
_ROW_ID_COLUMN = "rerun.controls.RowId"
_RERUN_TIMELINES = frozenset({"log_time", "log_tick"})


# ----------------------------------------------------------------------------------------------
# Blueprint


#: Training scalars shown in the ``training`` tab, by view (the last view shows everything).
TRAINING_VIEWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("return", ("eval_return", "train_return")),
    ("apex", ("eval_apex",)),
    ("losses", ("loss_critic", "loss_actor")),
)
#: Leg time-series views: (view name, entity groups under ``<prefix>/signals``).
LEG_VIEWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foot and planned reference", ("foot", "foot_reference")),
    ("joint angles", ("joint_angle",)),
    ("cylinder lengths", ("cylinder_length",)),
    ("cylinder velocities", ("cylinder_velocity",)),
    ("chamber pressures", ("pressure",)),
    ("cylinder forces", ("cylinder_force",)),
    ("valve commands", ("valve_command",)),
    ("supply flows", ("supply_flow",)),
    ("reward terms", ("reward",)),
)


def default_blueprint(
    prefix: str = "eval",
    system: str = "pogo",
    *,
    eye: tuple[Sequence[float], Sequence[float]] | None = None,
) -> rrb.Blueprint:
    """The viewer layout: an episode tab and a ``training`` tab.

    ``system="pogo"``, tab ``<prefix>``: a 3D view of ``<prefix>/world`` beside a vertical stack
    of time-series views of ``<prefix>/signals``: height; actuator position, velocity and
    acceleration; power and cumulative power; reward.

    ``system="leg"``, tab ``<prefix>``: a 3D view ``leg`` of ``<prefix>/world`` beside a two-column
    grid of the time-series views in :data:`LEG_VIEWS` (foot and planned reference, joint angles,
    cylinder lengths and velocities, chamber pressures, cylinder forces, valve commands, supply
    flows, reward terms). ``eye=(position, look_target)`` (world metres, z up) fixes the 3D
    camera (e.g. :func:`leg_view_eye` of an episode: a side view); ``None`` lets the viewer fit it.

    Tab ``training``: time-series views of ``/train``: ``return`` (evaluation and training
    return), ``apex``, ``losses`` and ``all scalars`` (``train/**``).

    The blueprint and selection panels start collapsed, the time panel on ``sim_time`` (time
    series are drawn against the selected timeline: the training tab needs ``step``).
    """
    prefix = _clean_path(prefix, "prefix")
    if system == "pogo":
        episode = _pogo_tab(prefix)
    elif system == "leg":
        episode = _leg_tab(prefix, eye)
    else:
        raise ValueError(f"system={system!r} must be 'pogo' or 'leg'")
    training = rrb.Grid(
        *(rrb.TimeSeriesView(name=name, origin="/train", contents=[f"$origin/{k}" for k in keys])
          for name, keys in TRAINING_VIEWS),
        rrb.TimeSeriesView(name="all scalars", origin="/train", contents="$origin/**"),
        grid_columns=2,
        name="training",
    )
    # Side panels collapsed (the top-right buttons open them): the views get the width.
    return rrb.Blueprint(rrb.Tabs(episode, training, name="hydraulic_hop"),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=SIM_TIMELINE))


def _pogo_tab(prefix: str) -> rrb.Container:
    signals = f"/{prefix}/signals"
    return rrb.Horizontal(
        rrb.Spatial3DView(name="pogo stick", origin=f"/{prefix}/world"),
        rrb.Vertical(
            rrb.TimeSeriesView(name="height", origin=signals, contents="$origin/height"),
            rrb.TimeSeriesView(
                name="actuator",
                origin=signals,
                contents=[
                    "$origin/actuator_position",
                    "$origin/actuator_velocity",
                    "$origin/actuator_acceleration",
                ],
            ),
            rrb.TimeSeriesView(
                name="power", origin=signals, contents=["$origin/power", "$origin/cumulative_power"]
            ),
            rrb.TimeSeriesView(name="reward", origin=signals, contents="$origin/reward"),
        ),
        column_shares=[3, 2],
        name=prefix,
    )


def _leg_tab(prefix: str, eye: tuple[Sequence[float], Sequence[float]] | None) -> rrb.Container:
    signals = f"/{prefix}/signals"
    controls = None
    if eye is not None:
        position, target = (np.asarray(v, dtype=np.float64).reshape(3) for v in eye)
        controls = rrb.EyeControls3D(position=position, look_target=target, eye_up=(0.0, 0.0, 1.0))
    view3d = rrb.Spatial3DView(name="leg", origin=f"/{prefix}/world", eye_controls=controls)
    series = [
        rrb.TimeSeriesView(name=name, origin=signals,
                           contents=[f"$origin/{group}/**" for group in groups])
        for name, groups in LEG_VIEWS
    ]
    return rrb.Horizontal(view3d, rrb.Grid(*series, grid_columns=2), column_shares=[1, 1],
                          name=prefix)


# ----------------------------------------------------------------------------------------------
# Logger


class RerunLogger(Logger):
    """TorchRL logger that streams to ``<log_dir>/<exp_name>.rrd`` through its own recording stream.

    Args:
        exp_name: experiment name; the file is ``<log_dir>/<exp_name>.rrd`` (overwritten if it
            exists) and the recording is named after it.
        log_dir: directory of the file, created if missing.

    Keyword Args:
        application_id: Rerun application id; the viewer applies a blueprint to every recording
            with the same application id.
        recording_id: Rerun recording id; ``None`` picks a random one.
        blueprint: blueprint sent (active and default) when the logger starts;
            ``None`` sends :func:`default_blueprint`\\ ``()``.
        flush_every: flush the file after this many ``log_scalar`` calls.
        flush_secs: ... or when this many seconds passed since the last flush, whichever is first.
        write_footer: write the footer (chunk manifest) on close. The sink keeps one manifest row
            per chunk in memory until then; pass ``False`` for very long runs.

    The running step: ``step=None`` logs at one past the last step used for the same entity
    (0 for the first value), so explicit and implicit steps can be mixed.

    ``experiment`` is the ``rr.RecordingStream``; pass it to :func:`log_pogo_episode`. The logger
    is a context manager; ``close()`` is idempotent and logging after it raises ``RuntimeError``.
    """

    experiment: rr.RecordingStream

    def __init__(
        self,
        exp_name: str,
        log_dir: str,
        *,
        application_id: str = "hydraulic_hop",
        recording_id: str | None = None,
        blueprint: rrb.BlueprintLike | None = None,
        flush_every: int = 50,
        flush_secs: float = 10.0,
        write_footer: bool = True,
    ) -> None:
        if not exp_name or "/" in exp_name or "\\" in exp_name:
            raise ValueError(f"exp_name={exp_name!r} must be a non-empty file name without '/'")
        if int(flush_every) < 1:
            raise ValueError(f"flush_every={flush_every!r} must be >= 1")
        if not flush_secs > 0:
            raise ValueError(f"flush_secs={flush_secs!r} must be > 0")
        self.application_id = application_id
        self.recording_id = recording_id
        self.flush_every = int(flush_every)
        self.flush_secs = float(flush_secs)
        self.write_footer = bool(write_footer)
        self._blueprint = default_blueprint() if blueprint is None else blueprint
        self._path = Path(log_dir) / f"{exp_name}.rrd"
        self._last_step: dict[str, int] = {}
        self._since_flush = 0
        self._last_flush = time.monotonic()
        self._closed = False
        super().__init__(exp_name=exp_name, log_dir=str(log_dir))

    def _create_experiment(self) -> rr.RecordingStream:
        """Open the stream, attach the file sink, send name and blueprint; called by ``Logger``."""
        self._path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(
            self.application_id,
            recording_id=self.recording_id,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
        rec.save(self._path, write_footer=self.write_footer)  # before anything is logged
        self.recording_id = rec.get_recording_id()
        rec.send_recording_name(self.exp_name)
        rec.send_blueprint(self._blueprint, make_active=True, make_default=True)
        return rec

    # -- properties / lifecycle ----------------------------------------------------------------

    @property
    def path(self) -> Path:
        """The ``.rrd`` file this logger writes."""
        return self._path

    @property
    def closed(self) -> bool:
        return self._closed

    def flush(self, timeout: float | None = None) -> None:
        """Block until everything logged so far is written to the file (``None``: no time limit)."""
        if self._closed:
            return
        self.experiment.flush(timeout_sec=1e38 if timeout is None else float(timeout))
        self._since_flush = 0
        self._last_flush = time.monotonic()

    def shutdown(self, timeout: float | None = None) -> None:
        """Flush, then disconnect the file sink so the ``.rrd`` gets its footer. Idempotent."""
        if self._closed:
            return
        try:
            self.flush(timeout)
            self.experiment.disconnect()
        finally:
            self._closed = True
            self._service_shutdown = True

    def close(self, timeout: float | None = None) -> None:
        """Alias of :meth:`shutdown`."""
        self.shutdown(timeout)

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _checkpoint_state(self) -> dict[str, Any]:
        return {"last_step": dict(self._last_step)}

    def _load_checkpoint_state(self, state_dict: Mapping[str, Any]) -> None:
        self._last_step = {str(k): int(v) for k, v in dict(state_dict.get("last_step", {})).items()}

    def __repr__(self) -> str:
        return (
            f"RerunLogger(exp_name={self.exp_name!r}, path={str(self._path)!r}, "
            f"application_id={self.application_id!r}, recording_id={self.recording_id!r}, "
            f"closed={self._closed})"
        )

    # -- logging -------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{self!r} is closed")

    def _step(self, entity: str, step: int | None) -> int:
        if step is None:
            step = self._last_step.get(entity, -1) + 1
        else:
            step = int(step)
        self._last_step[entity] = step
        return step

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        """Log ``value`` as ``rr.Scalars`` at ``train/<name>``, sequence timeline ``step``."""
        self._check_open()
        entity = f"train/{_clean_path(name, 'name')}"
        rec = self.experiment
        rec.set_time(STEP_TIMELINE, sequence=self._step(entity, step))
        rec.log(entity, rr.Scalars(_as_float(value, name)))
        self._since_flush += 1
        if (
            self._since_flush >= self.flush_every
            or time.monotonic() - self._last_flush >= self.flush_secs
        ):
            self.flush()

    def log_hparams(self, cfg: Any) -> None:
        """Log a dict, an OmegaConf ``DictConfig`` or a dataclass as YAML (markdown) at ``config``."""
        self._check_open()
        text = "# Hyperparameters\n\n```yaml\n" + _to_yaml(cfg).rstrip() + "\n```\n"
        self.experiment.log("config", rr.TextDocument(text, media_type="text/markdown"), static=True)

    def log_histogram(
        self,
        name: str,
        data: Sequence[float] | np.ndarray | Any,
        step: int | None = None,
        bins: int | Sequence[float] | str = 32,
        **kwargs: Any,
    ) -> None:
        """Log ``np.histogram(data, bins, range=kwargs.get("range"))`` as ``rr.BarChart``.

        At ``train/hist/<name>``; the bar positions are the bin centres and the widths the bin
        widths. Non-finite values are dropped. ``step`` may also come in ``kwargs`` (TorchRL's
        other loggers read it from there).
        """
        self._check_open()
        step = kwargs.pop("step", step) if step is None else step
        hist_range = kwargs.pop("range", None)
        if kwargs:
            raise TypeError(f"log_histogram got unexpected keyword arguments {sorted(kwargs)}")
        values = _to_numpy(data).astype(np.float64, copy=False).ravel()
        values = values[np.isfinite(values)]
        counts, edges = np.histogram(values, bins=bins, range=hist_range)
        entity = f"train/hist/{_clean_path(name, 'name')}"
        rec = self.experiment
        rec.set_time(STEP_TIMELINE, sequence=self._step(entity, step))
        rec.log(
            entity,
            rr.BarChart(
                counts.astype(np.float64),
                abscissa=0.5 * (edges[:-1] + edges[1:]),
                widths=np.diff(edges).astype(np.float32),
            ),
        )

    def log_str(self, name: str, value: str, step: int | None = None) -> None:
        """Log ``value`` as ``rr.TextLog`` at ``train/text/<name>`` (timeline ``step``)."""
        self._check_open()
        entity = f"train/text/{_clean_path(name, 'name')}"
        rec = self.experiment
        rec.set_time(STEP_TIMELINE, sequence=self._step(entity, step))
        rec.log(entity, rr.TextLog(str(value)))

    def log_video(self, name: str, video: Any, step: int | None = None, **kwargs: Any) -> None:
        """Log the frames of ``video`` as ``rr.Image`` at ``video/<name>``.

        ``video`` is a tensor or array shaped ``(T, C, H, W)`` or ``((N), T, C, H, W)`` as TorchRL's
        ``VideoRecorder`` produces (leading dims are flattened into frames), with C in {1, 3, 4};
        floats are taken as [0, 1] and converted to ``uint8``. All frames share the ``step`` and
        are told apart by the sequence timeline ``video_frame``. Other ``kwargs`` (``fps``...) are
        accepted and ignored. This uses ``set_time``, unlike :func:`log_pogo_episode`.
        """
        self._check_open()
        frames = _to_numpy(video)
        if frames.ndim < 4 or frames.shape[-3] not in (1, 3, 4):
            raise ValueError(
                f"log_video({name!r}): expected a video shaped ((N), T, C, H, W) with C in (1, 3, 4), "
                f"got shape {tuple(frames.shape)}"
            )
        frames = frames.reshape(-1, *frames.shape[-3:])
        if np.issubdtype(frames.dtype, np.floating):
            frames = np.clip(np.rint(frames * 255.0), 0, 255)
        frames = np.moveaxis(frames.astype(np.uint8, copy=False), 1, -1)  # (T, H, W, C)
        if frames.shape[-1] == 1:
            frames = frames[..., 0]
        entity = f"video/{_clean_path(name, 'name')}"
        rec = self.experiment
        rec.set_time(STEP_TIMELINE, sequence=self._step(entity, step))
        for i, frame in enumerate(frames):
            rec.set_time(VIDEO_FRAME_TIMELINE, sequence=i)
            rec.log(entity, rr.Image(frame))
        rec.disable_timeline(VIDEO_FRAME_TIMELINE)


# ----------------------------------------------------------------------------------------------
# Pogo-stick episode


@dataclass(frozen=True)
class PogoGeometry:
    """Drawing sizes of the pogo stick, metres. Positions come from the episode, not from here.

    The model treats rod and actuator as point masses; only ``stroke`` enters the dynamics.
    ``from_config`` takes ``rod_length`` and ``stroke`` from a ``PogoConfig``-like object.
    """

    rod_length: float = 0.5
    rod_radius: float = 0.008
    mass_radius: float = 0.03  # half-width (x and y) of the actuator box
    mass_height: float = 0.04  # full height (z) of the actuator box
    spring_free_length: float = 0.1  # distance from the foot to the ground at height 0
    spring_radius: float = 0.015
    spring_coils: int = 8
    stroke: float = 0.025  # actuator travel; mid-stroke at the rod's middle
    ground_size: float = 0.4  # square side of the ground box
    ground_thickness: float = 0.01

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"PogoGeometry.{f.name}={value!r} must be a positive number")
        if 2 * self.rod_radius >= self.rod_length:
            raise ValueError("PogoGeometry.rod_radius must be less than half of rod_length")

    @classmethod
    def from_config(cls, pogo: Any, **overrides: Any) -> PogoGeometry:
        """Geometry with ``rod_length`` and ``stroke`` read from ``pogo`` (e.g. ``PogoConfig``)."""
        values = {k: getattr(pogo, k) for k in ("rod_length", "stroke") if hasattr(pogo, k)}
        values.update(overrides)
        return cls(**values)


def log_pogo_episode(
    rec: rr.RecordingStream,
    episode: Mapping[str, Any],
    *,
    prefix: str = "eval",
    geometry: PogoGeometry | None = None,
) -> None:
    """Draw a pogo-stick episode in 3D and plot its signals, on the duration timeline ``sim_time``.

    ``episode`` maps each of :data:`EPISODE_KEYS` to a 1-D array, all of one length: ``time`` (s),
    ``height`` (foot height x, m; negative = spring compressed), ``actuator_position`` (m from
    mid-stroke), ``actuator_velocity``, ``actuator_acceleration``, ``power`` (W),
    ``cumulative_power``, ``reward``. Extra keys are ignored. ``rec`` may also be a
    :class:`RerunLogger` (its ``experiment`` is used). A missing key, a non-numeric,
    non-1-D, non-finite or empty array, or a length that differs from ``time``'s raises
    ``ValueError`` naming the key.

    Entities (z up, metres, true geometry: nothing exaggerated):

    * ``<prefix>/world``: ``ViewCoordinates.RIGHT_HAND_Z_UP`` (static).
    * ``<prefix>/world/ground``: static box whose top face is the ground, at
      ``z = -spring_free_length`` (the spring just touches it when ``height == 0``).
    * ``<prefix>/world/pogo/rod``: capsule spanning ``z = height`` (foot) to ``height + rod_length``.
    * ``<prefix>/world/pogo/actuator``: box centred at the rod middle + ``actuator_position``.
    * ``<prefix>/world/pogo/stroke``: two ticks on the rod at mid-stroke +- ``stroke / 2``.
    * ``<prefix>/world/pogo/spring``: zigzag under the foot, drawn in every step. In flight
      (``height > 0``) it hangs at its free length below the foot (grey); in contact
      (``height <= 0``) it spans ground to foot, length ``free_length + height`` (orange).
    * ``<prefix>/signals/<key>`` for the seven non-time keys: ``rr.Scalars``, one row per step.

    All rows go out with ``rec.send_columns`` (one chunk per entity; shapes, sizes and colours that
    do not change are logged static), so ``rec``'s time cursor is left untouched. Times are
    rounded to whole nanoseconds. Logging two episodes under one prefix overlays them on
    ``sim_time``: give each its own prefix (and a matching :func:`default_blueprint`).
    """
    if isinstance(getattr(rec, "experiment", None), rr.RecordingStream):
        rec = rec.experiment  # a RerunLogger
    if not isinstance(rec, rr.RecordingStream):
        raise TypeError(f"rec must be an rr.RecordingStream, got {type(rec).__name__}")
    prefix = _clean_path(prefix, "prefix")
    geo = PogoGeometry() if geometry is None else geometry
    data = _validate_episode(episode)
    n = data["time"].shape[0]
    ns = np.rint(data["time"] * 1e9).astype(np.int64)
    times = [rr.TimeColumn(SIM_TIMELINE, duration=ns.astype("timedelta64[ns]"))]

    world = f"{prefix}/world"
    rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    ground_top = -geo.spring_free_length
    rec.log(
        f"{world}/ground",
        rr.Boxes3D(
            centers=[[0.0, 0.0, ground_top - geo.ground_thickness / 2]],
            sizes=[[geo.ground_size, geo.ground_size, geo.ground_thickness]],
            colors=[[110, 110, 110]],
            fill_mode="solid",
        ),
        static=True,
    )

    height = data["height"]
    zeros = np.zeros(n)

    # Rod: a capsule's length is between its cap centres, so it starts one radius above the foot.
    rod = f"{world}/pogo/rod"
    rec.log(
        rod,
        rr.Capsules3D.from_fields(
            lengths=[geo.rod_length - 2 * geo.rod_radius],
            radii=[geo.rod_radius],
            colors=[[70, 130, 200]],
        ),
        static=True,
    )
    rec.send_columns(
        rod,
        indexes=times,
        columns=rr.Capsules3D.columns(
            translations=np.stack([zeros, zeros, height + geo.rod_radius], axis=1)
        ),
    )

    mid = height + geo.rod_length / 2
    actuator = f"{world}/pogo/actuator"
    rec.log(
        actuator,
        rr.Boxes3D.from_fields(
            half_sizes=[[geo.mass_radius, geo.mass_radius, geo.mass_height / 2]],
            colors=[[200, 60, 60]],
            fill_mode="solid",
        ),
        static=True,
    )
    rec.send_columns(
        actuator,
        indexes=times,
        columns=rr.Boxes3D.columns(
            centers=np.stack([zeros, zeros, mid + data["actuator_position"]], axis=1)
        ),
    )

    # Stroke limits: two horizontal ticks through the rod, moving with it.
    tick = 1.5 * geo.mass_radius
    stroke = f"{world}/pogo/stroke"
    rec.log(stroke, rr.LineStrips3D.from_fields(radii=[0.001], colors=[[40, 40, 40]]), static=True)
    ticks = np.empty((n, 2, 2, 3))
    for j, sign in enumerate((-1.0, 1.0)):
        z = mid + sign * geo.stroke / 2
        ticks[:, j, 0] = np.stack([zeros - tick, zeros, z], axis=1)
        ticks[:, j, 1] = np.stack([zeros + tick, zeros, z], axis=1)
    rec.send_columns(
        stroke,
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=ticks.reshape(2 * n, 2, 3)).partition(np.full(n, 2)),
    )

    # Spring: bottom on the ground in contact, hanging at free length in flight.
    contact = height <= 0.0
    bottom = np.where(contact, ground_top, height - geo.spring_free_length)
    strips = _zigzag(bottom, height, geo.spring_radius, geo.spring_coils)
    spring = f"{world}/pogo/spring"
    rec.log(spring, rr.LineStrips3D.from_fields(radii=[0.0015]), static=True)
    colors = np.where(contact[:, None], [[240, 140, 20]], [[150, 150, 150]]).astype(np.uint8)
    rec.send_columns(
        spring,
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=strips, colors=colors),
    )

    for key, unit in SIGNAL_UNITS.items():
        path = f"{prefix}/signals/{key}"
        label = f"{key} [{unit}]" if unit else key
        rec.log(path, rr.SeriesLines(names=label), static=True)
        rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=data[key]))


def _validate_episode(episode: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(episode, Mapping):
        raise ValueError(f"episode must be a mapping of arrays, got {type(episode).__name__}")
    data: dict[str, np.ndarray] = {}
    for key in EPISODE_KEYS:
        if key not in episode:
            raise ValueError(f"episode is missing key {key!r} (needs {list(EPISODE_KEYS)})")
        try:
            arr = _to_numpy(episode[key]).astype(np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"episode[{key!r}] is not numeric: {err}") from err
        if arr.ndim != 1:
            raise ValueError(f"episode[{key!r}] must be 1-D, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"episode[{key!r}] has non-finite values")
        data[key] = arr
    n = data["time"].shape[0]
    if n == 0:
        raise ValueError("episode['time'] is empty")
    for key in EPISODE_KEYS[1:]:
        if data[key].shape[0] != n:
            raise ValueError(
                f"episode[{key!r}] has length {data[key].shape[0]}, but episode['time'] has {n}"
            )
    return data


def _zigzag(bottom: np.ndarray, top: np.ndarray, radius: float, coils: int) -> np.ndarray:
    """``(n, 2 * coils + 2, 3)`` zigzag strips on the z axis from ``bottom`` to ``top``."""
    # Axis end points, then 2 * coils apexes alternating +-radius in x at the segment middles.
    frac = np.concatenate([[0.0], (np.arange(2 * coils) + 0.5) / (2 * coils), [1.0]])
    x = np.concatenate([[0.0], np.tile([radius, -radius], coils), [0.0]])
    pts = np.zeros((bottom.shape[0], frac.shape[0], 3))
    pts[:, :, 0] = x
    pts[:, :, 2] = bottom[:, None] + (top - bottom)[:, None] * frac
    return pts


# ----------------------------------------------------------------------------------------------
# Hydraulic-leg episode

#: Per-sample state keys of a leg episode (see :func:`leg_episode_arrays`): name -> columns.
LEG_STATE_KEYS: dict[str, int] = {
    "hip_position": 2,  # world (x, z) of the hip joint, m
    "joint_angles": 2,  # (q1, q2), rad
    "foot_position": 2,  # (x from the start, height of the sphere's lowest point), m
    "reference_position": 2,  # planned foot position relative to the hip, m
    "cylinder_length": 2,  # (hip, knee), m
    "cylinder_velocity": 2,  # m/s, positive extending
    "pressure_a": 2,  # cap-side chamber pressure, Pa
    "pressure_b": 2,  # rod-side chamber pressure, Pa
    "valve_command": 2,  # [-1, 1]
    "supply_flow": 2,  # L/s (decision rate: mean over the last decision period)
}
#: Per-decision keys (one value per step, at ``reward_time``): reward terms and their sum.
LEG_REWARD_KEYS: tuple[str, ...] = ("reward_height", "reward_distance", "reward_flow", "reward")
_JOINTS = ("hip", "knee")
_M3S_TO_LPS = 1000.0  # the leg env reports supply flows in litres per second


@dataclass(frozen=True)
class LegGeometry:
    """The leg's drawing geometry, metres: the same numbers the MJCF of ``hydraulic_hop.leg`` uses.

    Defaults are those of ``LegTaskConfig()`` (``leg.LegConfig`` links and cylinder mounting,
    the scaled 20/10 mm cylinders at 16 MPa); build it from a task's config with
    :meth:`from_config` so the drawing follows any override. ``obstacles`` are
    ``(x, height, width)`` boxes standing on the ground (z = 0) at world x.
    """

    thigh_length: float = 0.35
    shank_length: float = 0.35
    thigh_radius: float = 0.025
    shank_radius: float = 0.015
    foot_radius: float = 0.02
    hip_cylinder_a: float = 0.232  # joint -> cylinder base
    hip_cylinder_b: float = 0.036  # joint -> rod eye
    hip_cylinder_phi0: float = math.pi / 2
    hip_cylinder_mount: float = math.pi  # base direction, ccw from +x in the hip body
    knee_cylinder_a: float = 0.232
    knee_cylinder_b: float = 0.036
    knee_cylinder_phi0: float = math.radians(8.0)
    knee_cylinder_mount: float = math.pi / 2  # base direction in the thigh, from the knee
    area_a: float = 0.25 * math.pi * 0.020**2  # cap-side piston area, m^2
    area_b: float = 0.25 * math.pi * (0.020**2 - 0.010**2)  # rod-side annulus, m^2
    supply_pressure: float = 16.0e6  # Pa: the force colour scale is supply_pressure * area_a
    carriage_height: float = 0.5  # world z of the rig's x carriage (drawing)
    obstacles: tuple[tuple[float, float, float], ...] = ()
    # Drawing only.
    cylinder_radius: float = 0.008
    cylinder_offset_y: float = -0.045  # cylinders drawn in front of the links (towards -y)
    hip_half_size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    carriage_half_size: tuple[float, float, float] = (0.08, 0.04, 0.02)

    @classmethod
    def from_config(cls, leg: Any, **overrides: Any) -> LegGeometry:
        """From a ``LegTaskConfig`` (``model``: ``LegConfig``, ``hydraulics``: ``HydraulicConfig``,
        ``obstacles``) or a bare ``LegConfig``."""
        model = getattr(leg, "model", leg)
        values: dict[str, Any] = {}
        for name in ("thigh_length", "shank_length", "thigh_radius", "shank_radius",
                     "foot_radius", "hip_cylinder_a", "hip_cylinder_b", "hip_cylinder_phi0",
                     "hip_cylinder_mount", "knee_cylinder_a", "knee_cylinder_b",
                     "knee_cylinder_phi0", "knee_cylinder_mount"):
            if hasattr(model, name):
                values[name] = float(getattr(model, name))
        if hasattr(model, "stance_hip_height"):
            values["carriage_height"] = float(model.stance_hip_height()) + 0.1  # as in leg_mjcf
        hydraulics = getattr(leg, "hydraulics", None)
        if hydraulics is not None:
            values.update(area_a=float(hydraulics.AA), area_b=float(hydraulics.AB),
                          supply_pressure=float(hydraulics.supply_pressure))
        if getattr(leg, "obstacles", None):
            values["obstacles"] = tuple(tuple(float(v) for v in box) for box in leg.obstacles)
        values.update(overrides)
        return cls(**values)

    def points(self, hip_position: Any, joint_angles: Any) -> dict[str, np.ndarray]:
        """World (x, z) points, each ``(n, 2)``, of ``hip_position`` (n, 2) and ``joint_angles`` (n, 2).

        Keys: ``hip``, ``knee`` = hip + L1 (sin q1, -cos q1), ``foot`` = hip +
        ``kinematics.forward_kinematics(q1, q2)``, and the four cylinder sites of ``leg_mjcf``:
        ``hip_cylinder_base`` (on the hip body, which does not turn: a (cos m, sin m) from the
        hip), ``hip_cylinder_eye`` (on the thigh: b (cos(m + phi0), sin(m + phi0)) turned by q1),
        ``knee_cylinder_base`` (on the thigh: a (cos m, sin m) from the knee, turned by q1) and
        ``knee_cylinder_eye`` (on the shank: b (cos(m + phi0), sin(m + phi0)) from the knee,
        turned by q1 + q2). A positive angle turns counter-clockwise in (x, z), as in the MJCF
        (hinges about -y).
        """
        from hydraulic_hop.kinematics import forward_kinematics

        hip = np.asarray(hip_position, dtype=np.float64).reshape(-1, 2)
        q = np.asarray(joint_angles, dtype=np.float64).reshape(-1, 2)
        q1, q2 = q[:, 0], q[:, 1]
        l1, l2 = self.thigh_length, self.shank_length

        def turned(angle: np.ndarray, px: float, pz: float) -> np.ndarray:
            c, s = np.cos(angle), np.sin(angle)
            return np.stack([px * c - pz * s, px * s + pz * c], axis=1)

        def polar(radius: float, angle: float) -> tuple[float, float]:
            return radius * math.cos(angle), radius * math.sin(angle)

        knee = hip + l1 * np.stack([np.sin(q1), -np.cos(q1)], axis=1)
        fx, fz = forward_kinematics(q1, q2, l1=l1, l2=l2)
        foot = hip + np.stack([fx, fz], axis=1)
        hip_base = hip + np.array(polar(self.hip_cylinder_a, self.hip_cylinder_mount))
        hx, hz = polar(self.hip_cylinder_b, self.hip_cylinder_mount + self.hip_cylinder_phi0)
        hip_eye = hip + turned(q1, hx, hz)
        kx, kz = polar(self.knee_cylinder_a, self.knee_cylinder_mount)
        knee_base = hip + turned(q1, kx, kz - l1)
        ex, ez = polar(self.knee_cylinder_b, self.knee_cylinder_mount + self.knee_cylinder_phi0)
        knee_eye = knee + turned(q1 + q2, ex, ez)
        return {"hip": hip, "knee": knee, "foot": foot,
                "hip_cylinder_base": hip_base, "hip_cylinder_eye": hip_eye,
                "knee_cylinder_base": knee_base, "knee_cylinder_eye": knee_eye}

    def cylinder_forces(self, pressure_a: Any, pressure_b: Any) -> np.ndarray:
        """Hydraulic forces pA AA - pB AB [N] (positive extending; seal friction left out)."""
        return (np.asarray(pressure_a, dtype=np.float64) * self.area_a
                - np.asarray(pressure_b, dtype=np.float64) * self.area_b)


class LegSubstepRecorder:
    """Samples a leg env's physics every ``every`` physics substeps while episodes run.

    The leg env reports its signals once per decision (every 50 ms by default); this records
    them between decisions too, without changing what the env computes::

        with LegSubstepRecorder(env, every=2) as recorder:   # every 2 x 0.5 ms
            rollout = run_episode(env, policy)
        arrays = leg_episode_arrays(rollout, decision_period, substeps=recorder.arrays())

    While installed it shadows three methods on the instances of the env's dm_control
    ``Environment`` (``reset``, ``step``) and its ``HydraulicLegPhysics`` (``step``): each
    decision's ``physics.step(n)`` runs as ``n`` calls of ``physics.step(1)`` with a sample after
    every ``every``-th, the same end-of-episode check after each substep, and the decision's
    mean supply flow put back (summed in the same order, so the observations, rewards and
    metrics are bit-identical to an unrecorded rollout: tests check it). Physics steps outside
    ``Environment.step`` (the settling in the first reset) run untouched. Samples restart at
    every reset; :meth:`arrays` holds those of the last episode: ``time`` (s since its reset, from
    MuJoCo's clock), the :data:`LEG_STATE_KEYS` (instantaneous supply flows), ``cylinder_force``
    (the force applied to MuJoCo, friction included) and ``decision_time`` (the end of each
    decision: an episode ends at the substep where a rule fires, so the last one is short).
    """

    def __init__(self, env: Any, every: int = 2) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every={every!r} must be a positive number of physics substeps")
        self.every = every
        self.environment = _dm_environment(env)
        self.physics = self.environment.physics
        for name in ("cylinders", "stop_check", "reference", "foot_height", "supply_flow"):
            if not hasattr(self.physics, name):
                raise TypeError(f"{type(self.physics).__name__} is not the hydraulic leg's physics"
                                f" (no {name!r})")
        self._installed = False
        self._active = False
        self._originals: tuple[Any, Any, Any] | None = None
        self._clear(0.0)

    # -- install / remove ------------------------------------------------------------------------
    def __enter__(self) -> LegSubstepRecorder:
        self.install()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.remove()

    def install(self) -> None:
        if self._installed:
            return
        env, physics = self.environment, self.physics
        self._originals = (env.reset, env.step, physics.step)
        env.reset, env.step, physics.step = self._reset, self._step, self._physics_step
        self._installed = True

    def remove(self) -> None:
        if not self._installed:
            return
        for obj, name in ((self.environment, "reset"), (self.environment, "step"),
                          (self.physics, "step")):
            obj.__dict__.pop(name, None)
        self._installed = False

    # -- the shadowing methods ---------------------------------------------------------------------
    def _reset(self, *args: Any, **kwargs: Any) -> Any:
        timestep = self._originals[0](*args, **kwargs)
        self._clear(float(self.physics.data.time))
        self._sample()
        return timestep

    def _step(self, action: Any) -> Any:
        self._active = True
        try:
            timestep = self._originals[1](action)
        finally:
            self._active = False
        now = float(self.physics.data.time) - self._t0
        if not self._samples["time"] or self._samples["time"][-1] != now:
            self._sample()
        self._decision_time.append(now)
        return timestep

    def _physics_step(self, nstep: int = 1) -> None:
        step = self._originals[2]
        if not self._active:
            return step(nstep)
        physics = self.physics
        flow_sum = np.zeros(2)
        done = 0
        for _ in range(int(nstep)):
            step(1)
            if physics.diverged:  # step() flagged it and returned: leave the signals as they are
                return None
            flow_sum += physics.supply_flow  # one substep: its own flow, as step(n) sums them
            done += 1
            self._count += 1
            if self._count % self.every == 0:
                self._sample()
            if not np.all(np.isfinite(physics.data.qpos)):
                break
            if physics.stop_check is not None and physics.stop_check():
                break
        physics.supply_flow = flow_sum / max(done, 1)
        return None

    # -- samples -----------------------------------------------------------------------------------
    def _clear(self, t0: float) -> None:
        self._t0 = t0
        self._count = 0
        self._samples: dict[str, list[Any]] = {k: [] for k in ("time", *LEG_STATE_KEYS,
                                                               "cylinder_force")}
        self._decision_time: list[float] = []

    def _sample(self) -> None:
        p = self.physics
        foot = p.foot_position()
        s = self._samples
        s["time"].append(float(p.data.time) - self._t0)
        s["hip_position"].append(p.hip_position())
        s["joint_angles"].append(p.joint_angles())
        s["foot_position"].append(np.array([foot[0] - p.start_x, p.foot_height()]))
        s["reference_position"].append(np.asarray(p.reference()[0], dtype=np.float64))
        s["cylinder_length"].append(p.cylinder_lengths())
        s["cylinder_velocity"].append(p.cylinder_velocities())
        s["pressure_a"].append(np.array(p.cylinders.pressure_a, dtype=np.float64))
        s["pressure_b"].append(np.array(p.cylinders.pressure_b, dtype=np.float64))
        s["valve_command"].append(np.array(p.valve_command, dtype=np.float64))
        s["supply_flow"].append(np.maximum(p.cylinders.supply_flow, 0.0) * _M3S_TO_LPS)
        s["cylinder_force"].append(p.cylinder_forces())

    def arrays(self) -> dict[str, np.ndarray]:
        """The last episode's samples (see the class docstring)."""
        out = {"time": np.array(self._samples["time"], dtype=np.float64)}
        for key, values in self._samples.items():
            if key != "time":
                out[key] = np.array(values, dtype=np.float64).reshape(-1, 2)
        out["decision_time"] = np.array(self._decision_time, dtype=np.float64)
        return out


def _dm_environment(env: Any) -> Any:
    """The dm_control ``Environment`` under a TorchRL env (``TransformedEnv`` / ``DMControlWrapper``)."""
    from dm_control.rl.control import Environment

    seen = env
    for _ in range(16):
        if isinstance(seen, Environment):
            return seen
        inner = getattr(seen, "base_env", None)  # TransformedEnv
        if inner is None or inner is seen:
            inner = getattr(seen, "_env", None)  # DMControlWrapper
        if inner is None:
            break
        seen = inner
    raise TypeError(f"{type(env).__name__} does not wrap a dm_control environment")


def replay_leg_substeps(task_cfg: Any, episode: Any, every: int = 2
                        ) -> dict[str, np.ndarray] | None:
    """Substep samples (:meth:`LegSubstepRecorder.arrays`) of a finished leg episode, by replaying
    its actions in a fresh env of ``task_cfg`` (a ``TaskConfig``): leg episodes start from the
    same settled state, so the replay repeats the episode exactly. Returns ``None``, with a
    ``RuntimeWarning``, when the replay does not reproduce the episode's observations and
    rewards, or fails (then record at the decision rate).
    """
    import torch

    from hydraulic_hop.envs import make_env_from_config
    from hydraulic_hop.rollouts import run_episode

    actions = episode["action"].reshape(-1, episode["action"].shape[-1]).clone()

    def replay(td: Any) -> Any:
        k = int(td["step_count"].reshape(-1)[0])
        return td.set("action", actions[min(k, actions.shape[0] - 1)])

    try:
        env = make_env_from_config(task_cfg)
        try:
            with LegSubstepRecorder(env, every=every) as recorder:
                again = run_episode(env, replay, max_steps=int(actions.shape[0]))
        finally:
            env.close()
    except Exception as err:  # the recording must not cost the run: fall back, say why
        warnings.warn(f"replaying the leg episode failed ({type(err).__name__}: {err}); "
                      "recording it at the decision rate", RuntimeWarning, stacklevel=2)
        return None
    keys = [("next", k) for k in ("foot_position", "pressure_a", "pressure_b", "reward")]
    same = again.shape == episode.shape and all(torch.equal(again[k], episode[k]) for k in keys)
    if not same:
        warnings.warn("replaying the leg episode did not reproduce it; recording it at the "
                      "decision rate", RuntimeWarning, stacklevel=2)
        return None
    return recorder.arrays()


def leg_episode_arrays(episode: Any, decision_period: float,
                       substeps: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The arrays :func:`log_leg_episode` draws, from a leg rollout tensordict (``run_episode``).

    Without ``substeps``: the states (:data:`LEG_STATE_KEYS`, ``(n + 1, 2)``) are the reset
    observation followed by the ``n`` step observations, at ``time = decision_period * [0, 1,
    ..., n]``: the env's own decision rate (the last step of an episode may really be shorter:
    episodes end at the substep where a rule fires). With ``substeps`` (a
    :meth:`LegSubstepRecorder.arrays` of the same episode) the states are its samples, at their
    own times. Either way the reward terms (:data:`LEG_REWARD_KEYS`, ``(n,)``) come from the
    rollout, one per decision, at ``reward_time``.
    """
    n = int(episode.shape[-1])
    nxt = episode["next"]

    def numpy(value: Any) -> np.ndarray:
        return _to_numpy(value).astype(np.float64)

    if substeps is None:
        arrays = {"time": float(decision_period) * np.arange(n + 1, dtype=np.float64)}
        for key, width in LEG_STATE_KEYS.items():
            first = numpy(episode[key][..., 0, :]).reshape(1, width)
            arrays[key] = np.concatenate([first, numpy(nxt[key]).reshape(n, width)])
        arrays["reward_time"] = arrays["time"][1:].copy()
    else:
        decisions = np.asarray(substeps["decision_time"], dtype=np.float64)
        if decisions.shape != (n,):
            raise ValueError(f"substeps hold {decisions.shape[0]} decisions, the rollout {n}: "
                             "record the same episode")
        arrays = {k: np.array(v, dtype=np.float64) for k, v in substeps.items()
                  if k != "decision_time"}
        arrays["reward_time"] = decisions
    for key in LEG_REWARD_KEYS:
        arrays[key] = numpy(nxt[key]).reshape(n)
    return arrays


def leg_view_eye(episodes: Mapping[str, Any] | Sequence[Mapping[str, Any]],
                 geometry: LegGeometry | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A side-view camera ``(position, look_target)`` that frames a leg episode (or a list of
    them: hip, foot, obstacles, ground), for :func:`default_blueprint`'s ``eye``: from -y,
    slightly above, looking +y."""
    geo = LegGeometry() if geometry is None else geometry
    if isinstance(episodes, Mapping):
        episodes = [episodes]
    parts = []
    for episode in episodes:
        data = _validate_leg_episode(episode)
        pts = geo.points(data["hip_position"], data["joint_angles"])
        parts += [pts["hip"], pts["foot"], pts["hip_cylinder_base"], [[pts["hip"][0, 0], 0.0]]]
    if not parts:
        raise ValueError("leg_view_eye needs at least one episode")
    xz = np.concatenate(parts)
    for x, height, width in geo.obstacles:
        xz = np.concatenate([xz, [[x - width / 2, height], [x + width / 2, 0.0]]])
    lo, hi = xz.min(axis=0), xz.max(axis=0)
    center = 0.5 * (lo + hi)
    extent = max(float(hi[0] - lo[0]), float(hi[1] - lo[1]) * 1.6, 1.0)
    distance = 1.1 * extent + 0.4
    target = np.array([center[0], 0.0, center[1]])
    return target + np.array([0.0, -distance, 0.12 * distance]), target


def log_leg_episode(
    rec: rr.RecordingStream,
    episode: Mapping[str, Any],
    *,
    prefix: str = "eval",
    geometry: LegGeometry | None = None,
    target: Sequence[float] = (),
    time_offset: float = 0.0,
    path_period: float = 0.01,
) -> None:
    """Draw a hydraulic-leg episode in 3D and plot its signals, on the duration timeline ``sim_time``.

    ``episode`` is what :func:`leg_episode_arrays` returns: ``time`` ``(m,)`` seconds and the
    :data:`LEG_STATE_KEYS` arrays ``(m, 2)`` at those times (optionally ``cylinder_force``
    ``(m, 2)`` N; else pA AA - pB AB), ``reward_time`` ``(n,)`` and the :data:`LEG_REWARD_KEYS`
    arrays ``(n,)`` at those times. ``rec`` may be a :class:`RerunLogger`. ``target`` is the
    task's ``[h]`` or ``[h, d]`` (drawn as an apex line and a landing mark); ``time_offset`` (s)
    shifts the episode on ``sim_time`` (to play several back to back); the foot and reference
    paths are redrawn every ``path_period`` seconds (or every sample, if samples are further
    apart). A missing key, a wrong shape or a non-finite value raises ``ValueError`` naming it.

    Geometry comes from the logged hip position and joint angles through
    :meth:`LegGeometry.points` (``kinematics.forward_kinematics``); nothing is exaggerated.
    Entities (x forward, z up, the leg in the y = 0 plane):

    * ``<prefix>/world``: ``ViewCoordinates.RIGHT_HAND_Z_UP`` (static);
      ``<prefix>/world/ground`` (box, top at z = 0, over the episode's x range) and
      ``<prefix>/world/obstacles`` (boxes), static; ``<prefix>/world/target``: the apex target
      height (line) and, for ``[h, d]``, the landing target on the ground (static).
    * ``<prefix>/world/leg/rig``: the x carriage (at its fixed height) and the hip assembly
      (boxes), ``<prefix>/world/leg/slider``: the vertical slide between them;
      ``<prefix>/world/leg/thigh`` (hip -> knee) and ``<prefix>/world/leg/shank`` (knee -> foot):
      two-point line strips as thick as the links; ``<prefix>/world/leg/joints``: hip and knee
      points; ``<prefix>/world/leg/foot``: the foot sphere (a point of the foot's radius).
    * ``<prefix>/world/leg/hip_cylinder``, ``<prefix>/world/leg/knee_cylinder``: line base ->
      rod eye between the MJCF sites (drawn ``cylinder_offset_y`` in front of the links),
      coloured by the cylinder force: red pushing (extending), blue pulling, grey near zero,
      full colour at supply pressure times the cap area.
    * ``<prefix>/world/foot_reference``: the planned foot position, hip + ``reference_position``
      (the quintic's state at that time); ``<prefix>/world/reference_path`` and
      ``<prefix>/world/foot_path``: the planned and the actual foot paths up to that time.
    * ``<prefix>/signals/...`` (``rr.Scalars``): ``foot/x``, ``foot/height`` and
      ``foot_reference/x``, ``foot_reference/height`` (x of the foot centre from the start,
      height of the foot's lowest point above the ground), ``joint_angle/{hip,knee}`` (rad),
      ``cylinder_length/{hip,knee}`` (m), ``cylinder_velocity/{hip,knee}`` (m/s),
      ``pressure/{hip,knee}_{a,b}`` (MPa), ``cylinder_force/{hip,knee}`` (kN),
      ``valve_command/{hip,knee}``, ``supply_flow/{hip,knee}`` (L/s),
      ``reward/{height,distance,flow,total}`` (one value per decision).

    Everything goes out with ``rec.send_columns``, so ``rec``'s time cursor is left untouched.
    """
    if isinstance(getattr(rec, "experiment", None), rr.RecordingStream):
        rec = rec.experiment  # a RerunLogger
    if not isinstance(rec, rr.RecordingStream):
        raise TypeError(f"rec must be an rr.RecordingStream, got {type(rec).__name__}")
    prefix = _clean_path(prefix, "prefix")
    geo = LegGeometry() if geometry is None else geometry
    data = _validate_leg_episode(episode)
    t = data["time"] + float(time_offset)
    n = t.shape[0]
    states = [_sim_time(t)]
    decisions = [_sim_time(data["reward_time"] + float(time_offset))]
    world = f"{prefix}/world"
    pts = geo.points(data["hip_position"], data["joint_angles"])

    def xyz(xz: np.ndarray, y: float = 0.0) -> np.ndarray:
        return np.stack([xz[:, 0], np.full(xz.shape[0], y), xz[:, 1]], axis=1)

    # -- static scene
    rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    xs = np.concatenate([pts["foot"][:, 0], pts["hip_cylinder_base"][:, 0],
                         [x + s * w / 2 for x, _, w in geo.obstacles for s in (-1, 1)]])
    x_lo, x_hi = float(xs.min()) - 0.4, float(xs.max()) + 0.4
    rec.log(f"{world}/ground", rr.Boxes3D(
        centers=[[(x_lo + x_hi) / 2, 0.0, -0.005]], sizes=[[x_hi - x_lo, 0.6, 0.01]],
        colors=[[110, 110, 110]], fill_mode="solid"), static=True)
    if geo.obstacles:
        rec.log(f"{world}/obstacles", rr.Boxes3D(
            centers=[[x, 0.0, h / 2] for x, h, _ in geo.obstacles],
            sizes=[[w, 0.6, h] for _, h, w in geo.obstacles],
            colors=[[205, 130, 50]], fill_mode="solid"), static=True)
    target = [float(v) for v in target]
    if target:
        x0 = float(pts["foot"][0, 0])
        strips = [[[x0 - 0.3, 0.0, target[0]], [x0 + 0.3, 0.0, target[0]]]]
        labels = [f"apex target {target[0]:.2f} m"]
        if len(target) > 1:
            xd = x0 + target[1]
            strips.append([[xd, -0.15, 0.002], [xd, 0.15, 0.002]])
            labels.append(f"landing target {target[1]:.2f} m")
        rec.log(f"{world}/target", rr.LineStrips3D(strips, radii=0.004, colors=[[40, 170, 70]],
                                                   labels=labels), static=True)

    # -- the leg
    hip, knee, foot = pts["hip"], pts["knee"], pts["foot"]
    carriage = np.stack([hip[:, 0], np.full(n, geo.carriage_height)], axis=1)
    rec.log(f"{world}/leg/rig", rr.Boxes3D.from_fields(
        half_sizes=[geo.carriage_half_size, geo.hip_half_size],
        colors=[[150, 150, 165], [75, 75, 130]], fill_mode="solid"), static=True)
    rec.send_columns(f"{world}/leg/rig", indexes=states, columns=rr.Boxes3D.columns(
        centers=np.stack([xyz(carriage), xyz(hip)], axis=1).reshape(2 * n, 3)).partition(
        np.full(n, 2)))
    rec.log(f"{world}/leg/slider", rr.LineStrips3D.from_fields(radii=[0.006],
                                                               colors=[[150, 150, 165]]),
            static=True)
    rec.send_columns(f"{world}/leg/slider", indexes=states, columns=rr.LineStrips3D.columns(
        strips=np.stack([xyz(carriage), xyz(hip)], axis=1)))
    for name, a, b, radius, color in (("thigh", hip, knee, geo.thigh_radius, [150, 155, 180]),
                                      ("shank", knee, foot, geo.shank_radius, [120, 125, 150])):
        rec.log(f"{world}/leg/{name}", rr.LineStrips3D.from_fields(radii=[radius], colors=[color]),
                static=True)
        rec.send_columns(f"{world}/leg/{name}", indexes=states, columns=rr.LineStrips3D.columns(
            strips=np.stack([xyz(a), xyz(b)], axis=1)))
    rec.log(f"{world}/leg/joints", rr.Points3D.from_fields(radii=[0.012], colors=[[40, 40, 40]]),
            static=True)
    rec.send_columns(f"{world}/leg/joints", indexes=states, columns=rr.Points3D.columns(
        positions=np.stack([xyz(hip, -0.03), xyz(knee, -0.03)], axis=1).reshape(2 * n, 3)
    ).partition(np.full(n, 2)))
    rec.log(f"{world}/leg/foot", rr.Points3D.from_fields(radii=[geo.foot_radius],
                                                         colors=[[25, 25, 25]]), static=True)
    rec.send_columns(f"{world}/leg/foot", indexes=states,
                     columns=rr.Points3D.columns(positions=xyz(foot)))

    forces = data.get("cylinder_force")
    if forces is None:
        forces = geo.cylinder_forces(data["pressure_a"], data["pressure_b"])  # (m, 2)
    scale = geo.supply_pressure * geo.area_a
    for j, joint in enumerate(_JOINTS):
        entity = f"{world}/leg/{joint}_cylinder"
        base = xyz(pts[f"{joint}_cylinder_base"], geo.cylinder_offset_y)
        eye = xyz(pts[f"{joint}_cylinder_eye"], geo.cylinder_offset_y)
        rec.log(entity, rr.LineStrips3D.from_fields(radii=[geo.cylinder_radius]), static=True)
        rec.send_columns(entity, indexes=states, columns=rr.LineStrips3D.columns(
            strips=np.stack([base, eye], axis=1), colors=force_colors(forces[:, j], scale)))

    # -- planned reference and paths
    reference = hip + data["reference_position"]
    rec.log(f"{world}/foot_reference", rr.Points3D.from_fields(radii=[0.012],
                                                               colors=[[40, 170, 70]]), static=True)
    rec.send_columns(f"{world}/foot_reference", indexes=states,
                     columns=rr.Points3D.columns(positions=xyz(reference, -0.01)))
    rows = _path_rows(data["time"], path_period)
    path_times = [_sim_time(t[rows])]
    for name, path, color in (("reference_path", reference, [40, 170, 70]),
                              ("foot_path", foot, [230, 150, 30])):
        points = xyz(path, -0.01)[rows]
        rec.log(f"{world}/{name}", rr.LineStrips3D.from_fields(radii=[0.004], colors=[color]),
                static=True)
        rec.send_columns(f"{world}/{name}", indexes=path_times, columns=rr.LineStrips3D.columns(
            strips=[points[: k + 1] for k in range(rows.size)]))

    # -- time series
    signals = f"{prefix}/signals"
    x0 = float(foot[0, 0]) - float(data["foot_position"][0, 0])  # the env's start x
    reference_height = reference[:, 1] - geo.foot_radius
    series: list[tuple[str, str, np.ndarray, list[Any]]] = [
        ("foot/x", "foot x [m]", data["foot_position"][:, 0], states),
        ("foot/height", "foot height [m]", data["foot_position"][:, 1], states),
        ("foot_reference/x", "reference x [m]", reference[:, 0] - x0, states),
        ("foot_reference/height", "reference height [m]", reference_height, states),
    ]
    for j, joint in enumerate(_JOINTS):
        series += [
            (f"joint_angle/{joint}", f"{joint} angle [rad]", data["joint_angles"][:, j], states),
            (f"cylinder_length/{joint}", f"{joint} length [m]", data["cylinder_length"][:, j],
             states),
            (f"cylinder_velocity/{joint}", f"{joint} velocity [m/s]",
             data["cylinder_velocity"][:, j], states),
            (f"pressure/{joint}_a", f"{joint} pA [MPa]", data["pressure_a"][:, j] / 1e6, states),
            (f"pressure/{joint}_b", f"{joint} pB [MPa]", data["pressure_b"][:, j] / 1e6, states),
            (f"cylinder_force/{joint}", f"{joint} force [kN]", forces[:, j] / 1e3, states),
            (f"valve_command/{joint}", f"{joint} valve", data["valve_command"][:, j], states),
            (f"supply_flow/{joint}", f"{joint} supply flow [L/s]", data["supply_flow"][:, j],
             states),
        ]
    for key in LEG_REWARD_KEYS:
        name = "total" if key == "reward" else key.removeprefix("reward_")
        series.append((f"reward/{name}", f"reward {name}", data[key], decisions))
    for path, label, values, index in series:
        rec.log(f"{signals}/{path}", rr.SeriesLines(names=label), static=True)
        rec.send_columns(f"{signals}/{path}", indexes=index,
                         columns=rr.Scalars.columns(scalars=values))


def force_colors(force: Any, scale: float) -> np.ndarray:
    """RGB ``uint8`` per force: grey at 0, red towards +scale (pushing), blue towards -scale."""
    f = np.clip(np.asarray(force, dtype=np.float64) / float(scale), -1.0, 1.0)[:, None]
    grey = np.array([170.0, 170.0, 170.0])
    red = np.array([220.0, 30.0, 30.0])
    blue = np.array([30.0, 80.0, 220.0])
    mix = np.where(f >= 0, grey + f * (red - grey), grey - f * (blue - grey))
    return np.rint(mix).astype(np.uint8)


def _path_rows(time: np.ndarray, period: float) -> np.ndarray:
    """Indices of the samples at which the paths are redrawn: about every ``period`` s, and the last."""
    if time.size < 2:
        return np.arange(time.size)
    step = max(1, int(round(period / max(float(np.median(np.diff(time))), 1e-12))))
    rows = np.arange(0, time.size, step)
    return rows if rows[-1] == time.size - 1 else np.append(rows, time.size - 1)


def _sim_time(t: np.ndarray) -> rr.TimeColumn:
    ns = np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(SIM_TIMELINE, duration=ns.astype("timedelta64[ns]"))


def _validate_leg_episode(episode: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(episode, Mapping):
        raise ValueError(f"episode must be a mapping of arrays, got {type(episode).__name__}")
    needed = ("time", *LEG_STATE_KEYS, "reward_time", *LEG_REWARD_KEYS)
    optional = ("cylinder_force",)
    data: dict[str, np.ndarray] = {}
    for key in (*needed, *optional):
        if key not in episode:
            if key in optional:
                continue
            raise ValueError(f"episode is missing key {key!r} (needs {list(needed)})")
        try:
            arr = _to_numpy(episode[key]).astype(np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"episode[{key!r}] is not numeric: {err}") from err
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"episode[{key!r}] has non-finite values")
        data[key] = arr
    for key in ("time", "reward_time"):
        if data[key].ndim != 1:
            raise ValueError(f"episode[{key!r}] must be 1-D, got shape {data[key].shape}")
    m, n = data["time"].shape[0], data["reward_time"].shape[0]
    if m < 1:
        raise ValueError("episode['time'] is empty")
    for key in (*LEG_STATE_KEYS, *(k for k in optional if k in data)):
        if data[key].shape != (m, 2):
            raise ValueError(f"episode[{key!r}] has shape {data[key].shape}, expected ({m}, 2)"
                             " (one row per entry of episode['time'])")
    for key in LEG_REWARD_KEYS:
        if data[key].shape != (n,):
            raise ValueError(f"episode[{key!r}] has shape {data[key].shape}, expected ({n},)"
                             " (one value per entry of episode['reward_time'])")
    return data


# ----------------------------------------------------------------------------------------------
# Read-back


def read_recording(
    path: str | Path,
    entity: str | Iterable[str] | None = None,
    *,
    timeline: str | None = None,
) -> dict[str, Any]:
    """Summarise an ``.rrd`` file with ``rerun.chunk.RrdReader`` (works with or without footer).

    Returns a dict with

    * ``application_id``, ``recording_id``: of the (first) recording store;
    * ``entity_paths``: sorted entity paths without the leading ``/`` (e.g. ``"train/loss"``;
      includes Rerun's ``__properties``);
    * ``timelines``: sorted names of all timelines (includes Rerun's ``log_time``);
    * ``has_footer``: ``False`` for a file whose writer was not closed (``store()`` refuses it);
    * ``blueprints``: one dict per blueprint store, in the order they were sent (the viewer
      shows the last one sent as active): ``application_id``, ``recording_id``,
      ``entity_paths`` (``viewport``, ``container/<uuid>``, ``view/<uuid>``...) and ``views``, a
      list of ``{"class_identifier": "3D" | "TimeSeries" | ..., "name", "origin", "contents"}``
      sorted by name;
    * ``series``: for each scalar ``entity`` asked for, ``(time, values)`` sorted by time;
      ``time`` is ``int64`` for a sequence timeline and float seconds for a duration or
      timestamp one; ``values`` is 1-D when each row holds one scalar (else 2-D).
      ``timeline=None`` picks the entity's only timeline other than ``log_time``/``log_tick``.
    """
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        # A file without footer makes the reader warn; we report ``has_footer`` instead.
        warnings.filterwarnings("ignore", message=".*no footer.*")
        reader = RrdReader(path)
        try:
            reader.store()
            has_footer = True
        except (RuntimeError, ValueError):
            has_footer = False
        recordings = reader.recordings()
        if not recordings:
            raise ValueError(f"{path}: no recording store in the file")
        chunks = list(reader.stream(store=recordings[0]))
        blueprints = [_read_blueprint(reader, bp) for bp in reader.blueprints()]
        # In the order they were sent (row ids are time-ordered TUIDs): the viewer shows the last.
        blueprints.sort(key=lambda bp: bp.pop("_first_row"))

    wanted = [] if entity is None else [entity] if isinstance(entity, str) else list(entity)
    wanted_paths = {"/" + _clean_path(e, "entity"): e for e in wanted}
    entity_paths: set[str] = set()
    timelines: set[str] = set()
    parts: dict[str, list[Any]] = {e: [] for e in wanted_paths}
    for chunk in chunks:
        entity_paths.add(chunk.entity_path.lstrip("/"))
        timelines.update(chunk.timeline_names)
        if chunk.entity_path in wanted_paths and not chunk.is_static:
            batch = chunk.to_record_batch()
            if _SCALAR_COLUMN in batch.schema.names:
                parts[chunk.entity_path].append(batch)

    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for ep, name in wanted_paths.items():
        if not parts[ep]:
            raise KeyError(f"{path}: no scalar data at entity {name!r}")
        series[name] = _scalar_series(parts[ep], timeline, name)

    rec = recordings[0]
    return {
        "application_id": rec.application_id,
        "recording_id": rec.recording_id,
        "entity_paths": sorted(entity_paths),
        "timelines": sorted(timelines),
        "has_footer": has_footer,
        "blueprints": blueprints,
        "series": series,
    }


def _scalar_series(batches: list[Any], timeline: str | None, name: str) -> tuple[np.ndarray, np.ndarray]:
    import pyarrow as pa

    if timeline is None:
        candidates = set.intersection(*(_index_names(b) for b in batches)) - _RERUN_TIMELINES
        if len(candidates) != 1:
            raise ValueError(
                f"entity {name!r} has timelines {sorted(candidates)}; pass timeline= to pick one"
            )
        timeline = candidates.pop()
    times, values, counts = [], [], []
    for batch in batches:
        if timeline not in batch.schema.names:
            raise ValueError(f"entity {name!r} has no timeline {timeline!r}")
        col = batch.column(timeline)
        if pa.types.is_integer(col.type):
            times.append(col.to_numpy(zero_copy_only=False).astype(np.int64))
        else:  # duration / timestamp in ns -> float seconds
            times.append(col.cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9)
        scal = batch.column(_SCALAR_COLUMN)
        counts.append(scal.value_lengths().fill_null(0).to_numpy(zero_copy_only=False))
        values.append(scal.flatten().to_numpy(zero_copy_only=False).astype(np.float64))
    t = np.concatenate(times)
    per_row = np.concatenate(counts)
    v = np.concatenate(values)
    if np.all(per_row == 1):
        vals = v
    elif per_row.size and np.all(per_row == per_row[0]):
        vals = v.reshape(-1, int(per_row[0]))
    else:
        raise ValueError(f"entity {name!r} has rows with different numbers of scalars")
    order = np.argsort(t, kind="stable")
    return t[order], vals[order]


def _index_names(batch: Any) -> set[str]:
    names = set()
    for field in batch.schema:
        meta = field.metadata or {}
        if meta.get(b"rerun:kind") == b"index":
            names.add(field.name)
    return names


def _read_blueprint(reader: Any, store: Any) -> dict[str, Any]:
    def first(batch: Any, column: str) -> Any:
        if column not in batch.schema.names:
            return None
        cell = batch.column(column).to_pylist()[-1]
        return cell[0] if isinstance(cell, list) and len(cell) == 1 else cell

    paths: set[str] = set()
    views: dict[str, dict[str, Any]] = {}
    queries: dict[str, Any] = {}
    first_row = b"\xff" * 16
    for chunk in reader.stream(store=store):
        path = chunk.entity_path.lstrip("/")
        paths.add(path)
        batch = chunk.to_record_batch()
        if _ROW_ID_COLUMN in batch.schema.names and batch.num_rows:
            first_row = min(first_row, min(batch.column(_ROW_ID_COLUMN).to_pylist()))
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            views[path] = {
                "class_identifier": first(batch, "ViewBlueprint:class_identifier"),
                "name": first(batch, "ViewBlueprint:display_name"),
                "origin": first(batch, "ViewBlueprint:space_origin"),
            }
        if "ViewContents:query" in batch.schema.names:
            queries[path.rsplit("/", 1)[0]] = batch.column("ViewContents:query").to_pylist()[-1]
    for path, view in views.items():
        view["contents"] = queries.get(path)
    return {
        "application_id": store.application_id,
        "recording_id": store.recording_id,
        "entity_paths": sorted(paths),
        "views": sorted(views.values(), key=lambda v: (str(v["name"]), str(v["origin"]))),
        "_first_row": first_row,
    }


# ----------------------------------------------------------------------------------------------
# Helpers


def _clean_path(name: str, what: str) -> str:
    if not isinstance(name, str):
        raise TypeError(f"{what} must be a string, got {type(name).__name__}")
    cleaned = name.strip("/")
    if not cleaned:
        raise ValueError(f"{what}={name!r} must contain something other than '/'")
    return cleaned


def _to_numpy(data: Any) -> np.ndarray:
    if hasattr(data, "detach"):  # torch.Tensor without importing torch here
        data = data.detach().cpu().numpy()
    return np.asarray(data)


def _as_float(value: Any, name: str) -> float:
    arr = _to_numpy(value)
    if arr.size != 1:
        raise ValueError(f"log_scalar({name!r}): expected one number, got shape {arr.shape}")
    return float(arr.reshape(()))


def _to_yaml(cfg: Any) -> str:
    from omegaconf import DictConfig, OmegaConf

    try:
        if isinstance(cfg, DictConfig):
            node = cfg
        elif dataclasses.is_dataclass(cfg) or isinstance(cfg, Mapping):
            node = OmegaConf.create(cfg if not isinstance(cfg, Mapping) else dict(cfg))
        else:
            raise TypeError(f"log_hparams expects a dict, DictConfig or dataclass, got {type(cfg).__name__}")
        try:
            return OmegaConf.to_yaml(node, resolve=True)
        except Exception:  # unresolvable interpolation or missing value: show it as written
            return OmegaConf.to_yaml(node, resolve=False)
    except TypeError:
        raise
    except Exception:  # values OmegaConf cannot hold (tensors, paths...): plain text
        return _plain_yaml(cfg)


def _plain_yaml(obj: Any, indent: int = 0) -> str:
    pad = "  " * indent
    if isinstance(obj, Mapping):
        lines = []
        for key, val in obj.items():
            if isinstance(val, Mapping) and val:
                lines.append(f"{pad}{key}:\n{_plain_yaml(val, indent + 1)}")
            else:
                lines.append(f"{pad}{key}: {val!r}")
        return "\n".join(lines)
    return f"{pad}{obj!r}"

