"""Tests of the sweep report (hydraulic_hop.analysis) on a tiny fake sweep with numbers worked
out by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from hydraulic_hop.analysis import leg_report
from hydraulic_hop.analysis.leg_report import _cell_title, course_hops, reward_label
from hydraulic_hop.analysis.replay import agent_traces
from hydraulic_hop.analysis.report import main, write_report
from hydraulic_hop.analysis.runs import ReportError, load_run
from hydraulic_hop.analysis.stats import BOOTSTRAP_SEED, efficiency_gain

POGO_COLUMNS = ["frames", "episodes", "updates", "wall_time_s", "eval_return", "eval_apex",
                "eval_steps", "eval_cumulative_power", "eval_apex_per_power", "eval_terminated",
                "train_return", "loss_critic", "loss_actor"]
TOTAL = 1000
# The final evaluations of the fake runs: (return, apex [m], sum p [W]) per seed 0, 1, 2.
HEIGHT = [(1.0, 0.010, 20.0), (2.0, 0.012, 22.0), (3.0, 0.014, 24.0)]
EFFICIENCY = [(0.5, 0.008, 10.0), (0.7, 0.009, 11.0), (0.9, 0.010, 13.0)]
# Student t, 97.5% quantiles (from tables)
T_975_1DOF = 12.706204736174696
T_975_2DOF = 4.302652729911275


def _algo_yaml(name: str = "td3", total: int = TOTAL, result: str | None = None,
               flat: bool = False) -> str:
    """A run's algo config as .hydra/config.yaml holds it; ``flat``: as runs from before the
    algo keys were grouped wrote it."""
    if flat:
        return (f"algo:\n  name: {name}\n  total_frames: {total}\n"
                + (f"  result: {result}\n" if result else ""))
    return (f"algo:\n  name: {name}\n  collector:\n    total_frames: {total}\n"
            + (f"  eval:\n    result: {result}\n" if result else ""))


def _write_run(path: Path, *, task="pogo_single", reward="height", seed=0, system="pogo",
               total=TOTAL, rows=None, columns=POGO_COLUMNS, log: str = "",
               algo: str = "td3", result: str | None = None, flat: bool = False,
               residual: str | None = None, jump_start: str | None = None,
               demonstrations: str | None = None) -> Path:
    (path / ".hydra").mkdir(parents=True)
    reward_node = f"\n  reward:\n    kind: {reward}" if system == "pogo" else ""
    if residual is not None:
        reward_node += f"\n  residual:\n    source: {residual}"
    algo_node = "".join(f"  {key}:\n    source: {source}\n" for key, source in
                        (("jump_start", jump_start), ("demonstrations", demonstrations)) if source)
    (path / ".hydra" / "config.yaml").write_text(
        f"task:\n  name: {task}\n  system: {system}{reward_node}\n"
        + _algo_yaml(algo, total, result, flat) + algo_node + f"seed: {seed}\n")
    (path / ".hydra" / "overrides.yaml").write_text(f"- task={task}\n- seed={seed}\n")
    (path / "train.log").write_text(log)
    if rows is not None:
        lines = [",".join(columns)] + [",".join(str(row.get(c, "nan")) for c in columns)
                                       for row in rows]
        (path / "metrics.csv").write_text("\n".join(lines) + "\n")
    return path


def _pogo_rows(ret, apex, sum_p, frames=TOTAL):
    """An untrained first evaluation, then the final one."""
    first = {"frames": 0, "eval_return": 0.0, "eval_apex": 0.0, "eval_cumulative_power": 2.0,
             "eval_apex_per_power": 0.0}
    last = {"frames": frames, "eval_return": ret, "eval_apex": apex,
            "eval_cumulative_power": sum_p, "eval_apex_per_power": apex / sum_p}
    return [first, {**first, "frames": frames // 2, "eval_return": ret / 2}, last]


@pytest.fixture
def sweep(tmp_path):
    """Two sweep dirs: pogo_single x {height, efficiency} x 3 seeds, four broken runs and a
    scripted one; a leg run in a second dir."""
    root = tmp_path / "sweep"
    n = 0
    for reward, finals in (("height", HEIGHT), ("efficiency", EFFICIENCY)):
        for seed, final in enumerate(finals):
            _write_run(root / f"{n}_pogo_single_seed{seed}", reward=reward, seed=seed,
                       rows=_pogo_rows(*final))
            n += 1
    _write_run(root / f"{n}_pogo_single_seed3", seed=3, rows=_pogo_rows(9.0, 0.05, 30.0, 500))
    _write_run(root / f"{n + 1}_pogo_single_seed4", seed=4)  # no metrics.csv
    nan_rows = _pogo_rows(9.0, 0.05, 30.0)
    nan_rows[1]["eval_return"] = "nan"
    _write_run(root / f"{n + 2}_pogo_single_seed5", seed=5, rows=nan_rows)
    _write_run(root / f"{n + 3}_pogo_single_seed6", seed=6, rows=_pogo_rows(9.0, 0.05, 30.0),
               log="[2025-01-01][__main__][INFO] - start\nTraceback (most recent call last):\n"
                   '  File "x.py", line 1\nRuntimeError: boom\n')
    _write_run(root / f"{n + 4}_pogo_single_seed7", seed=7, algo="scripted",
               rows=_pogo_rows(9.0, 0.05, 30.0, 0))
    legs = tmp_path / "legs" / "leg_distance_seed0"
    _write_run(legs, task="leg_distance", system="leg", rows=[
        {"frames": 0, "eval_return": -13.5, "eval_apex": 0.02, "eval_landing_x": 0.13,
         "eval_success": 0.0},
        {"frames": TOTAL, "eval_return": -5.5, "eval_apex": 0.49, "eval_landing_x": 0.99,
         "eval_success": 1.0}],
        columns=["frames", "eval_return", "eval_apex", "eval_landing_x", "eval_success"])
    return root, tmp_path / "legs"


def _group(report, task, reward):
    (group,) = [g for g in report["pogo"] if g["task"] == task and g["reward"] == reward]
    return group


def test_table_means_and_intervals_by_hand(sweep, tmp_path):
    root, legs = sweep
    report = write_report([root, legs], out=tmp_path / "out")
    height = _group(report, "pogo_single", "height")
    assert height["n"] == 3 and height["seeds"] == [0, 1, 2]
    # Returns 1, 2, 3: mean 2, s = 1, half width t * 1 / sqrt(3).
    m = height["metrics"]["return"]
    assert m["mean"] == pytest.approx(2.0)
    assert m["low"] == pytest.approx(2.0 - T_975_2DOF / math.sqrt(3))
    assert m["high"] == pytest.approx(2.0 + T_975_2DOF / math.sqrt(3))
    # Apex 10, 12, 14 mm: mean 12, s = 2.
    m = height["metrics"]["apex"]
    assert m["mean"] == pytest.approx(12.0)
    assert m["high"] - m["mean"] == pytest.approx(T_975_2DOF * 2 / math.sqrt(3))
    # sum p 10, 11, 13 W: mean 34/3, s^2 = ((-4/3)^2 + (-1/3)^2 + (5/3)^2) / 2 = 7/3.
    m = _group(report, "pogo_single", "efficiency")["metrics"]["sum_p"]
    assert m["mean"] == pytest.approx(34 / 3)
    assert m["high"] - m["mean"] == pytest.approx(T_975_2DOF * math.sqrt(7 / 3) / math.sqrt(3))
    # Apex per power in mm/W, straight from the runs' eval_apex_per_power.
    app = _group(report, "pogo_single", "efficiency")["metrics"]["apex_per_power"]
    assert app["values"] == pytest.approx([0.8, 9 / 11, 10 / 13])
    assert "return_pct_of_optimum" not in height["metrics"]  # no optimum given

    md = (tmp_path / "out" / "report.md").read_text()
    assert "| pogo_single | height | 3 | 2.00 [" in md
    assert "95% confidence interval" in md and "Student t" in md


def test_guided_runs_get_their_own_rows(sweep, tmp_path):
    """A run that corrects the optimizer's command (task.residual) is never pooled with the
    unguided runs of its task and reward: its row is in a table of its own."""
    root, _ = sweep
    command = {"frames": 0, "eval_return": 9.0, "eval_apex": 0.04,  # a residual's untrained
               "eval_cumulative_power": 30.0, "eval_apex_per_power": 0.04 / 30.0}
    _write_run(root / "99_guided_seed0", seed=0, residual="opt/optimize.json", result="best",
               rows=[command] + _pogo_rows(5.0, 0.03, 30.0)[1:])
    _write_run(root / "98_guided_seed0", seed=0, jump_start="opt/optimize.json",
               rows=_pogo_rows(8.0, 0.04, 30.0))
    _write_run(root / "97_guided_seed0", seed=0, demonstrations="opt/optimize.json",
               rows=_pogo_rows(7.0, 0.04, 30.0))
    report = write_report([root], out=tmp_path / "out")
    assert _group(report, "pogo_single", "height")["seeds"] == [0, 1, 2]
    guided = {g["guide"]: g for g in report["pogo_guided"]}
    assert sorted(guided) == ["demonstrations", "jump_start", "residual"]
    assert guided["demonstrations"]["metrics"]["return"]["mean"] == pytest.approx(7.0)
    assert (guided["residual"]["task"], guided["residual"]["reward"], guided["residual"]["n"]) == (
        "pogo_single", "height", 1)
    assert guided["residual"]["metrics"]["return"]["mean"] == pytest.approx(9.0)
    assert guided["jump_start"]["metrics"]["return"]["mean"] == pytest.approx(8.0)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "### Guided runs (the optimizer's command as a prior)" in md
    assert "the command the optimum is measured by (demonstrations, jump_start, residual)" in md
    assert (guided["residual"]["untrained_delivered"], guided["jump_start"]["untrained_delivered"]
            ) == (1, 0)
    assert "delivered the untrained policy (a residual's: the command)" in md


def test_each_learner_gets_its_own_rows_and_curves(sweep, tmp_path):
    """Population learners' runs (algo=cemrl, pga_me) are rows of their own per task and
    reward, never pooled with TD3's, and the learners' mean curves share a figure."""
    root, _ = sweep
    for seed, ret in enumerate((4.0, 6.0)):
        _write_run(root / f"90_cemrl_seed{seed}", seed=seed, algo="cemrl",
                   rows=_pogo_rows(ret, 0.03, 30.0))
    _write_run(root / "92_pga_me_seed0", seed=0, algo="pga_me", rows=_pogo_rows(7.0, 0.03, 30.0))
    report = write_report([root], out=tmp_path / "out")
    assert _group(report, "pogo_single", "height")["seeds"] == [0, 1, 2]  # TD3's alone
    methods = {g["method"]: g for g in report["pogo_methods"]
               if (g["task"], g["reward"]) == ("pogo_single", "height")}
    assert sorted(methods) == ["cemrl", "pga_me", "td3"]  # TD3's row beside them
    assert methods["td3"]["seeds"] == [0, 1, 2]
    assert methods["cemrl"]["n"] == 2 and methods["cemrl"]["seeds"] == [0, 1]
    assert methods["cemrl"]["metrics"]["return"]["mean"] == pytest.approx(5.0)
    assert methods["pga_me"]["metrics"]["return"]["mean"] == pytest.approx(7.0)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "### Learners side by side" in md and "| cemrl | pogo_single | height | 2 | 5.00 [" in md
    assert (tmp_path / "out" / "learning_curves_methods.png").stat().st_size > 0


def test_learner_rows_count_the_last_evaluation_and_the_time_to_the_target(tmp_path):
    """With a return optimum, a learner's row counts its seeds at >= 95% of it at the last
    evaluation, and each seed's wall time to its first evaluation there (by hand)."""
    root = tmp_path / "sweep"
    opt = tmp_path / "opt"
    opt.mkdir()
    (opt / "optimize.json").write_text(json.dumps(_optimum([1.0] * 20, ret=10.0)))
    for seed, (mid, last) in enumerate(((9.6, 9.0), (9.0, 9.7), (5.0, 6.0))):
        rows = _pogo_rows(last, 0.03, 30.0)
        rows[1]["eval_return"] = mid
        for k, row in enumerate(rows):
            row["wall_time_s"] = 10.0 * (k + 1)
        _write_run(root / f"{seed}_cemrl_seed{seed}", seed=seed, algo="cemrl", rows=rows)
    _write_run(root / "9_td3_seed0", rows=_pogo_rows(9.0, 0.03, 30.0))
    report = write_report([root], out=tmp_path / "out", optimum=[opt])
    (row,) = [g for g in report["pogo_methods"] if g["method"] == "cemrl"]
    # at the last evaluation only seed 1 is at 9.5 or more; seed 0 reached it mid-run (20 s)
    assert row["last_seeds_at_target"] == 1
    assert row["wall_time_to_target_s"] == [20.0, 30.0, None]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| 1 of 3 | 2 of 3, median 25 |" in md


def test_efficiency_gain_and_welch_p(sweep, tmp_path):
    root, _ = sweep
    report = write_report([root], out=tmp_path / "out")
    (gain,) = report["efficiency_gain"]
    eff = [1e3 * a / p for _, a, p in EFFICIENCY]
    hei = [1e3 * a / p for _, a, p in HEIGHT]
    assert gain["gain"] == pytest.approx(np.mean(eff) / np.mean(hei) - 1)
    # Welch: t over the unpooled standard error, Welch-Satterthwaite degrees of freedom (3.25
    # here; a pooled Student test would take 4, and give p = 0.0008 instead of 0.0021)
    se2 = [np.var(x, ddof=1) / len(x) for x in (eff, hei)]
    t_welch = (np.mean(eff) - np.mean(hei)) / math.sqrt(sum(se2))
    dof = sum(se2) ** 2 / sum(s ** 2 / (len(eff) - 1) for s in se2)
    assert 3 < dof < 4
    assert gain["p_value"] == pytest.approx(2 * stats.t.sf(t_welch, dof))
    assert gain["paper_b"] == 0.154
    assert gain["low"] <= gain["gain"] <= gain["high"]
    # The bootstrap is seeded: the same data give the same interval, another seed another one.
    again = efficiency_gain(eff, hei)
    assert (again["low"], again["high"]) == (gain["low"], gain["high"])
    other = efficiency_gain(eff, hei, seed=BOOTSTRAP_SEED + 1)
    assert (other["low"], other["high"]) != (gain["low"], gain["high"])
    md = (tmp_path / "out" / "report.md").read_text()
    assert f"{100 * gain['gain']:+.1f}%" in md and "+15.4%" in md


def test_failed_runs_are_listed_with_reasons(sweep, tmp_path):
    root, legs = sweep
    report = write_report([root, legs], out=tmp_path / "out")
    reasons = {f["seed"]: "; ".join(f["reasons"]) for f in report["failed"]}
    assert set(reasons) == {3, 4, 5, 6, 7}
    assert "unfinished: 500 of 1000 frames" in reasons[3]
    assert "no metrics.csv" in reasons[4]
    assert "NaN evaluation return (first at 500 frames)" in reasons[5]
    assert "error in train.log: RuntimeError: boom" in reasons[6]
    assert "algo=scripted: not a training run" in reasons[7]
    assert _group(report, "pogo_single", "height")["n"] == 3  # none of them in the table
    md = (tmp_path / "out" / "report.md").read_text()
    for reason in reasons.values():
        assert reason.split(";")[0] in md
    # The leg run has its own table.
    (leg,) = report["leg"]
    assert leg["task"] == "leg_distance" and leg["landing_x"] == pytest.approx(0.99)
    assert leg["successes"] == 1 and leg["evaluations"] == 2
    assert "## Leg runs" in md and "| 0.490 | 0.990 | yes | 1 / 2 |" in md


def test_result_best_scores_every_run_at_its_best_evaluation(tmp_path):
    """Two runs trained with algo.eval.result=last whose best evaluation is not their last: by
    default the table takes their last rows, with result=best their best ones; the traces then
    skip the recording (it holds the last evaluation) for the best checkpoint."""
    root = tmp_path / "sweep"
    # (return, apex [m], sum p [W]) per evaluation; seed 0 peaks in the middle, seed 1 last.
    evaluations = {0: [(0.0, 0.0, 2.0), (5.0, 0.030, 40.0), (3.0, 0.020, 30.0)],
                   1: [(0.0, 0.0, 2.0), (4.0, 0.025, 35.0), (4.5, 0.027, 36.0)]}
    for seed, evals in evaluations.items():
        rows = [{"frames": TOTAL * k // 2, "eval_return": r, "eval_apex": a,
                 "eval_cumulative_power": p, "eval_apex_per_power": a / p}
                for k, (r, a, p) in enumerate(evals)]
        run = _write_run(root / f"{seed}_pogo_single_seed{seed}", seed=seed, rows=rows)
        (run / "pogo_single.rrd").write_bytes(b"not read")
    last = _group(write_report([root], out=tmp_path / "last"), "pogo_single", "height")
    assert last["metrics"]["return"]["values"] == pytest.approx([3.0, 4.5])
    assert last["results"] == ["last"]
    report = write_report([root], out=tmp_path / "best", result="best")
    best = _group(report, "pogo_single", "height")
    assert best["metrics"]["return"]["values"] == pytest.approx([5.0, 4.5])
    assert best["metrics"]["apex"]["values"] == pytest.approx([30.0, 27.0])
    assert best["results"] == ["best"] and report["result"] == "best"
    assert "scored at its best evaluation (`result=best`)" in (
        tmp_path / "best" / "report.md").read_text()
    run = load_run(root / "0_pogo_single_seed0")
    run.result_override = "best"
    arrays, why = agent_traces(run)
    assert arrays is None and why == "pogo_single.rrd holds the last evaluation"
    with pytest.raises(ReportError, match="result='first'"):
        write_report([root], result="first")


def test_runs_from_before_the_algo_groups_pool_with_todays(tmp_path):
    """A run dir whose config keeps the algo keys flat (written before they were grouped) reads
    as today's: its total_frames and result, and no config difference from a grouped run of the
    same recipe when the two are pooled as seeds."""
    root = tmp_path / "sweep"
    evals = [(0.0, 0.0, 2.0), (5.0, 0.030, 40.0), (3.0, 0.020, 30.0)]  # the best in the middle
    rows = [{"frames": TOTAL * k // 2, "eval_return": r, "eval_apex": a,
             "eval_cumulative_power": p, "eval_apex_per_power": a / p}
            for k, (r, a, p) in enumerate(evals)]
    for seed, flat in ((0, True), (1, False)):
        _write_run(root / f"{seed}_pogo_single_seed{seed}", seed=seed, rows=rows, result="best",
                   flat=flat)
    _write_run(root / "2_pogo_single_seed2", seed=2, rows=rows[:2], flat=True)  # stopped short
    old, new = (load_run(root / f"{seed}_pogo_single_seed{seed}") for seed in (0, 1))
    assert old.config["algo"] == new.config["algo"] == {
        "name": "td3", "collector": {"total_frames": TOTAL}, "eval": {"result": "best"}}
    assert old.total_frames == new.total_frames == TOTAL and old.result == "best"
    report = write_report([root], out=tmp_path / "out")
    group = _group(report, "pogo_single", "height")
    assert group["n"] == 2 and group["config_differences"] == []
    assert group["metrics"]["return"]["values"] == pytest.approx([5.0, 5.0])  # their best
    (failed,) = report["failed"]
    assert f"unfinished: {TOTAL // 2} of {TOTAL} frames" in "; ".join(failed["reasons"])


LEG_COLUMNS = ["frames", "episodes", "eval_return", "eval_apex", "eval_landing_x", "eval_success",
               "eval_supply_volume_l", "eval_hydraulic_energy_j", "eval_peak_pressure_mpa"]


def _leg_run(path: Path, seed: int, finals: list[tuple], *, printed: bool = False,
             preset: str | None = None, jump: bool = False) -> None:
    """A leg_distance run for target (0.5, 1.0), or with ``jump`` a leg_jump run for 0.5 m:
    evaluations (episodes, apex, landing, success), the last with oil 0.05 + seed/100 L,
    energy 800 + seed J, 20 MPa."""
    switches = ("close_shaping: false\n    goal_weight: 0.0\n    overshoot_penalty: 0.0\n"
                "    overshoot_reset: true" if printed else
                "close_shaping: true\n    goal_weight: -10.0\n    overshoot_penalty: -2.0\n"
                "    overshoot_reset: false")
    (path / ".hydra").mkdir(parents=True)
    (path / ".hydra" / "config.yaml").write_text(
        f"task:\n  name: {'leg_jump' if jump else 'leg_distance'}\n  system: leg\n"
        f"  target: {[0.5] if jump else [0.5, 1.0]}\n"
        f"  preset: {preset or 'null'}\n  presets: {{h0.6_d1.2: [0.6, 1.2]}}\n  leg:\n    "
        f"{switches}\n" + _algo_yaml() + f"seed: {seed}\n")
    rows = [{"frames": TOTAL * (k + 1) // len(finals), "episodes": episodes, "eval_return": -1.0,
             "eval_apex": apex, "eval_landing_x": landing, "eval_success": float(success),
             "eval_supply_volume_l": 0.05 + seed / 100, "eval_hydraulic_energy_j": 800 + seed,
             "eval_peak_pressure_mpa": 20.0}
            for k, (episodes, apex, landing, success) in enumerate(finals)]
    lines = [",".join(LEG_COLUMNS)] + [",".join(str(r[c]) for c in LEG_COLUMNS) for r in rows]
    (path / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_paper_a_table_by_hand(tmp_path):
    root = tmp_path / "legs"
    _leg_run(root / "0", 0, [(100, 0.30, 0.6, 0), (240, 0.52, 1.03, 1), (400, 0.51, 0.98, 1)])
    _leg_run(root / "1", 1, [(100, 0.40, 0.7, 0), (250, 0.45, 1.20, 0), (410, 0.47, 1.02, 1)])
    _leg_run(root / "2", 2, [(100, 0.40, 0.7, 0), (250, 0.60, 1.20, 0), (390, 0.60, 1.30, 0)])
    _leg_run(root / "3", 0, [(100, 0.56, 0.9, 0), (200, 0.56, 0.9, 0)], printed=True)
    # a preset's run: its saved config keeps the yaml's default target beside the preset's name
    _leg_run(root / "4", 0, [(100, 0.61, 1.19, 1)], preset="h0.6_d1.2")
    report = write_report([root], out=tmp_path / "out")
    goal, printed, preset = report["paper_a"]  # sorted by target, then reward label
    assert preset["target"] == [0.6, 1.2] and preset["apex_error_m"]["values"] == pytest.approx(
        [0.01])
    assert (goal["reward"], printed["reward"]) == ("goal-directed", "paper A as printed")
    assert goal["task"] == "leg_distance" and goal["target"] == [0.5, 1.0]
    assert goal["seeds"] == 3 and goal["successes"] == 2 and printed["successes"] == 0
    # every evaluation of these short runs is among each seed's last 8: 2 + 1 + 0 of 3 each
    assert (goal["late_successes"], goal["late_evaluations"]) == (3, 9)
    errors = [0.01, -0.03, 0.10]
    assert goal["apex_error_m"]["values"] == pytest.approx(errors)
    assert goal["apex_error_m"]["mean"] == pytest.approx(np.mean(errors))
    assert goal["largest_apex_miss_m"] == pytest.approx(0.10)
    assert goal["landing_error_m"]["values"] == pytest.approx([-0.02, 0.02, 0.30])
    assert goal["first_success_episode"][:2] == [240, 410] and math.isnan(
        goal["first_success_episode"][2])
    assert goal["oil_l"]["mean"] == pytest.approx(0.06) and goal["energy_j"]["mean"] == 801
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Paper A's table (leg)" in md
    assert ("| leg_distance | 0.5, 1 | goal-directed | 2 of 3 | 3 of 9 | +2.7 [" in md
            and "| 240, 410, never | 0.060 | 801 | 20.0 |" in md)
    assert (tmp_path / "out" / "leg_curves.png").stat().st_size > 0
    assert "leg_curves.png" in report["figures"]


def test_leg_jump_rows_give_the_landing_offset_from_take_off(tmp_path):
    """leg_jump has no landing target: its row says how far from take-off each jump landed."""
    root = tmp_path / "legs"
    _leg_run(root / "0", 0, [(100, 0.52, 0.10, 1)], jump=True)
    _leg_run(root / "1", 1, [(100, 0.49, -0.30, 1)], jump=True)
    report = write_report([root], out=tmp_path / "out")
    (row,) = report["paper_a"]
    assert row["task"] == "leg_jump" and row["successes"] == 2
    assert row["landing_error_m"]["n"] == 0  # no d to miss
    assert row["landing_offset_m"]["values"] == pytest.approx([0.10, -0.30])
    assert row["largest_landing_offset_m"] == pytest.approx(0.30)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| +0.5 [-18.6, +19.6]; 2.0 | offset -10.0 [" in md and "]; 30.0 |" in md


def _goal_run(path: Path, seed: int, grid: list[tuple]) -> None:
    """A leg_goal run over h 0.5-0.6 m, d 1.0-1.2 m (a 2 x 2 grid): its final goal_grid.json
    holds ``grid``'s (h, d, apex, landing) episodes; success within 5 cm of both."""
    (path / ".hydra").mkdir(parents=True)
    (path / ".hydra" / "config.yaml").write_text(
        "task:\n  name: leg_goal\n  system: leg\n  target_range: [[0.5, 0.6], [1.0, 1.2]]\n"
        "  target_grid: 2\n  leg:\n    close_shaping: true\n    goal_weight: -10.0\n"
        "    overshoot_penalty: -2.0\n    overshoot_reset: false\n"
        + _algo_yaml() + f"seed: {seed}\n")
    episodes = [{"target": [h, d], "apex": apex, "landing_x": landing,
                 "success": float(abs(apex - h) <= 0.05 and abs(landing - d) <= 0.05)}
                for h, d, apex, landing in grid]
    row = {"frames": TOTAL, "episodes": 500, "eval_return": -1.0,
           "eval_apex": np.mean([e["apex"] for e in episodes]),
           "eval_landing_x": np.mean([e["landing_x"] for e in episodes]),
           "eval_success": np.mean([e["success"] for e in episodes]),
           "eval_supply_volume_l": 0.05, "eval_hydraulic_energy_j": 800,
           "eval_peak_pressure_mpa": 20.0}
    (path / "metrics.csv").write_text(",".join(LEG_COLUMNS) + "\n"
                                      + ",".join(str(row[c]) for c in LEG_COLUMNS) + "\n")
    (path / "goal_grid.json").write_text(json.dumps(
        {"frames": TOTAL, "target_range": [[0.5, 0.6], [1.0, 1.2]], "success_tolerance": 0.05,
         "episodes": episodes}))


def test_goal_conditioned_section_by_hand(tmp_path):
    root = tmp_path / "sweep"
    _goal_run(root / "0", 0, [(0.5, 1.0, 0.51, 0.98), (0.5, 1.2, 0.52, 1.21),
                              (0.6, 1.0, 0.62, 1.03), (0.6, 1.2, 0.70, 1.20)])  # 3 hits
    _goal_run(root / "1", 1, [(0.5, 1.0, 0.40, 1.00), (0.5, 1.2, 0.50, 1.30),
                              (0.6, 1.0, 0.50, 1.00), (0.6, 1.2, 0.61, 1.24)])  # 1 hit
    _leg_run(root / "2", 0, [(100, 0.52, 1.03, 1)])  # a per-target policy at (0.5, 1.0)
    report = write_report([root], out=tmp_path / "out")
    goal = report["leg_goal"]
    assert [s["hits"] for s in goal["seeds"]] == [3, 1] and goal["targets"] == 4
    assert goal["hit_rate"]["mean"] == pytest.approx(0.5)
    # hit rates 0.75 and 0.25: s = sqrt(2 * 0.25^2), s / sqrt(2) = 0.25
    assert goal["hit_rate"]["high"] == pytest.approx(0.5 + T_975_1DOF * 0.25)
    first, second, third = goal["paper_targets"]
    assert first["target"] == [0.5, 1.0] and first["hits"] == 1 and first["seeds"] == 2
    assert first["apex_error_m"]["values"] == pytest.approx([0.01, -0.10])
    assert first["landing_error_m"]["values"] == pytest.approx([-0.02, 0.0])
    assert first["per_target_policies"]["successes"] == 1
    assert second["target"] == [0.6, 1.2] and second["hits"] == 1
    assert second["per_target_policies"] is None
    assert third["seeds"] == 0  # (0.7, 1.4) is not on this grid
    # the per-target run keeps its own row in paper A's table; leg_goal has none there
    assert [r["task"] for r in report["paper_a"]] == ["leg_distance"]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## One policy for every target (leg_goal)" in md
    assert "| 0 | 1000 | 3 of 4 (75%) |" in md and "Hit rate over seeds: 50%" in md
    assert "| 0.5, 1 | 1 of 2 | -4.5 [" in md and "| 1 of 1 | +2.0 | +3.0 |" in md
    # its run row: the share of the grid hit, and no evaluation that hit all of it
    assert "| 75% of the grid | 0 / 1 hit the whole grid |" in md
    assert (tmp_path / "out" / "leg_goal_grid.png").stat().st_size > 0


def test_leg_foot_paths_come_from_the_episode_recordings(tmp_path):
    import rerun as rr

    from hydraulic_hop.recording import RerunLogger

    root = tmp_path / "legs"
    _leg_run(root / "0", 0, [(100, 0.30, 0.6, 0), (240, 0.52, 1.03, 1)])
    _leg_run(root / "1", 1, [(100, 0.40, 0.7, 0), (250, 0.45, 1.20, 0)])  # no recording
    t = np.linspace(0.0, 0.8, 9)
    x, z = 1.03 * t / 0.8, 0.52 * np.sin(np.pi * t / 0.8)
    with RerunLogger("leg_distance", root / "0") as logger:
        for ti, xi, zi in zip(t, x, z):
            logger.experiment.set_time("sim_time", duration=float(ti))
            logger.experiment.log("eval/signals/foot/x", rr.Scalars(float(xi)))
            logger.experiment.log("eval/signals/foot/height", rr.Scalars(float(zi)))
    runs = [load_run(root / "0"), load_run(root / "1")]
    path = leg_report._foot_path(runs[0])
    np.testing.assert_allclose(path[0], x)
    np.testing.assert_allclose(path[1], z)
    assert leg_report._foot_path(runs[1]) is None
    report = write_report([root], out=tmp_path / "out")
    assert (tmp_path / "out" / "leg_foot_paths.png").stat().st_size > 0
    assert "leg_foot_paths.png" in report["figures"]


def _optimum(command, *, objective="return", ret=4.0, apex=0.020):
    """An optimizer result (tools.optimize's optimize.json keys) with made-up figures."""
    return {"task": "pogo_single", "reward_kind": "height", "objective": objective,
            "parameterization": "bang_bang", "command": command, "return": ret, "apex": apex,
            "apex_per_jump": [apex], "sum_p": 30.0, "apex_per_power": apex / 30.0,
            "steps": len(command),
            "pareto": [{"weight": w, "apex": apex * (1 - w), "sum_p": 30.0 * (1 - w) + 1,
                        "return": ret * (1 - w), "command": command} for w in (0.0, 0.5, 0.9)]}


def test_optimum_percentages_and_figures(sweep, tmp_path):
    root, _ = sweep
    command = [[1.0]] * 10 + [[-1.0]] * 10 + [[0.0]] * 20
    # Two results for pogo_single / height, as tools.optimize writes them (optimize.json in a
    # Hydra run dir): the best return is objective=return's, the best apex objective=apex's.
    for objective, ret, apex in (("return", 4.0, 0.020), ("apex", 3.0, 0.025)):
        run = root / "optimize" / f"pogo_single_height_{objective}"
        (run / ".hydra").mkdir(parents=True)
        (run / ".hydra" / "config.yaml").write_text("task:\n  name: pogo_single\n")
        (run / "optimize.json").write_text(json.dumps(
            _optimum(command, objective=objective, ret=ret, apex=apex)))
    out = tmp_path / "out"
    report = write_report([root], optimum=[root / "optimize"], out=out)
    # 6 + 5 left out; the optimizer's run dirs are not training runs
    assert report["counts"]["runs"] == 11
    m = _group(report, "pogo_single", "height")["metrics"]
    assert m["return_pct_of_optimum"]["values"] == pytest.approx([25.0, 50.0, 75.0])  # of 4.0
    assert m["apex_pct_of_optimum"]["values"] == pytest.approx([40.0, 48.0, 56.0])  # of 25 mm
    group = _group(report, "pogo_single", "height")  # the bar: >= 95% per seed
    assert group["return_seeds_at_target"] == 0 and group["apex_seeds_at_target"] == 0
    # The efficiency runs: no return optimum for their reward, the task's best apex for apex.
    m = _group(report, "pogo_single", "efficiency")["metrics"]
    assert "return_pct_of_optimum" not in m
    assert m["apex_pct_of_optimum"]["values"] == pytest.approx([32.0, 36.0, 40.0])
    assert [o["objective"] for o in report["optima"]] == ["apex", "return"]
    for entry in report["optima"]:
        replay = entry["replay"]
        assert "error" not in replay, replay
        assert replay["steps"] <= len(command) and not replay["agrees"]  # made-up figures
    for name in ("learning_curves.png", "pareto.png", "traces_pogo_single.png"):
        assert (out / name).stat().st_size > 10_000, name
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "(pareto.png)" in md and "(traces_pogo_single.png)" in md
    assert "| 50.0 [" in md and "**differs from the file**" in md
    assert "| 0 of 3 / 0 of 3 |" in md
    assert json.loads((out / "report.json").read_text())["optima"][0]["task"] == "pogo_single"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["{tmp}/nowhere"], "no such directory: '{tmp}/nowhere'"),
        (["{tmp}/empty"], "no training runs under '{tmp}/empty'"),
        (["{sweep}", "optimum={tmp}/bad.json"], "'{tmp}/bad.json' is not valid JSON"),
        (["{sweep}", "optimum={tmp}/partial.json"], "'{tmp}/partial.json' lacks ["),
        (["{sweep}", "colour=red"], "unknown key 'colour'"),
        (["{sweep}", "result=median"], "result='median': expected one of ['last', 'best']"),
        (["{sweep}", "out="], "'out=': out= needs a value"),
        (["{sweep}", "out={tmp}/a", "result=last", "result=best"],
         "result= given twice ('last' and 'best')"),
        (["{sweep}", "--colour"], "unrecognized arguments: --colour; usage: python -m "),
        (["out={tmp}/a"], "no SWEEP_DIR given; usage: python -m hydraulic_hop.report SWEEP_DIR"),
        ([], "no SWEEP_DIR given; usage:"),
    ],
)
def test_cli_errors_are_one_line(sweep, tmp_path, capsys, args, message):
    (tmp_path / "empty").mkdir()
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "partial.json").write_text(json.dumps({"task": "pogo_single",
                                                       "reward_kind": "height"}))
    subst = {"tmp": str(tmp_path), "sweep": str(sweep[0])}
    assert main([a.format(**subst) for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert message.format(**subst) in err


@pytest.mark.parametrize(("key", "filename", "content", "message"), [
    ("sizing", "sizing.json", None, "sizing='{path}': no such file or directory"),
    ("sizing", "sizing.json", {"targets": [{"task": "leg_jump"}]},
     "lacks its config or its targets' summaries"),
    ("sizing", "sizing.json", "{", "is not readable JSON"),
    ("robustness", "robustness.json", None, "robustness='{path}': no such file or directory"),
    ("robustness", "robustness.json", {"task": "leg_jump", "system": "leg"},
     "lacks its system, controllers or episodes"),
    ("robustness", "robustness.json", "[", "is not readable JSON"),
])
def test_a_bad_result_file_is_a_one_line_error(tmp_path, key, filename, content, message):
    """sizing= and robustness= name a file that is missing, unreadable or not the command's."""
    from test_sizing import _leg_sweep

    path = tmp_path / filename
    if content is not None:
        path.write_text(content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(ReportError) as err:
        write_report([_leg_sweep(tmp_path / "runs")], out=tmp_path / "out", **{key: [path]})
    assert message.format(path=path) in str(err.value) and "\n" not in str(err.value)


def test_cli_takes_key_value_items_and_prints_a_usage(sweep, tmp_path, capsys):
    root, legs = sweep
    out = tmp_path / "out"
    assert main([str(root), f"out={out}", str(legs), "result=best"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["result"] == "best" and report["counts"]["leg"] == 1  # both dirs read
    assert f"  {out / 'report.md'}" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    help_text = capsys.readouterr().out
    assert help_text.startswith("usage: python -m hydraulic_hop.report SWEEP_DIR [SWEEP_DIR ...]"
                                " [optimum=DIR_OR_JSON ...] [design=DIR_OR_JSON ...]"
                                " [sizing=DIR_OR_JSON ...] [courses=DIR_OR_JSON ...]"
                                " [robustness=DIR_OR_JSON ...] [out=DIR] [result=last|best]\n")
    for item in ("optimum=DIR_OR_JSON", "design=DIR_OR_JSON", "sizing=DIR_OR_JSON",
                 "courses=DIR_OR_JSON", "robustness=DIR_OR_JSON", "out=DIR", "result=last|best"):
        assert f"\n  {item} " in help_text


def test_reward_label_reads_the_switches_with_leg_jumps_fall_penalty():
    goal = {"close_shaping": True, "goal_weight": -10.0, "overshoot_penalty": -2.0,
            "overshoot_reset": False}
    printed = {"close_shaping": False, "goal_weight": 0.0, "overshoot_penalty": 0.0,
               "overshoot_reset": True}
    for fall in (0.0, -5.0):  # leg_distance's and leg_jump's defaults: both goal-directed
        assert reward_label({"task": {"leg": {**goal, "fall_penalty": fall}}}) == "goal-directed"
    assert reward_label({"task": {"leg": printed}}) == "paper A as printed"
    course = reward_label({"task": {"leg": {**printed, "fall_penalty": -5.0,
                                            "collision_penalty": -10.0}}})
    assert course == "paper A + fall_penalty=-5, collision_penalty=-10"
    steeper = reward_label({"task": {"leg": {**goal, "goal_weight": -30.0}}})
    assert steeper == "goal-directed, goal_weight=-30"
    # a jump priced for landing in place is its own cell, never pooled with the plain one
    in_place = reward_label({"task": {"leg": {**goal, "landing_weight": -2.0}}})
    assert in_place == "goal-directed, landing_weight=-2"
    mixed = reward_label({"task": {"leg": {**printed, "goal_weight": -10.0}}})
    assert mixed != "paper A as printed" and "goal_weight=-10.0" in mixed


def test_leg_panel_titles_name_the_target_and_leave_the_course_bare():
    assert _cell_title(("leg_distance", (0.5, 1.0), "goal-directed")) == \
        "leg_distance 0.5, 1 m (goal-directed)"
    assert _cell_title(("leg_obstacles", (), "paper A as printed")) == \
        "leg_obstacles (paper A as printed)"


def test_course_hops_reads_clearances_and_hop_apexes_from_a_foot_path():
    # two parabolic hops: x 0-1 m (apex 0.6 m) and 1-2 m (apex 0.3 m), over boxes at 0.5 m
    # (0.4 tall) and 1.5 m (0.5 tall: the second hop passes below its top), and one at 3 m
    x = np.linspace(0.0, 2.0, 2001)
    s = np.mod(x, 1.0)
    z = np.where(x < 1.0, 2.4, 1.2) * s * (1.0 - s)
    hops = course_hops(x, z, [[0.5, 0.4, 0.1], [1.5, 0.5, 0.1], [3.0, 0.6, 0.1]],
                       takeoff_height=0.005)
    # lowest foot over the first box: at x = 0.45 (or 0.55), 2.4 * 0.45 * 0.55 = 0.594
    assert hops["clearance_m"][0] == pytest.approx(0.594 - 0.4, abs=1e-3)
    assert hops["clearance_m"][1] == pytest.approx(1.2 * 0.45 * 0.55 - 0.5, abs=1e-3)
    assert hops["clearance_m"][2] is None  # the foot never got there
    assert hops["hop_apex_m"] == pytest.approx([0.6, 0.3], abs=1e-3)


def _design_run(path: Path, seed: int, frequency: float, apex: float) -> Path:
    """A pogo_single run trained on a spring of ``frequency`` (no end stop), final apex given."""
    run = _write_run(path, seed=seed, rows=_pogo_rows(7.0, apex, 40.0))
    config = run / ".hydra" / "config.yaml"
    config.write_text(config.read_text().replace(
        "  system: pogo\n", f"  system: pogo\n  pogo:\n    natural_frequency_hz: {frequency}\n"
        "    spring_travel: null\n    control_timestep: 0.01\n"))
    return run


def _design_sweep_file(path: Path) -> Path:
    rows = [{"design": {"natural_frequency_hz": f}, "apex": a, "energy": e, "sum_p": 100 * e}
            for f, a, e in ((3.0, 0.090, 1.0), (18.0, 0.012, 0.2))]
    nominal = {"design": {"natural_frequency_hz": 11.13}, "apex": 0.0335, "energy": 0.5,
               "sum_p": 50.0}
    front = {"library": "optuna (NSGAIISampler)", "front": [
        {"design": {"natural_frequency_hz": 9.0}, "apex": 0.040, "energy": 0.45},
        {"design": {"natural_frequency_hz": 3.0}, "apex": 0.090, "energy": 1.0}]}
    path.mkdir(parents=True)
    (path / "design_sweep.json").write_text(json.dumps({
        "task": "pogo_single", "objective": "apex", "parameterization": "bang_bang",
        "swept": ["natural_frequency_hz"],
        "nominal": nominal, "designs": rows, "best": rows[0], "front": front,
        "spring_travel": 0.05, "end_stop_restitution": 0.5}))
    return path


def test_design_section_scores_agents_on_their_own_and_the_best_design(tmp_path):
    # three agents on paper B's spring, one on the swept 3 Hz spring and one on a spring the
    # sweep never optimized (7 Hz: no own-design score)
    runs = tmp_path / "runs"
    finals = ((11.13, 0.030), (11.13, 0.0335), (11.13, 0.0368), (3.0, 0.045), (7.0, 0.02))
    for seed, (frequency, apex) in enumerate(finals):
        _design_run(runs / f"{seed}_pogo_single_seed{seed}", seed, frequency, apex)
    sweep_dir = _design_sweep_file(tmp_path / "design")
    report = write_report([runs], design=[sweep_dir], out=tmp_path / "out")
    (row,) = report["designs"]
    (agents,) = row["agents"]
    assert agents["n"] == 5 and agents["n_own_design"] == 4
    own = agents["apex_pct_of_own_design"]
    assert own["values"] == pytest.approx([100 * 0.030 / 0.0335, 100.0, 100 * 0.0368 / 0.0335,
                                           50.0])
    best = agents["apex_pct_of_best_design"]
    assert best["values"] == pytest.approx([100 * a / 0.090 for _, a in finals])
    assert agents["other_end_stop"] == ["none (no end stop)"]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Designs: the agents against the optimum of every design" in md
    assert "(4 of 5 on a swept design)" in md and "no end stop" in md
    assert (tmp_path / "out" / "design_front_pogo_single.png").stat().st_size > 10_000
    # an optimum= search of the same dir passes over the sweep's own file
    with pytest.raises(ReportError, match="no optimizer JSON"):
        write_report([runs], optimum=[sweep_dir], out=tmp_path / "out")


def test_learned_designs_are_scored_apart_at_the_design_they_delivered(tmp_path):
    """Runs with algo.design.learn: their design is the result evaluation's (the metrics row's
    design columns), not their config's; they form their own row, named as learned."""
    runs = tmp_path / "runs"
    _design_run(runs / "0_pogo_single_seed0", 0, 11.13, 0.0335)
    for seed, (frequency, apex) in enumerate(((3.0, 0.081), (5.2, 0.070)), start=1):
        run = _design_run(runs / f"{seed}_pogo_single_seed{seed}", seed, 11.13, apex)
        config = run / ".hydra" / "config.yaml"
        config.write_text(config.read_text().replace(
            "algo:\n", "algo:\n  design:\n    learn: true\n"))
        columns = POGO_COLUMNS + ["design_natural_frequency_hz", "design_stiffness",
                                  "design_stiffness_std"]
        rows = [{**r, "design_natural_frequency_hz": f, "design_stiffness": (f / 11.13) ** 2 - 1,
                 "design_stiffness_std": 0.1} for r, f in zip(
            _pogo_rows(7.0, apex, 40.0), (8.97, 6.0, frequency))]
        lines = [",".join(columns)] + [",".join(str(r.get(c, "nan")) for c in columns)
                                       for r in rows]
        (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    report = write_report([runs], design=[_design_sweep_file(tmp_path / "design")],
                          out=tmp_path / "out")
    fixed, learned = report["designs"][0]["agents"]
    assert not fixed["learned_design"] and fixed["n"] == 1
    assert learned["learned_design"] and learned["n"] == 2 and learned["n_own_design"] == 1
    assert learned["designs"] == [{"natural_frequency_hz": 3.0}, {"natural_frequency_hz": 5.2}]
    assert learned["apex_pct_of_own_design"]["values"] == pytest.approx([90.0])
    assert learned["apex_pct_of_best_design"]["values"] == pytest.approx([90.0, 70 / 0.9])
    md = (tmp_path / "out" / "report.md").read_text()
    assert "height, learned design (natural_frequency_hz 3, 5.2)" in md
    # the runs' own table: each delivered design and its jump; never pooled with fixed designs
    assert [(r["seed"], r["design"]["natural_frequency_hz"], r["apex"])
            for r in report["learned_designs"]] == [(1, 3.0, 0.081), (2, 5.2, 0.070)]
    assert "## Learned designs" in md and "| spring [Hz] 5.2 | 70.0 |" in md
    (pooled,) = report["pogo"]
    assert pooled["n"] == 1
    assert (tmp_path / "out" / "learned_designs.png").stat().st_size > 10_000


@pytest.mark.parametrize(("content", "message"), [
    (None, "design='{path}': no such file or directory"),
    ({"task": "pogo_single"},
     "lacks ['objective', 'parameterization', 'swept', 'nominal', 'designs', 'best']"),
    ({"task": "pogo_single", "objective": "apex", "parameterization": "free", "swept": [],
      "designs": [], "best": {}, "nominal": {"apex": 0.03}},
     "every design's row needs its design, apex and energy"),
])
def test_a_bad_design_sweep_is_a_one_line_error(sweep, tmp_path, content, message):
    path = tmp_path / "design_sweep.json"
    if content is not None:
        path.write_text(json.dumps(content))
    with pytest.raises(ReportError) as err:
        write_report([sweep[0]], design=[path], out=tmp_path / "out")
    assert message.format(path=path) in str(err.value)
