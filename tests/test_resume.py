"""resume=RUN_DIR: a run SIGKILLed at any point continues exactly (learn/resume.py), and every
file a run rewrites is replaced atomically."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.checkpoint import Checkpoint

from hydraulic_hop.files import atomic_write_text
from hydraulic_hop.learn import resume as resume_points
from hydraulic_hop.learn.checkpoint import load_checkpoint, save_checkpoint

REPO = Path(__file__).resolve().parents[1]
# Short, but past the random warm-up, with several evaluations (resume points) and updates.
SHORT = ("algo.collector.total_frames=700", "algo.collector.init_random_frames=200",
         "algo.collector.frames_per_batch=50", "algo.optim.updates_per_batch=10",
         "algo.network.hidden_sizes=[32,32]", "algo.eval.every_frames=100", "progress=false")


def _train(*overrides: str, fault: str | None = None) -> subprocess.CompletedProcess:
    """``python -m hydraulic_hop.train``, or with ``fault`` (WHERE:N) tests/killed_train.py,
    which SIGKILLs it there."""
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    command = ["-m", "hydraulic_hop.train"] if fault is None else [
        str(REPO / "tests" / "killed_train.py"), fault]
    return subprocess.run([sys.executable, *command, *overrides], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)


def _rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv") as f:
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(f)]


def _parameters(run_dir: Path) -> dict[str, torch.Tensor]:
    return dict(load_checkpoint(run_dir)["agent"]["loss"])


def _resumes_as(run_dir: Path, reference_dir: Path, invocation: Path) -> None:
    """``resume=run_dir`` finishes, with the metrics rows and parameters of ``reference_dir``."""
    resumed = _train(f"resume={run_dir}", "progress=false", f"hydra.run.dir={invocation}")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert _rows(run_dir) == _rows(reference_dir)
    mine, reference = _parameters(run_dir), _parameters(reference_dir)
    assert mine.keys() == reference.keys()
    for key in reference:
        torch.testing.assert_close(mine[key], reference[key], rtol=0, atol=0)


# ``uninterrupted`` (conftest.py): a run of SHORT never stopped, shared with test_signals.py.
# Where the kill lands: in the collection between two evaluations (as the 8th batch starts,
# after 350 frames), right after an evaluation and its saves (the 4th resume point, at 400
# frames), and inside a resume save (its files written, LATEST not yet moved on to them).
@pytest.mark.parametrize("fault", ["collect:8", "saved:4", "latest:4"])
def test_a_killed_run_resumes_exactly(tmp_path, uninterrupted, fault):
    run_dir = tmp_path / "run"
    killed = _train(*SHORT, f"hydra.run.dir={run_dir}", fault=fault)
    assert killed.returncode == -9  # SIGKILL: nothing after the fault point ran
    assert (run_dir / "resume" / "LATEST").is_file()
    resumed = _train(f"resume={run_dir}", "progress=false",
                     f"hydra.run.dir={tmp_path / 'invocation'}")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert not (tmp_path / "invocation").exists()  # the resumed run writes into its own dir
    assert _rows(run_dir) == _rows(uninterrupted)
    mine, reference = _parameters(run_dir), _parameters(uninterrupted)
    assert mine.keys() == reference.keys()
    for key in reference:
        torch.testing.assert_close(mine[key], reference[key], rtol=0, atol=0)
    assert list(run_dir.glob("pogo_single.resumed_*.rrd"))  # the recordings' second segments
    assert list(run_dir.glob("training.resumed_*.rrd"))
    summary = json.loads((run_dir / "metrics.json").read_text())
    assert summary["frames"] == 700 and len(summary["evaluations"]) == 8


@pytest.mark.parametrize("learner", ["cemrl", "pga_me"])
def test_a_killed_population_run_resumes_exactly(tmp_path, learner):
    """A population learner's search (CMA-ES with its random stream, the archive with its
    elites and its emitter's) is in the resume point: the resumed run asks for the same actors."""
    short = (*SHORT, f"algo={learner}", "env.num_envs=5", "algo.population.gradient_actors=2")
    whole, run_dir = tmp_path / "whole", tmp_path / "run"
    assert _train(*short, f"hydra.run.dir={whole}").returncode == 0
    killed = _train(*short, f"hydra.run.dir={run_dir}", fault="saved:3")
    assert killed.returncode == -9
    _resumes_as(run_dir, whole, tmp_path / "invocation")


def test_a_killed_demonstrations_run_resumes_exactly(tmp_path, uninterrupted):
    """A guided replay (algo.demonstrations) rebuilds its demonstration from the saved config's
    command, so the resumed run draws the same mixed batches; and the demonstration is in every
    update: the parameters differ from the plain run's."""
    optimum = tmp_path / "optimize.json"
    optimum.write_text(json.dumps({"task": "pogo_single",
                                   "command": [-1.0] * 6 + [1.0] * 10 + [0.3] * 4}))
    guided = (*SHORT, f"algo.demonstrations.source={optimum}")
    whole, run_dir = tmp_path / "whole", tmp_path / "run"
    assert _train(*guided, f"hydra.run.dir={whole}").returncode == 0
    killed = _train(*guided, f"hydra.run.dir={run_dir}", fault="saved:4")
    assert killed.returncode == -9
    optimum.unlink()  # the saved config holds the command
    _resumes_as(run_dir, whole, tmp_path / "invocation")
    def last(run: Path) -> dict[str, torch.Tensor]:  # the trained policy, not the best one
        return dict(load_checkpoint(run / "checkpoint.pt")["agent"]["loss"])

    plain = last(uninterrupted)
    assert any(not torch.equal(value, plain[key]) for key, value in last(whole).items())


def test_a_run_from_before_the_algo_groups_resumes_exactly(tmp_path, uninterrupted):
    """A killed run whose .hydra/config.yaml keeps the algo config flat (written before its keys
    were grouped) resumes with that recipe, grouped: the same rows and parameters."""
    from omegaconf import OmegaConf

    from hydraulic_hop.config import FLAT_ALGO_KEYS

    run_dir = tmp_path / "run"
    assert _train(*SHORT, f"hydra.run.dir={run_dir}", fault="saved:4").returncode == -9
    saved = run_dir / ".hydra" / "config.yaml"
    config = OmegaConf.to_container(OmegaConf.load(saved))
    grouped = config["algo"]
    config["algo"] = {"name": grouped["name"], "scripted": grouped["scripted"],
                      **{key: grouped[group][name]
                         for key, (group, name) in FLAT_ALGO_KEYS.items()}}
    OmegaConf.save(OmegaConf.create(config), saved)
    assert OmegaConf.load(saved).algo.total_frames == 700
    _resumes_as(run_dir, uninterrupted, tmp_path / "invocation")


def test_resume_errors_name_the_problem(tmp_path):
    out = _train(f"resume={tmp_path / 'nowhere'}", f"hydra.run.dir={tmp_path / 'x'}")
    assert out.returncode == 2 and "is not a directory" in out.stderr
    (tmp_path / "empty").mkdir()
    out = _train(f"resume={tmp_path / 'empty'}", f"hydra.run.dir={tmp_path / 'x'}")
    assert out.returncode == 2 and "holds no resume point" in out.stderr
    out = _train(f"resume={tmp_path / 'empty'}", "seed=3", f"hydra.run.dir={tmp_path / 'x'}")
    assert out.returncode == 2 and "drop ['seed']" in out.stderr
    assert not (tmp_path / "x").exists()


# ----------------------------------------------------------------------------------------------
# Atomic writes: an exception in the middle of a write (as a kill would leave it) keeps the old
# file whole.


class _Killed(BaseException):
    """Stands in for SIGKILL inside a write (not an Exception: nothing may catch it)."""


def test_a_write_cut_off_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    import importlib

    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"task": {"name": "first"}, "frames": 1})
    checkpoint_module = importlib.import_module(Checkpoint.__module__)

    def dies(*args, **kwargs):  # the components are written, the manifest is not
        raise _Killed

    monkeypatch.setattr(checkpoint_module.json, "dump", dies)
    with pytest.raises(_Killed):
        save_checkpoint(path, {"task": {"name": "second"}, "frames": 2})
    monkeypatch.undo()
    assert load_checkpoint(path)["frames"] == 1


def test_a_write_cut_off_leaves_the_previous_text_and_resume_point(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    atomic_write_text(target, '{"old": 1}')
    real_fsync = os.fsync

    def dies(*args):
        raise _Killed

    monkeypatch.setattr(os, "fsync", dies)
    with pytest.raises(_Killed):
        atomic_write_text(target, '{"new": 2}')
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert json.loads(target.read_text()) == {"old": 1}

    class Buffer:
        def dumps(self, path):
            Path(path).mkdir()

    first = resume_points.write_point(tmp_path, 100, {"frames": 100}, Buffer())
    # the kill lands after the second save's files, before LATEST names them
    monkeypatch.setattr(resume_points, "atomic_write_text", dies)
    with pytest.raises(_Killed):
        resume_points.write_point(tmp_path, 200, {"frames": 200}, Buffer())
    assert (tmp_path / "resume" / "frames_000000000200" / "state.pt").is_file()
    assert resume_points.latest(tmp_path) == first  # the cut-off save is not used
    payload, _ = resume_points.read_point(tmp_path)
    assert payload["frames"] == 100


def test_a_killed_leg_run_resumes_exactly(tmp_path):
    """The leg's runtime state is larger (cylinders, pressures, spool states, episode counts)."""
    leg = ("task=leg_jump", "algo=td3_leg", "env.num_envs=1", "algo.collector.total_frames=60",
           "algo.collector.init_random_frames=20", "algo.collector.frames_per_batch=10",
           "algo.optim.updates_per_batch=5", "algo.network.hidden_sizes=[16,16]",
           "algo.eval.every_frames=20", "progress=false")
    whole = tmp_path / "whole"
    assert _train(*leg, f"hydra.run.dir={whole}").returncode == 0
    run_dir = tmp_path / "run"
    assert _train(*leg, f"hydra.run.dir={run_dir}", fault="collect:4").returncode == -9
    out = _train(f"resume={run_dir}", f"hydra.run.dir={tmp_path / 'invocation'}")
    assert out.returncode == 0, out.stderr[-3000:]
    assert _rows(run_dir) == _rows(whole)
    mine, reference = _parameters(run_dir), _parameters(whole)
    for key in reference:
        torch.testing.assert_close(mine[key], reference[key], rtol=0, atol=0)


def test_resume_points_every_k_evaluations(tmp_path):
    every_second = tmp_path / "k2"
    assert _train(*SHORT, "algo.eval.resume_every_evals=2", f"hydra.run.dir={every_second}"
                  ).returncode == 0
    # evaluations at 0, 100, ..., 700 frames: points at the 2nd, 4th, 6th: the last at 600
    assert (every_second / "resume" / "LATEST").read_text().strip() == "frames_000000000600"
    none = tmp_path / "k0"
    assert _train(*SHORT, "algo.eval.resume_every_evals=0", f"hydra.run.dir={none}").returncode == 0
    assert not (none / "resume").exists()


def test_a_killed_run_keeps_its_best_evaluation(tmp_path):
    """algo.eval.result=best: the result episode is carried across the kill, so the resumed run's
    best checkpoint and recorded episode are the uninterrupted run's, even when the best came
    before the kill and no later evaluation beats it."""
    from hydraulic_hop.recording.reader import read_recording

    best = (*SHORT, "algo.eval.result=best", "seed=2")
    whole = tmp_path / "whole"
    assert _train(*best, f"hydra.run.dir={whole}").returncode == 0
    summary = json.loads((whole / "metrics.json").read_text())
    # measured: this seed's best is the 300-frame evaluation, before the kill below (at 400)
    assert summary["best_eval_frames"] == 300 < summary["frames"] == 700
    run_dir = tmp_path / "run"
    assert _train(*best, f"hydra.run.dir={run_dir}", fault="saved:4").returncode == -9
    out = _train(f"resume={run_dir}", "progress=false", f"hydra.run.dir={tmp_path / 'inv'}")
    assert out.returncode == 0, out.stderr[-3000:]
    assert _rows(run_dir) == _rows(whole)
    assert json.loads((run_dir / "metrics.json").read_text())["best_eval_frames"] == 300
    # a run dir's result checkpoint: best_checkpoint.pt for algo.eval.result=best
    assert load_checkpoint(run_dir)["frames"] == 300
    mine, reference = _parameters(run_dir), _parameters(whole)
    for key in reference:
        torch.testing.assert_close(mine[key], reference[key], rtol=0, atol=0)
    # the resumed segment records the carried best episode, as the uninterrupted run did
    height = "eval/signals/height"
    resumed, = run_dir.glob("pogo_single.resumed_*.rrd")
    recorded = read_recording(resumed, entity=height)["series"][height][1]
    uninterrupted = read_recording(whole / "pogo_single.rrd", entity=height)["series"][height][1]
    np.testing.assert_array_equal(recorded, uninterrupted)
