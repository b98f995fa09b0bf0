"""SIGINT and SIGTERM stop a run, or a sweep and its workers, with a resume point at the stop, one
line naming the resume command and exit status 130 / 143 (learn/interrupt.py); a requeued
submitit job continues its run; resuming a finished run changes nothing."""

from __future__ import annotations

import hashlib
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from test_resume import REPO, SHORT, _parameters, _rows, _train

from hydraulic_hop.learn import interrupt

RESUME = re.compile(r"resume with: (python -m hydraulic_hop\.train \S+)$")


def _start(*args: str, **popen) -> subprocess.Popen:
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    return subprocess.Popen([sys.executable, "-m", "hydraulic_hop.train", *args], cwd=REPO,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **popen)


def _wait_for_rows(process: subprocess.Popen, *run_dirs: Path, rows: int = 1,
                   timeout: float = 300) -> None:
    """Until each run's metrics.csv has ``rows`` rows (its evaluations so far)."""
    deadline = time.monotonic() + timeout
    while True:
        counts = [(d / "metrics.csv").read_text().count("\n") - 1
                  if (d / "metrics.csv").is_file() else 0 for d in run_dirs]
        if all(n >= rows for n in counts):
            return
        assert process.poll() is None, process.communicate()[1][-3000:]
        assert time.monotonic() < deadline
        time.sleep(0.05)


def _stop(process: subprocess.Popen, signum: int) -> tuple[float, str]:
    """Send ``signum``; the seconds until the process ended, and its stderr."""
    sent = time.monotonic()
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    return time.monotonic() - sent, stderr


def _same_run(run_dir: Path, reference: Path) -> None:
    assert _rows(run_dir) == _rows(reference)
    mine, theirs = _parameters(run_dir), _parameters(reference)
    assert mine.keys() == theirs.keys()
    for key in theirs:
        torch.testing.assert_close(mine[key], theirs[key], rtol=0, atol=0)


@pytest.mark.slow
def test_sigterm_stops_a_run_in_one_line_and_it_resumes_exactly(tmp_path, uninterrupted):
    run_dir = tmp_path / "run"
    process = _start(*SHORT, f"hydra.run.dir={run_dir}")
    _wait_for_rows(process, run_dir)  # its first evaluation: the stop comes while it learns
    seconds, stderr = _stop(process, signal.SIGTERM)
    assert seconds < 10 and process.returncode == 143, stderr[-3000:]
    line, = stderr.splitlines()  # progress=false: nothing else
    assert re.match(r"stopped by SIGTERM at \d+/700 frames; resume with: ", line), line
    assert interrupt.resume_frames(run_dir) == int(line.split()[4].split("/")[0])  # saved there
    command = shlex.split(RESUME.search(line).group(1))
    resumed = _train(*command[3:], "progress=false", f"hydra.run.dir={tmp_path / 'inv'}")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    _same_run(run_dir, uninterrupted)


@pytest.mark.slow
def test_a_signal_between_evaluations_resumes_exactly(tmp_path, uninterrupted, monkeypatch):
    """SIGINT as the 7th batch is collected: the run stops after it, at 350 frames, halfway
    between two evaluations, its next row's training means half collected; resumed, it makes
    the uninterrupted run's rows and parameters (in this process: no start-up to wait for)."""
    from torchrl.collectors import Collector

    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_training

    cfg = compose_train_config(SHORT)
    rollout, calls = Collector.rollout, 0

    def signalled(self, *args, **kwargs):
        nonlocal calls
        calls += 1
        if calls == 7:
            os.kill(os.getpid(), signal.SIGINT)
        return rollout(self, *args, **kwargs)

    monkeypatch.setattr(Collector, "rollout", signalled)
    run_dir = tmp_path / "run"
    before = signal.getsignal(signal.SIGINT)  # Python's default, or SIG_IGN in a background job
    with interrupt.stop_on_signals(), pytest.raises(interrupt.Interrupted) as stopped:
        run_training(cfg, run_dir)
    assert stopped.value.signum == signal.SIGINT and not stopped.value.forced
    assert stopped.value.frames == 350 == interrupt.resume_frames(run_dir)
    assert signal.getsignal(signal.SIGINT) is before  # put back
    monkeypatch.undo()
    run_training(cfg, run_dir, resume=True)
    _same_run(run_dir, uninterrupted)


@pytest.mark.slow
def test_a_signal_right_after_the_untrained_evaluation_resumes_exactly(tmp_path, uninterrupted,
                                                                        monkeypatch):
    """SIGTERM just after the untrained policy's evaluation is written: the run stops at 0
    frames with its replay buffer still empty, saves a resume point anyway, and resumed makes
    the uninterrupted run's rows and parameters."""
    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.resume import ResumePoint
    from hydraulic_hop.learn.train import run_training

    cfg = compose_train_config(SHORT)
    evaluated, calls = ResumePoint.evaluated, 0

    def signalled(self, *args, **kwargs):
        nonlocal calls
        evaluated(self, *args, **kwargs)
        calls += 1
        if calls == 1:
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(ResumePoint, "evaluated", signalled)
    run_dir = tmp_path / "run"
    with interrupt.stop_on_signals(), pytest.raises(interrupt.Interrupted) as stopped:
        run_training(cfg, run_dir)
    assert stopped.value.signum == signal.SIGTERM
    assert stopped.value.frames == 0 == interrupt.resume_frames(run_dir)
    monkeypatch.undo()
    run_training(cfg, run_dir, resume=True)
    _same_run(run_dir, uninterrupted)


def test_a_stopped_run_exits_with_128_plus_the_signal(capsys, monkeypatch):
    """SIGINT: 130 and the line; a run that has not stopped GRACE_S after SIGTERM is stopped
    where it stands: 143."""

    @interrupt.exit_on_interrupt
    def stops_at_once():
        os.kill(os.getpid(), signal.SIGINT)
        while (signum := interrupt.requested()) is None:
            time.sleep(0.01)
        raise interrupt.Interrupted(signum)

    with pytest.raises(SystemExit) as exited:
        stops_at_once()
    assert exited.value.code == 130
    assert capsys.readouterr().err == ("stopped by SIGINT before training started; no resume "
                                       "point yet (none before the first evaluation): nothing "
                                       "to resume\n")

    monkeypatch.setattr(interrupt, "GRACE_S", 0.2)

    @interrupt.exit_on_interrupt
    def never_looks():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)

    start = time.monotonic()
    with pytest.raises(SystemExit) as exited:
        never_looks()
    assert exited.value.code == 143 and time.monotonic() - start < 5
    assert capsys.readouterr().err.startswith("stopped by SIGTERM")
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def _tree(pid: int) -> dict[int, int]:
    """pid -> parent pid of ``pid``'s descendants (/proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parents[int(entry.name)] = int(
                    (entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError):
                continue
    found, frontier = {}, [pid]
    while frontier:
        parent = frontier.pop()
        for child, its_parent in parents.items():
            if its_parent == parent:
                found[child] = parent
                frontier.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in "ZX"
    except OSError:
        return False


def _command(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="reads processes from /proc")
def test_sigterm_to_a_sweep_stops_every_worker(tmp_path):
    """A 2-job joblib sweep, SIGTERM to its main process only: both runs save and say so, no
    worker outlives it, no traceback, no semaphore warnings."""
    sweep = tmp_path / "sweep"
    longer = [o for o in SHORT if not o.startswith("algo.collector.total_frames")]
    process = _start("-m", "hydra/launcher=parallel", "hydra.launcher.n_jobs=2", "seed=0,1",
                     "algo.collector.total_frames=2000", *longer, f"hydra.sweep.dir={sweep}")
    runs = [sweep / "0_pogo_single_seed0", sweep / "1_pogo_single_seed1"]
    _wait_for_rows(process, *runs)
    workers = _tree(process.pid)  # loky's workers and resource tracker
    assert len(workers) >= 2
    seconds, stderr = _stop(process, signal.SIGTERM)
    assert seconds < 10 and process.returncode == 143, stderr[-3000:]
    while [pid for pid in workers if _alive(pid)] and seconds < 10:
        time.sleep(0.1)
        seconds += 0.1
    assert not [pid for pid in workers if _alive(pid)]
    lines = stderr.splitlines()
    assert "Traceback" not in stderr and "leaked" not in stderr, stderr[-3000:]
    assert len(lines) == 2 and all(re.match(r"stopped by SIGTERM at \d+/2000 frames; resume "
                                            r"with: ", line) for line in lines), stderr
    assert {Path(RESUME.search(line).group(1).split("resume=")[1]) for line in lines} == set(runs)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="reads processes from /proc")
def test_a_requeued_submitit_job_continues_its_run(tmp_path, uninterrupted):
    """hydra/launcher=submitit_local: submitit's requeue signal (SIGUSR2, as Slurm sends it at
    a time limit or a preemption) to the job after its first resume point: it saves, submitit
    requeues the job, and the new attempt continues the run in its directory, exactly."""
    sweep = tmp_path / "sweep"
    process = _start("-m", "hydra/launcher=submitit_local", *SHORT, f"hydra.sweep.dir={sweep}")
    run_dir = sweep / "0_pogo_single_seed0"
    _wait_for_rows(process, run_dir, rows=2)  # the first resume point: 100 frames
    job, = [pid for pid in _tree(process.pid) if "submitit.core._submit" in _command(pid)]
    os.kill(job, signal.SIGUSR2)
    _, stderr = process.communicate(timeout=600)
    assert process.returncode == 0, stderr[-3000:]
    _same_run(run_dir, uninterrupted)
    log, = sweep.glob(".submitit/*/*_0_log.out")
    assert "continuing its previous attempt from its resume point" in log.read_text()
    assert "Requeued job" in log.read_text()


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_resuming_a_finished_run_changes_nothing(tmp_path, uninterrupted):
    before = _digests(uninterrupted)
    out = _train(f"resume={uninterrupted}", f"hydra.run.dir={tmp_path / 'inv'}")
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout == f"{uninterrupted} already finished at 700/700 frames; nothing to resume\n"
    assert _digests(uninterrupted) == before
    assert not (tmp_path / "inv").exists()


def test_a_resumed_progress_bar_counts_only_the_frames_it_makes(capsys):
    from hydraulic_hop.learn.progress import ProgressBar

    cfg = SimpleNamespace(progress=True, task=SimpleNamespace(name="pogo_single"),
                          algo=SimpleNamespace(collector=SimpleNamespace(
                              init_random_frames=2000, total_frames=20000)))
    row = {"eval_return": 1.0, "eval_apex": 0.1}
    past_warmup = ProgressBar(cfg, 6000, row)  # the learning bar at once, from 6000
    assert not past_warmup.warmup and past_warmup.bar.desc.startswith("TD3")
    assert past_warmup.bar.initial == past_warmup.bar.n == 6000
    assert past_warmup.bar.total == 20000
    past_warmup.close()
    assert "warm-up" not in capsys.readouterr().err  # no warm-up bar run through at once
    in_warmup = ProgressBar(cfg, 1000, row)  # the warm-up bar, from 1000
    assert in_warmup.warmup and in_warmup.bar.initial == in_warmup.bar.n == 1000
    in_warmup.update(2000)
    assert not in_warmup.warmup and in_warmup.bar.initial == 2000
    in_warmup.close()
