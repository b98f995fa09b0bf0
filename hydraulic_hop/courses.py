"""``python -m hydraulic_hop.courses RUN [RUN ...] [key=value ...]``: leg_obstacles policies on
courses they never trained on.

Each run (a leg_obstacles run dir; a sweep dir stands for its runs) meets the same set of
courses, one deterministic episode each on its own task (analysis/courses.py says what is
measured): ``set=generated`` draws ``n`` courses from ``course_ranges`` with the set's own
``seed`` (a held-out set: training never draws from it), ``set=moved`` moves every box of the
run's own course (paper A's; the first run's, where they differ) by up to ``shift`` and changes
its height by up to ``lift``, and ``set=FILE`` runs a courses file (the ``courses.json`` this
writes, or a list of {"boxes": [[x, height, width], ...], "end": x}).

Keys (``key=value``, values parsed as YAML; schema: hydraulic_hop/config/courses.py):
  set=generated|moved|FILE   the courses (default generated)
  n=N, seed=S                how many, drawn from which seed (default 100 from 1000003)
  shift=M, lift=M            set=moved: up to this along x and in height (0.1, 0.05 m)
  course_ranges.KEY=[low, high]
                             set=generated: boxes, first, spacing, height, width;
                             course_ranges.end_margin=M
  paths=K                    courses drawn in courses_paths.png (default 4)
  out=DIR                    default outputs/courses/<id>
  progress=BOOL

Writes courses.json (the courses, every episode and each run's summary), courses.md and
courses_paths.png, and episodes.jsonl as it goes (an interrupted run keeps what it measured).
"""

from __future__ import annotations

import dataclasses
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydraulic_hop.config.courses import CoursesConfig
from hydraulic_hop.validation import ConfigError, UserError, did_you_mean

USAGE = ("usage: python -m hydraulic_hop.courses RUN [RUN ...] [set=generated|moved|FILE] [n=N] "
         "[seed=S] [shift=M] [lift=M] [course_ranges.KEY=[low,high]] [paths=K] [out=DIR] "
         "[progress=BOOL]")
_FIELDS = [f.name for f in dataclasses.fields(CoursesConfig)]
TASK = "leg_obstacles"
EPISODE_SEED = 0  # the env seed of every episode: the episodes are deterministic anyway


def parse_cli(argv: Sequence[str]) -> tuple[list[str], CoursesConfig]:
    """``(run specs, config)``; an unknown key or a bad value is a one-line error."""
    from omegaconf import OmegaConf

    from hydraulic_hop.learn.evaluate import _yaml_value

    specs, items = [], []
    for item in argv:
        if item in ("-h", "--help"):
            raise UserError(USAGE)
        key, sep, text = item.partition("=")
        if sep and key.split(".")[0] in _FIELDS:
            value = text if key == "set" else _yaml_value(key, text)
            items.append((key, value))
        elif sep and not Path(item).exists():
            raise ConfigError(f"{item!r}: unknown key {key!r}{did_you_mean(key, _FIELDS)}; "
                              f"the keys are {_FIELDS}")
        else:
            specs.append(item)
    tree: dict[str, Any] = {}
    for key, value in items:
        node = tree
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    try:
        cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(CoursesConfig),
                                                  OmegaConf.create(tree)))
    except ConfigError:
        raise
    except Exception as err:
        raise ConfigError(f"invalid courses option: {str(err).splitlines()[0]}") from None
    return specs, cfg


def run(argv: Sequence[str]) -> dict[str, Any]:
    from hydraulic_hop.analysis.controllers import labelled, load_controllers, named_runs
    from hydraulic_hop.analysis.courses import PATH_KEYS, course_set, measure, summary, write
    from hydraulic_hop.config import run_id
    from hydraulic_hop.config.robustness import RobustnessConfig

    start = time.perf_counter()
    specs, cfg = parse_cli(argv)
    runs = [run for run, _ in named_runs(specs, (TASK,), "the courses command")]
    labelled_runs = labelled(runs)
    # each run on its own task (its episode limit, what it sees of a course), every run on the
    # same courses
    loaded = [load_controllers([spec], RobustnessConfig()) for spec in labelled_runs]
    controllers = [c for _, (c,) in loaded]
    courses = course_set(cfg, loaded[0][0])
    out = Path(cfg.out or Path("outputs") / "courses" / run_id())
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "episodes.jsonl", "a") as log:
        rows = measure(controllers, courses, EPISODE_SEED, cfg.progress, log=log)
    # the drawn courses' foot paths travel in the JSON, so the report can draw them again
    paths = {label: [{key: row[key] for key in PATH_KEYS} for row in r[:cfg.paths]]
             for label, r in rows.items()}
    result = {"command_line": "python -m hydraulic_hop.courses " + shlex.join(argv),
              "config": dataclasses.asdict(cfg),
              "courses": [c.as_dict() for c in courses],
              "runs": {c.label: c.sources[0] for c in controllers},
              "summary": {label: summary(r) for label, r in rows.items()},
              "episodes": {label: [{k: v for k, v in row.items()
                                    if k not in ("foot_x", "foot_height")} for row in r]
                           for label, r in rows.items()},
              "paths": paths,
              "wall_time_s": round(time.perf_counter() - start, 1)}
    return write(result, out)


def _summary(result: dict[str, Any]) -> list[str]:
    lines = []
    for label, s in result["summary"].items():
        low, high = s["cleared_interval"]
        lines.append(f"{label}: cleared {s['cleared']} of {s['courses']} courses "
                     f"({low:.0%}-{high:.0%}), {s['collided']} collisions, {s['fell']} falls")
    return lines + [f"{len(result['courses'])} courses in {result['wall_time_s']:.0f} s"]


def main(argv: Sequence[str] | None = None) -> int:
    from hydraulic_hop.validation import run_command

    return run_command(run, argv, _summary)


if __name__ == "__main__":
    sys.exit(main())
