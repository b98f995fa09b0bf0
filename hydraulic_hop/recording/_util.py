"""Small helpers shared by the recording modules: timeline names, path and array checks."""

from __future__ import annotations

from typing import Any

import numpy as np

STEP_TIMELINE = "step"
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
