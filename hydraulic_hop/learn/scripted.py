"""A scripted jump built on paper A's stance and swing formulas, speaking the policy's language.

Push (stance) for ``push_time``: the foot (relative to the hip) sweeps in x by paper A's stance
formula from its crouch x to ``push_x`` while z extends along the same minimum-jerk blend to
``push_depth``: the leg straightens and throws the body up (and forward when push_x < 0).
Flight (swing) for ``swing_time``: paper A's swing formula from the push end to
(``landing_x``, ``landing_z``) through the retracted peak ``swing_peak``. Then hold.
At each decision the controller takes the formulas' position and velocity at the decision's end
and maps them to the normalised action [-1, 1]^4, so the same QuinticActionDecoder and tracking
loop as for TD3 execute it: what it reaches, a learned policy can reach.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from tensordict import TensorDictBase

from hydraulic_hop.config import LegTaskConfig, ScriptedJumpConfig, TaskConfig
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
