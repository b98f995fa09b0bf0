"""Guided pogo policies (beyond the papers): the open-loop optimizer's command as a prior.

A user with a trajectory optimizer can hand its command to the learner, three ways:
- ``task.residual``: the env plays the command and the policy corrects it, the env's action at
  step t being clip(command[t] + scale * policy action, -1, 1) (envs/residual.py): an untrained
  policy, which starts at 0, replays the optimum, and the policy learns feedback around it;
- ``algo.jump_start``: while collecting, the command plays the first h steps of every training
  episode and the policy the rest, h shrinking from the command's length to 0 over the first
  ``until`` of the run (learn/jump_start.py, after Uchendu et al. 2023's jump-start RL);
  evaluations run the policy alone;
- ``algo.demonstrations``: the command's episode, played once before training, is a replay
  buffer of its own, and every update's batch draws ``share`` of its transitions from it
  (learn/demonstrations.py, RLPD's symmetric sampling after Ball et al. 2023).
Results of such runs are guided, and the report keeps them apart from unguided ones
(analysis/runs.py, ``Run.guide``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Optional

from hydraulic_hop.files import read_optimizer_result
from hydraulic_hop.validation import ConfigError, check_range

# Each guide's name (the report's label) and its config node
GUIDES = {"residual": "task.residual", "jump_start": "algo.jump_start",
          "demonstrations": "algo.demonstrations"}


@dataclass
class GuideCommand:
    # An optimizer result (python -m hydraulic_hop.optimize: its optimize.json, or the dir
    # holding it); read once into ``command``, so that a run's saved config holds the command
    # and rebuilds without the file. None: unguided.
    source: Optional[str] = None
    command: list[float] = field(default_factory=list)  # per control step, in [-1, 1]
    source_task: Optional[str] = None  # the task the command was optimized for, read with it
    KEY: ClassVar[str] = "guide"  # the config key, for messages

    def __post_init__(self) -> None:
        if self.source is not None and not self.command:
            self.command, self.source_task = read_command(self.source, self.KEY)
        for i, value in enumerate(self.command):
            check_range(f"{self.KEY}.command[{i}]", value, -1.0, 1.0)

    @property
    def enabled(self) -> bool:
        return bool(self.command)

    def check_task(self, name: str, system: str, max_steps: int | None) -> None:
        """The command is the pogo's, of this task, no longer than an episode."""
        if not self.enabled:
            return
        where = self.source or f"{self.KEY}.command"
        if system != "pogo":
            raise ConfigError(f"{self.KEY} ({where}) guides the pogo with an optimizer's "
                              f"command; {name} has none")
        if self.source_task is not None and self.source_task != name:
            raise ConfigError(f"{self.KEY}.source={where!r} holds a command for "
                              f"{self.source_task}, not for {name}")
        if max_steps is not None and len(self.command) > max_steps:
            raise ConfigError(f"{self.KEY}.command has {len(self.command)} steps, more than an "
                              f"episode's {max_steps} (pogo.max_steps)")


@dataclass
class ResidualConfig(GuideCommand):
    # The correction's reach: the policy's action in [-1, 1] times this, in the same units
    scale: float = 0.5
    KEY: ClassVar[str] = "task.residual"

    def __post_init__(self) -> None:
        check_range(f"{self.KEY}.scale", self.scale, 0.0, 2.0, low_open=True)
        super().__post_init__()


@dataclass
class JumpStartConfig(GuideCommand):
    # The share of the run's frames over which the hand-over step falls from the command's
    # length to 0; after it the policy plays whole episodes
    until: float = 0.5
    KEY: ClassVar[str] = "algo.jump_start"

    def __post_init__(self) -> None:
        check_range(f"{self.KEY}.until", self.until, 0.0, 1.0, low_open=True)
        super().__post_init__()

    def guided_steps(self, frames: int, total_frames: int) -> int:
        """h: the steps of an episode the command plays after ``frames`` of ``total_frames``."""
        left = max(0.0, 1.0 - frames / (self.until * total_frames))
        return math.ceil(len(self.command) * left)


@dataclass
class DemonstrationsConfig(GuideCommand):
    # The share of every update's batch drawn from the command's episode; the rest comes from
    # the run's own replay as without it. 0.5: RLPD's half and half
    share: float = 0.5
    KEY: ClassVar[str] = "algo.demonstrations"

    def __post_init__(self) -> None:
        check_range(f"{self.KEY}.share", self.share, 0.0, 1.0, low_open=True, high_open=True)
        super().__post_init__()

    def batch_split(self, batch_size: int) -> tuple[int, int]:
        """An update's (demonstration, own) transitions: at least one of each."""
        demos = min(max(round(self.share * batch_size), 1), batch_size - 1)
        return demos, batch_size - demos


def read_command(source: str, key: str) -> tuple[list[float], str]:
    """The command and task of an optimizer result: ConfigError naming the file otherwise."""
    try:
        _, data = read_optimizer_result(source, needs=("command", "task"))
    except ValueError as err:
        raise ConfigError(f"{key}.source: {err}") from None
    if not isinstance(data["command"], list) or not data["command"]:
        raise ConfigError(f"{key}.source={source!r} holds no command")
    return [float(a) for a in data["command"]], str(data["task"])
