"""The soak (tools/soak.py): 10k hostile steps per task, and the counts that must stay zero."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydraulic_hop.config import SoakConfig, load_task_config
from hydraulic_hop.tools.soak import MUST_BE_ZERO, run_soak

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("task", ["pogo_single", "pogo_stutter", "leg_jump", "leg_distance",
                                  "leg_obstacles"])
def test_ten_thousand_hostile_steps_stay_sane(task, tmp_path):
    cfg = SoakConfig(task=load_task_config(task), steps=10_000, num_envs=16, progress=False)
    result = run_soak(cfg, tmp_path)
    total = result["total"]
    assert total["steps"] >= 10_000
    for key in MUST_BE_ZERO:
        assert total[key] == 0, (key, result)
    assert result["passed"]
    assert json.loads((tmp_path / "soak.json").read_text())["total"] == total
    if task.startswith("leg"):  # the extremes are measured, and physical
        hyd = cfg.task.leg.hydraulics
        # the hostile actions drive the cylinders to both ends of their stroke, so that
        # stroke_violations == 0 says something
        assert total["cylinder_length_min_m"] < hyd.stroke_min + 1e-3
        assert total["cylinder_length_max_m"] > hyd.stroke_max - 1e-3
        # the check valves (0.05 MPa) and the relief valves (21 MPa) hold the pressures, clear
        # of the safety clip's 0 and 24 MPa
        assert 0.5 * hyd.anticavitation_pressure < 1e6 * total["pressure_min_mpa"]
        assert 1e6 * total["pressure_max_mpa"] < 1.1 * hyd.relief_pressure
        # the rail's end stops hold the rig: the foot at most a leg's length (0.7 m) past them
        rail = cfg.task.leg.model
        assert rail.rail_min - 0.75 < total["foot_x_min_m"]
    else:  # at the ends of the 25 mm stroke about mid-stroke, not past them
        assert 0.99 * 12.5 < total["actuator_excursion_mm"] <= 12.5 + 1e-6


def test_soak_cli_reports_and_rejects_bad_input(tmp_path):
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    run = lambda *args: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "hydraulic_hop.soak", *args], cwd=REPO, env=env,
        capture_output=True, text=True, timeout=300)
    out = run("steps=300", "num_envs=4", "progress=false", f"hydra.run.dir={tmp_path / 'ok'}")
    assert out.returncode == 0, out.stderr[-2000:]
    assert "soak pogo_single" in out.stdout and "passed" in out.stdout
    assert (tmp_path / "ok" / "soak.json").is_file()
    out = run("kinds=[random,wild]", f"hydra.run.dir={tmp_path / 'bad'}")
    assert out.returncode == 2 and "kinds entry='wild'" in out.stderr
    assert not (tmp_path / "bad").exists()
