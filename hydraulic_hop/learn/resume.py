"""Continuing a killed run: ``python -m hydraulic_hop.train resume=RUN_DIR``.

At every ``algo.eval.resume_every_evals``-th evaluation, and where a signal stops it (the end of a
batch: learn/interrupt.py), a training run saves what continuing needs into ``RUN_DIR/resume/``
(``ResumePoint.save``):
  state.pt   where the run stands (``RunState``: frame, episode and next-evaluation counters,
             the metrics rows, the result's episode, the recordings' ids, the wall time and the
             training means of the next row, collected since the last evaluation); networks, target
             networks and optimizers; torch and numpy RNG states; the simulations' runtime state
             (MuJoCo's integration state and the kernels' arrays, BatchedEnv.runtime_state) and
             the disturbances' (delayed actions, observation noise streams: make.TaskEnv); the
             exploration noise's state; the collector's carried tensordict and counters
             (collector_state.py); with learned co-design, the design distribution and its
             RNG (learn/design_search.py)
  buffer/    the replay buffer, TorchRL's own ``dumps`` / ``loads``
Each save is written into a new folder ``resume/frames_<N>/`` and only then named in
``resume/LATEST`` (a temporary file renamed over it), so a kill in the middle of a save leaves
the previous complete save in force; older folders are deleted after. With the batched engine
on CPU a resumed run continues exactly: the same metrics rows and final parameters as a run that
was never stopped (tests/test_resume.py).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hydraulic_hop.envs.batched import BatchedEnv
from hydraulic_hop.files import atomic_write_text
from hydraulic_hop.learn.collector_state import collector_state, set_collector_state
from hydraulic_hop.learn.metrics import TrainingMeans
from hydraulic_hop.validation import UserError

SAVE_FORMAT = "hydraulic_hop/resume/1"
LATEST = "LATEST"


class ResumeError(UserError):
    """A run directory that cannot be resumed (none saved, another task, a damaged save)."""


@dataclass
class RunState:
    """Where a training run stands: its counters, its evaluations' metrics rows so far, the
    result's evaluation episode (recorded at the end), its recordings' ids, its wall time when
    saved and what the next row's training means have collected so far."""

    frames: int = 0
    episodes: int = 0
    next_eval: int = 0  # the frame count at which the next evaluation is due
    rows: list[dict[str, float]] = field(default_factory=list)
    result_episode: Any = None
    recording_id: str | None = None
    training_recording_id: str | None = None
    wall_time_s: float = 0.0  # set before each save: a resumed run's clock goes on from it
    means: TrainingMeans = field(default_factory=TrainingMeans)


class ResumePoint:
    """``RUN_DIR/resume/``: ``save`` writes a ``RunState`` and the state of the objects the run
    goes on with; ``restore`` puts the latest save back into fresh ones, built as the saving run
    built them. The dm engine has no runtime state to save: its runs make none."""

    def __init__(self, run_dir: Path, *, agent, env, eval_env, collector, buffer, every: int,
                 design=None):
        self.run_dir, self.every, self.design = Path(run_dir), every, design
        self.agent, self.env, self.eval_env = agent, env, eval_env
        self.collector, self.buffer = collector, buffer
        self.saves = isinstance(env.base_env, BatchedEnv) and every > 0
        self.saved_frames: int | None = None  # of the save this run made or resumed from last

    def evaluated(self, state: RunState) -> None:
        """After each evaluation (its row in ``state``): a save at every ``every``-th, not at the
        untrained policy's (nothing to continue)."""
        evaluation = len(state.rows) - 1
        if self.saves and evaluation > 0 and evaluation % self.every == 0:
            self.save(state)

    def stopped(self, state: RunState) -> None:
        """A signal stops the run where it stands, between two batches: a save, unless one of
        this very point is there already or it has not evaluated yet (the untrained policy's
        evaluation comes first; nothing to continue before it)."""
        if self.saves and state.rows and self.saved_frames != state.frames:
            self.save(state)

    def save(self, state: RunState) -> Path:
        agent = self.agent
        folder = write_point(self.run_dir, state.frames, {
            "frames": state.frames, "episodes": state.episodes, "next_eval": state.next_eval,
            "rows": list(state.rows), "recording_id": state.recording_id,
            "result_episode": state.result_episode,
            "training_recording_id": state.training_recording_id,
            "wall_time_s": state.wall_time_s, "means": state.means.state(),
            "agent": agent.state_dict(), "rng": rng_states(),
            "env": self.env.runtime_state(),
            "exploration": getattr(agent.exploration, "noise_state", dict)(),
            "collector": collector_state(self.collector),
            "design": None if self.design is None else self.design.state_dict()},
            # a stop right after the untrained policy's evaluation has collected nothing yet,
            # and TorchRL refuses to dump a storage that was never written to
            self.buffer if len(self.buffer) else None)
        self.saved_frames = state.frames
        return folder

    def restore(self) -> RunState:
        """The latest save's ``RunState``; the agent, buffer, simulations, noise, collector and
        RNGs are back where they were saved. Nothing may draw random numbers between this and
        the next batch: the RNG states are set last."""
        saved, buffer_dir = read_point(self.run_dir)
        if not saved.get("buffer_empty", False):  # saves before this key always held data
            self.buffer.loads(buffer_dir)
        self.agent.load_state_dict(saved["agent"])
        self.env.set_runtime_state(saved["env"])
        if saved["exploration"]:
            self.agent.exploration.set_noise_state(saved["exploration"])
        set_collector_state(self.collector, saved["collector"])
        if self.design is not None:  # the caller hands its distribution to the engines
            if saved.get("design") is None:
                raise ResumeError(f"{str(self.run_dir)!r} was saved without a learned design "
                                  "(algo.design.learn)")
            self.design.load_state_dict(saved["design"])
        # past its first episode, as in the killed run (the leg's first episode differs)
        self.eval_env.reset()
        set_rng_states(saved["rng"])  # last: everything above may draw numbers
        self.saved_frames = saved["frames"]
        rows = list(saved["rows"])
        # saves from before the stop at a signal: always at an evaluation, means empty
        wall_time_s = saved.get("wall_time_s", rows[-1]["wall_time_s"] if rows else 0.0)
        return RunState(frames=saved["frames"], episodes=saved["episodes"],
                        next_eval=saved["next_eval"], rows=rows,
                        result_episode=saved.get("result_episode"),
                        recording_id=saved["recording_id"],
                        training_recording_id=saved.get("training_recording_id"),
                        wall_time_s=wall_time_s,
                        means=TrainingMeans.from_state(saved.get("means")))


def rng_states() -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state()}


def set_rng_states(states: dict[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])


def write_point(run_dir: Path, frames: int, payload: dict[str, Any], buffer) -> Path:
    """Write one resume point (``payload`` and ``buffer``, None for an empty one) and make it
    the latest."""
    root = run_dir / "resume"
    folder = root / f"frames_{frames:012d}"
    if folder.exists():  # a save of the same frame cut off earlier
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    if buffer is None:
        (folder / "buffer").mkdir()  # latest() checks it is there
    else:
        buffer.dumps(folder / "buffer")
    torch.save({"format": SAVE_FORMAT, **payload, "buffer_empty": buffer is None},
               folder / "state.pt")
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


def read_point(run_dir: Path) -> tuple[dict[str, Any], Path]:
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
