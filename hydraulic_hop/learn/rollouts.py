"""Deterministic evaluation episodes and the numbers we report about them."""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from hydraulic_hop.tasks.rewards import LEG_REWARD_TERMS


def max_episode_steps(task_cfg) -> int:
    return task_cfg.leg.max_decisions if task_cfg.system == "leg" else task_cfg.pogo.max_steps


def run_episode(env: EnvBase, policy=None, *, max_steps: int | None = None) -> TensorDictBase:
    """One episode; ``policy=None`` draws uniform random actions from the action spec."""
    steps = max_steps or max_episode_steps(env.task_config)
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


def leg_episode_metrics(episode: TensorDictBase, task_cfg) -> dict[str, float]:
    """Return, apex, landing, success and hydraulic figures of one leg episode."""
    nxt = episode["next"]
    leg = task_cfg.leg
    apex = float(nxt["apex"][-1])
    landing = float(nxt["landing_x"][-1])
    target = list(task_cfg.target)
    success = bool(target) and abs(apex - target[0]) <= leg.success_tolerance
    if task_cfg.name == "leg_distance":
        success = success and abs(landing - target[1]) <= leg.success_tolerance
    return {
        "return": float(nxt["reward"].sum()),
        "apex": apex,
        "landing_x": landing,
        "success": float(success),
        "steps": int(episode.shape[-1]),
        "supply_volume_l": float(nxt["supply_volume"][-1].sum()),
        "hydraulic_energy_j": float(nxt["hydraulic_energy"][-1]),
        "peak_pressure_mpa": float(nxt["peak_pressure"].max()) / 1e6,
        "collided": float(nxt["collided"][-1]),
        **{f"sum_{k}": float(nxt[k].sum()) for k in LEG_REWARD_TERMS},
    }


def episode_metrics(episode: TensorDictBase, task_cfg) -> dict[str, float]:
    if task_cfg.system == "leg":
        return leg_episode_metrics(episode, task_cfg)
    return pogo_episode_metrics(episode)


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
    return {key: float(np.mean([float(ep[key]) for ep in episodes])) for key in episodes[0]}
