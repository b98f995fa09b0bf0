"""Learning-curve picture of a run:
``python -m hydraulic_hop.recording.plots RUN_DIR_OR_METRICS_CSV [OUT.png]``.

``write_learning_curve`` reads the ``metrics.csv`` that ``train.run_training`` writes (one row per
evaluation: frames, episodes, the deterministic evaluation's return and episode figures, the mean
training return since the last evaluation, the mean losses) and draws, against environment frames
(bottom axis) and training episodes (top axis):

* **return**: evaluation return (markers) and mean training-episode return;
* **reward terms** (leg tasks: the evaluation episode's sums of paper A's R1 / R1*, R2, R3) or,
  for the pogo, the evaluation episode's **apex** [mm] with paper B's sum of its power samples,
  one a control step (sum p [W], the denominator of its efficiency);
* **losses**: critic loss (log scale) and actor loss (-Q, its own linear axis).

Missing columns or NaN cells (no training episode finished yet, no update yet) are left out;
a CSV with a header but no rows raises ``ValueError``. ``run_training`` calls this once at the end
of a run and writes ``<run dir>/learning_curve.png``.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["load_metrics", "write_learning_curve", "main"]

FILE_NAME = "learning_curve.png"


def _csv_path(source: str | Path) -> Path:
    path = Path(source)
    if path.is_dir():
        path = path / "metrics.csv"
    if not path.is_file():
        raise FileNotFoundError(f"no metrics file at {str(path)!r}")
    return path


def load_metrics(source: str | Path) -> dict[str, np.ndarray]:
    """Columns of ``metrics.csv`` (or a run dir holding one) as float arrays (blank/text -> NaN)."""
    path = _csv_path(source)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{str(path)!r} has no rows")

    def number(cell: str | None) -> float:
        try:
            return float(cell) if cell not in (None, "") else math.nan
        except ValueError:
            return math.nan

    return {key: np.array([number(row.get(key)) for row in rows]) for key in rows[0]}


def _title(csv_path: Path) -> str:
    summary_path = csv_path.with_name("metrics.json")
    try:
        summary = json.loads(summary_path.read_text())
    except (OSError, ValueError):
        return csv_path.parent.name
    # "reward" (task.reward.kind) is only in pogo summaries; the leg's terms are paper A's.
    parts = [str(summary.get(k)) for k in ("task", "reward") if summary.get(k)]
    if "seed" in summary:
        parts.append(f"seed {summary['seed']}")
    return ", ".join(parts) or csv_path.parent.name


def _plot(ax, x: np.ndarray, y: np.ndarray, label: str, **style) -> bool:
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return False
    ax.plot(x[ok], y[ok], label=label, **style)
    return True


def write_learning_curve(source: str | Path, out: str | Path | None = None, *,
                         title: str | None = None, dpi: int = 120) -> Path:
    """Draw the learning curve of ``source`` (a run dir or its ``metrics.csv``) into ``out``
    (default ``<run dir>/learning_curve.png``); returns the PNG's path."""
    import matplotlib

    matplotlib.use("Agg", force=False)  # no display needed; a no-op if a backend is in use
    import matplotlib.pyplot as plt

    csv_path = _csv_path(source)
    m = load_metrics(csv_path)
    out = csv_path.with_name(FILE_NAME) if out is None else Path(out)
    frames = m.get("frames", np.arange(len(next(iter(m.values())))).astype(float))
    terms = sorted(k for k in m if k.startswith("eval_sum_reward_"))
    leg = bool(terms)

    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.5), sharex=True, constrained_layout=True)
    ax_ret, ax_mid, ax_loss = axes
    _plot(ax_ret, frames, m.get("eval_return", frames * np.nan), "evaluation return",
          marker="o", ms=4, lw=1.5)
    _plot(ax_ret, frames, m.get("train_return", frames * np.nan), "training return (mean)",
          lw=1.2, alpha=0.8)
    ax_ret.set_ylabel("return")
    ax_ret.set_title(title or _title(csv_path))

    if leg:
        names = {"eval_sum_reward_height": "height term R1 / R1*",
                 "eval_sum_reward_distance": "distance term R2",
                 "eval_sum_reward_flow": "flow term R3",
                 "eval_sum_reward_goal": "goal term (miss at the end)"}
        for key in terms:
            _plot(ax_mid, frames, m[key], names.get(key, key.removeprefix("eval_sum_")),
                  marker=".", lw=1.2)
        ax_mid.set_ylabel("reward terms\n(evaluation episode sums)")
    else:
        _plot(ax_mid, frames, 1e3 * m.get("eval_apex", frames * np.nan), "evaluation apex",
              marker="o", ms=4, lw=1.5, color="C2")
        ax_mid.set_ylabel("apex [mm]")
        if "eval_cumulative_power" in m:
            twin = ax_mid.twinx()
            if _plot(twin, frames, m["eval_cumulative_power"], "sum p over steps", lw=1.0,
                     ls="--", color="C3"):
                twin.set_ylabel("sum p over control steps [W]")
                h1, l1 = ax_mid.get_legend_handles_labels()
                h2, l2 = twin.get_legend_handles_labels()
                ax_mid.legend(h1 + h2, l1 + l2, loc="best", fontsize=8)

    critic = m.get("loss_critic", frames * np.nan)
    if _plot(ax_loss, frames, critic, "critic loss", lw=1.2, color="C0"):
        if np.nanmin(np.where(np.isfinite(critic), critic, np.inf)) > 0:
            ax_loss.set_yscale("log")
    ax_loss.set_ylabel("critic loss (log)")
    twin = ax_loss.twinx()
    if _plot(twin, frames, m.get("loss_actor", frames * np.nan), "actor loss (-Q)", lw=1.2,
             ls="--", color="C1"):
        twin.set_ylabel("actor loss")
    h1, l1 = ax_loss.get_legend_handles_labels()
    h2, l2 = twin.get_legend_handles_labels()
    if h1 or h2:
        ax_loss.legend(h1 + h2, l1 + l2, loc="best", fontsize=8)
    ax_loss.set_xlabel("environment frames (losses: mean since the previous evaluation)")

    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0] and ax.get_legend() is None:
            ax.legend(loc="best", fontsize=8)
    _episode_axis(ax_ret, frames, m.get("episodes"))

    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _episode_axis(ax, frames: np.ndarray, episodes: np.ndarray | None) -> None:
    """Training episodes on the top axis (interpolated between evaluations)."""
    if episodes is None:
        return
    ok = np.isfinite(frames) & np.isfinite(episodes)
    f, e = frames[ok], episodes[ok]
    if f.size < 2 or not np.all(np.diff(f) > 0) or e[-1] <= e[0]:
        return
    from matplotlib.ticker import FixedLocator, MaxNLocator

    e = np.maximum.accumulate(e) + 1e-9 * np.arange(e.size)  # strictly increasing for the inverse
    top = ax.secondary_xaxis("top", functions=(lambda x: np.interp(x, f, e),
                                               lambda y: np.interp(y, e, f)))
    # Ticks only where episodes are known (np.interp clamps outside, ticks would pile up there).
    ticks = MaxNLocator(nbins=8, integer=True).tick_values(e[0], e[-1])
    top.xaxis.set_major_locator(FixedLocator([t for t in ticks if e[0] <= t <= e[-1]]))
    top.set_xlabel("training episodes")


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not 1 <= len(args) <= 2 or args[0] in ("-h", "--help"):
        print(" ".join(__doc__.split("\n\n")[0].split()), file=sys.stderr)
        return 2
    try:
        path = write_learning_curve(args[0], args[1] if len(args) > 1 else None)
    except (OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
