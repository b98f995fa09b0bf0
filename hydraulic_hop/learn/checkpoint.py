"""Saving and loading training checkpoints: TorchRL's ``Checkpoint``, as one archive file.

A checkpoint holds JSON components (the task and algo configs, frames, observation size) and the
agent's state dict, each readable on its own (``Checkpoint.read_component``), with the torch,
TorchRL and TensorDict versions that wrote it in its manifest. Files from before the switch to
TorchRL's format (a ``torch.save`` dict) still load.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torchrl.checkpoint import Checkpoint

from hydraulic_hop.config.flat_algo import regroup_flat_algo
from hydraulic_hop.validation import UserError

FORMAT = "hydraulic_hop/td3/2"
TORCH_SAVE_FORMAT = "hydraulic_hop/td3/1"  # a torch.save dict, written until TorchRL's format
STATE_DICTS = ("agent",)  # payload entries that hold tensors; the others are JSON values


class CheckpointError(UserError):
    """A checkpoint is missing, unreadable, or not one of ours."""


class _StateDict:
    """A plain state dict as a component: TorchRL's Checkpoint saves objects with state_dict()."""

    def __init__(self, state: dict[str, Any]):
        self.state = state

    def state_dict(self) -> dict[str, Any]:
        return self.state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.state = state


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    """Write ``payload`` (JSON values, and the state dicts named in ``STATE_DICTS``) to ``path``;
    TorchRL's Checkpoint stages and renames, so an interrupted save never leaves a half-written
    checkpoint behind."""
    checkpoint = Checkpoint(format="archive")
    for name, value in payload.items():
        checkpoint.register(name, _StateDict(value) if name in STATE_DICTS else value)
    return checkpoint.save(path, metadata={"format": FORMAT})


def result_checkpoint(run_dir: str | Path) -> Path:
    """A run dir's result policy: its checkpoint.pt (the last evaluation's), or for a run
    trained with ``algo.eval.result=best`` its best_checkpoint.pt (a checkpoint from before the
    algo groups stores it as ``algo.result``: ``regroup_flat_algo``)."""
    run_dir = Path(run_dir)
    last, best = run_dir / "checkpoint.pt", run_dir / "best_checkpoint.pt"
    if not last.is_file():
        raise CheckpointError(_no_checkpoint_in(run_dir))
    algo = regroup_flat_algo(_read(last).get("algo", {}))
    if best.is_file() and algo.get("eval", {}).get("result") == "best":
        return best
    return last


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """The payload ``save_checkpoint`` wrote to ``path`` (a run dir: its result checkpoint,
    ``result_checkpoint``), on CPU."""
    path = Path(path)
    if path.is_dir():
        path = result_checkpoint(path)
    return _read(path)


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {str(path)!r}")
    if not Checkpoint.is_checkpoint(path):
        return _load_torch_save(path)
    try:
        manifest = Checkpoint.manifest(path)
        written_as = manifest["metadata"].get("format")
        if not str(written_as).startswith("hydraulic_hop/"):
            raise CheckpointError(f"{str(path)!r} is a TorchRL checkpoint, but not a "
                                  "hydraulic_hop one")
        if written_as != FORMAT:
            raise CheckpointError(f"{str(path)!r} was written by another version of "
                                  f"hydraulic_hop (format {written_as!r}; this one reads "
                                  f"{FORMAT!r})")
        return {name: Checkpoint.read_component(path, name, map_location="cpu")
                for name in manifest["components"]}
    except CheckpointError:
        raise
    except Exception as err:
        raise CheckpointError(f"{str(path)!r} is a damaged checkpoint ({_first_line(err)})"
                              ) from err


def _first_line(err: Exception) -> str:
    return (str(err).strip().splitlines() or [type(err).__name__])[0][:200]


def _no_checkpoint_in(run_dir: Path) -> str:
    """What a run dir without checkpoint.pt holds instead."""
    from omegaconf import OmegaConf

    config = run_dir / ".hydra" / "config.yaml"
    try:
        algo = OmegaConf.load(config).algo.name if config.is_file() else None
    except Exception:  # an unreadable config: say only what is missing
        algo = None
    if algo == "scripted":
        return (f"{str(run_dir)!r} is a scripted run (algo=scripted): it has no policy to "
                "evaluate; its jump is in metrics.json and its recording (.rrd)")
    present = sorted(p.name for p in run_dir.iterdir() if not p.name.startswith("."))
    return (f"no checkpoint.pt in {str(run_dir)!r} (it holds: {', '.join(present) or 'nothing'}); "
            "a training run writes one at its first evaluation")


def _load_torch_save(path: Path) -> dict[str, Any]:
    """A checkpoint from before TorchRL's format, less the ``algo.update`` key it had then."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch's own text (weights_only advice, ...) would mislead here
        raise CheckpointError(f"{str(path)!r} is not a checkpoint (a run's checkpoint.pt or "
                              "best_checkpoint.pt, or its run directory)") from err
    if not isinstance(payload, dict) or payload.get("format") != TORCH_SAVE_FORMAT:
        raise CheckpointError(f"{str(path)!r} is not a hydraulic_hop/td3 checkpoint")
    if isinstance(payload.get("algo"), dict):
        payload["algo"].pop("update", None)  # the choice of update path is gone (agent.py)
    return payload
