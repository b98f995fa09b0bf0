"""Stopping a training run on SIGINT (Ctrl-C) or SIGTERM (``kill``, a cluster) without losing it.

A run (``stop_on_signals``, around the task function) notes the first signal and goes on to the
end of the batch or evaluation it is in; there ``run_training`` saves a resume point and raises
``Interrupted``, and the task function prints one line naming the resume command and exits with
128 + the signal (130 for SIGINT, 143 for SIGTERM), without a traceback. A run that has not got
there ``GRACE_S`` after the signal (a long evaluation, the start-up) is stopped where it is, as a
kill would stop it: it continues from its previous resume point. Further signals change nothing.

Under submitit (``hydra/launcher=slurm``) the signal submitit requeues on (SIGUSR2: Slurm sends
it ``signal_delay_s`` before the time limit, and on preemption where the cluster is set to) stops
the run the same way, then goes to submitit's own handler, which requeues the job; the requeued
job continues the run from that resume point (learn/train.py).

A sweep's main process (``stop_workers_on_signals``; joblib's workers, submitit-local's jobs)
passes the signal on to its workers every half second (a worker that takes up a queued job
meanwhile hears it too) until each has stopped (with its resume point and its line), ends them
(any left after ``KILL_AFTER_S`` too) and exits with 128 + the signal.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import multiprocessing
import os
import shlex
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator

GRACE_S = 5.0  # from the signal to a stop where the run stands, if it has not stopped by then
KILL_AFTER_S = 7.0  # a sweep's workers still running this long after the signal are killed
FORWARD_EVERY_S = 0.5
MAIN_PID_VARIABLE = "HYDRAULIC_HOP_MAIN_PID"  # the sweep's main process, for its workers
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """A run stopped by a signal; not an Exception, so that no ``except Exception`` (a sweep
    job's error report, Hydra's) takes it for a failure. ``forced``: stopped where it stood
    (``GRACE_S``), not at the end of a batch. ``run_training`` adds where the run stood."""

    def __init__(self, signum: int, forced: bool = False):
        super().__init__(signal.Signals(signum).name)
        self.signum, self.forced = signum, forced
        self.frames: int | None = None
        self.total_frames: int | None = None
        self.run_dir: Path | None = None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


class _Stop:
    active = False  # stop_on_signals' handlers are in place
    signum: int | None = None  # the first signal
    closed = False  # the run is past stopping: later signals are ignored


_stop = _Stop()


def requested() -> int | None:
    """The signal that asked the run to stop, if one did."""
    return None if _stop.closed else _stop.signum


def acknowledge() -> None:
    """The run is stopping by itself (or has finished training): no forced stop, and signals
    from now on change nothing."""
    if _stop.active:
        _stop.closed = True
        signal.setitimer(signal.ITIMER_REAL, 0)


def _request(signum: int, frame: Any) -> None:
    if _stop.signum is None and not _stop.closed:
        _stop.signum = signum
        signal.setitimer(signal.ITIMER_REAL, GRACE_S)


def _force(signum: int, frame: Any) -> None:
    if not _stop.closed and _stop.signum is not None:
        _stop.closed = True
        raise Interrupted(_stop.signum, forced=True)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def submitit_signal() -> int | None:
    """The signal submitit checkpoints and requeues on, in a submitit job (else None)."""
    if not os.environ.get("SUBMITIT_EXECUTOR"):
        return None
    return getattr(signal, "SIG" + os.environ.get("SUBMITIT_PREEMPT_SIGNAL", "USR2"), None)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[dict[int, Any]]:
    """SIGINT, SIGTERM (and in a submitit job its requeue signal) ask the run to stop
    (``requested``); yields the handlers they had, put back on leaving."""
    if not _main_thread():  # signal handlers can only be set from the main thread
        yield {}
        return
    signals = list(STOP_SIGNALS)
    requeue = submitit_signal()
    if requeue is not None and callable(signal.getsignal(requeue)):
        signals.append(requeue)
    previous = {s: signal.getsignal(s) for s in (*signals, signal.SIGALRM)}
    _stop.active, _stop.signum, _stop.closed = True, None, False
    for s in signals:
        signal.signal(s, _request)
    signal.signal(signal.SIGALRM, _force)
    try:
        yield previous
    finally:

        signal.setitimer(signal.ITIMER_REAL, 0)
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        _stop.active, _stop.signum, _stop.closed = False, None, False


def resume_frames(run_dir: Path | None) -> int | None:
    """The frame count of ``run_dir``'s latest resume point, None if it has none."""
    from hydraulic_hop.learn.resume import ResumeError, latest

    if run_dir is None:
        return None
    try:
        return int(latest(run_dir).name.split("_")[-1])
    except (ResumeError, ValueError):
        return None


def resume_command(run_dir: Path) -> str:
    """``python -m hydraulic_hop.train resume=RUN_DIR``, RUN_DIR relative when below here."""
    path = os.path.relpath(run_dir)
    if path.startswith(".."):
        path = str(Path(run_dir).resolve())
    return f"python -m hydraulic_hop.train {shlex.quote(f'resume={path}')}"


def describe(stop: Interrupted) -> str:
    """The one line a stopped run prints."""
    if stop.frames is None:
        where = "before training started"
    else:
        where = f"at {stop.frames}/{stop.total_frames} frames"
    line = f"stopped by {stop.name} {where}"
    point = resume_frames(stop.run_dir)
    if point is None:
        return line + "; no resume point yet (none before the first evaluation): nothing to resume"
    if point != stop.frames:
        line += f" (it continues from its resume point at {point} frames)"
    return line + f"; resume with: {resume_command(stop.run_dir)}"


def exit_on_interrupt(task: Callable[..., Any]) -> Callable[..., Any]:
    """Wraps a Hydra task function: a run stopped by a signal prints ``describe``'s line on
    stderr and exits with 128 + the signal. Submitit's requeue signal then goes to submitit's
    handler, which requeues the job. In a joblib worker of a sweep (its main process passes
    signals on, ``stop_workers_on_signals``) the worker does not exit by itself (loky would
    take that for a crash and kill the other workers, which may still be saving): it tells the
    main process it has stopped, which then ends all of them."""

    @functools.wraps(task)
    def run(*args: Any, **kwargs: Any) -> Any:
        board = _board() if _sweep_worker() else None
        if board is not None:
            if (board / "stopping").exists():  # a job taken up while the sweep stops
                from hydraulic_hop.validation import remove_empty_run_dir

                remove_empty_run_dir()
                return None
            board.mkdir(exist_ok=True)
            (board / f"{os.getpid()}.worker").touch()
        try:
            # Everything happens with these handlers in place: a signal passed on again while
            # this run reports must not end it mid-line.
            with stop_on_signals() as previous:
                try:
                    return task(*args, **kwargs)
                except Interrupted as stop:
                    acknowledge()
                    _leave(stop, previous)
        finally:
            if board is not None:  # an idle worker that hears the sweep stop: as a stopped one
                for s in STOP_SIGNALS:
                    signal.signal(s, _park_idle)

    return run


def _leave(stop: Interrupted, previous: dict[int, Any]) -> None:
    code = 128 + stop.signum
    if stop.signum == submitit_signal() and callable(previous.get(stop.signum)):
        print(describe(stop) + " (submitit requeues the job: it continues from there)",
              file=sys.stderr, flush=True)
        previous[stop.signum](stop.signum, None)  # checkpoint_and_try_requeue: exits
        sys.exit(code)
    print(describe(stop), file=sys.stderr, flush=True)
    if _sweep_worker():
        _park(code)
    sys.exit(code)


# ----------------------------------------------------------------------------------------------
# A joblib sweep: its main process and its workers. The workers note themselves on a board, a
# folder named after the main process: ``<pid>.worker`` once they take up a job, ``<pid>.stopped``
# once a signal has stopped them; ``stopping``: the main process is stopping the sweep.


def _board() -> Path:
    return Path(tempfile.gettempdir()) / f"hydraulic_hop-sweep-{os.environ[MAIN_PID_VARIABLE]}"


def _sweep_worker() -> bool:
    """A worker process of a sweep whose main process passes signals on."""
    return os.environ.get(MAIN_PID_VARIABLE) == str(os.getppid())


def _park(code: int) -> None:
    """A stopped worker: release what it holds as Python's exit would (its semaphores: no
    "leaked semlock" warnings when it is killed), say so on the board, wait for the main process
    to end it (or to be gone)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    sys.stdout.flush()
    sys.stderr.flush()
    atexit._run_exitfuncs()
    main = os.getppid()
    with contextlib.suppress(OSError):
        (_board() / f"{os.getpid()}.stopped").touch()
    while os.getppid() == main:
        time.sleep(0.1)
    os._exit(code)


def _park_idle(signum: int, frame: Any) -> None:
    _park(128 + signum)


def stop_workers_on_signals() -> None:
    """In the main process (``python -m hydraulic_hop.train``, before Hydra starts): SIGINT and
    SIGTERM go on to its worker processes, which stop as above; then it exits with 128 + the
    signal. Where the run happens in this process (no ``-m``, Hydra's basic launcher), the run's
    own handlers (``stop_on_signals``) take over while it runs."""
    if not _main_thread():
        return
    os.environ[MAIN_PID_VARIABLE] = str(os.getpid())
    atexit.register(shutil.rmtree, _board(), ignore_errors=True)
    for s in STOP_SIGNALS:
        signal.signal(s, _stop_workers)


class _Sweep:
    stopping = False


def _stop_workers(signum: int, frame: Any) -> None:
    """Pass the signal on, every FORWARD_EVERY_S, to the workers that have taken up jobs (loky's
    others have no handlers: killed by it, they would break the pool), and as SIGTERM to other
    children (submitit-local's job controllers pass it on to their jobs); until the first have
    stopped and the others ended, or KILL_AFTER_S. Then end the workers and exit."""
    if _Sweep.stopping:  # a second signal while the workers stop
        return
    _Sweep.stopping = True
    board = _board()
    with contextlib.suppress(OSError):
        board.mkdir(exist_ok=True)
        (board / "stopping").touch()
    deadline = time.monotonic() + KILL_AFTER_S
    while True:
        children = _children()
        loky = {pid for pid, command in children.items() if "loky" in command}
        working = {pid for pid in loky if (board / f"{pid}.worker").exists()
                   and not (board / f"{pid}.stopped").exists()}
        others = set(children) - loky
        if not (working or others) or time.monotonic() > deadline:
            break
        for pid in working:
            _send(pid, signum)
        for pid in others:
            _send(pid, signal.SIGTERM)
        time.sleep(FORWARD_EVERY_S)
    for pid in children:
        for descendant in [*_descendants(pid), pid]:
            _send(descendant, signal.SIGKILL)
    if working or others:
        print(f"{len(working | others)} worker process(es) had not stopped {KILL_AFTER_S:.0f} s "
              f"after {signal.Signals(signum).name} and were killed; their runs continue from "
              "their last resume point", file=sys.stderr, flush=True)
    _shut_down_loky()
    shutil.rmtree(board, ignore_errors=True)
    raise SystemExit(128 + signum)


def _send(pid: int, signum: int) -> None:
    with contextlib.suppress(OSError):
        os.kill(pid, signum)


def _shut_down_loky() -> None:
    """joblib's worker pool, its workers gone: shut down now, not while Python exits."""
    module = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(module, "_executor", None)
    if executor is not None:
        with contextlib.suppress(Exception):
            executor.shutdown(wait=True, kill_workers=True)


def _processes() -> dict[int, tuple[int, str]]:
    """pid -> (parent pid, command line) of the live processes (/proc; none without it)."""
    table = {}
    if not os.path.isdir("/proc/self"):
        return table
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                command = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if fields[0] not in ("Z", "X"):  # a child that has ended, not yet waited for
            table[int(entry.name)] = (int(fields[1]), command)
    return table


def _children() -> dict[int, str]:
    """pid -> command line of this process's children, but multiprocessing's and loky's
    resource trackers (they ignore SIGINT and SIGTERM and end with this process). Without
    /proc: multiprocessing's (loky's workers among them)."""
    table = _processes()
    if not table:
        return {p.pid: "loky" for p in multiprocessing.active_children() if p.pid is not None}
    me = os.getpid()
    return {pid: command for pid, (parent, command) in table.items()
            if parent == me and "resource_tracker" not in command}


def _descendants(pid: int) -> list[int]:
    table = _processes()
    found, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        children = [p for p, (pp, _) in table.items() if pp == parent]
        found += children
        frontier += children
    return found
