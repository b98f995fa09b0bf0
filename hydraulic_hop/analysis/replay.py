"""Episodes for the traces figure: the optimal command stepped through the task's env, and an
agent's result evaluation read from its recording or replayed from its checkpoint.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hydraulic_hop.analysis.runs import ReportError, Run, first_line

# The optimal command is replayed on this env seed (the pogo starts at rest, so it matters little).
REPLAY_SEED = 0
# A replayed optimal command whose apex or return differs from the JSON's by more than this
# (relative) is flagged in the report: the runs' task config differs from the optimizer's.
REPLAY_RTOL = 0.01
# Traces of the best agent and of the optimal command: recording entity key, label, factor.
TRACES = (("height", "height [mm]", 1e3), ("actuator_position", "actuator position [mm]", 1e3),
          ("power", "power p [W]", 1.0))


def pogo_task_config(task: str, reward: str, runs: Sequence[Run]):
    """The runs' own task config (so the optimal command is replayed on their physics and
    reward), or conf/task/<task>.yaml with the reward kind if no run's config composes."""
    from hydraulic_hop.config import ConfigError, load_task_config

    for run in runs:
        try:
            return load_task_config(task, run.config.get("task") or {}), "the runs' task config"
        except ConfigError:
            continue
    return load_task_config(task, {"reward": {"kind": reward}}), f"conf/task/{task}.yaml"


class _CommandPolicy:
    """Plays a fixed per-step action list into ``env.rollout``."""

    def __init__(self, command: Sequence[Any], action_shape: Sequence[int]):
        import torch

        actions = torch.as_tensor(np.asarray(command, dtype=float), dtype=torch.float32)
        try:
            self.actions = actions.reshape(len(command), *action_shape)
        except RuntimeError:
            raise ReportError(f"the command's actions have shape {tuple(actions.shape[1:])}, the "
                              f"env's action has shape {tuple(action_shape)}") from None
        self.step = 0

    def __call__(self, td):
        td.set("action", self.actions[self.step])  # rollout stops after len(command) steps
        self.step += 1
        return td


def replay_command(task_cfg, command: Sequence[Any]) -> tuple[dict[str, np.ndarray],
                                                              dict[str, float]]:
    """Step the task's env with the command (until it ends or the command does): its traces
    (``rollouts.pogo_episode_arrays``) and episode figures (``pogo_episode_metrics``)."""
    import torch

    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.rollouts import pogo_episode_arrays, pogo_episode_metrics

    env = make_env_from_config(task_cfg, seed=REPLAY_SEED)
    policy = _CommandPolicy(command, env.action_spec.shape)
    with torch.no_grad():
        episode = env.rollout(len(command), policy, break_when_any_done=True)
    return (pogo_episode_arrays(episode, task_cfg.pogo.control_timestep),
            pogo_episode_metrics(episode))


def agent_traces(run: Run) -> tuple[dict[str, np.ndarray] | None, str]:
    """The run's result evaluation episode: from its recording ``<task>.rrd`` (train.py records
    its own result's evaluation there) where that is the result scored, else replayed from the
    result's checkpoint: the final ``checkpoint.pt`` (``best_checkpoint.pt`` if there is no final
    one), or with result best ``best_checkpoint.pt``. ``(None, why)`` if neither works."""
    rrd = run.path / f"{run.task}.rrd"
    why = f"no {rrd.name}"
    if run.result != run.own_result:
        why = f"{rrd.name} holds the {run.own_result} evaluation"
    elif rrd.is_file():
        try:
            from hydraulic_hop.recording.reader import read_recording

            entities = [f"eval/signals/{k}" for k, _, _ in TRACES]
            series = read_recording(rrd, entities)["series"]
            time = series[entities[0]][0]
            arrays = {"time": np.asarray(time, dtype=float)}
            for (key, _, _), entity in zip(TRACES, entities):
                arrays[key] = np.asarray(series[entity][1], dtype=float)
            return arrays, f"recording {rrd.name}"
        except (KeyError, ValueError, OSError, RuntimeError) as err:
            why = f"{rrd.name} unreadable or incomplete ({first_line(err)})"
    names = ("best_checkpoint.pt",) if run.result == "best" else ("checkpoint.pt",
                                                                    "best_checkpoint.pt")
    for name in names:
        ckpt = run.path / name
        if not ckpt.is_file():
            continue
        try:
            from hydraulic_hop.learn.evaluate import EVAL_SEED_OFFSET, load_policy
            from hydraulic_hop.learn.rollouts import pogo_episode_arrays, run_episode

            seed = None if run.seed is None else run.seed + EVAL_SEED_OFFSET
            task_cfg, env, actor, _, _ = load_policy(ckpt, seed=seed)
            episode = run_episode(env, actor)
            return (pogo_episode_arrays(episode, task_cfg.pogo.control_timestep),
                    f"{why}; replayed {name}")
        except Exception as err:  # any failure here costs one figure, not the report
            why = f"{why}; replaying {name} failed ({first_line(err)})"
    return None, why
