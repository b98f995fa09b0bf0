"""Files a run rewrites are replaced whole: a kill mid-write leaves the previous version."""

from __future__ import annotations

import os
from pathlib import Path

GOAL_GRID_FILE = "goal_grid.json"  # leg_goal runs: the latest evaluation at every grid target


def atomic_write_text(path: Path, text: str) -> None:
    """``path`` holds either its old content or ``text``, never a part of it: the text goes to a
    hidden temporary file beside it, is synced to disk, then renamed over it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
