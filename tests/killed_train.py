"""``python tests/killed_train.py WHERE:N [override ...]``: ``python -m hydraulic_hop.train
[override ...]`` that SIGKILLs itself the N-th time it reaches WHERE (tests/test_resume.py):

  collect  the start of a batch's collection (collect:8: the 7th batch learnt from, and its
           evaluation if one was due, all done)
  saved    right after a resume point was saved (saved:4: the 4th, its evaluation's files all
           written)
  latest   inside a resume point's save: its files written, LATEST not yet moved on to them
  sigint, sigterm
           as collect, but it sends itself SIGINT / SIGTERM instead (tests/test_signals.py):
           sigterm:8 stops the run at the end of the 8th batch

The kill comes at a counted call, not after a delay: no timing luck involved.
"""

import os
import signal
import sys
from pathlib import Path

# this checkout first, as ``python -m`` from its root puts it
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _kill_at(owner, name: str, n: int, *, after: bool, signum=signal.SIGKILL) -> None:
    """Replace ``owner.name`` by a wrapper that sends the process ``signum`` at its n-th call,
    before calling the original or ``after`` it returned."""
    original = getattr(owner, name)
    calls = 0

    def wrapper(*args, **kwargs):
        nonlocal calls
        calls += 1
        if calls == n and not after:
            os.kill(os.getpid(), signum)
        result = original(*args, **kwargs)
        if calls == n and after:
            os.kill(os.getpid(), signum)
        return result

    setattr(owner, name, wrapper)


def main() -> None:
    from torchrl.collectors import Collector

    from hydraulic_hop.learn import resume
    from hydraulic_hop.learn.train import main as train

    where, _, n = sys.argv.pop(1).partition(":")
    seams = {"collect": (Collector, "rollout", False, signal.SIGKILL),
             "saved": (resume.ResumePoint, "save", True, signal.SIGKILL),
             # resume.py writes LATEST with it
             "latest": (resume, "atomic_write_text", False, signal.SIGKILL),
             "sigint": (Collector, "rollout", False, signal.SIGINT),
             "sigterm": (Collector, "rollout", False, signal.SIGTERM)}
    if where not in seams or not n.isdigit():
        raise SystemExit(f"error: {where}:{n} must be one of {sorted(seams)}, a colon and a count")
    owner, name, after, signum = seams[where]
    _kill_at(owner, name, int(n), after=after, signum=signum)
    train()


if __name__ == "__main__":
    main()
