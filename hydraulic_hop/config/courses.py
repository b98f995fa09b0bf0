"""``python -m hydraulic_hop.courses``: its schema (leg_obstacles policies on courses they never
trained on), and the ranges a generated course is drawn from."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from hydraulic_hop.validation import ConfigError, check_range


def _check_span(name: str, span: list, low: float, high: float) -> None:
    if len(span) != 2 or not low <= span[0] <= span[1] <= high:
        raise ConfigError(f"{name}={span} must be [low, high] with {low} <= low <= high <= "
                          f"{high}")


@dataclass
class CourseRanges:
    """A generated course: the number of boxes, the first box's centre, the spacing between
    centres, and each box's height and width (m), each drawn uniformly; the end line lies
    ``end_margin`` past the last box's centre. The defaults contain paper A's course (three boxes
    0.35-0.60 m tall and 0.1 m wide at 0.4, 1.6 and 3.2 m, the end at 3.6 m)."""

    boxes: list[int] = field(default_factory=lambda: [2, 4])
    first: list[float] = field(default_factory=lambda: [0.3, 0.6])
    spacing: list[float] = field(default_factory=lambda: [0.8, 1.8])
    height: list[float] = field(default_factory=lambda: [0.2, 0.65])
    width: list[float] = field(default_factory=lambda: [0.08, 0.15])
    end_margin: float = 0.4

    def __post_init__(self) -> None:
        p = "course_ranges."
        _check_span(p + "boxes", self.boxes, 1, 20)
        if any(int(b) != b for b in self.boxes):
            raise ConfigError(f"{p}boxes={self.boxes} must be whole numbers")
        _check_span(p + "width", self.width, 0.01, 1.0)
        _check_span(p + "height", self.height, 0.01, 2.0)
        # the first box wholly ahead of the start, boxes apart however they are drawn
        _check_span(p + "first", self.first, self.width[1] / 2 + 1e-6, 10.0)
        _check_span(p + "spacing", self.spacing, self.width[1] + 1e-6, 10.0)
        check_range(p + "end_margin", self.end_margin, self.width[1] / 2, 10.0, low_open=True)

    def at_level(self, level: int, levels: int) -> CourseRanges:
        """The ranges of curriculum level ``level`` of ``levels`` (task.leg.course_levels): the
        box heights and the number of boxes from their low end up to (level + 1) / levels of
        their span, the spacing over that share of its span about its middle; the top level
        is the whole ranges."""
        share = (level + 1) / levels
        middle, half = sum(self.spacing) / 2, (self.spacing[1] - self.spacing[0]) / 2
        return CourseRanges(
            boxes=[self.boxes[0], self.boxes[0] + round((self.boxes[1] - self.boxes[0]) * share)],
            first=list(self.first), width=list(self.width), end_margin=self.end_margin,
            spacing=[middle - half * share, middle + half * share],
            height=[self.height[0], self.height[0] + (self.height[1] - self.height[0]) * share])


@dataclass
class CoursesConfig:
    # "generated": n courses drawn from ``course_ranges`` (task.leg.course_ranges' schema);
    # "moved": the run's own course (paper A's) with every box shifted by up to ``shift`` and
    # its height changed by up to ``lift``; or the path of a courses JSON file (a list of
    # {"boxes": [[x, height, width], ...], "end": x}, as courses.json's "courses" holds them)
    set: str = "generated"
    n: int = 100
    # the held-out set's seed: training draws its courses from the run's own seeds
    seed: int = 1_000_003
    shift: float = 0.1  # m, "moved"
    lift: float = 0.05  # m, "moved"
    course_ranges: CourseRanges = field(default_factory=CourseRanges)
    paths: int = 4  # courses drawn in courses_paths.png
    out: Optional[str] = None  # default outputs/courses/<id>
    progress: bool = True

    def __post_init__(self) -> None:
        if not self.set:
            raise ConfigError("set= must be 'generated', 'moved' or a courses JSON file")
        check_range("n", self.n, 1, 100_000)
        check_range("seed", self.seed, 0, 2**32 - 1)
        check_range("shift", self.shift, 0.0, 1.0)
        check_range("lift", self.lift, 0.0, 1.0)
        check_range("paths", self.paths, 0, 12)
