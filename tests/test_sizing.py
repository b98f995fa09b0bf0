"""The leg's pump sizing (hydraulic_hop.sizing, analysis/sizing.py): the pressure grid, the
smallest pressure that still hits, and the episodes it rests on against an independent
evaluation of the same actor on the perturbed model."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest
import torch

from hydraulic_hop.analysis.sizing import pressure_levels, run_sizing, target_summary
from hydraulic_hop.config import AlgoConfig, NetworkConfig, load_task_config
from hydraulic_hop.config.perturb import perturbed_task
from hydraulic_hop.config.sizing import SizingConfig
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.learn.checkpoint import save_checkpoint
from hydraulic_hop.learn.rollouts import episode_metrics, run_episode
from hydraulic_hop.sizing import main, run

# a short episode: the sizing's grid is what is under test, not the jump
SHORT = {"leg": {"max_decisions": 4}}
OBSERVED = {"randomize": {"supply_pressure": [-0.5, 0.0], "observe": True}}


def _checkpoint(run_dir, task):
    """An untrained TD3 actor on ``task``, saved as training would save it."""
    algo = AlgoConfig(network=NetworkConfig([16, 16]))
    torch.manual_seed(0)
    env = make_env_from_config(task, seed=0)
    dim = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(env.action_spec, dim, algo)
    env.close()
    save_checkpoint(run_dir / "checkpoint.pt", {
        "task": asdict(task), "algo": asdict(algo), "frames": 0, "observation_dim": dim,
        "agent": agent.state_dict()})
    return agent


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two leg_jump runs of one target (a blind one and one told its supply pressure) and a
    leg_distance run, in one sweep dir."""
    root = tmp_path_factory.mktemp("sweep")
    tasks = {"jump_blind": load_task_config("leg_jump", SHORT),
             "jump_told": load_task_config("leg_jump", {**SHORT, **OBSERVED}),
             "distance": load_task_config("leg_distance", SHORT)}
    agents = {}
    for name, task in tasks.items():
        (root / name).mkdir()
        agents[name] = (task, _checkpoint(root / name, task))
    return root, agents


def test_the_grid_steps_down_from_the_nominal_supply():
    task = load_task_config("leg_jump")
    levels = pressure_levels(task, SizingConfig(lowest_pressure_mpa=6.0, step_mpa=0.5))
    pressures = [16.0 * (1 + level) for level in levels]
    assert pressures == pytest.approx([6.0 + 0.5 * k for k in range(21)], abs=1e-9)
    levels = pressure_levels(task, SizingConfig(lowest_pressure_mpa=13.2, step_mpa=1.0))
    assert [16.0 * (1 + level) for level in levels] == pytest.approx([14.0, 15.0, 16.0])


@pytest.mark.parametrize("lowest", [16.0, 17.0, 1.0])
def test_a_grid_the_model_cannot_take_is_a_one_line_error(lowest):
    from hydraulic_hop.analysis.controllers import RobustnessError

    with pytest.raises(RobustnessError, match=f"lowest_pressure_mpa={lowest:g}"):
        pressure_levels(load_task_config("leg_jump"), SizingConfig(lowest_pressure_mpa=lowest))


def _row(level, success, volume):
    return {"level": level, "success": float(success), "miss": 0.0 if success else 0.2,
            "apex": 0.5, "landing_x": 0.0, "supply_volume_l": volume,
            "hydraulic_energy_j": 100 * volume}


def test_the_smallest_pressure_is_the_lowest_hit_and_a_gap_above_it_is_flagged():
    nominal = 16e6
    # 8, 10, 12, 14, 16 MPa: a hit at 10 MPa, a miss at 12, hits from 14 up
    rows = [_row(-0.5, False, 0.1), _row(-0.375, True, 0.2), _row(-0.25, False, 0.3),
            _row(-0.125, True, 0.4), _row(0.0, True, 0.5)]
    sized = run_sizing(list(reversed(rows)), nominal)  # in any order
    assert sized["pressures_mpa"] == pytest.approx([8.0, 10.0, 12.0, 14.0, 16.0])
    assert sized["smallest_mpa"] == pytest.approx(10.0) and not sized["holds_above"]
    assert sized["holds_from_mpa"] == pytest.approx(14.0)  # every pressure from 14 MPa up hits
    assert sized["at_smallest"]["supply_volume_l"] == 0.2
    assert sized["at_nominal"]["supply_volume_l"] == 0.5
    clean = run_sizing([_row(-0.5, False, 0.1), _row(-0.25, True, 0.3), _row(0.0, True, 0.5)],
                       nominal)
    assert clean["smallest_mpa"] == pytest.approx(12.0) and clean["holds_above"]
    never = run_sizing([_row(-0.5, False, 0.1), _row(0.0, False, 0.5)], nominal)
    assert never["smallest_mpa"] is None and never["at_smallest"] is None
    assert never["holds_from_mpa"] is None
    floor = run_sizing([_row(-0.5, True, 0.1), _row(0.0, True, 0.5)], nominal)
    assert floor["smallest_mpa"] == pytest.approx(8.0) and floor["at_grid_floor"]
    assert not sized["at_grid_floor"] and not never["at_grid_floor"]

    summary = target_summary([sized, clean, never])
    assert (summary["runs"], summary["runs_hitting"], summary["runs_holding_above"]) == (3, 2, 1)
    assert summary["smallest_mpa_median"] == pytest.approx(11.0)
    assert summary["smallest_mpa_max"] == pytest.approx(12.0)  # the pump for both hitting runs
    assert summary["supply_volume_l_at_smallest"] == pytest.approx(0.25)
    assert summary["supply_volume_l_at_nominal"] == pytest.approx(0.5)
    assert summary["hits_at_nominal"] == 2
    assert summary["holds_from_mpa_median"] == pytest.approx(13.0)  # 14 and 12 MPa


def _independent(task, agent, level):
    """The actor's episode on a dm env of the perturbed model, told ``level`` (over the
    range's largest magnitude) when it observes its supply pressure."""
    env = make_env_from_config(perturbed_task(task, {"supply_pressure": level}))
    if task.randomize.observe:
        env.base_env._env.task.observed_levels[:] = level / 0.5
    return episode_metrics(run_episode(env, agent.deployed), env.task_config)


def test_each_pressure_is_the_actors_episode_on_that_model_with_its_oil(runs, tmp_path):
    root, agents = runs
    out = run([str(root), "lowest_pressure_mpa=12", "step_mpa=2", f"out={tmp_path}",
               "progress=false"])
    assert [(t["task"], t["target"]) for t in out["targets"]] == [("leg_distance", [0.5, 1.0]),
                                                                 ("leg_jump", [0.5])]
    jump = out["targets"][1]
    assert sorted(r["run"] for r in jump["runs"]) == ["jump_blind", "jump_told"]
    for sized in jump["runs"]:
        task, agent = agents[sized["run"]]
        assert sized["pressures_mpa"] == pytest.approx([12.0, 14.0, 16.0])
        assert sized["trained_pressures_mpa"] == (
            pytest.approx([8.0, 16.0]) if task.randomize.observe else None)
        for k, level in enumerate((-0.25, -0.125, 0.0)):
            want = _independent(task, agent, level)
            assert sized["apex"][k] == pytest.approx(want["apex"], abs=1e-6)
            assert sized["supply_volume_l"][k] == pytest.approx(want["supply_volume_l"],
                                                                rel=1e-5)
            assert sized["success"][k] == want["success"]
    # a lower supply is a different model: the blind actor's jump changes with it
    blind = next(r for r in jump["runs"] if r["run"] == "jump_blind")
    assert blind["apex"][0] != blind["apex"][2]
    saved = json.loads((tmp_path / "sizing.json").read_text())
    assert saved["targets"] == out["targets"]
    assert (tmp_path / "sizing_miss.png").is_file()
    text = (tmp_path / "sizing.md").read_text()
    assert "leg_jump 0.5 m" in text and "8.0-16.0" in text
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 3 * 3


def test_bad_input_is_a_one_line_error(runs, tmp_path, capsys):
    root, _ = runs
    pogo = tmp_path / "pogo"
    pogo.mkdir()
    _checkpoint(pogo, load_task_config("pogo_single"))
    for argv, message in (([str(root), "lowest_pressur_mpa=8"], "unknown key"),
                          ([str(root), "step_mpa=0"], "step_mpa"),
                          ([str(tmp_path / "missing")], "no such directory"),
                          ([str(pogo)], "is a run of pogo_single"),
                          ([str(root), "lowest_pressure_mpa=20"], "lowest_pressure_mpa=20"),
                          ([], "no run")):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, (argv, err)


def _sizing_result():
    """A sizing of leg_jump 0.5 m by two runs (the rows of the test above), as the command
    writes it."""
    nominal = 16e6
    runs = [{"run": "seed1", "source": "a", "trained_pressures_mpa": [6.4, 16.0],
             **run_sizing([_row(-0.5, False, 0.1), _row(-0.375, True, 0.2),
                           _row(-0.25, False, 0.3), _row(-0.125, True, 0.4),
                           _row(0.0, True, 0.5)], nominal)},
            {"run": "seed2", "source": "b", "trained_pressures_mpa": None,
             **run_sizing([_row(-0.5, False, 0.1), _row(-0.25, True, 0.3),
                           _row(0.0, True, 0.5)], nominal)}]
    return {"command_line": "python -m hydraulic_hop.sizing sweep",
            "config": asdict(SizingConfig()),
            "targets": [{"task": "leg_jump", "target": [0.5], "nominal_mpa": 16.0,
                         "tolerance_m": 0.05, "runs": runs, "summary": target_summary(runs)}]}


def _leg_sweep(root):
    """A sweep dir holding one finished leg_jump run (the report's own test layout)."""
    from test_report import _write_run

    _write_run(root / "leg_jump_seed0", task="leg_jump", system="leg",
               rows=[{"frames": 100, "eval_return": -1.0, "eval_apex": 0.5,
                      "eval_landing_x": 0.0, "eval_success": 1.0}],
               columns=["frames", "eval_return", "eval_apex", "eval_landing_x", "eval_success"])
    return root


def test_the_report_shows_a_sizing_table(tmp_path):
    from hydraulic_hop.analysis.report import write_report
    from hydraulic_hop.analysis.sizing import write

    write(_sizing_result(), tmp_path / "sizing")
    report = write_report([_leg_sweep(tmp_path / "runs")], sizing=[tmp_path / "sizing"],
                          out=tmp_path / "out")
    (entry,) = report["sizing"]
    assert entry["targets"][0]["summary"]["smallest_mpa_max"] == pytest.approx(12.0)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Leg sizing: the smallest supply pressure per target" in md
    assert ("| leg_jump 0.5 m | 2/2 | 1/2 | 2/2 | 11.0 (12.0) | 13.0 | 0.250 | 0.500 | 25 / 50 |"
            in md)
    per_run = (tmp_path / "sizing" / "sizing.md").read_text()
    assert ("| leg_jump 0.5 m | seed1 | 6.4-16.0 | 10.0 | no | 14.0 | 0.0 | 0.0 | 0.200 / 0.500 |"
            in per_run)
