"""Small helpers shared by the recording modules: timeline names, path and array checks."""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

STEP_TIMELINE = "step"
#: The training recording's timeline: environment frames (TrainingRecordings, training_blueprint).
FRAMES_TIMELINE = "frames"
SIM_TIMELINE = "sim_time"
VIDEO_FRAME_TIMELINE = "video_frame"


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


def _as_stream(rec: Any) -> rr.RecordingStream:
    """The recording stream of ``rec``: a stream itself, or a RerunLogger's."""
    if isinstance(getattr(rec, "experiment", None), rr.RecordingStream):
        rec = rec.experiment
    if not isinstance(rec, rr.RecordingStream):
        raise TypeError(f"rec must be an rr.RecordingStream, got {type(rec).__name__}")
    return rec


def _sim_time(t: np.ndarray) -> rr.TimeColumn:
    """A ``sim_time`` column of seconds, rounded to whole nanoseconds."""
    ns = np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(SIM_TIMELINE, duration=ns.astype("timedelta64[ns]"))
