"""A training run's metrics: one row per evaluation in metrics.csv, and metrics.json (the
run's summary and every row)."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hydraulic_hop.files import atomic_write_text


class MetricsWriter:
    """metrics.csv grows one flushed row per evaluation (columns from the first row);
    metrics.json (a summary and every row) is replaced atomically."""

    def __init__(self, run_dir: Path, rows: Sequence[dict[str, float]] = ()):
        """``rows``: a resumed run's rows so far; metrics.csv is rewritten with exactly them
        (a row the killed run wrote after its last resume point is dropped: it comes again)."""
        self.csv_path = run_dir / "metrics.csv"
        self.json_path = run_dir / "metrics.json"
        tmp = self.csv_path.with_name(".metrics.csv.tmp")
        self._file = open(tmp, "w", newline="")
        self._writer: csv.DictWriter | None = None
        for row in rows:
            self.add(row)
        os.replace(tmp, self.csv_path)  # the file stays open: appends go on in metrics.csv

    def add(self, row: dict[str, float]) -> None:
        if self._writer is None:
            self._writer = csv.DictWriter(self._file, fieldnames=list(row))
            self._writer.writeheader()
        self._writer.writerow({k: row.get(k, "") for k in self._writer.fieldnames})
        self._file.flush()

    def write_summary(self, summary: dict[str, Any], rows: list[dict[str, float]]) -> None:
        atomic_write_text(self.json_path, json.dumps({**summary, "evaluations": rows},
                                                     indent=2))

    def close(self) -> None:
        self._file.close()


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


class TrainingMeans:
    """What a row reports of training since the previous evaluation: the mean return of the
    training episodes that ended, and the mean losses of the updates."""

    def __init__(self):
        self.returns: list[float] = []
        self.losses: dict[str, list[float]] = {"loss_critic": [], "loss_actor": []}

    def state(self) -> dict[str, Any]:
        """What a resume point keeps of them (a run stopped between two evaluations)."""
        return {"returns": list(self.returns),
                "losses": {key: list(values) for key, values in self.losses.items()}}

    @classmethod
    def from_state(cls, state: dict[str, Any] | None) -> TrainingMeans:
        means = cls()
        if state:
            means.returns = list(state["returns"])
            means.losses = {key: list(values) for key, values in state["losses"].items()}
        return means

    def add_returns(self, returns: torch.Tensor) -> None:
        self.returns.extend(returns.reshape(-1).tolist())

    def add_losses(self, losses: dict[str, float]) -> None:
        for key, value in losses.items():
            self.losses[key].append(value)

    def pop(self) -> dict[str, float]:
        """The means so far (NaN where there was none); the next ones start from nothing."""
        means = {"train_return": _mean(self.returns),
                 **{key: _mean(values) for key, values in self.losses.items()}}
        self.returns.clear()
        for values in self.losses.values():
            values.clear()
        return means


def result_row(rows: list[dict[str, float]], result: str, selected_by: str) -> dict[str, float]:
    """The result evaluation's row (algo.eval.result): the first with the highest
    ``selected_by`` (best_checkpoint.pt's), or the last."""
    return max(rows, key=lambda r: r[selected_by]) if result == "best" else rows[-1]


def run_summary(header: dict[str, Any], rows: list[dict[str, float]],
                selected_by: str) -> dict[str, Any]:
    """The run so far: ``header``, the first, last and best (first highest) evaluation, and the
    return of the result's (``header["result"]``; best by ``selected_by``, as
    best_checkpoint.pt)."""
    best = max(rows, key=lambda r: r["eval_return"])
    last = rows[-1]
    result = result_row(rows, header["result"], selected_by)
    outcome = {f"result_eval_{key}": result[f"eval_{key}"]
               for key in ("success", "landing_x") if f"eval_{key}" in result}  # leg tasks
    # learned co-design (learn/design_search.py): the design its evaluation ran on
    outcome.update({f"result_{key}": value for key, value in result.items()
                    if key.startswith("design_") and not key.endswith("candidate_return")})
    return {**header, "first_eval_return": rows[0]["eval_return"],
            "result_eval_return": result["eval_return"], "result_eval_frames": result["frames"],
            "result_eval_apex": result["eval_apex"], **outcome,
            "last_eval_return": last["eval_return"], "last_eval_apex": last["eval_apex"],
            "frames": last["frames"], "episodes": last["episodes"],
            "wall_time_s": last["wall_time_s"], "best_eval_return": best["eval_return"],
            "best_eval_frames": best["frames"]}
