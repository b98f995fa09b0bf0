"""Timing helpers shared by the benchmarks (bench.py, bench_training.py), kept apart so that
neither imports the other."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def rate(fn: Callable[[], object], seconds: float) -> float:
    """Calls of ``fn`` per second, timed for about ``seconds`` after one warm-up call."""
    fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        calls += 1
    return calls / (time.perf_counter() - start)


def interleaved_rates(fns: dict[str, Callable[[], object]], seconds: float,
                      rounds: int = 5) -> dict[str, float]:
    """Median rate of each of ``fns``, timed in turns (``rounds`` times ``seconds / rounds``
    each): on a shared machine the load drifts, and alternating short runs spreads it evenly
    over what is compared, where back-to-back runs would charge it to one side."""
    runs: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            runs[name].append(rate(fn, seconds / rounds))
    return {name: statistics.median(r) for name, r in runs.items()}
