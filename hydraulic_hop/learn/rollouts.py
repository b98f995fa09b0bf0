"""Deterministic evaluation episodes and the numbers we report about them."""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from hydraulic_hop.config import LEG_TARGET_SIZES
from hydraulic_hop.envs.make import pin_targets
from hydraulic_hop.tasks.rewards import LEG_REWARD_TERMS


def max_episode_steps(task_cfg) -> int:
    return task_cfg.leg.max_decisions if task_cfg.system == "leg" else task_cfg.pogo.max_steps


def run_episode(env: EnvBase, policy=None, *, max_steps: int | None = None) -> TensorDictBase:
    """One episode; ``policy=None`` draws uniform random actions from the action spec. A
    batched env of one simulation (its levels pinned: learned co-design) gives its episode
    without the batch dimension, as the dm env does."""
    steps = max_steps or max_episode_steps(env.task_config)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        episode = env.rollout(steps, policy, break_when_any_done=True)
    return episode[0] if env.batch_size == (1,) else episode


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


def episode_target(episode: TensorDictBase, task_cfg) -> list[float]:
    """The target of one leg episode, as its observed context reports it: [h] or [h, d] (drawn
    for each episode on leg_goal); [] on the obstacle course."""
    size = LEG_TARGET_SIZES.get(task_cfg.name, 0)
    return episode["next", "context"][-1, :size].double().tolist()  # float32 values


def leg_episode_metrics(episode: TensorDictBase, task_cfg) -> dict[str, float]:
    """Return, apex, landing, success and hydraulic figures of one leg episode."""
    nxt = episode["next"]
    leg = task_cfg.leg
    apex = float(nxt["apex"][-1])
    landing = float(nxt["landing_x"][-1])
    target = episode_target(episode, task_cfg)
    success = bool(target) and abs(apex - target[0]) <= leg.success_tolerance
    if len(target) > 1:
        success = success and abs(landing - target[1]) <= leg.success_tolerance
    if task_cfg.name == "leg_obstacles":  # the course's end rule, the one ending that is no
        # failure: a landing past course_end, every box cleared (no collision, no fall)
        success = (bool(nxt["terminated"][-1]) and not bool(nxt["collided"][-1])
                   and not bool(nxt["fell"][-1])
                   and float(nxt["foot_position"][-1, 0]) > leg.course_end)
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


def evaluation_targets(task_cfg) -> list[list[float]] | None:
    """The targets an evaluation runs one episode each at: leg_goal's grid over its target range
    when it draws targets; None for every other task (its own target, ``episodes`` times)."""
    return task_cfg.target_grid_points() if task_cfg.samples_targets else None


def evaluation_episodes(env: EnvBase, policy, episodes: int) -> list[TensorDictBase]:
    """An evaluation's deterministic episodes: ``episodes`` of the task, or one per point of
    leg_goal's target grid (``evaluation_targets``; then ``episodes`` is not used)."""
    grid = evaluation_targets(env.task_config)
    if grid is None:
        return [run_episode(env, policy) for _ in range(episodes)]
    return target_episodes(env, policy, grid)


def target_episodes(env: EnvBase, policy, targets: list[list[float]]) -> list[TensorDictBase]:
    """One deterministic episode at each (h, d) of ``targets``; the env draws its own after."""
    rollouts = []
    try:
        for target in targets:
            pin_targets(env, target)
            rollouts.append(run_episode(env, policy))
    finally:
        pin_targets(env, None)
    return rollouts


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
