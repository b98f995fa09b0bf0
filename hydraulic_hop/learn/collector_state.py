"""A TorchRL Collector's state between two batches, for a resume point (learn/resume.py).

``Collector.state_dict`` holds the counters but not the carried tensordict (the current
observation, step counts, episode returns of every simulation), and loading it also reloads the
policy's weights; continuing exactly needs the three private attributes below. They are read
and written here only: tests/test_collector_state.py fails when TorchRL renames them.
"""

from __future__ import annotations

from typing import Any

from torchrl.collectors import Collector

# Frames collected so far, batches yielded so far, and the tensordict carried to the next step.
PRIVATE_ATTRIBUTES = ("_frames", "_iter", "_carrier")


def collector_state(collector) -> dict[str, Any]:
    """The counters and a copy of the carried tensordict of ``collector`` (a population
    learner's collector, learn/population.py: its own state_dict)."""
    if not isinstance(collector, Collector):
        return collector.state_dict()
    return {"frames": collector._frames, "iter": collector._iter,
            "carrier": collector._carrier.clone()}


def set_collector_state(collector, state: dict[str, Any]) -> None:
    """Make ``collector`` (a new one, on an env in the saved runtime state) go on from ``state``."""
    if not isinstance(collector, Collector):
        collector.load_state_dict(state)
        return
    missing = [name for name in PRIVATE_ATTRIBUTES if not hasattr(collector, name)]
    if missing:  # assigning them would go unnoticed, and the run would silently start over
        raise AttributeError(f"this TorchRL's Collector has no {missing}: collector_state.py "
                             "needs updating for it")
    collector._frames, collector._iter = state["frames"], state["iter"]
    collector._carrier.update(state["carrier"])
