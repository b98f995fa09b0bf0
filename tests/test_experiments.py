"""Experiment configs (conf/experiment/): what they sweep, and that a sweep really runs its jobs
in parallel into one sweep directory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hydra import compose, initialize_config_dir

from hydraulic_hop.config import CONF_DIR, register_configs

# A sweep job of a few seconds: 200 frames, a small network.
TINY = ("algo.collector.total_frames=200", "algo.collector.init_random_frames=100",
        "algo.eval.every_frames=100", "algo.network.hidden_sizes=[16]")


def test_paper_b_is_the_papers_grid_on_the_joblib_launcher():
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=paper_b"],
                      return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    assert params["task"].split(",") == ["pogo_single", "pogo_stutter"]
    assert params["task.reward.kind"].split(",") == ["height", "efficiency"]
    assert params["seed"] == "range(10)"  # 2 x 2 x 10 = 40 agents, as in paper B
    assert "joblib" in cfg.hydra.launcher._target_.lower()
    assert cfg.hydra.launcher.n_jobs == -1


def test_paper_b_sweep_runs_in_parallel_into_one_directory(tmp_path: Path):
    env = {k: v for k, v in os.environ.items() if k != "HYDRAULIC_HOP_RUN_ID"}
    out = subprocess.run(
        [sys.executable, "-m", "hydraulic_hop.train", "-m", "experiment=paper_b", "seed=0",
         "task=pogo_single", "task.reward.kind=height,efficiency", *TINY],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Joblib.Parallel" in out.stdout + out.stderr
    runs = sorted(p.parent for p in tmp_path.glob("outputs/multirun/*/*/*/metrics.json"))
    assert len(runs) == 2 and runs[0].parent == runs[1].parent, runs


def _compose(*overrides):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides), return_hydra_config=True)


PAPER_A_CELLS = {"goal": ("leg_goal", []), "jump_h0.5": ("leg_jump", [0.5]),
                 "jump_h0.6": ("leg_jump", [0.6]), "jump_h0.7": ("leg_jump", [0.7]),
                 "distance_h0.5_d1.0": ("leg_distance", [0.5, 1.0]),
                 "distance_h0.6_d1.2": ("leg_distance", [0.6, 1.2]),
                 "distance_h0.7_d1.4": ("leg_distance", [0.7, 1.4]),
                 "obstacles": ("leg_obstacles", [])}


def _typed(*overrides):
    from omegaconf import OmegaConf

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return OmegaConf.to_object(compose(config_name="config", overrides=list(overrides)))


def test_paper_a_sweeps_its_six_targets_and_the_course_on_the_leg_recipe():
    cfg = _compose("experiment=paper_a")
    params = cfg.hydra.sweeper.params
    assert params["paper_a_task"].split(",") == list(PAPER_A_CELLS) and params["seed"] == "range(5)"
    assert "joblib" in cfg.hydra.launcher._target_.lower()
    for cell, (task, target) in PAPER_A_CELLS.items():
        typed = _typed("experiment=paper_a", f"paper_a_task={cell}")
        assert (typed.task.name, typed.task.target) == (task, target), cell
        assert typed.task.leg.decision_period == 0.25
        # leg_distance's preset takes twice the gradient steps per frame, on 128 x 128 networks
        assert typed.algo.optim.updates_per_batch == (200 if task == "leg_distance" else 100)
        assert typed.algo.network.hidden_sizes == (
            [128, 128] if task == "leg_distance" else [256, 256])
        # the course needs its 6 s; a single jump is over in 3-4 decisions of 8
        assert typed.task.leg.max_decisions == (24 if task == "leg_obstacles" else 8)
        # the leg recipe: action search, the Polyak-averaged actor deployed (the course: the
        # slower average)
        assert typed.algo.loss.action_search_samples == 16
        assert typed.algo.eval.deployed_policy == (
            "average" if task == "leg_obstacles" else "target")
        # the one policy for every target trains 8x longer than a leg_jump one, the course 2x,
        # leg_distance 1.75x
        frames = {"leg_goal": 64000, "leg_obstacles": 16000, "leg_distance": 14000}.get(task, 8000)
        assert typed.algo.collector.total_frames == frames
        # every leg task keeps its best evaluation as its result (leg_goal the one its
        # validation targets pick)
        assert typed.algo.eval.result == "best"
        # a single jump is a jump in place: leg_jump also prices its landing's offset
        assert typed.task.leg.landing_weight == (-3.0 if task == "leg_jump" else 0.0)
        assert typed.task.samples_targets == (task == "leg_goal")
        assert typed.task.validation_grid == (task == "leg_goal")
        # the course's curriculum: training episodes also start before the second and third box
        assert len(typed.task.leg.start_ranges) == (3 if task == "leg_obstacles" else 0)
    # a key given on the command line still wins over the cell's
    typed = _typed("experiment=paper_a", "paper_a_task=obstacles", "task.leg.max_decisions=30")
    assert typed.task.leg.max_decisions == 30


def test_robust_experiments_train_every_cell_on_perturbed_models():
    """robust_pogo and robust_leg: each cell is its task's default recipe with per-episode
    draws of the robustness targets' axes (unobserved), on the batched engine that draws them."""
    pogo = _compose("experiment=robust_pogo").hydra.sweeper.params
    assert pogo["task"].split(",") == ["pogo_single", "pogo_stutter"]
    leg = _compose("experiment=robust_leg").hydra.sweeper.params
    cells = leg["paper_a_task"].split(",")
    assert cells == [c for c in PAPER_A_CELLS if c.startswith(("jump", "distance"))]
    assert pogo["seed"] == leg["seed"] == "1,2,3,4,5"
    expected = {"pogo_single": {"stiffness": [-0.2, 0.2], "damping": [-0.5, 2.0],
                                "actuator_mass": [-0.2, 0.2], "delay": [0, 1]},
                "leg": {"supply_pressure": [-0.15, 0.15], "valve_bandwidth": [-0.3, 0.3],
                        "friction": [-0.5, 0.5], "rig_mass": [-0.15, 0.15], "delay": [0, 1]}}
    for experiment, cell, key in (("robust_pogo", "task=pogo_single", "pogo_single"),
                                  ("robust_leg", "paper_a_task=jump_h0.6", "leg"),
                                  ("robust_leg", "paper_a_task=distance_h0.7_d1.4", "leg")):
        typed = _typed(f"experiment={experiment}", cell)
        drawn = {name: getattr(typed.task.randomize, name) for name in expected[key]}
        assert drawn == expected[key], (experiment, cell)
        assert not typed.task.randomize.observe and typed.env.engine == "batched"
        # the leg's delayed policy is told the action its delay holds back
        assert typed.task.observed_pending_actions == (1 if key == "leg" else 0)
    default = _typed("experiment=paper_a", "paper_a_task=distance_h0.7_d1.4")
    typed = _typed("experiment=robust_leg", "paper_a_task=distance_h0.7_d1.4")
    assert (typed.task.name, typed.task.target) == ("leg_distance", [0.7, 1.4])
    assert typed.algo == default.algo  # the task's own recipe


def test_size_leg_trains_every_target_on_observed_supply_pressures():
    """size_leg: paper A's six targets, each its task's default recipe, trained on supply
    pressures from 40% to 100% of the nominal supply that the policy is told."""
    params = _compose("experiment=size_leg").hydra.sweeper.params
    cells = params["paper_a_task"].split(",")
    assert sorted(cells) == sorted(c for c in PAPER_A_CELLS if c.startswith(("jump", "distance")))
    for cell in ("jump_h0.7", "distance_h0.5_d1.0"):
        typed = _typed("experiment=size_leg", f"paper_a_task={cell}")
        default = _typed("experiment=paper_a", f"paper_a_task={cell}")
        assert (typed.task.name, typed.task.target) == PAPER_A_CELLS[cell]
        assert typed.task.randomize.supply_pressure == [-0.6, 0.0]
        assert typed.task.randomize.observe and typed.env.engine == "batched"
        assert typed.algo == default.algo


def test_random_courses_trains_the_course_recipe_on_drawn_courses():
    """random_courses: leg_obstacles's recipe on a course drawn per episode at a curriculum
    level, the policy seeing the next two boxes, with time for the longest course the ranges
    allow at paper A's pace (24 decisions for its 3.6 m), and the final policy delivered."""
    import math

    typed = _typed("experiment=random_courses")
    default = _typed("task=leg_obstacles")
    leg, ranges = typed.task.leg, typed.task.leg.course_ranges
    assert typed.task.name == "leg_obstacles" and typed.env.engine == "batched"
    assert (leg.course, leg.course_view, leg.start_ranges) == ("random", "two", [])
    assert leg.course_levels == 5
    longest = ranges.first[1] + (ranges.boxes[1] - 1) * ranges.spacing[1] + ranges.end_margin
    pace = default.task.leg.max_decisions / default.task.leg.course_end
    assert leg.max_decisions == math.ceil(pace * longest)
    assert leg.obstacles == default.task.leg.obstacles  # evaluations on paper A's course
    assert typed.algo.eval.result == "last"
    assert typed.algo.collector == default.algo.collector


def test_paper_a_printed_trains_each_paper_task_on_paper_as_printed_reward():
    from hydraulic_hop.analysis.leg_report import reward_label

    cfg = _compose("experiment=paper_a_printed")
    params = cfg.hydra.sweeper.params
    cells = params["paper_a_task"].split(",")
    assert sorted(cells) == ["distance_h0.5_d1.0", "jump_h0.5", "obstacles"]
    assert str(params["seed"]) == "0" and "joblib" in cfg.hydra.launcher._target_.lower()
    for cell in cells:
        task, target = PAPER_A_CELLS[cell]
        typed = _typed("experiment=paper_a_printed", f"paper_a_task={cell}")
        assert (typed.task.name, typed.task.target) == (task, target), cell
        # the report's reward column reads these switches: the row is paper A's reward
        leg = {"task": {"leg": vars(typed.task.leg)}}
        assert reward_label(leg) == "paper A as printed", cell
        # without the curricula: the course's training starts, leg_distance's target jitter
        assert typed.task.leg.start_ranges == [] and typed.task.leg.target_jitter == 0, cell
        assert typed.task.leg.landing_weight == 0.0, cell  # paper A's jump, not one in place
        # the leg recipe otherwise: the task's own algo preset and decision period
        assert typed.algo == _typed(f"task={task}").algo, cell
        assert typed.task.leg.decision_period == 0.25


def test_slurm_launcher_replaces_the_local_one():
    cfg = _compose("experiment=paper_b", "hydra/launcher=slurm")
    assert "SlurmLauncher" in cfg.hydra.launcher._target_
    assert cfg.hydra.launcher.cpus_per_task == 1
    assert "n_jobs" not in cfg.hydra.launcher  # joblib's key does not leak into submitit's


def test_tune_pogo_is_a_seeded_optuna_study():
    cfg = _compose("experiment=tune_pogo")
    sweeper = cfg.hydra.sweeper
    assert "optuna" in sweeper._target_.lower()
    assert sweeper.direction == "maximize" and sweeper.sampler.seed == 0
    assert {"algo.exploration.noise", "algo.optim.actor_lr",
            "algo.optim.updates_per_batch"} <= set(sweeper.params)


def test_submitit_local_runs_a_job(tmp_path: Path):
    """The submitit launcher (the one SLURM uses) runs a sweep job end to end on this machine."""
    env = {k: v for k, v in os.environ.items() if k != "HYDRAULIC_HOP_RUN_ID"}
    out = subprocess.run(
        [sys.executable, "-m", "hydraulic_hop.train", "-m", "experiment=paper_b",
         "hydra/launcher=submitit_local", "seed=0", "task=pogo_single",
         "task.reward.kind=height", *TINY],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert len(list(tmp_path.glob("outputs/multirun/*/*/*/metrics.json"))) == 1


def test_a_failing_job_does_not_stop_the_sweep_and_the_report_names_its_error(tmp_path: Path):
    from hydraulic_hop.analysis.report import write_report

    sweep = tmp_path / "sweep"
    out = subprocess.run(
        [sys.executable, "-m", "hydraulic_hop.train", "-m", "hydra/launcher=parallel",
         "algo.loss.gamma=0.5,2.0,0.9", *TINY, "progress=false", f"hydra.sweep.dir={sweep}"],
        capture_output=True, text=True, timeout=600)
    assert out.returncode != 0  # the sweep as a whole reports its failure
    assert "algo.loss.gamma=2.0 is out of range" in out.stderr
    finished = sorted(p.parent.name for p in sweep.glob("*/metrics.json"))
    assert finished == ["0_pogo_single_seed0", "2_pogo_single_seed0"]  # the others ran
    assert (sweep / "1_pogo_single_seed0" / "error.txt").read_text().startswith(
        "ConfigError: algo.loss.gamma=2.0 is out of range")
    write_report([sweep], out=tmp_path / "report")
    text = (tmp_path / "report" / "report.md").read_text()
    assert "failed: ConfigError: algo.loss.gamma=2.0 is out of range" in text


def test_td3_paper_b_is_paper_bs_exact_settings_whatever_the_default_recipe():
    from omegaconf import OmegaConf

    from hydraulic_hop.config import PAPER_B_OBSERVATION, TrainConfig

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for task in ("pogo_single", "pogo_stutter"):
            cfg = compose(config_name="config", overrides=[f"task={task}", "algo=td3_paper_b"])
            train: TrainConfig = OmegaConf.to_object(cfg)
            algo = train.algo
            assert (algo.optim.actor_lr, algo.optim.critic_lr, algo.optim.batch_size,
                    algo.loss.tau) == (1e-3, 1e-3, 100, 0.005)
            assert (algo.collector.total_frames, algo.collector.init_random_frames,
                    algo.network.hidden_sizes) == (500_000, 10_000, [400, 300])
            assert algo.exploration.kind == "gaussian" and algo.exploration.noise == 0.1
            assert algo.loss.action_search_samples == 0 and algo.loss.n_steps == 1
            assert algo.loss.actor_preactivation_penalty == 0.0
            assert tuple(train.task.observation) == PAPER_B_OBSERVATION


def test_codesign_presets_learn_the_spring_of_each_jump_against_the_sweeps_end_stop():
    """experiment=codesign_single / codesign_stutter: the task's default recipe, with the spring
    drawn from the learned design distribution, observed, against the design sweep's 50 mm end
    stop, and a height reward whose x_max is above that task's best jump over the springs."""
    for experiment, task, height_max, scouts in (("codesign_single", "pogo_single", 0.1, 0),
                                                 ("codesign_stutter", "pogo_stutter", 0.2, 2)):
        typed = _typed(f"experiment={experiment}")
        assert typed.task.name == task and typed.algo.design.learn
        assert typed.algo.design.scouts == scouts
        assert typed.algo.design.axes == ["stiffness"]
        assert typed.task.randomize.stiffness == [-0.9, 0.2] and typed.task.randomize.observe
        assert typed.task.pogo.spring_travel == 0.05
        assert typed.task.reward.height_max == height_max
        default = _typed(f"task={task}")
        assert typed.algo.collector == default.algo.collector  # the task's own budget
        assert typed.task.jumps == default.task.jumps
