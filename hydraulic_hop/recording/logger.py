"""The TorchRL logger :class:`RerunLogger`, which writes ``.rrd`` files.

:class:`RerunLogger` (a ``torchrl.record.loggers.Logger``) owns a private ``rr.RecordingStream``
(never the global one; no viewer is spawned and nothing is sent over the network) whose only sink
is the file ``<log_dir>/<exp_name>.rrd``:

- ``log_scalar``: ``rr.Scalars`` at ``train/<name>``, sequence timeline ``step`` (or the
  logger's ``timeline``: ``frames`` for a run's training recording);
- ``log_series_style``: the legend name, colour and line or point style of ``train/<name>``;
- ``log_histogram``: ``rr.BarChart`` at ``train/hist/<name>``, the same timeline;
- ``log_str``: ``rr.TextLog`` at ``train/text/<name>``, the same timeline;
- ``log_video``: ``rr.Image`` frames at ``video/<name>``, the same plus sequence ``video_frame``;
- ``log_hparams``: ``rr.TextDocument`` (markdown with a YAML block) at ``config``, static.

Rerun also adds its ``log_time`` (wall clock) timeline to rows logged with ``rec.log``, and a
static ``__properties`` entity (the recording's start time and name).

Interrupt safety
----------------
``rr.RecordingStream`` batches rows in a background thread and hands the batches to the file sink
every 200 ms (``RERUN_FLUSH_TICK_SECS``) or 1 MiB. :meth:`RerunLogger.flush` calls the stream's
blocking ``flush()``, which returns once everything logged so far has been written to the file
descriptor (about 1 ms); ``log_scalar`` calls it after every ``flush_every`` scalars, and on the
first scalar that comes ``flush_secs`` or more after the last flush. Whatever was flushed
survives a crash or a ``kill -9`` of the process (not a power loss: there is no fsync). Such a
file has no footer: ``RrdReader(path).stream()`` still reads every chunk in it (with a
``RerunWarning``), ``RrdReader(path).store()`` refuses it, and ``rerun rrd optimize`` can add the
footer afterwards. :meth:`RerunLogger.close` flushes and
disconnects the sink, which writes the footer (chunk manifest).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from torchrl.record.loggers import Logger

from hydraulic_hop.recording._util import (
    STEP_TIMELINE,
    VIDEO_FRAME_TIMELINE,
    _clean_path,
    _to_numpy,
)
from hydraulic_hop.recording.blueprint import default_blueprint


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
        timeline: the sequence timeline of the ``step`` arguments (``"step"``; a run's training
            recording uses ``"frames"``: environment frames).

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
        timeline: str = STEP_TIMELINE,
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
        self.timeline = _clean_path(timeline, "timeline")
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
        """Log ``value`` as ``rr.Scalars`` at ``train/<name>``, on the logger's sequence timeline
        (``step``). A NaN is a gap in the curve (and still a sample: see blueprint.py)."""
        self._check_open()
        entity = f"train/{_clean_path(name, 'name')}"
        rec = self.experiment
        rec.set_time(self.timeline, sequence=self._step(entity, step))
        rec.log(entity, rr.Scalars(_as_float(value, name)))
        self._since_flush += 1
        if (
            self._since_flush >= self.flush_every
            or time.monotonic() - self._last_flush >= self.flush_secs
        ):
            self.flush()

    def log_series_style(self, name: str, *, label: str | None = None,
                         color: Sequence[int] | None = None, points: bool = False,
                         marker: str = "circle", size: float | None = None) -> None:
        """How ``train/<name>`` is drawn, static: a line (``rr.SeriesLines``, width ``size``) or,
        with ``points``, markers (``rr.SeriesPoints``, ``marker`` of ``size``), named
        ``label`` in the legend and the hover text, in ``color`` (RGB)."""
        self._check_open()
        entity = f"train/{_clean_path(name, 'name')}"
        colors = None if color is None else [list(color)]
        sizes = None if size is None else [float(size)]
        names = None if label is None else [label]
        if points:
            style = rr.SeriesPoints(colors=colors, names=names, markers=[marker],
                                    marker_sizes=sizes)
        else:
            style = rr.SeriesLines(colors=colors, names=names, widths=sizes)
        self.experiment.log(entity, style, static=True)

    def log_hparams(self, cfg: Any) -> None:
        """Log a dict, an OmegaConf ``DictConfig`` or a dataclass as YAML (markdown) at
        ``config``."""
        self._check_open()
        text = "# Hyperparameters\n\n```yaml\n" + _to_yaml(cfg).rstrip() + "\n```\n"
        self.experiment.log("config", rr.TextDocument(text, media_type="text/markdown"),
                            static=True)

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
        rec.set_time(self.timeline, sequence=self._step(entity, step))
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
        rec.set_time(self.timeline, sequence=self._step(entity, step))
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
                f"log_video({name!r}): expected a video shaped ((N), T, C, H, W) "
                f"with C in (1, 3, 4), got shape {tuple(frames.shape)}"
            )
        frames = frames.reshape(-1, *frames.shape[-3:])
        if np.issubdtype(frames.dtype, np.floating):
            frames = np.clip(np.rint(frames * 255.0), 0, 255)
        frames = np.moveaxis(frames.astype(np.uint8, copy=False), 1, -1)  # (T, H, W, C)
        if frames.shape[-1] == 1:
            frames = frames[..., 0]
        entity = f"video/{_clean_path(name, 'name')}"
        rec = self.experiment
        rec.set_time(self.timeline, sequence=self._step(entity, step))
        for i, frame in enumerate(frames):
            rec.set_time(VIDEO_FRAME_TIMELINE, sequence=i)
            rec.log(entity, rr.Image(frame))
        rec.disable_timeline(VIDEO_FRAME_TIMELINE)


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
            raise TypeError("log_hparams expects a dict, DictConfig or dataclass, "
                            f"got {type(cfg).__name__}")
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
