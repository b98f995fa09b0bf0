"""The scripted jump: paper A's formulas, aimed in the simulator at the task's target."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydraulic_hop.config import ConfigError, ScriptedJumpConfig, load_task_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.rollouts import leg_episode_metrics, run_episode
from hydraulic_hop.learn.scripted import (
    aim_scripted_jump,
    aim_target,
    scripted_policy_for,
    scripted_task_config,
)

REPO = Path(__file__).resolve().parents[1]


def _jump(task_name: str, jump: ScriptedJumpConfig, **task) -> dict[str, float]:
    cfg = scripted_task_config(load_task_config(task_name, task), jump)
    env = make_env_from_config(cfg, seed=0)
    return leg_episode_metrics(run_episode(env, scripted_policy_for(env, jump)), cfg)


def test_the_formulas_alone_ignore_the_target():
    """Why the jump is aimed: unaimed, it jumps the same 0.73 m, and lands 1.2 m behind its
    start, whichever target the task names (the hip lags the knee in the 0.15 s push)."""
    fixed = ScriptedJumpConfig(aim=False)
    low, high = (_jump("leg_jump", fixed, target=[h]) for h in (0.5, 0.7))
    assert low["apex"] == high["apex"] == pytest.approx(0.731, abs=0.005)
    assert low["landing_x"] == pytest.approx(-1.18, abs=0.02)
    assert (low["success"], high["success"]) == (0.0, 1.0)


def test_aiming_finds_a_push_that_meets_the_target_and_reports_what_it_did():
    task = scripted_task_config(load_task_config("leg_jump", {"target": [0.6]}),
                                ScriptedJumpConfig())
    env = make_env_from_config(task, seed=0)
    aim = aim_scripted_jump(env, ScriptedJumpConfig(), aim_target(task))
    assert aim.target == (0.6, 0.0)
    assert abs(aim.apex - 0.6) <= 0.05 and abs(aim.landing_x) <= 0.3
    # what it reports is what its push does when flown again
    again = _jump("leg_jump", aim.jump, target=[0.6])
    assert (again["apex"], again["landing_x"]) == pytest.approx((aim.apex, aim.landing_x))
    assert again["success"] == 1.0
    lo, hi = ScriptedJumpConfig().aim_push_depth
    assert lo <= aim.jump.push_depth <= hi and aim.jumps >= ScriptedJumpConfig().aim_grid ** 2


def test_only_fixed_targets_are_aimed_at():
    assert aim_target(load_task_config("leg_distance", {"target": [0.6, 1.2]})) == (0.6, 1.2)
    assert aim_target(load_task_config("leg_obstacles")) is None
    assert aim_target(load_task_config("leg_goal")) is None  # a target drawn per episode


def test_aim_ranges_are_checked():
    with pytest.raises(ConfigError, match=r"algo.scripted.aim_push_x=\[0.1, -0.4\]"):
        ScriptedJumpConfig(aim_push_x=[0.1, -0.4])
    with pytest.raises(ConfigError, match="algo.scripted.aim_grid=1"):
        dataclasses.replace(ScriptedJumpConfig(), aim_grid=1)


def test_the_scripted_command_meets_leg_jumps_default_target(tmp_path):
    """``python -m hydraulic_hop.train task=leg_jump algo=scripted``: within 5 cm of the default
    0.5 m, landing within 0.3 m of its start, and the terminal says so."""
    out = subprocess.run(
        [sys.executable, "-m", "hydraulic_hop.train", "task=leg_jump", "algo=scripted",
         f"hydra.run.dir={tmp_path}"], cwd=REPO, capture_output=True, text=True, timeout=300,
        env={**os.environ, "HYDRA_FULL_ERROR": "0"})
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads((tmp_path / "metrics.json").read_text())
    assert summary["target"] == [0.5]
    assert abs(summary["eval_apex"] - 0.5) <= 0.05 and abs(summary["eval_landing_x"]) <= 0.3
    lines = out.stdout.strip().splitlines()
    assert lines[-6] == "task       leg_jump  (target h 0.50 m)"
    assert lines[-4] == "success    yes"
    assert lines[-1] == f"run dir    {tmp_path.resolve()}"
