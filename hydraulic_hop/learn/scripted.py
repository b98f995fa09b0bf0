"""A scripted jump built on paper A's stance and swing formulas, speaking the policy's language.

Push (stance) for ``push_time``: the foot (relative to the hip) sweeps in x by paper A's stance
formula from its crouch x to ``push_x`` while z extends along the same minimum-jerk blend to
``push_depth``: the leg straightens and throws the body up (and forward when push_x < 0).
Flight (swing) for ``swing_time``: paper A's swing formula from the push end to
(``landing_x``, ``landing_z``) through the retracted peak ``swing_peak``. Then hold.
At each decision the controller takes the formulas' position and velocity at the decision's end
and maps them to the normalised action [-1, 1]^4, so the same QuinticActionDecoder and tracking
loop as for TD3 execute it: what it reaches, a learned policy can reach.

Aimed (``algo.scripted.aim``, the default), the run first searches push_depth and push_x in the
simulator for the jump closest to the task's target (``aim_scripted_jump``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase

from hydraulic_hop.config import LEG_TARGET_SIZES, LegTaskConfig, ScriptedJumpConfig, TaskConfig
from hydraulic_hop.learn.rollouts import leg_episode_metrics, run_episode
from hydraulic_hop.physics.trajectory import minimum_jerk_blend, stance_reference, swing_reference


class ScriptedJumpPolicy:
    """Callable policy for a leg env: reads ``step_count``, writes ``action``."""

    def __init__(self, cfg: ScriptedJumpConfig, leg: LegTaskConfig, start: tuple[float, float]):
        self.cfg, self.leg = cfg, leg
        self.x0, self.z0 = start  # crouch foot position relative to the hip
        self.low = np.asarray(leg.action_low)
        self.high = np.asarray(leg.action_high)

    def end_state(self, t: float) -> np.ndarray:
        """Foot reference [x, z, vx, vz] (relative to the hip) at time t of the jump."""
        c = self.cfg
        if t <= c.push_time:
            x, _ = stance_reference(t, c.push_time, c.push_x, self.x0, self.z0)
            vx, _ = stance_reference(t, c.push_time, c.push_x, self.x0, self.z0, derivative=1)
            s = t / c.push_time
            z = self.z0 + minimum_jerk_blend(s) * (c.push_depth - self.z0)
            vz = minimum_jerk_blend(s, derivative=1) * (c.push_depth - self.z0) / c.push_time
            return np.array([x, z, vx, vz])
        ts = t - c.push_time
        args = (c.swing_time, c.push_x, c.push_depth, c.landing_x, c.landing_z, c.swing_peak)
        x, z = swing_reference(ts, *args)
        vx, vz = swing_reference(ts, *args, derivative=1)
        return np.array([x, z, vx, vz])

    def action(self, decision: int) -> np.ndarray:
        end = self.end_state((decision + 1) * self.leg.decision_period)
        return np.clip(2.0 * (end - self.low) / (self.high - self.low) - 1.0, -1.0, 1.0)

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        decisions = tensordict["step_count"].reshape(-1).tolist()
        actions = np.stack([self.action(int(k)) for k in decisions])
        return tensordict.set("action", torch.as_tensor(actions, dtype=torch.float32)
                              .reshape(*tensordict.batch_size, 4))


def scripted_task_config(task: TaskConfig, cfg: ScriptedJumpConfig) -> TaskConfig:
    """``task`` at the scripted jump's decision period, with the same episode time limit."""
    leg = task.leg
    decisions = max(1, round(leg.max_decisions * leg.decision_period / cfg.decision_period))
    return dataclasses.replace(task, leg=dataclasses.replace(
        leg, decision_period=cfg.decision_period, max_decisions=decisions))


def scripted_policy_for(env, cfg: ScriptedJumpConfig) -> ScriptedJumpPolicy:
    """The scripted policy for a leg env, starting from that env's crouch. The env must decide
    at ``cfg.decision_period`` (``scripted_task_config``)."""
    leg = env.task_config.leg
    if abs(leg.decision_period - cfg.decision_period) > 1e-12:
        raise ValueError(f"the scripted jump samples its formulas every algo.scripted."
                         f"decision_period={cfg.decision_period} s, but this env decides every "
                         f"task.leg.decision_period={leg.decision_period} s (build it from "
                         "scripted_task_config)")
    td = env.reset()
    start = tuple(float(v) for v in td["reference_position"].reshape(-1, 2)[0])
    return ScriptedJumpPolicy(cfg, leg, start)


@dataclass
class Aim:
    """Where an aimed jump was aimed, and what the best jump found did."""

    target: tuple[float, float]  # (h, d): apex height, landing x relative to the start (m)
    jump: ScriptedJumpConfig  # the formulas' constants with the push found
    apex: float
    landing_x: float
    jumps: int  # simulated jumps the search ran

    @property
    def miss(self) -> float:
        """Distance (m) in (apex, landing) from the target."""
        return math.hypot(self.apex - self.target[0], self.landing_x - self.target[1])


def aim_target(task: TaskConfig) -> tuple[float, float] | None:
    """(h, d) an aimed jump aims at: leg_distance's target, or leg_jump's height with a landing
    where the foot took off; None where the task has no fixed target (the obstacle course, or
    leg_goal drawing a target per episode)."""
    if task.samples_targets or LEG_TARGET_SIZES.get(task.name, 0) == 0 or not task.target:
        return None
    return float(task.target[0]), float(task.target[1]) if len(task.target) > 1 else 0.0


def aim_scripted_jump(env, cfg: ScriptedJumpConfig, target: tuple[float, float]) -> Aim:
    """The push (push_depth, push_x) whose jump in ``env`` lands closest to ``target`` (h, d):
    the best of a grid over cfg.aim_push_depth x cfg.aim_push_x, refined by a pattern search
    (a step to a better neighbour, or half the step) within those ranges. The env decides at
    cfg.decision_period (``scripted_task_config``); its episodes are deterministic, so every
    jump is evaluated once."""
    spans = np.array([cfg.aim_push_depth, cfg.aim_push_x], dtype=float)
    results: dict[tuple[float, float], tuple[float, float, float]] = {}

    def evaluate(push: np.ndarray) -> float:
        key = (round(float(push[0]), 9), round(float(push[1]), 9))
        if key not in results:
            jump = dataclasses.replace(cfg, push_depth=key[0], push_x=key[1])
            metrics = leg_episode_metrics(run_episode(env, scripted_policy_for(env, jump)),
                                          env.task_config)
            apex, landing = metrics["apex"], metrics["landing_x"]
            miss = math.hypot(apex - target[0], landing - target[1])
            results[key] = (miss if math.isfinite(miss) else math.inf, apex, landing)
        return results[key][0]

    grid = [np.linspace(low, high, cfg.aim_grid) for low, high in spans]
    best = min((np.array([depth, x]) for depth in grid[0] for x in grid[1]), key=evaluate)
    step = (spans[:, 1] - spans[:, 0]) / (cfg.aim_grid - 1)
    for _ in range(cfg.aim_refinements):
        step = step / 2.0
        while True:  # walk to better neighbours at this step
            neighbours = [np.clip(best + sign * step * axis, spans[:, 0], spans[:, 1])
                          for axis in np.eye(2) for sign in (-1.0, 1.0)]
            better = min(neighbours, key=evaluate)
            if evaluate(better) >= evaluate(best):
                break
            best = better
    _, apex, landing = results[(round(float(best[0]), 9), round(float(best[1]), 9))]
    jump = dataclasses.replace(cfg, push_depth=float(best[0]), push_x=float(best[1]))
    return Aim(target, jump, apex, landing, len(results))
