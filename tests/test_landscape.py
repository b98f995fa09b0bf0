"""The landscape probe (analysis/landscape.py): a trained agent's deterministic episode is one
open-loop command whose replay gives its return exactly, and the probe's pieces measure what
they say on the real physics."""

import json

import numpy as np
import pytest

from hydraulic_hop.analysis import landscape
from hydraulic_hop.config import load_task_config
from hydraulic_hop.tools.open_loop import PopulationEvaluator, random_held

TINY = {"collector.total_frames": 300, "collector.init_random_frames": 200,
        "collector.frames_per_batch": 100, "optim.updates_per_batch": 5,
        "network.hidden_sizes": [16, 16], "eval.every_frames": 100}


def test_an_agents_episode_replays_open_loop_to_its_return(train_pogo, tmp_path):
    train_pogo(tmp_path / "run", TINY)
    task_cfg, command, agent_return = landscape.agent_command(tmp_path / "run")
    evaluator = PopulationEvaluator(task_cfg)
    line = landscape.interpolation(evaluator, command, command, points=3)
    assert line == [agent_return] * 3  # float32 sums of the same rewards


def test_interpolation_ends_are_the_two_commands_and_the_probe_reports_them(train_pogo,
                                                                            tmp_path):
    task_cfg = load_task_config("pogo_single")
    evaluator = PopulationEvaluator(task_cfg)
    rng = np.random.default_rng(0)
    a, b = rng.choice([-1.0, 1.0], 30), rng.choice([-1.0, 1.0], 30)
    line = landscape.interpolation(evaluator, a, b, points=5)
    ends = evaluator(np.stack([np.pad(a, (0, 470)), np.pad(b, (0, 470))]))
    assert (line[0], line[-1]) == (ends.exact_return(0), ends.exact_return(1))

    # with sigma 0 every sample is the command itself
    best = landscape.neighbourhood(evaluator, a, [0.0], 4, rng)
    assert best["0.0"] == float(ends.returns[0])

    # the take-off windows, against a plain loop over the same random commands
    rows = landscape.held_takeoffs(evaluator, 64, 6, np.random.default_rng(1))
    batch = evaluator(random_held(np.random.default_rng(1), 64, 60, 6))
    for row in rows:
        low, high = row["takeoff_steps"]
        inside = [i for i in range(64) if (batch.rewards[:, i] > 0).any()
                  and low <= int(np.flatnonzero(batch.rewards[:, i] > 0)[0]) < (high or 10**9)]
        assert row["count"] == len(inside)
        assert row["best_return"] == (max(batch.returns[inside]) if inside else None)
    assert sum(r["count"] for r in rows) > 0

    train_pogo(tmp_path / "run", TINY)
    optimum = {"task": "pogo_single", "reward_kind": "height", "return": line[-1],
               "command": b.tolist()}
    (tmp_path / "optimize.json").write_text(json.dumps(optimum))
    out = landscape.probe(tmp_path / "run", tmp_path / "optimize.json", samples=16)
    assert out["agent_open_loop_return"] == out["agent_return"]
    assert out["interpolation"][-1] == round(line[-1], 3)
    assert set(out["neighbourhood_best"]) == {str(s) for s in landscape.SIGMAS}
    (tmp_path / "other.json").write_text(json.dumps({**optimum, "task": "pogo_stutter"}))
    with pytest.raises(ValueError, match="pogo_stutter"):  # another task's optimum
        landscape.probe(tmp_path / "run", tmp_path / "other.json", samples=16)
