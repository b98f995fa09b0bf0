"""The training run's progress bar."""

from __future__ import annotations

from tqdm.auto import tqdm

from hydraulic_hop.config import TrainConfig


class ProgressBar:
    """Two phases, one bar each: the random warm-up (fast: no updates), then learning, whose ETA
    counts learning frames only (one bar over both would promise the warm-up's pace). The
    postfix is the latest evaluation's return and apex ("ground": it never left it)."""

    def __init__(self, cfg: TrainConfig, frames: int = 0,
                 last_row: dict[str, float] | None = None):
        """``frames``, ``last_row``: where a resumed run starts, and its last evaluation. A resumed
        run's bar opens at its frames (tqdm's ``initial``: its rate and ETA count the frames it
        makes, not those it resumed from), in the phase it resumes in."""
        self.cfg, self.collector = cfg, cfg.algo.collector
        self.warmup = frames < self.collector.init_random_frames
        self.bar = self._open(frames)
        self.postfix: dict[str, str] = {}
        if last_row is not None:
            self.evaluated(last_row)

    def _open(self, frames: int):
        collector, name = self.collector, self.cfg.task.name
        if self.warmup:
            total, desc = collector.init_random_frames, f"warm-up {name} (random actions)"
        else:
            total, desc = collector.total_frames, f"TD3 {name}"
        return tqdm(total=total, initial=min(frames, total), desc=desc, unit="frame",
                    disable=not self.cfg.progress, dynamic_ncols=True)

    def update(self, frames: int) -> None:
        if self.warmup and frames >= self.collector.init_random_frames:
            self.bar.update(self.bar.total - self.bar.n)
            self.bar.close()
            self.warmup = False
            self.bar = self._open(frames)
            self.bar.set_postfix(self.postfix)
            return
        self.bar.update(min(frames, self.bar.total) - self.bar.n)

    def evaluated(self, row: dict[str, float]) -> None:
        apex = row["eval_apex"]
        self.postfix = {"eval_return": f"{row['eval_return']:.3f}",
                        "apex_mm": f"{1e3 * apex:.1f}" if apex > 0 else "ground"}
        self.bar.set_postfix(self.postfix)

    def close(self) -> None:
        self.bar.close()
