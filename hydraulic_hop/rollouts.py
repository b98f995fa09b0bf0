"""Deterministic evaluation episodes and the numbers we report about them."""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


def run_episode(env: EnvBase, policy=None, *, max_steps: int | None = None) -> TensorDictBase:
    """One episode; ``policy=None`` draws uniform random actions from the action spec."""
    steps = max_steps or env.task_config.pogo.max_steps
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return env.rollout(steps, policy, break_when_any_done=True)


def pogo_episode_metrics(episode: TensorDictBase) -> dict[str, float]:
    """Return, apex, length, power figures of one pogo episode (a rollout tensordict)."""
    nxt = episode["next"]
    cumulative = float(nxt["cumulative_power"][-1])
    apex = float(nxt["apex"][-1])
    return {
        "return": float(nxt["reward"].sum()),
        "apex": apex,
        "steps": int(episode.shape[-1]),
        "cumulative_power": cumulative,
        "apex_per_power": apex / cumulative if cumulative > 0 else 0.0,
        "terminated": bool(nxt["terminated"][-1]),
    }


def pogo_episode_arrays(episode: TensorDictBase, control_timestep: float) -> dict[str, np.ndarray]:
    """The per-step signals of a pogo episode, as 1-D arrays for the recording."""
    nxt = episode["next"]

    def column(key: str) -> np.ndarray:
        return nxt[key].reshape(-1).double().numpy()

    steps = episode.shape[-1]
    arrays = {key: column(key) for key in ("height", "actuator_position", "actuator_velocity",
                                           "actuator_acceleration", "power", "cumulative_power",
                                           "reward")}
    arrays["time"] = control_timestep * np.arange(1, steps + 1)
    return arrays


def mean_metrics(episodes: list[dict[str, float]]) -> dict[str, float]:
    return {key: float(np.mean([ep[key] for ep in episodes])) for key in episodes[0]}
