"""The benchmark runs and reports consistent figures (no speed is asserted: that is its job)."""

import math
import subprocess
from pathlib import Path

import pytest

from hydraulic_hop.tools import bench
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
        stack = f["transform_stack_n1"]
        assert stack["env_step_us"] > 0 and stack["full_step_us"] > 0
        assert stack["stack_us"] == pytest.approx(stack["full_step_us"] - stack["env_step_us"])
        assert stack["stack_over_env_step"] == pytest.approx(stack["stack_us"]
                                                             / stack["env_step_us"])
        assert stack["wrapper_us"] + stack["transforms_us"] == pytest.approx(stack["stack_us"])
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
        for r in f["per_num_envs"].values():
            assert r["substeps_per_s"] > 0
            assert r["substeps_per_s"] == pytest.approx(
                r["control_steps_per_s"] * figures[system]["substeps_per_control_step"])
            assert r["over_raw"] == pytest.approx(r["substeps_per_s"] / r["raw_mj_step_per_s"])
            assert r["over_dm_wrapper_n1"] == pytest.approx(
                r["substeps_per_s"] / f["dm_wrapper_substeps_per_s"])
        assert f["best_num_envs"] in (1, 2)
        assert f["n1_over_dm_wrapper"] == f["per_num_envs"]["1"]["over_dm_wrapper_n1"]
        assert all(v > 0 for v in f["full_stack_substeps_per_s"].values())


def test_compare_runs_both_trees_alternately_in_a_removed_worktree(monkeypatch, capsys):
    """compare= orchestration, with each benchmark run replaced by canned figures."""
    root = Path(bench.__file__).resolve().parents[2]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                          text=True, check=True).stdout.strip()
    calls = []

    def fake_run(tree, args, out):
        at = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tree, capture_output=True,
                            text=True, check=True).stdout.strip()
        calls.append((tree, at, args, out))
        if tree == root:  # this tree: a new figure, and a faster env
            return {"pogo": {"rate": 300.0 + len(calls), "new": 1.0}, "cpus": 2, "tag": "x"}
        return {"pogo": {"rate": 100.0 + len(calls), "old": 5.0}, "cpus": 2, "tag": "y"}

    monkeypatch.setattr(bench, "_run_bench", fake_run)
    result = bench.compare("HEAD", ["seconds=0.1"], repeats=3)
    assert [c[0] == root for c in calls] == [False, True] * 3  # REV first, then in turns
    rev_tree = calls[0][0]
    assert all(c[0] == rev_tree and c[1] == head and c[3] is None for c in calls[::2])
    assert all(c[2] == ["seconds=0.1"] for c in calls)
    assert all(c[3] is not None for c in calls[1::2])  # this tree is given out=
    assert not rev_tree.exists()  # the worktree is removed...
    listed = subprocess.run(["git", "worktree", "list"], cwd=root, capture_output=True,
                            text=True, check=True).stdout
    assert str(rev_tree) not in listed  # ...and unregistered
    assert result["rev_commit"] == head
    assert result["this_tree"] == {"pogo.rate": 304.0, "pogo.new": 1.0, "cpus": 2.0}
    assert result["rev_tree"] == {"pogo.rate": 103.0, "pogo.old": 5.0, "cpus": 2.0}
    bench._print_compare(result)
    printed = capsys.readouterr().out
    assert "pogo.rate" in printed and "2.951" in printed  # 304 / 103
    assert "only in this tree (not compared): pogo.new" in printed
    assert "only in HEAD (not compared): pogo.old" in printed


@pytest.mark.parametrize("argv,message", [
    (["repeats=2"], "repeats= goes with compare=REV"), (["compare=HEAD", "repeats=0"], ">= 1"),
    (["speed=1"], "'speed=1': unknown argument 'speed'"), (["seconds=0"], "must be > 0"),
    (["secnds=3"], "(did you mean seconds?)"), (["num_envs=a"], "num_envs='a' must be positive")])
def test_bad_arguments_say_what_is_wrong(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        bench.main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.startswith("error: ") and err.count("\n") == 1
    assert message in err
