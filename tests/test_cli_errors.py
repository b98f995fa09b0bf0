"""Every command's user errors: one line, exit status 2, the same "did you mean" everywhere."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydraulic_hop.config import CONF_DIR, ConfigError, TrainConfig, register_configs
from hydraulic_hop.validation import check_overrides, did_you_mean, unknown_name

REPO = Path(__file__).resolve().parents[1]


def test_one_did_you_mean_for_every_unknown_name():
    hint = " (did you mean pogo_single?)"
    assert did_you_mean("pogo_singel", ["leg_jump", "pogo_single"]) == hint
    hint = " (did you mean algo.loss.gamma?)"
    assert did_you_mean("gama", ["gamma", "tau"], "algo.loss.") == hint
    assert did_you_mean("zzz", ["gamma"]) == ""
    err = unknown_name("task", "pogo_singel", ["pogo_stutter", "pogo_single"])
    assert str(err) == ("unknown task 'pogo_singel' (did you mean pogo_single?); known: "
                        "pogo_single, pogo_stutter")


@pytest.mark.parametrize(("argv", "message"), [
    (["seed=abc"], "seed=abc: Value 'abc' of type 'str' could not be converted to Integer"),
    (["-m", "seed=0,1,abc"], "seed=abc: Value 'abc' of type 'str' could not be converted"),
    (["hydra.run.dir=/tmp/[0.7]"], "cannot parse the override 'hydra.run.dir=/tmp/[0.7]': "
                                   "mismatched input '['"),
    (["task.leg.goal_weight=1"], "task.leg.goal_weight=1: task.leg is null in this config, so "
                                 "it has no key 'goal_weight'"),
    (["task=leg_jump", "task.leg.goal_wieght=1"],
     "unknown config key 'task.leg.goal_wieght' (did you mean task.leg.goal_weight?)"),
])
def test_what_hydra_cannot_merge_is_named_in_one_line(argv, message):
    register_configs()
    with pytest.raises(ConfigError) as err:
        check_overrides(argv, CONF_DIR, "config", TrainConfig)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("argv", [
    ["task=leg_jump", "task.target=[0.7]", "seed=3"],
    # each job of the sweep composes: the leg key is checked on the leg tasks, not the default
    ["-m", "task=leg_jump,leg_distance", "task.leg.goal_weight=-3", "seed=range(2)"],
    ["--cfg", "job"],  # Hydra's own flags are Hydra's
])
def test_good_command_lines_pass(argv):
    register_configs()
    check_overrides(argv, CONF_DIR, "config", TrainConfig)


def _run(module: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=REPO, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "HYDRA_FULL_ERROR": "0"})


@pytest.mark.parametrize(("module", "args", "message"), [
    ("hydraulic_hop.train", ["seed=abc"], "error: seed=abc: Value 'abc' of type 'str' could not "
                                          "be converted to Integer"),
    ("hydraulic_hop.optimize", ["max_envs=many"], "error: max_envs=many: Value 'many'"),
    ("hydraulic_hop.evaluate", ["outputs", "episdes=3"],
     "error: 'episdes=3': unknown key 'episdes' (did you mean episodes?)"),
    ("hydraulic_hop.bench", ["secnds=3"], "error: 'secnds=3': unknown argument 'secnds' "
                                          "(did you mean seconds?)"),
    ("hydraulic_hop.report", ["outputs", "resutl=best"],
     "error: 'resutl=best': unknown key 'resutl' (did you mean result?)"),
])
def test_every_command_answers_a_bad_argument_in_one_line(module, args, message):
    out = _run(module, *args)
    assert out.returncode == 2, out.stderr[-2000:]
    assert out.stderr.startswith(message) and out.stderr.count("\n") == 1, out.stderr
    assert "Traceback" not in out.stdout + out.stderr


def test_evaluate_names_an_unknown_task_with_a_suggestion(tmp_path, capsys):
    from hydraulic_hop.config import load_task_config

    with pytest.raises(ConfigError, match=r"unknown task 'pogo_singel' \(did you mean "
                                          r"pogo_single\?\); known: leg_distance, "):
        load_task_config("pogo_singel")
