"""``python -m hydraulic_hop.robustness CONTROLLER [CONTROLLER ...] [key=value ...]``: how
controllers cope when the world is not the model.

Controllers (each ``[LABEL=]SPEC``): a training run dir; a sweep dir (its runs of the task, one
controller whose members are the training seeds); an optimizer result (``optimize.json`` or its
dir: the command replayed unchanged); ``scripted`` (the leg's scripted jump, aimed on the nominal
model). ``ceiling.enabled=true`` adds the pogo's ceiling, the optimizer re-run on each perturbed
model. Every controller meets the same perturbed models (config/perturb.py's axes, each a config
override) and the same noise streams.

Keys (``key=value``, values parsed as YAML; schema: hydraulic_hop/config/robustness.py):
  perturb=AXIS[,AXIS...]   the axes (default: all of the task's system)
  levels=[...]             the levels, with one axis in perturb; levels.AXIS=[...] for several
  seeds=K, seed=S          perturbation seeds (env seeds S..S+K-1; default 5 from 0)
  task=NAME                the task, when no run names it
  task.KEY=VALUE           a change of the nominal model every controller meets
                           (task.min_flight_height=0.001)
  ceiling.KEY=VALUE        the ceiling's budget (ceiling.bang_bang_evaluations=...)
  out=DIR                  default outputs/robustness/<task>_<id>
  progress=BOOL

Writes robustness.json (every episode, and per controller, axis and level the mean and 95%
interval), robustness.md (a table per axis), robustness_<figure>.png, and episodes.jsonl as it
goes (an interrupted run keeps the models it finished).
"""

from __future__ import annotations

import dataclasses
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydraulic_hop.config.robustness import RobustnessConfig
from hydraulic_hop.validation import ConfigError, UserError, did_you_mean

USAGE = ("usage: python -m hydraulic_hop.robustness CONTROLLER [CONTROLLER ...] "
         "[perturb=AXIS,...] [levels=[...]] [seeds=K] [seed=S] [task=NAME] [task.KEY=VALUE] "
         "[ceiling.enabled=true] [out=DIR] [progress=BOOL]")
_FIELDS = [f.name for f in dataclasses.fields(RobustnessConfig)]


def _option_key(key: str) -> bool:
    return key in _FIELDS or key.split(".")[0] in ("levels", "ceiling", "task")


def _levels(key: str, value: Any) -> list[float]:
    """A list of levels as floats (the schema's type: YAML reads ``[0, 1]`` as ints)."""
    if not isinstance(value, list) or not all(isinstance(v, (int, float))
                                              and not isinstance(v, bool) for v in value):
        raise ConfigError(f"{key}={value!r} must be a list of numbers")
    return [float(v) for v in value]


def parse_cli(argv: Sequence[str]) -> tuple[list[str], RobustnessConfig, dict[str, Any]]:
    """``(controller specs, config, nested task overrides)``; a bad item is a one-line error."""
    from omegaconf import OmegaConf

    from hydraulic_hop.learn.evaluate import _yaml_value

    specs, options, task_items = [], [], []
    one_axis_levels = None
    for item in argv:
        if item in ("-h", "--help"):
            raise UserError(USAGE)
        key, sep, text = item.partition("=")
        if not sep or not _option_key(key):
            if sep and not Path(text).exists() and did_you_mean(key, _FIELDS):
                raise ConfigError(f"{item!r}: unknown key {key!r}{did_you_mean(key, _FIELDS)}")
            specs.append(item)
            continue
        if key.startswith("task."):
            task_items.append(f"{key[len('task.'):]}={text}")
        elif key == "perturb":
            value = _yaml_value(key, text)
            names = value if isinstance(value, list) else str(value).split(",")
            options.append(("perturb", [str(n).strip() for n in names if str(n).strip()]))
        elif key == "levels":
            one_axis_levels = _yaml_value(key, text)
        else:
            options.append((key, _levels(key, _yaml_value(key, text))
                            if key.startswith("levels.") else _yaml_value(key, text)))
    tree: dict[str, Any] = {}
    for key, value in options:
        node = tree
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    if one_axis_levels is not None:
        axes = tree.get("perturb", [])
        if len(axes) != 1 or not isinstance(one_axis_levels, list):
            raise ConfigError(f"levels={one_axis_levels!r} needs exactly one axis in perturb= "
                              "and a list; levels.AXIS=[...] sets several")
        tree.setdefault("levels", {})[axes[0]] = _levels("levels", one_axis_levels)
    try:
        cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(RobustnessConfig),
                                                  OmegaConf.create(tree)))
        overrides = OmegaConf.to_container(OmegaConf.from_dotlist(task_items))
    except ConfigError:
        raise
    except Exception as err:
        raise ConfigError(f"invalid robustness option: {str(err).splitlines()[0]}") from None
    return specs, cfg, overrides


def run(argv: Sequence[str]) -> dict[str, Any]:
    from hydraulic_hop.analysis.controllers import load_controllers
    from hydraulic_hop.analysis.robustness import (
        add_pogo_success,
        apply_overrides,
        measure,
        overall,
        summarize,
        sweep,
    )
    from hydraulic_hop.analysis.robustness_report import write
    from hydraulic_hop.config import run_id

    start = time.perf_counter()
    specs, cfg, task_overrides = parse_cli(argv)
    task, controllers = load_controllers(specs, cfg)
    nominal = apply_overrides(task, task_overrides) if task_overrides else task
    perturbations = sweep(nominal, cfg)
    out = Path(cfg.out or Path("outputs") / "robustness" / f"{task.name}_{run_id()}")
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "episodes.jsonl", "a") as log:
        rows = measure(controllers, perturbations, cfg, task_overrides, log=log)
    if task.system == "pogo":
        add_pogo_success(rows, cfg.success_fraction)
    result = {
        "task": task.name, "system": task.system,
        "target": list(nominal.target) or None,  # a leg task's one, if it has one
        "command_line": "python -m hydraulic_hop.robustness " + shlex.join(argv),
        "seeds": cfg.seeds, "seed": cfg.seed, "success_fraction": cfg.success_fraction,
        "task_overrides": task_overrides,
        "axes": list(dict.fromkeys(p.axis for p in perturbations)),
        "models": [{"axis": p.axis, "level": p.level, "overrides": p.overrides}
                   for p in perturbations],
        "controllers": [{"label": c.label, "kind": c.kind, "sources": c.sources,
                         "members": [m.name for m in c.members], "skipped": c.skipped}
                        for c in controllers],
        "summary": summarize(rows),
        "overall": overall(rows),
        "episodes": rows,
        "wall_time_s": round(time.perf_counter() - start, 1),
    }
    return write(result, out)


def _summary(result: dict[str, Any]) -> list[str]:
    return [f"{result['task']}: {len(result['controllers'])} controllers on "
            f"{len(result['models'])} models in {result['wall_time_s']:.0f} s"]


def main(argv: Sequence[str] | None = None) -> int:
    from hydraulic_hop.validation import run_command

    return run_command(run, argv, _summary)


if __name__ == "__main__":
    sys.exit(main())
