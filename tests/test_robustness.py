"""Perturbation axes (config/perturb.py) and the robustness command (hydraulic_hop.robustness)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest
import torch

from hydraulic_hop.analysis.controllers import model_keys
from hydraulic_hop.analysis.robustness import add_pogo_success, overall, summarize
from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.config.perturb import AXES, axes_of, perturbation_overrides, perturbed_task
from hydraulic_hop.physics.kinematics import forward_kinematics
from hydraulic_hop.robustness import main, parse_cli, run
from hydraulic_hop.tools.open_loop import replay

TINY = {"collector.total_frames": 300, "collector.init_random_frames": 200,
        "collector.frames_per_batch": 100, "optim.updates_per_batch": 5,
        "network.hidden_sizes": [16, 16], "eval.every_frames": 100, "eval.episodes": 1}
# a counter-movement and push: the foot leaves the ground (apex > 0)
COMMAND = [-1.0] * 4 + [1.0] * 8 + [-1.0] * 4 + [0.0] * 4


# -- the axes: each changes its physical quantity and keeps the others ------------------------
@pytest.fixture(scope="module")
def pogo():
    return load_task_config("pogo_single")


def test_stiffness_scales_k_and_keeps_c(pogo):
    p = perturbed_task(pogo, {"stiffness": 0.2}).pogo
    assert p.stiffness == pytest.approx(1.2 * pogo.pogo.stiffness, rel=1e-12)
    assert p.damping == pytest.approx(pogo.pogo.damping, rel=1e-12)
    assert p.static_deflection == pytest.approx(pogo.pogo.static_deflection / 1.2, rel=1e-12)


def test_masses_keep_the_spring(pogo):
    for name, key in (("actuator_mass", "actuator_mass"), ("rod_mass", "rod_mass")):
        p = perturbed_task(pogo, {name: -0.15}).pogo
        assert getattr(p, key) == pytest.approx(0.85 * getattr(pogo.pogo, key), rel=1e-12)
        assert p.stiffness == pytest.approx(pogo.pogo.stiffness, rel=1e-12)
        assert p.damping == pytest.approx(pogo.pogo.damping, rel=1e-12)


def test_axes_combine_each_keeping_the_others_change(pogo):
    p = perturbed_task(pogo, {"stiffness": 0.2, "actuator_mass": 0.1, "damping": 1.0}).pogo
    assert p.stiffness == pytest.approx(1.2 * pogo.pogo.stiffness, rel=1e-12)
    assert p.damping == pytest.approx(2.0 * pogo.pogo.damping, rel=1e-12)
    assert p.actuator_mass == pytest.approx(1.1 * pogo.pogo.actuator_mass, rel=1e-12)


def test_leg_axes_scale_their_keys():
    leg = load_task_config("leg_jump")
    changed = perturbed_task(leg, {"supply_pressure": -0.15, "friction": 0.5, "rig_mass": 0.1})
    h0, h1 = leg.leg.hydraulics, changed.leg.hydraulics
    assert h1.supply_pressure == pytest.approx(0.85 * h0.supply_pressure)
    assert h1.viscous_friction == pytest.approx(1.5 * h0.viscous_friction)
    assert h1.coulomb_friction == pytest.approx(1.5 * h0.coulomb_friction)
    assert changed.leg.model.rig_z_mass == pytest.approx(1.1 * leg.leg.model.rig_z_mass)
    assert h1.bulk_modulus == h0.bulk_modulus


def test_a_larger_piston_scales_both_areas_and_the_cylinders_force():
    """Both areas x 1.3 and the area ratio kept; the force a cylinder can push at full supply
    and tank pressure, ps AA - pt AB, is 1.3 times as large."""
    leg = load_task_config("leg_jump")
    h0 = leg.leg.hydraulics
    h1 = perturbed_task(leg, {"piston_area": 0.3}).leg.hydraulics
    assert h1.AA == pytest.approx(1.3 * h0.AA, rel=1e-12)
    assert h1.AB == pytest.approx(1.3 * h0.AB, rel=1e-12)
    push = [h.supply_pressure * h.AA - h.tank_pressure * h.AB for h in (h0, h1)]
    assert push[1] == pytest.approx(1.3 * push[0], rel=1e-12)
    assert h1.supply_pressure == h0.supply_pressure and h1.rated_flow == h0.rated_flow


def test_a_deeper_start_posture_keeps_the_foot_under_the_hip():
    leg = load_task_config("leg_jump")
    m0 = leg.leg.model
    m1 = perturbed_task(leg, {"start_posture": 6.0}).leg.model
    x0, z0 = forward_kinematics(m0.initial_hip_angle, m0.initial_knee_angle)
    x1, z1 = forward_kinematics(m1.initial_hip_angle, m1.initial_knee_angle)
    assert m1.initial_knee_angle - m0.initial_knee_angle == pytest.approx(math.radians(6.0))
    assert abs(x1 - x0) < 0.01 * abs(z0)  # equal links: the foot moves along the leg's line
    assert abs(z1) < abs(z0)  # a deeper crouch: the foot closer to the hip


def test_what_a_policy_observes_of_its_delay_leaves_the_model_it_meets():
    delayed = {"randomize": {"delay": [0, 1]}}
    observing = load_task_config("leg_jump", {**delayed, "observed_pending_actions": 1})
    assert model_keys(observing) == model_keys(load_task_config("leg_jump", delayed))
    assert model_keys(observing) != model_keys(load_task_config("leg_jump", {"action_delay": 1}))


def test_every_axis_builds_a_valid_model_at_its_default_levels():
    """All of a system's axes at once, at their lowest and at their highest default level."""
    for system, task in (("pogo", "pogo_single"), ("leg", "leg_jump")):
        nominal = load_task_config(task)
        for end in (0, -1):
            perturbed_task(nominal, {name: AXES[name].levels[end] for name in axes_of(system)})


def test_bad_levels_and_axes_are_one_line_errors(pogo):
    with pytest.raises(ConfigError, match=r"rod_mass.*-1.0.*outside what the model can take"):
        perturbation_overrides(pogo, {"rod_mass": -1.0})  # a massless rod
    with pytest.raises(ConfigError, match=r"stiffnes.*did you mean stiffness"):
        perturbation_overrides(pogo, {"stiffnes": 0.1})
    with pytest.raises(ConfigError, match="supply_pressure"):
        perturbation_overrides(pogo, {"supply_pressure": 0.1})  # a leg axis on the pogo
    with pytest.raises(ConfigError, match="whole number"):
        perturbation_overrides(pogo, {"delay": 0.5})
    with pytest.raises(ConfigError, match=r"task.randomize.stiffness.*not an axis of the leg"):
        load_task_config("leg_jump", {"randomize": {"stiffness": [-0.1, 0.1]}})
    with pytest.raises(ConfigError, match=r"\[low, high\]"):
        load_task_config("pogo_single", {"randomize": {"stiffness": [0.2, -0.2]}})


# -- the command ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def controllers(tmp_path_factory, train_pogo, pogo):
    """A tiny trained pogo run and an optimizer-style result holding COMMAND."""
    root = tmp_path_factory.mktemp("robust")
    run_dir = root / "run"
    train_pogo(run_dir, TINY, seed=1)
    opt = root / "opt"
    opt.mkdir()
    (opt / "optimize.json").write_text(json.dumps(
        {"task": "pogo_single", "reward_kind": "height", "command": COMMAND,
         "task_config": asdict(pogo)}))
    return root, run_dir, opt


@pytest.fixture(scope="module")
def result(controllers):
    root, run_dir, opt = controllers
    return run([f"trained={run_dir}", str(opt), "perturb=stiffness,actuator_mass",
                "levels.stiffness=[-0.2,0.0,0.2]", "levels.actuator_mass=[0.1]", "seeds=2",
                f"out={root / 'out'}", "progress=false"])


def test_the_command_replays_as_an_independent_replay_does(result, pogo):
    """Paired models: the command controller's episode on each perturbed model is exactly the
    command replayed by tools.open_loop (dm_control engine) in perturbed_task's model."""
    for entry in result["episodes"]:
        if entry["controller"] != "optimal command":
            continue
        model = perturbed_task(pogo, {entry["axis"]: entry["level"]})
        nxt = replay(model, COMMAND)["next"]
        assert entry["apex"] == pytest.approx(float(nxt["apex"][-1]), abs=1e-12)
        assert entry["return"] == pytest.approx(float(nxt["reward"].sum()), abs=1e-5)


def test_a_softer_spring_changes_the_jump(result):
    apex = {e["level"]: e["apex"] for e in result["episodes"]
            if e["controller"] == "optimal command" and e["axis"] == "stiffness"}
    assert len(set(np.round(list(apex.values()), 9))) == 3


def test_the_outputs_cover_every_controller_axis_and_level(result, controllers):
    root = controllers[0] / "out"
    summary = {(e["controller"], e["axis"], e["level"]) for e in result["summary"]}
    assert summary == {(c, a, lv) for c in ("trained", "optimal command")
                       for a, lv in (("stiffness", -0.2), ("stiffness", 0.0), ("stiffness", 0.2),
                                     ("actuator_mass", 0.1))}
    assert all(e["episodes"] == 2 for e in result["summary"])  # one per perturbation seed
    for name in ("robustness.json", "robustness.md", "robustness_apex.png",
                 "robustness_return.png", "robustness_success.png", "episodes.jsonl"):
        assert (root / name).stat().st_size > 0, name
    saved = json.loads((root / "robustness.json").read_text())
    assert saved["summary"] == result["summary"]
    assert len((root / "episodes.jsonl").read_text().splitlines()) == len(result["episodes"])
    md = (root / "robustness.md").read_text()
    assert "| level | trained | optimal command |" in md and "## actuator_mass" in md
    assert "## Every perturbed model" in md
    assert {e["controller"] for e in saved["overall"]} == {"trained", "optimal command"}


def test_pogo_success_is_relative_to_the_best_on_the_same_model():
    rows = [{"controller": c, "axis": "stiffness", "level": 0.1, "perturbation_seed": 0,
             "apex": apex, "return": 1.0} for c, apex in (("a", 0.030), ("b", 0.026),
                                                          ("ceiling", 0.032))]
    add_pogo_success(rows, 0.9)
    assert [r["success"] for r in rows] == [1.0, 0.0, 1.0]  # 0.026 < 0.9 * 0.032
    summary = summarize(rows + [{**rows[0], "perturbation_seed": 1, "apex": 0.020,
                                 "success": 0.0}])
    a = next(e for e in summary if e["controller"] == "a")
    assert a["apex"]["mean"] == pytest.approx(0.025) and a["apex"]["n"] == 2
    assert a["apex"]["low"] < 0.020 < 0.030 < a["apex"]["high"]


def test_intervals_are_over_training_seeds_not_repeated_episodes():
    """Two members, each one episode repeated over three perturbation seeds: the interval is
    over the two members' means (n = 2), not over six episodes."""
    rows = [{"controller": "m", "member": member, "axis": "delay", "level": 1.0,
             "perturbation_seed": seed, "apex": apex, "return": apex}
            for member, apex in (("s1", 0.030), ("s2", 0.020)) for seed in range(3)]
    entry = summarize(rows)[0]
    assert entry["apex"]["n"] == 2 and entry["episodes"] == 6
    assert entry["apex"]["mean"] == pytest.approx(0.025)
    assert entry["apex"]["high"] - entry["apex"]["low"] > 0.05  # t(1 dof): a wide interval


def test_overall_success_is_each_members_share_of_the_perturbed_models():
    """Each member's share of the perturbed models (level 0, the nominal model, apart), then
    the interval over members; a nominal model repeated per axis counts as one rate."""
    def row(member, axis, level, success):
        return {"controller": "m", "member": member, "axis": axis, "level": level,
                "perturbation_seed": 0, "success": success, "apex": 0.0, "return": 0.0}

    rows = [row(m, a, 0.0, 1.0) for m in ("s1", "s2") for a in ("delay", "friction")]
    rows += [row("s1", "delay", 1.0, 1.0), row("s1", "friction", 0.5, 0.0),
             row("s1", "friction", -0.5, 1.0), row("s1", "delay", 2.0, 1.0)]
    rows += [row("s2", "delay", 1.0, 0.0), row("s2", "friction", 0.5, 0.0),
             row("s2", "friction", -0.5, 1.0), row("s2", "delay", 2.0, 0.0)]
    entry, = overall(rows)
    assert entry["models"] == 4 and entry["nominal_success"]["mean"] == 1.0
    assert entry["nominal_success"]["low"] == entry["nominal_success"]["high"] == 1.0
    perturbed = entry["perturbed_success"]
    assert perturbed["n"] == 2 and perturbed["mean"] == pytest.approx((0.75 + 0.25) / 2)
    assert perturbed["low"] < 0.25 < 0.75 < perturbed["high"]


def test_ceiling_is_at_least_every_controller_on_its_model(controllers, pogo):
    """The ceiling starts from the optimum's command and from what every other controller
    played on the same model, so it is at least the best of them."""
    root, run_dir, opt = controllers
    out = run([str(run_dir), str(opt), "perturb=stiffness", "levels=[-0.1,0.1]", "seeds=1",
               "ceiling.enabled=true", "ceiling.random_samples=16",
               "ceiling.bang_bang_evaluations=64", "ceiling.held_samples=0",
               "ceiling.free_evaluations=64", f"out={root / 'ceiling'}", "progress=false"])
    by = {(e["controller"], e["level"]): e["apex"] for e in out["episodes"]}
    for level in (-0.1, 0.1):
        best = max(by[("optimal command", level)], by[("run", level)])
        assert by[("ceiling (re-optimized)", level)] >= best - 1e-12


def test_bad_commands_are_one_line_errors(controllers, capsys):
    root, run_dir, opt = controllers
    cases = [
        ([str(run_dir), "perturb=stifness"], "did you mean stiffness"),
        ([str(run_dir), "perturb=stiffness", "levels=[-1.5]"], "outside what the model can"),
        ([str(run_dir), "perturb=supply_pressure"], "axis of the pogo"),
        ([str(run_dir), "task=leg_jump"], "not of the evaluation task leg_jump"),
        ([str(root / "nowhere")], "no such file or directory"),
        ([str(run_dir), "seeds=0"], "seeds=0"),
        ([str(run_dir), "seedz=3"], "unknown key 'seedz'"),
        ([], "no controller"),
    ]
    for argv, message in cases:
        assert main(argv + [f"out={root / 'bad'}", "progress=false"]) == 2, argv
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (argv, err)


def test_levels_need_one_axis():
    with pytest.raises(ConfigError, match="exactly one axis"):
        parse_cli(["x", "perturb=stiffness,damping", "levels=[0.1]"])
    specs, cfg, overrides = parse_cli(["a=b", "perturb=stiffness", "levels=[0.1]",
                                       "task.min_flight_height=0.001"])
    assert specs == ["a=b"] and cfg.levels == {"stiffness": [0.1]}
    assert overrides == {"min_flight_height": 0.001}


@pytest.fixture(scope="module")
def scripted_run(tmp_path_factory):
    """An ``algo=scripted`` leg_jump run (not aimed: one jump), with the config Hydra saves."""
    from omegaconf import OmegaConf

    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_scripted

    run_dir = tmp_path_factory.mktemp("scripted")
    cfg = compose_train_config(["task=leg_jump", "algo=scripted", "algo.scripted.aim=false",
                                "progress=false"])
    (run_dir / ".hydra").mkdir()
    OmegaConf.save(OmegaConf.structured(cfg), run_dir / ".hydra" / "config.yaml")
    return run_dir, run_scripted(cfg, run_dir)


def test_the_scripted_jump_jumps_lower_on_a_sagging_supply(scripted_run, tmp_path):
    run_dir, summary = scripted_run
    out = run([str(run_dir), "perturb=supply_pressure", "levels=[-0.15,0.0]", "seeds=1",
               f"out={tmp_path}", "progress=false"])
    apex = {e["level"]: e for e in out["episodes"]}
    assert apex[0.0]["apex"] == pytest.approx(summary["result_eval_apex"], abs=1e-6)
    assert apex[0.0]["miss"] == pytest.approx(abs(summary["result_eval_apex"] - 0.5), abs=1e-6)
    assert apex[-0.15]["apex"] < apex[0.0]["apex"] - 0.01  # 15% less pressure: a lower jump
    assert (tmp_path / "robustness_miss.png").is_file()


def test_noise_seeds_are_paired_and_repeat(controllers, tmp_path):
    """Observation noise is drawn per perturbation seed: the seeds differ, a second run repeats
    the first exactly, and an open-loop command (which observes nothing) is unaffected."""
    root, run_dir, opt = controllers
    argv = [str(run_dir), str(opt), "perturb=observation_noise", "levels=[0.0,0.5]", "seeds=3",
            "progress=false"]
    first = run(argv + [f"out={tmp_path / 'a'}"])["episodes"]
    second = run(argv + [f"out={tmp_path / 'b'}"])["episodes"]
    assert first == second
    policy = [e["return"] for e in first if e["controller"] == "run" and e["level"] == 0.5]
    assert len(set(policy)) > 1  # each seed its own noise stream
    quiet = [e["return"] for e in first if e["controller"] == "run" and e["level"] == 0.0]
    assert max(quiet) - min(quiet) < 1e-6  # the batched actor's float32 rounding, per row
    assert max(policy) - min(policy) > 1e-3
    command = {e["return"] for e in first if e["controller"] == "optimal command"}
    assert len(command) == 1


def test_a_delay_shifts_the_command(controllers, tmp_path, pogo):
    root, _, opt = controllers
    out = run([str(opt), "perturb=delay", "levels=[1]", "seeds=1", f"out={tmp_path}",
               "progress=false"])
    nxt = replay(pogo, [0.0] + COMMAND)["next"]
    assert out["episodes"][0]["apex"] == pytest.approx(float(nxt["apex"][-1]), abs=1e-12)


@pytest.fixture(scope="module")
def observing_run(tmp_path_factory):
    """A tiny pogo run trained on randomized stiffness, observing its level."""
    from conftest import hydra_value

    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_training

    run_dir = tmp_path_factory.mktemp("observing") / "run"
    overrides = ["seed=2", "progress=false", "env.num_envs=2",
                 "task.randomize.stiffness=[-0.2,0.2]", "task.randomize.observe=true"]
    overrides += [f"algo.{k}={hydra_value(v)}" for k, v in TINY.items()]
    run_training(compose_train_config(overrides), run_dir)
    return run_dir


def test_a_policy_that_observes_its_model_is_told_the_level(observing_run, tmp_path):
    """It meets the perturbed model once (k x 1.1, not 1.1^2) and sees the level: its episode
    equals the same actor on a dm env of perturbed_task whose observation carries the level
    (over the range's largest magnitude, 0.2)."""
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.evaluate import load_agent
    from hydraulic_hop.learn.rollouts import run_episode

    out = run([str(observing_run), "perturb=stiffness", "levels=[0.1]", "seeds=1",
               f"out={tmp_path}", "progress=false"])
    task, _, agent, _, _ = load_agent(observing_run)
    env = make_env_from_config(perturbed_task(task, {"stiffness": 0.1}))
    env.base_env._env.task.observed_levels[:] = 0.1 / 0.2
    episode = run_episode(env, agent.deployed)
    assert out["episodes"][0]["apex"] == pytest.approx(float(episode["next", "apex"][-1]),
                                                       abs=1e-9)
    assert out["episodes"][0]["steps"] == episode.shape[-1]


def test_the_ceiling_beside_a_policy_that_observes_is_optimized_on_the_perturbed_model(
        observing_run):
    """The evaluation task observes its levels, but the ceiling is open loop: the model it
    re-optimizes is the perturbed one (k x 0.8), not the nominal model its env would report
    were the level pinned in the engine, and its episode is at least the policy's there."""
    from hydraulic_hop.analysis.controllers import load_controllers
    from hydraulic_hop.analysis.robustness import run_member, sweep
    from hydraulic_hop.config.robustness import CeilingConfig, RobustnessConfig

    cfg = RobustnessConfig(perturb=["stiffness"], levels={"stiffness": [-0.2]}, seeds=1,
                           progress=False, ceiling=CeilingConfig(
                               enabled=True, random_samples=16, bang_bang_evaluations=64,
                               held_samples=0, free_evaluations=64))
    task, controllers = load_controllers([str(observing_run)], cfg)
    (perturbation,) = sweep(task, cfg)
    (policy,), (ceiling,) = controllers[0].members, controllers[-1].members
    (played,), command = run_member(policy, perturbation, {}, cfg)
    ceiling.policy_for.offered = [("run", command)]
    (reoptimized,), _ = run_member(ceiling, perturbation, {}, cfg)
    (searched,) = [json.loads(key) for key in ceiling.policy_for._found]
    softer = perturbed_task(task, {"stiffness": -0.2}).pogo
    assert searched["pogo"]["natural_frequency_hz"] == pytest.approx(softer.natural_frequency_hz)
    assert softer.natural_frequency_hz < task.pogo.natural_frequency_hz
    assert reoptimized["apex"] >= played["apex"] - 1e-12


def test_a_policy_that_observes_its_delay_meets_delays_past_its_range(tmp_path):
    """Trained on delays of 0 or 1 step, told the level, it is met two steps late: the env's
    queue is built long enough (the first two steps apply the neutral command), where an env
    built for the trained range refuses the level in one line."""
    from conftest import hydra_value

    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.train import run_training

    overrides = ["seed=2", "progress=false", "env.num_envs=2", "task.randomize.delay=[0,1]",
                 "task.randomize.observe=true"]
    overrides += [f"algo.{k}={hydra_value(v)}" for k, v in TINY.items()]
    cfg = compose_train_config(overrides)
    run_training(cfg, tmp_path / "run")
    out = run([str(tmp_path / "run"), "perturb=delay", "levels=[0,2]", "seeds=1",
               f"out={tmp_path / 'out'}", "progress=false"])
    assert [e["level"] for e in out["episodes"]] == [0, 2]

    env = make_env_from_config(cfg.task, num_envs=1, engine="batched", longest_delay=2)
    env.base_env.pin_levels({"delay": 2})
    td = env.reset()
    applied = []
    for _ in range(3):
        td = env.step(td.set("action", torch.ones(1, 1)))["next"]
        applied.append(float(td["actuator_acceleration"].reshape(-1)[0]))
    assert applied[:2] == [0.0, 0.0] and applied[2] > 0.0
    short = make_env_from_config(cfg.task, num_envs=1, engine="batched")
    short.base_env.pin_levels({"delay": 2})
    with pytest.raises(ValueError, match=r"episode delays \[2\] must be whole steps in \[0, 1\]"):
        short.reset()


# -- the report's robustness table (analysis/robustness_table.py) ------------------------------
def test_the_report_counts_each_robustness_run_and_pools_them(scripted_run, tmp_path):
    """Two robustness runs of the scripted jump (0.73 m unaimed, scored against 0.7 m): each
    row counts its episodes' successes, the nominal model once though both axes repeat it, and
    the pooled row is their sum."""
    from test_sizing import _leg_sweep

    from hydraulic_hop.analysis.report import write_report

    run_dir, _ = scripted_run
    common = ["seeds=1", "task.target=[0.7]", "progress=false"]
    sagging = run([str(run_dir), "perturb=supply_pressure,delay", "levels.delay=[0,1]",
                   "levels.supply_pressure=[-0.5,-0.15,0.0]", f"out={tmp_path / 'a'}", *common])
    assert sagging["target"] == [0.7]
    by_level = {(e["axis"], e["level"]): e for e in sagging["episodes"]}
    assert [by_level["supply_pressure", level]["success"] for level in (-0.5, -0.15, 0.0)] == [
        0.0, 1.0, 1.0]  # half the supply falls short; 15% less still lands within 5 cm
    assert by_level["delay", 1.0]["success"] == 1.0  # open loop: the same jump a step later
    run([str(run_dir), "perturb=delay", "levels=[0,1,2]", f"out={tmp_path / 'b'}", *common])
    report = write_report([_leg_sweep(tmp_path / "runs")], out=tmp_path / "out",
                          robustness=[tmp_path / "a", tmp_path / "b" / "robustness.json"])
    section = report["robustness"]
    first, second = section["rows"]
    assert first["task"] == "leg_jump (0.7 m)" and first["controller"] == "scripted"
    assert first["nominal"] == [1, 1] and first["perturbed"] == [2, 3]
    assert first["late"] == [1, 1]
    assert first["late_measure"] == pytest.approx(100 * by_level["delay", 1.0]["miss"])  # cm
    assert second["nominal"] == [1, 1] and second["perturbed"] == [2, 2]
    pooled, = section["pooled"]
    assert pooled["files"] == 2 and pooled["nominal"] == [2, 2]
    assert pooled["perturbed"] == [4, 5] and pooled["late"] == [2, 2]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Robustness: successes on the nominal and the perturbed models" in md
    assert "| all 2 | scripted | | 2 of 2 (100%) | **4 of 5 (80%)** | 2 of 2 (100%) |" in md
    assert "| leg_jump (0.7 m) | scripted | 1 | 1 of 1 | 2 of 3 (67%) | 1 of 1, " in md
