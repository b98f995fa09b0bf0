"""Continuing a killed run: ``python -m hydraulic_hop.train resume=RUN_DIR``.

At every evaluation a training run saves what continuing needs into ``RUN_DIR/resume/``:
  state.pt   networks, target networks and optimizers; torch, numpy and env RNG states; the
             simulations' runtime state (MuJoCo's integration state and the kernels' arrays,
             BatchedEnv.runtime_state); the collector's carried tensordict and counters; frame,
             episode and update counters; the metrics rows and the recording's id
  buffer/    the replay buffer, TorchRL's own ``dumps`` / ``loads``
Each save is written into a new folder ``resume/frames_<N>/`` and only then named in
``resume/LATEST`` (a temporary file renamed over it), so a kill in the middle of a save leaves
the previous complete save in force; older folders are deleted after. With the batched engine
on CPU a resumed run continues exactly: the same metrics rows and final parameters as a run that
was never stopped (tests/test_resume.py).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hydraulic_hop.files import atomic_write_text
from hydraulic_hop.validation import UserError

SAVE_FORMAT = "hydraulic_hop/resume/1"
LATEST = "LATEST"


class ResumeError(UserError):
    """A run directory that cannot be resumed (none saved, another task, a damaged save)."""


def rng_states() -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state()}


def set_rng_states(states: dict[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])


def save(run_dir: Path, frames: int, payload: dict[str, Any], buffer) -> Path:
    """Write one resume point (``payload`` and ``buffer``) and make it the latest."""
    root = run_dir / "resume"
    folder = root / f"frames_{frames:012d}"
    if folder.exists():  # a save of the same frame cut off earlier
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    buffer.dumps(folder / "buffer")
    torch.save({"format": SAVE_FORMAT, **payload}, folder / "state.pt")
    fault_point("resume_save")  # tests: a kill after the files, before LATEST names them
    atomic_write_text(root / LATEST, folder.name)
    for old in root.glob("frames_*"):
        if old.name != folder.name:
            shutil.rmtree(old, ignore_errors=True)
    return folder


def latest(run_dir: Path) -> Path:
    """The folder of the last complete save of ``run_dir``."""
    root = Path(run_dir) / "resume"
    if not Path(run_dir).is_dir():
        raise ResumeError(f"resume={str(run_dir)!r} is not a directory")
    try:
        name = (root / LATEST).read_text().strip()
    except OSError:
        raise ResumeError(f"resume={str(run_dir)!r} holds no resume point (resume/{LATEST}): "
                          "it was killed before its first evaluation, or is not a training "
                          "run") from None
    folder = root / name
    if not (folder / "state.pt").is_file() or not (folder / "buffer").is_dir():
        raise ResumeError(f"resume point {str(folder)!r} is incomplete")
    return folder


def load(run_dir: Path) -> tuple[dict[str, Any], Path]:
    """``(payload, buffer folder)`` of the last complete save of ``run_dir``."""
    folder = latest(run_dir)
    try:
        # our own file, written by this run: it holds numpy RNG states, hence weights_only=False
        payload = torch.load(folder / "state.pt", map_location="cpu", weights_only=False)
    except Exception as err:
        raise ResumeError(f"{str(folder / 'state.pt')!r} is damaged: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != SAVE_FORMAT:
        raise ResumeError(f"{str(folder / 'state.pt')!r} is not a {SAVE_FORMAT} save")
    return payload, folder / "buffer"


def fault_point(name: str) -> None:
    """Tests kill the process here: HYDRAULIC_HOP_FAULT=<name>:<n> SIGKILLs it at the n-th time
    the named point is reached (no timing luck involved)."""
    spec = os.environ.get("HYDRAULIC_HOP_FAULT")
    if not spec or not spec.startswith(name + ":"):
        return
    counts = fault_point.__dict__.setdefault("counts", {})
    counts[name] = counts.get(name, 0) + 1
    if counts[name] == int(spec.split(":")[1]):
        import signal

        os.kill(os.getpid(), signal.SIGKILL)

