"""The benchmark runs and reports consistent figures (no speed is asserted: that is its job)."""

import math

import pytest

from hydraulic_hop.tools.bench import run


def test_bench_reports_every_rate():
    figures = run(seconds=0.05, batch_sizes=(), memory_frames=2000)
    for system in ("pogo", "leg"):
        f = figures[system]
        for key in ("raw_mj_step_per_s", "dm_control_substeps_per_s", "torchrl_substeps_per_s"):
            assert math.isfinite(f[key]) and f[key] > 0, (system, key)
        assert f["torchrl_over_raw"] == pytest.approx(
            f["torchrl_substeps_per_s"] / f["raw_mj_step_per_s"])
        assert f["torchrl_control_steps_per_s"] * f["substeps_per_control_step"] == \
            pytest.approx(f["torchrl_substeps_per_s"])
    assert figures["td3_updates_per_s"] > 0
    td3 = figures["td3"]
    assert all(math.isfinite(v) and v > 0 for v in td3.values())
    assert figures["td3_updates_per_s"] == td3["sample_and_update_replay_keys_per_s"]
    # The memory probe really filled a buffer and measured a live process (torch alone > 100 MB).
    assert figures["peak_rss_mb"]["frames"] == 2000
    assert 100 < figures["peak_rss_mb"]["mb"] < 4000


def test_bench_reports_the_batched_engine():
    figures = run(seconds=0.02, batch_sizes=(1, 2), memory_frames=0)
    for system in ("pogo", "leg"):
        f = figures[system]["batched"]
        assert set(f["per_num_envs"]) == {"1", "2"}
        for n, r in f["per_num_envs"].items():
            assert r["substeps_per_s"] > 0
            assert r["substeps_per_s"] == pytest.approx(
                r["control_steps_per_s"] * figures[system]["substeps_per_control_step"])
            assert r["over_raw"] == pytest.approx(r["substeps_per_s"] / r["raw_mj_step_per_s"])
            assert r["over_dm_wrapper_n1"] == pytest.approx(
                r["substeps_per_s"] / f["dm_wrapper_substeps_per_s"])
        assert f["best_num_envs"] in (1, 2)
        assert f["n1_over_dm_wrapper"] == f["per_num_envs"]["1"]["over_dm_wrapper_n1"]
        assert all(v > 0 for v in f["full_stack_substeps_per_s"].values())
