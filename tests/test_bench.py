"""The benchmark runs and reports consistent figures (no speed is asserted: that is its job)."""

import math

import pytest

from hydraulic_hop.bench import run


def test_bench_reports_every_rate():
    figures = run(seconds=0.05)
    for system in ("pogo", "leg"):
        f = figures[system]
        for key in ("raw_mj_step_per_s", "dm_control_substeps_per_s", "torchrl_substeps_per_s"):
            assert math.isfinite(f[key]) and f[key] > 0, (system, key)
        assert f["torchrl_over_raw"] == pytest.approx(
            f["torchrl_substeps_per_s"] / f["raw_mj_step_per_s"])
        assert f["torchrl_control_steps_per_s"] * f["substeps_per_control_step"] == \
            pytest.approx(f["torchrl_substeps_per_s"])
    assert figures["td3_updates_per_s"] > 0
