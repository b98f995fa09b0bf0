"""``python tests/killed_train.py WHERE:N [override ...]``: ``python -m hydraulic_hop.train
[override ...]`` that SIGKILLs itself the N-th time it reaches WHERE (tests/test_resume.py):

  collect  the start of a batch's collection (collect:8: the 7th batch learnt from, and its
           evaluation if one was due, all done)
  saved    right after a resume point was saved (saved:4: the 4th, its evaluation's files all
           written)
  latest   inside a resume point's save: its files written, LATEST not yet moved on to them

The kill comes at a counted call, not after a delay: no timing luck involved.
"""

import os
import signal
import sys
from pathlib import Path

# this checkout first, as ``python -m`` from its root puts it
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _kill_at(owner, name: str, n: int, *, after: bool) -> None:
    """Replace ``owner.name`` by a wrapper that SIGKILLs the process at its n-th call, before
    calling the original or ``after`` it returned."""
    original = getattr(owner, name)
    calls = 0

    def wrapper(*args, **kwargs):
        nonlocal calls
        calls += 1
        if calls == n and not after:
            os.kill(os.getpid(), signal.SIGKILL)
        result = original(*args, **kwargs)
        if calls == n and after:
            os.kill(os.getpid(), signal.SIGKILL)
        return result

    setattr(owner, name, wrapper)


def main() -> None:
    from torchrl.collectors import Collector

    from hydraulic_hop.learn import resume
    from hydraulic_hop.learn.train import main as train

    where, _, n = sys.argv.pop(1).partition(":")
    seams = {"collect": (Collector, "rollout", False),
             "saved": (resume.ResumePoint, "save", True),
             "latest": (resume, "atomic_write_text", False)}  # resume.py writes LATEST with it
    if where not in seams or not n.isdigit():
        raise SystemExit(f"error: {where}:{n} must be one of {sorted(seams)}, a colon and a count")
    owner, name, after = seams[where]
    _kill_at(owner, name, int(n), after=after)
    train()


if __name__ == "__main__":
    main()
