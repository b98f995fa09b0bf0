"""Obstacle courses for the leg: a course is boxes on the ground and the line past which a landing
ends it (task.leg.obstacles, task.leg.course_end).

A :class:`Course` is a plain, checked value: printable, saved to and loaded from JSON, and turned
into the task-config overrides that build its model (``overrides``). ``generate`` draws one from
:class:`~hydraulic_hop.config.courses.CourseRanges` with a seeded RNG, and ``moved`` perturbs
one (every box shifted and its height changed), so a set of courses is reproducible from its
seed alone.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.validation import ConfigError

# m between the course's end line and the rail's end stop: a landing past the end still lands
# on the rail's travel
RAIL_BEYOND_END = 1.0
# m beyond the rail's end stop where a shorter course's unused box slots stand (the training
# engine's models keep one geom per box the ranges allow, so every course shares one layout);
# nothing reaches them, and the observation reads boxes before the end line only
SLOT_BEYOND_RAIL = 10.0
SLOT_SIZE = 0.01  # m, an unused slot's height and width


@dataclass(frozen=True)
class Course:
    """Boxes ``(x, height, width)`` (m: centre from the start, height, width along x), in x
    order and apart, and the end line (m from the start) past the last box."""

    boxes: tuple[tuple[float, float, float], ...]
    end: float

    def __post_init__(self) -> None:
        boxes = tuple(tuple(float(v) for v in box) for box in self.boxes)
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "end", float(self.end))
        for i, box in enumerate(boxes):
            if len(box) != 3 or box[1] <= 0.0 or box[2] <= 0.0 or box[0] - box[2] / 2 <= 0.0:
                raise ConfigError(f"course box {i} = {list(box)} must be [x, height, width] with "
                                  "positive height and width, wholly ahead of the start (x > "
                                  "width / 2)")
            if i and box[0] - box[2] / 2 <= boxes[i - 1][0] + boxes[i - 1][2] / 2:
                raise ConfigError(f"course box {i} = {list(box)} overlaps or precedes box {i - 1}"
                                  f" = {list(boxes[i - 1])}: boxes go in x order, apart")
        if not boxes:
            raise ConfigError("a course needs at least one box")
        last = boxes[-1]
        if self.end <= last[0] + last[2] / 2:
            raise ConfigError(f"course end {self.end:g} m must lie past the last box's far edge "
                              f"({last[0] + last[2] / 2:g} m)")

    def overrides(self, task: Any, slots: int = 0) -> dict:
        """The task-config overrides that put ``task``'s leg on this course: its boxes (and
        unused slots up to ``slots`` boxes, past the rail) and end, evaluation starts only (a
        training start range is the fixed course's), and a rail long enough for a landing past
        the end. A policy trained on the fixed course gets as many decisions per metre as that
        course gave (a longer course is not cut short sooner); one trained on drawn courses
        (task.leg.course=random) had its max_decisions on every course, and keeps it."""
        leg = task.leg
        rail = max(leg.model.rail_max, self.end + RAIL_BEYOND_END)
        decisions = leg.max_decisions
        if leg.course == "fixed" and leg.course_end > 0.0:
            decisions = max(decisions, math.ceil(decisions * self.end / leg.course_end - 1e-9))
        unused = [[rail + SLOT_BEYOND_RAIL + k, SLOT_SIZE, SLOT_SIZE]
                  for k in range(slots - len(self.boxes))]
        return {"leg": {"obstacles": [list(b) for b in self.boxes] + unused,
                        "course_end": self.end, "start_ranges": [], "max_decisions": decisions,
                        "model": {"rail_max": rail}}}

    def as_dict(self) -> dict[str, Any]:
        return {"boxes": [list(b) for b in self.boxes], "end": self.end}

    @classmethod
    def from_dict(cls, data: Any, what: str = "course") -> Course:
        if not isinstance(data, Mapping) or set(data) != {"boxes", "end"}:
            raise ConfigError(f"{what} must be {{'boxes': [[x, height, width], ...], 'end': x}}, "
                              f"not {data!r}")
        return cls(tuple(tuple(b) for b in data["boxes"]), data["end"])

    @classmethod
    def of_task(cls, task: Any) -> Course:
        """The course of a leg_obstacles config (paper A's by default): its boxes before the end
        line (those past it are unused slots)."""
        leg = task.leg
        return cls(tuple(tuple(b) for b in leg.obstacles if b[0] <= leg.course_end),
                   leg.course_end)

    def __str__(self) -> str:
        boxes = ", ".join(f"{x:.2f} m ({h:.2f} tall, {w:.2f} wide)" for x, h, w in self.boxes)
        return f"{len(self.boxes)} boxes at {boxes}; end {self.end:.2f} m"


def generate(ranges: Any, rng: np.random.Generator) -> Course:
    """A course drawn from ``ranges`` (config/courses.py's CourseRanges): the number of boxes,
    the first box's position, each next one's spacing (centre to centre), and every height and
    width, each uniform in its range."""
    count = int(rng.integers(ranges.boxes[0], ranges.boxes[1] + 1))
    x = float(rng.uniform(*ranges.first))
    boxes = []
    for i in range(count):
        if i:
            x += float(rng.uniform(*ranges.spacing))
        boxes.append((x, float(rng.uniform(*ranges.height)), float(rng.uniform(*ranges.width))))
    return Course(tuple(boxes), x + ranges.end_margin)


def moved(course: Course, rng: np.random.Generator, shift: float, lift: float) -> Course:
    """``course`` with every box shifted by up to ``shift`` m along x and its height changed by
    up to ``lift`` m (uniform draws), the end line kept as far past the last box."""
    boxes = tuple((x + float(rng.uniform(-shift, shift)), h + float(rng.uniform(-lift, lift)), w)
                  for x, h, w in course.boxes)
    return Course(boxes, boxes[-1][0] + course.end - course.boxes[-1][0])


def save_courses(path: Path, courses: Iterable[Course]) -> None:
    path.write_text(json.dumps([c.as_dict() for c in courses], indent=1))


def load_courses(path: str | Path) -> list[Course]:
    """The courses of a JSON file (``save_courses``'s list of {'boxes', 'end'}, or a courses.json
    holding it under "courses"); a missing or malformed file is a one-line ConfigError naming
    it."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as err:
        raise ConfigError(f"courses file {str(path)!r}: {err.strerror}") from None
    except ValueError as err:
        raise ConfigError(f"courses file {str(path)!r} is not JSON: {err}") from None
    if isinstance(data, Mapping) and "courses" in data:  # courses.json of the courses command
        data = data["courses"]
    if not isinstance(data, list) or not data:
        raise ConfigError(f"courses file {str(path)!r} must hold a list of courses (or "
                          "{'courses': [...]})")
    return [Course.from_dict(c, f"course {i} of {str(path)!r}") for i, c in enumerate(data)]

