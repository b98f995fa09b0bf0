"""Guided pogo policies (beyond the papers): the open-loop optimizer's command as a prior.

A user with a trajectory optimizer can hand its command to the learner. ``task.residual``
plays the command in the env and lets the policy correct it: the env's action at step t is
clip(command[t] + scale * policy action, -1, 1) (envs/residual.py), so an untrained policy near
0 starts from the optimum and the policy learns feedback around it. Results of such runs are
guided, and the report keeps them apart from unguided ones (analysis/runs.py, ``method``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from hydraulic_hop.validation import ConfigError, check_range

OPTIMIZER_JSON = "optimize.json"


@dataclass
class ResidualConfig:
    # An optimizer result (python -m hydraulic_hop.optimize: its optimize.json, or the dir
    # holding it) whose command the env plays; read once into ``command``, so that a run's saved
    # config rebuilds its env without the file. None: no residual, the policy acts alone.
    source: Optional[str] = None
    command: list[float] = field(default_factory=list)  # per control step, in [-1, 1]
    source_task: Optional[str] = None  # the task the command was optimized for, read with it
    # The correction's reach: the policy's action in [-1, 1] times this, in the same units
    scale: float = 0.5

    def __post_init__(self) -> None:
        check_range("task.residual.scale", self.scale, 0.0, 2.0, low_open=True)
        if self.source is not None and not self.command:
            self.command, self.source_task = read_command(self.source)
        for i, value in enumerate(self.command):
            check_range(f"task.residual.command[{i}]", value, -1.0, 1.0)

    @property
    def enabled(self) -> bool:
        return bool(self.command)


def read_command(source: str) -> tuple[list[float], str]:
    """The command and task of an optimizer result: ConfigError naming the file otherwise."""
    path = Path(source)
    file = path / OPTIMIZER_JSON if path.is_dir() else path
    try:
        data = json.loads(file.read_text())
    except (OSError, ValueError) as err:
        raise ConfigError(f"task.residual.source={source!r} is not a readable optimizer "
                          f"result: {err}") from None
    if (not isinstance(data, dict) or not isinstance(data.get("command"), list)
            or not data["command"] or "task" not in data):
        raise ConfigError(f"task.residual.source={source!r} is not an optimizer result (no "
                          "command and task)")
    return [float(a) for a in data["command"]], str(data["task"])
