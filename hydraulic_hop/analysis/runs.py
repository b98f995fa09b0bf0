"""Finding a sweep's runs and reading each one (config, metrics.csv, job log) as a ``Run``.

A run is any dir holding ``.hydra/config.yaml`` (optimizer runs aside: their ``optimize.json``
is read through ``optimum=``); ``load_run`` lists in ``Run.problems`` why a run is left out of
the statistics (no or empty metrics.csv, unfinished, a NaN evaluation, a missing column, an error
in its job log, a scripted jump).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.config.guide import GUIDES
from hydraulic_hop.files import OPTIMIZER_JSON
from hydraulic_hop.validation import JOB_ERROR_FILE, UserError

# What marks a failed job in its log: a Python traceback, a logging ERROR line, "XxxError: ...".
LOG_ERROR = re.compile(r"Traceback \(most recent call last\)|\[ERROR\]"
                       r"|^[ \t]*\w*(Error|Exception): ", re.MULTILINE)
REWARD_ORDER = ("height", "efficiency")  # the baseline first: the gain is efficiency / height

# (name in report.json, metrics.csv column, table heading, factor from SI to the shown unit)
POGO_METRICS = (
    ("return", "eval_return", "return", 1.0),
    ("apex", "eval_apex", "apex [mm]", 1e3),
    ("sum_p", "eval_cumulative_power", "sum p [W]", 1.0),
    ("apex_per_power", "eval_apex_per_power", "apex / sum p [mm/W]", 1e3),
)
LEG_COLUMNS = ("eval_return", "eval_apex", "eval_landing_x", "eval_success")


class ReportError(UserError):
    """A bad argument or input file; the message names it."""


@dataclass
class Run:
    """One training run as the report sees it; ``problems`` non-empty = left out, with why."""

    path: Path
    task: str = "?"
    system: str = "?"
    reward: str | None = None
    seed: int | None = None
    total_frames: int | None = None
    config: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, np.ndarray] | None = None
    problems: list[str] = field(default_factory=list)
    result_override: str | None = None  # the report's result=: score at this evaluation

    @property
    def ok(self) -> bool:
        return not self.problems

    def final(self, column: str) -> float:
        """The column's value at the run's result evaluation (NaN if absent): the last, or with
        ``algo.eval.result=best`` the first with the highest return, or validation return where
        there is one (train.py's best_checkpoint.pt)."""
        if not self.metrics or column not in self.metrics or not self.metrics[column].size:
            return math.nan
        return float(self.metrics[column][self.result_row])

    @property
    def guide(self) -> str | None:
        """How the run was guided by an optimizer's command (config/guide.py): "residual",
        "jump_start", "demonstrations" (or several, joined by "+"), or None for an unguided run,
        whose rows the report never pools with guided ones."""
        def node(key: str) -> dict:
            group, name = key.split(".")
            return (self.config.get(group) or {}).get(name) or {}

        used = [name for name, key in GUIDES.items()
                if node(key).get("source") or node(key).get("command")]
        return "+".join(used) or None

    @property
    def method(self) -> str:
        """The learner (``algo.name``): "td3", or "cemrl" (a population, config/population.py),
        whose rows the report keeps apart from TD3's; runs from before the name: "td3"."""
        return str((self.config.get("algo") or {}).get("name") or "td3")

    @property
    def own_result(self) -> str:
        """Which evaluation the run delivered (``algo.eval.result``; runs from before it: last):
        the one its recording holds."""
        return str(((self.config.get("algo") or {}).get("eval") or {}).get("result", "last"))

    @property
    def result(self) -> str:
        """Which evaluation the report scores: the report's ``result=``, else the run's own."""
        return self.result_override or self.own_result

    @property
    def result_row(self) -> int:
        if self.result == "best" and self.metrics:
            for column in ("val_return", "eval_return"):  # what train.py picks the best by
                if column in self.metrics:
                    return int(np.argmax(self.metrics[column]))  # NaN-free: checked on load
        return -1

    def name(self, roots: Sequence[Path] = ()) -> str:
        """The run dir relative to the sweep dir it was found under (for tables)."""
        for root in roots:
            try:
                rel = self.path.relative_to(root)
            except ValueError:
                continue
            return str(Path(root.name) / rel) if str(rel) != "." else root.name
        return str(self.path)


def read_named_json(specs: Iterable[str | Path], key: str,
                    filename: str) -> list[tuple[Path, Any]]:
    """The report's ``key=`` inputs: ``filename`` files, or dirs searched for them, each read as
    JSON; a missing path, a dir without one or unreadable JSON is a one-line ReportError naming
    it (the caller checks what the JSON holds)."""
    found = []
    for spec in specs:
        path = Path(spec)
        if path.is_dir():
            files = sorted(path.rglob(filename))
            if not files:
                raise ReportError(f"{key}={str(spec)!r}: no {filename} in that directory")
        elif path.is_file():
            files = [path]
        else:
            raise ReportError(f"{key}={str(spec)!r}: no such file or directory")
        for file in files:
            try:
                found.append((file, json.loads(file.read_text())))
            except (OSError, ValueError) as err:
                raise ReportError(f"{key} file {str(file)!r} is not readable JSON: "
                                  f"{err}") from None
    return found


def find_runs(paths: Iterable[str | Path]) -> tuple[list[Path], list[Path]]:
    """``(roots, run_dirs)``: every dir at or below each path holding ``.hydra/config.yaml``.

    A run dir's own subdirs are not searched (a run does not hold runs); hidden dirs are skipped,
    and so are optimizer runs (their ``optimize.json`` is read through ``optimum=``).
    """
    roots: list[Path] = []
    runs: list[Path] = []
    seen: set[Path] = set()
    for given in paths:
        root = Path(given)
        if not root.exists():
            raise ReportError(f"no such directory: {str(given)!r}")
        if not root.is_dir():
            raise ReportError(f"{str(given)!r} is not a directory")
        root = root.resolve()
        roots.append(root)
        found = optimizer_runs = 0
        for here, dirs, _ in os.walk(root):
            dirs.sort()
            here_path = Path(here)
            if (here_path / ".hydra" / "config.yaml").is_file():
                dirs[:] = []
                if (here_path / OPTIMIZER_JSON).is_file():
                    optimizer_runs += 1
                    continue
                found += 1
                if here_path not in seen:
                    seen.add(here_path)
                    runs.append(here_path)
            else:
                dirs[:] = [d for d in dirs if not d.startswith(".")]
        if not found:
            raise ReportError(f"no training runs under {str(given)!r}: " + (
                f"only {optimizer_runs} optimizer run(s) (pass those as optimum=)"
                if optimizer_runs else "no directory there holds .hydra/config.yaml"))
    return roots, runs


def _load_config(path: Path) -> dict[str, Any]:
    """A run's .hydra/config.yaml as a dict, its algo config grouped (a run from before the
    algo groups has it flat: ``regroup_flat_algo``), so that old and new runs compare alike."""
    from omegaconf import OmegaConf

    from hydraulic_hop.config.flat_algo import regroup_flat_algo

    node = OmegaConf.load(path)
    try:
        config = OmegaConf.to_container(node, resolve=True)
    except Exception:  # an interpolation we cannot resolve outside Hydra (${now:...}, ...)
        config = OmegaConf.to_container(node, resolve=False)
    if isinstance(config, dict) and isinstance(config.get("algo"), dict):
        config["algo"] = regroup_flat_algo(config["algo"])
    return config


def first_line(err: BaseException) -> str:
    """The first line of an exception's message (its type's name if it has none)."""
    return (str(err).splitlines() or [type(err).__name__])[0]


def _int_or_none(value: Any) -> int | None:
    try:
        return None if value is None or isinstance(value, bool) else int(value)
    except (TypeError, ValueError):
        return None


def _line_at(text: str, pos: int) -> str:
    start = text.rfind("\n", 0, pos) + 1
    end = text.find("\n", pos)
    return text[start:end if end >= 0 else len(text)].strip()


def _log_error(run_dir: Path) -> str | None:
    """The first error of the run's job log(s) (``<job name>.log``), or None. For a traceback,
    its last ``XxxError: ...`` line, which says what went wrong."""
    for log in sorted(run_dir.glob("*.log")):
        try:
            text = log.read_text(errors="replace")
        except OSError as err:
            return f"cannot read {log.name}: {err.strerror}"
        match = LOG_ERROR.search(text)
        if match is None:
            continue
        line = _line_at(text, match.start())
        if line.startswith("Traceback"):
            errors = [m for m in LOG_ERROR.finditer(text, match.end())
                      if not m.group(0).startswith("Traceback")]
            if errors:
                line = _line_at(text, errors[-1].start())
        return f"error in {log.name}: {line[:200]}"
    return None


def load_run(run_dir: str | Path) -> Run:
    """Read one run dir's config and metrics and check them (``Run.problems``)."""
    from hydraulic_hop.recording.plots import load_metrics

    run = Run(path=Path(run_dir))
    try:
        run.config = _load_config(run.path / ".hydra" / "config.yaml")
    except Exception as err:  # YAML syntax, unreadable file
        run.problems.append(f"unreadable .hydra/config.yaml: {first_line(err)}")
        return run
    task = run.config.get("task") or {}
    run.task = str(task.get("name", "?"))
    run.system = str(task.get("system") or ("leg" if run.task.startswith("leg") else "pogo"))
    if run.system == "pogo":
        run.reward = (task.get("reward") or {}).get("kind")
    run.seed = _int_or_none(run.config.get("seed"))
    algo = run.config.get("algo") or {}
    run.total_frames = _int_or_none((algo.get("collector") or {}).get("total_frames"))
    if algo.get("name") == "scripted":  # a scripted jump: nothing was trained
        run.problems.append("algo=scripted: not a training run")
        return run

    csv_path = run.path / "metrics.csv"
    if not csv_path.is_file():
        run.problems.append("no metrics.csv")
    else:
        try:
            run.metrics = load_metrics(csv_path)
        except (ValueError, OSError, UnicodeDecodeError) as err:
            run.problems.append("metrics.csv has no rows" if "no rows" in str(err)
                                else f"unreadable metrics.csv: {err}")
    if run.metrics is not None:
        needed = ([c for _, c, _, _ in POGO_METRICS] if run.system == "pogo"
                  else list(LEG_COLUMNS))
        missing = [c for c in ["frames", *needed] if c not in run.metrics]
        if missing:
            run.problems.append(f"metrics.csv lacks columns {missing}")
        if "frames" in run.metrics:
            frames = float(run.metrics["frames"][-1])  # the last, whatever the result
            if run.total_frames is None:
                run.problems.append("config has no algo.collector.total_frames: cannot tell if "
                                    "finished")
            elif not frames >= run.total_frames:
                run.problems.append(f"unfinished: {frames:.0f} of {run.total_frames} frames")
        for column, what in (("eval_return", "evaluation"), ("val_return", "validation")):
            bad = np.flatnonzero(~np.isfinite(run.metrics.get(column, np.zeros(0))))
            if bad.size:
                at = run.metrics["frames"][bad[0]] if "frames" in run.metrics else math.nan
                run.problems.append(f"NaN {what} return (first at {at:.0f} frames)")
    error = _job_error(run.path) or _log_error(run.path)
    if error:
        run.problems.append(error)
    return run


def _job_error(run_dir: Path) -> str | None:
    """The error a failed sweep job wrote (validation.JOB_ERROR_FILE): its first line."""
    path = run_dir / JOB_ERROR_FILE
    if not path.is_file():
        return None
    try:
        return f"failed: {path.read_text(errors='replace').splitlines()[0][:300]}"
    except (OSError, IndexError):
        return "failed (unreadable error.txt)"


def config_differences(runs: Sequence[Run]) -> list[str]:
    """Config keys (other than the seed) whose values differ within a group of runs: pooling
    runs of different recipes as seeds of one would be a silent mistake."""
    from hydraulic_hop.learn.evaluate import flatten_keys  # lazy: evaluate pulls in torch

    flat = [flatten_keys(r.config) for r in runs]
    keys = sorted(set().union(*flat) - {"seed"}) if flat else []
    return [k for k in keys if len({json.dumps(f.get(k), sort_keys=True, default=str)
                                    for f in flat}) > 1]


def reward_rank(reward: str | None) -> int:
    return REWARD_ORDER.index(reward) if reward in REWARD_ORDER else len(REWARD_ORDER)


def reward_sort(rewards: Iterable[str | None]) -> list[str]:
    """Height (the baseline) first, then efficiency, then anything else by name."""
    return sorted({r for r in rewards if r is not None}, key=lambda r: (reward_rank(r), r))
