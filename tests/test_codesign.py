"""Learned co-design (algo.design.learn, learn/design_search.py): the training engine's draws
follow the design distribution, CEM moves it to the best design of a known score, and a run
delivers its design to its checkpoint, metrics, recording and evaluate, and resumes exactly."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from test_resume import SHORT, _parameters, _rows, _train

from hydraulic_hop.config import ConfigError, TrainConfig, load_task_config
from hydraulic_hop.config.codesign import CoDesignConfig
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.checkpoint import load_checkpoint
from hydraulic_hop.learn.design_search import DesignSearch
from hydraulic_hop.learn.evaluate import evaluate
from hydraulic_hop.recording import read_recording

RANGE = [-0.9, 0.2]
CODESIGN = ("experiment=codesign_single", "algo.design.start_frames=300",
            "algo.design.candidates=3", "algo.design.elites=1")


def _task(**randomize):
    return load_task_config("pogo_single", {"randomize": {"stiffness": RANGE, "observe": True,
                                                          **randomize}})


def test_training_draws_follow_the_design_distribution():
    """Each new episode's stiffness level is a draw of N(mean, std) truncated to the range, and
    its simulation runs that spring; an axis without a distribution stays uniform."""
    task = _task(damping=[0.0, 1.0])
    env = make_env_from_config(task, num_envs=400, seed=3, training=True)
    env.base_env.set_level_distribution({"stiffness": (-0.8, 0.1)})
    env.reset()
    levels = env.base_env.episode_levels
    stiffness, damping = levels["stiffness"], levels["damping"]
    assert RANGE[0] <= stiffness.min() and stiffness.max() <= RANGE[1]
    # truncated at -0.9, one std below the mean: the truncated normal's mean and std
    a, b = (RANGE[0] + 0.8) / 0.1, (RANGE[1] + 0.8) / 0.1
    pdf = [math.exp(-x * x / 2) / math.sqrt(2 * math.pi) for x in (a, b)]
    mass = 0.5 * (math.erf(b / math.sqrt(2)) - math.erf(a / math.sqrt(2)))
    mean = -0.8 + 0.1 * (pdf[0] - pdf[1]) / mass
    std = 0.1 * math.sqrt(1 + (a * pdf[0] - b * pdf[1]) / mass - ((pdf[0] - pdf[1]) / mass) ** 2)
    assert stiffness.mean() == pytest.approx(mean, abs=4 * std / math.sqrt(400))
    assert stiffness.std() == pytest.approx(std, rel=0.15)
    assert damping.mean() == pytest.approx(0.5, abs=4 * 0.29 / math.sqrt(400))  # uniform
    # each simulation's kernel row holds its drawn spring
    from hydraulic_hop.physics import pogo_kernel as K

    k = env.base_env.engine.params[:, K.P_STIFFNESS]
    np.testing.assert_allclose(k, task.pogo.stiffness * (1 + stiffness), rtol=1e-12)
    with pytest.raises(ValueError, match="actuator_mass"):
        env.base_env.set_level_distribution({"actuator_mass": (0.0, 0.1)})  # not drawn


def test_cem_update_moves_the_given_way_toward_the_elites():
    """By hand: elites -0.5 and -0.3 of scores 3 and 2, smoothing 0.5, from mean -0.35."""
    cfg = CoDesignConfig(learn=True, candidates=4, elites=2, smoothing=0.5, initial_std=0.5,
                         min_std=0.05)
    search = DesignSearch(cfg, _task(), seed=0)
    assert search.mean[0] == pytest.approx(-0.35) and search.std[0] == pytest.approx(0.55)
    designs = [{"stiffness": v} for v in (-0.8, -0.5, 0.1, -0.3)]
    search.update(designs, [1.0, 3.0, 0.0, 2.0])
    assert search.mean[0] == pytest.approx(0.5 * -0.35 + 0.5 * -0.4)
    assert search.std[0] == pytest.approx(0.5 * 0.55 + 0.5 * 0.1)
    search.update([{"stiffness": -0.6}] * 4, [0.0] * 4)  # no spread among the elites
    assert search.std[0] == pytest.approx(max(0.5 * 0.325, 0.05 * 1.1))


def test_scouts_find_a_better_design_far_from_a_collapsed_distribution():
    """A spread at its floor around level -0.2 and a score whose better peak is at -0.75: the
    Gaussian's own candidates never reach it, the uniform scouts do and the mean moves there."""
    def score(d):
        x = d["stiffness"]
        return 1.0 - abs(x + 0.2) + 2.0 * math.exp(-((x + 0.75) / 0.15) ** 2)

    for scouts, found in ((0, -0.2), (2, -0.75)):
        cfg = CoDesignConfig(learn=True, start_frames=0, scouts=scouts)
        search = DesignSearch(cfg, _task(), seed=2)
        search.mean[:], search.std[:] = -0.2, search.min_std
        for _ in range(20):
            search.step(frames=1, score=score)
        assert search.mean[0] == pytest.approx(found, abs=0.03), scouts
    drawn = DesignSearch(CoDesignConfig(learn=True, scouts=3), _task(), seed=0).sample(8, 3)
    assert len(drawn) == 8


def test_cem_finds_the_best_design_of_a_known_score():
    """A score peaked at k x 0.2 (level -0.8), as the optimizer's single jump is: in 20
    generations of 8 candidates the mean is within 0.03 of it, the spread at its floor."""
    cfg = CoDesignConfig(learn=True, start_frames=0)
    search = DesignSearch(cfg, _task(), seed=5)
    for _ in range(20):
        search.step(frames=1, score=lambda d: -abs(d["stiffness"] + 0.8))
    assert search.mean[0] == pytest.approx(-0.8, abs=0.03)
    assert search.std[0] == pytest.approx(cfg.min_std * 1.1, rel=0.5)
    early = DesignSearch(CoDesignConfig(learn=True, start_frames=100), _task(), seed=5)
    figures = early.step(frames=99, score=lambda d: 1 / 0)  # before start_frames: no scoring
    assert all(math.isnan(v) for v in figures.values())
    assert early.generations == 0 and early.mean[0] == pytest.approx(-0.35)


@pytest.mark.parametrize("change, message", [
    ({"task": {"randomize": {"observe": False}}}, "observe=true"),
    ({"algo": {"design": {"axes": ["damping"]}}}, "task.randomize.damping"),
    ({"algo": {"design": {"axes": ["delay"]}}}, "not a design parameter"),
    ({"algo": {"design": {"axes": ["supply_pressure"]}}}, "supply_pressure"),
    ({"algo": {"design": {"elites": 9}}}, "algo.design.elites"),
])
def test_a_design_search_the_task_cannot_take_is_a_clear_error(change, message):
    from omegaconf import OmegaConf

    base = {"task": {"name": "pogo_single", "system": "pogo",
                     "randomize": {"stiffness": RANGE, "observe": True}},
            "algo": {"design": {"learn": True}}}
    merged = OmegaConf.merge(OmegaConf.structured(TrainConfig), base, change)
    with pytest.raises(ConfigError, match=message):
        OmegaConf.to_object(merged)


@pytest.fixture(scope="module")
def codesign_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("codesign") / "run"
    out = _train(*SHORT, *CODESIGN, f"hydra.run.dir={run_dir}")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "design     spring" in out.stdout
    return run_dir


def test_a_codesign_run_delivers_its_design(codesign_run, tmp_path):
    summary = json.loads((codesign_run / "metrics.json").read_text())
    rows = _rows(codesign_run)
    means = [float(r["design_stiffness"]) for r in rows]
    # the distribution holds still until start_frames, then moves every evaluation
    early = [m for r, m in zip(rows, means) if int(r["frames"]) <= 300]
    assert len(set(early)) == 1 and early[0] == pytest.approx(-0.35)
    late = means[len(early):]
    assert len(set(late)) == len(late) and math.isnan(float(rows[0][
        "design_best_candidate_return"]))
    # the result's checkpoint holds the design its evaluation ran on
    ckpt = load_checkpoint(codesign_run)
    assert ckpt["design"]["stiffness"] == pytest.approx(summary["result_design_stiffness"])
    f0 = load_task_config("pogo_single").pogo.natural_frequency_hz
    assert summary["result_design_natural_frequency_hz"] == pytest.approx(
        f0 * math.sqrt(1 + summary["result_design_stiffness"]))
    # evaluate runs the policy on that design: the result evaluation's return exactly
    result = evaluate(codesign_run, out=tmp_path, progress=False)
    assert result["mean"]["return"] == pytest.approx(summary["result_eval_return"], rel=1e-6)
    assert result["design"]["levels"] == ckpt["design"]
    # the training recording shows the distribution moving
    rec = read_recording(codesign_run / "training.rrd",
                         entity=["train/design_stiffness", "train/design_stiffness_high",
                                 "train/design_natural_frequency_hz"])
    frames, logged = rec["series"]["train/design_stiffness"]
    np.testing.assert_allclose(logged, means, rtol=1e-6)
    _, high = rec["series"]["train/design_stiffness_high"]
    stds = [float(r["design_stiffness_std"]) for r in rows]
    np.testing.assert_allclose(high, np.add(means, stds), rtol=1e-6)
    views = [v["name"] for v in rec["blueprints"][0]["views"]]
    assert any(name.startswith("design: stiffness level") for name in views)


def test_a_killed_codesign_run_resumes_exactly(codesign_run, tmp_path):
    """The design distribution and its RNG are in the resume point: the killed run's rows
    (designs included) and parameters are the uninterrupted run's."""
    run_dir = tmp_path / "run"
    killed = _train(*SHORT, *CODESIGN, f"hydra.run.dir={run_dir}", fault="collect:10")
    assert killed.returncode == -9
    resumed = _train(f"resume={run_dir}", "progress=false",
                     f"hydra.run.dir={tmp_path / 'invocation'}")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert _rows(run_dir) == _rows(codesign_run)
    mine, reference = _parameters(run_dir), _parameters(codesign_run)
    for key in reference:
        torch.testing.assert_close(mine[key], reference[key], rtol=0, atol=0)


def test_a_leg_run_learns_its_supply_pressure_and_records_the_episode_on_it(tmp_path):
    """The leg's engine draws by the same rule: a design search over the supply pressure. The
    result's episode is replayed on the learned design's model for its 1 ms recording; on any
    other model the replay would not reproduce it (and warn)."""
    import warnings

    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_training

    cfg = compose_train_config([
        "task=leg_jump", "algo=td3_leg", "env.num_envs=1", "algo.collector.total_frames=60",
        "algo.collector.init_random_frames=20", "algo.collector.frames_per_batch=10",
        "algo.optim.updates_per_batch=5", "algo.network.hidden_sizes=[16,16]",
        "algo.eval.every_frames=20", "progress=false", "task.randomize.supply_pressure=[-0.5,0.2]",
        "task.randomize.observe=true", "algo.design.learn=true",
        "algo.design.axes=[supply_pressure]", "algo.design.start_frames=20",
        "algo.design.candidates=2", "algo.design.elites=1"])
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="replaying the leg episode")
        summary = run_training(cfg, tmp_path)
    nominal = cfg.task.leg.hydraulics.supply_pressure / 1e6
    rows = _rows(tmp_path)
    assert float(rows[0]["design_supply_pressure_mpa"]) == pytest.approx(nominal * (1 - 0.15))
    assert summary["result_design_supply_pressure_mpa"] == pytest.approx(
        nominal * (1 + summary["result_design_supply_pressure"]))
    assert len({r["design_supply_pressure"] for r in rows}) > 1  # it moved
