"""``python -m hydraulic_hop.sizing RUN [RUN ...] [key=value ...]``: the leg's pump, sized.

For each of the targets the runs were trained on (leg_jump and leg_distance runs; a sweep dir
stands for its runs), the smallest supply pressure at which a trained policy still hits the
target within the task's tolerance, with the oil per jump there and at the nominal supply
(analysis/sizing.py says how). A policy trained on a range of supply pressures that it observes
(``task.randomize.supply_pressure=[low, high] task.randomize.observe=true``;
``experiment=size_leg`` trains paper A's six targets so) is told each pressure it meets.

Keys (``key=value``, values parsed as YAML; schema: hydraulic_hop/config/sizing.py):
  lowest_pressure_mpa=P    the grid's lowest supply pressure (default 6 MPa)
  step_mpa=S               its spacing, the table's resolution (default 0.5 MPa)
  out=DIR                  default outputs/sizing/<id>
  progress=BOOL

Writes sizing.json (every run's grid and the per-target summary), sizing.md (the sizing table)
and sizing_miss.png, and episodes.jsonl as it goes (an interrupted run keeps what it measured).
"""

from __future__ import annotations

import dataclasses
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydraulic_hop.config.sizing import SizingConfig
from hydraulic_hop.validation import ConfigError, UserError, did_you_mean

USAGE = ("usage: python -m hydraulic_hop.sizing RUN [RUN ...] [lowest_pressure_mpa=P] "
         "[step_mpa=S] [out=DIR] [progress=BOOL]")
_FIELDS = [f.name for f in dataclasses.fields(SizingConfig)]
TASKS = ("leg_jump", "leg_distance")  # the tasks with one target each


def parse_cli(argv: Sequence[str]) -> tuple[list[str], SizingConfig]:
    """``(run specs, config)``; an unknown key or a bad value is a one-line error."""
    from omegaconf import OmegaConf

    from hydraulic_hop.learn.evaluate import _yaml_value

    specs, tree = [], {}
    for item in argv:
        if item in ("-h", "--help"):
            raise UserError(USAGE)
        key, sep, text = item.partition("=")
        if sep and key in _FIELDS:
            tree[key] = _yaml_value(key, text)
        elif sep and not Path(item).exists():
            raise ConfigError(f"{item!r}: unknown key {key!r}{did_you_mean(key, _FIELDS)}; "
                              f"the keys are {_FIELDS}")
        else:
            specs.append(item)
    try:
        cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(SizingConfig),
                                                  OmegaConf.create(tree)))
    except ConfigError:
        raise
    except Exception as err:
        raise ConfigError(f"invalid sizing option: {str(err).splitlines()[0]}") from None
    return specs, cfg


def runs_by_target(specs: Sequence[str]) -> dict[tuple[str, tuple[float, ...]], list[Path]]:
    """The run dirs named by ``specs``, grouped by task and target."""
    from hydraulic_hop.analysis.controllers import named_runs

    groups: dict[tuple[str, tuple[float, ...]], list[Path]] = {}
    for run, task in named_runs(specs, TASKS, "sizing (one target a run)"):
        groups.setdefault((task.name, tuple(task.target)), []).append(run)
    return groups


def run(argv: Sequence[str]) -> dict[str, Any]:
    from hydraulic_hop.analysis.controllers import labelled, load_controllers
    from hydraulic_hop.analysis.sizing import pressure_levels, size_target, write
    from hydraulic_hop.config import run_id
    from hydraulic_hop.config.robustness import RobustnessConfig

    start = time.perf_counter()
    specs, cfg = parse_cli(argv)
    groups = runs_by_target(specs)
    loaded = []
    for _, runs in sorted(groups.items()):
        task, controllers = load_controllers(labelled(runs), RobustnessConfig())
        pressure_levels(task, cfg)  # a grid the task cannot take fails before any episode
        loaded.append((task, controllers))
    out = Path(cfg.out or Path("outputs") / "sizing" / run_id())
    out.mkdir(parents=True, exist_ok=True)
    targets = []
    with open(out / "episodes.jsonl", "a") as log:
        for task, controllers in loaded:
            targets.append(size_target(task, controllers, cfg, log=log))
    result = {"command_line": "python -m hydraulic_hop.sizing " + shlex.join(argv),
              "config": dataclasses.asdict(cfg), "targets": targets,
              "wall_time_s": round(time.perf_counter() - start, 1)}
    return write(result, out)


def _summary(result: dict[str, Any]) -> list[str]:
    lines = []
    for entry in result["targets"]:
        s = entry["summary"]
        smallest = s["smallest_mpa_max"]
        lines.append(
            f"{entry['task']} {entry['target']}: {s['runs_hitting']}/{s['runs']} runs hit it; "
            + ("no pressure of the grid" if smallest is None else
               f"smallest supply {s['smallest_mpa_median']:.1f} MPa (median; all hitting runs "
               f"by {smallest:.1f} MPa), {s['supply_volume_l_at_smallest']:.3f} L a jump"))
    return lines + [f"sized {len(result['targets'])} targets in {result['wall_time_s']:.0f} s"]


def main(argv: Sequence[str] | None = None) -> int:
    from hydraulic_hop.validation import run_command

    return run_command(run, argv, _summary)


if __name__ == "__main__":
    sys.exit(main())
