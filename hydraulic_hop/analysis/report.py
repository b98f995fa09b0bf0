"""Sweep report: ``python -m hydraulic_hop.report SWEEP_DIR [SWEEP_DIR ...] [optimum=DIR_OR_JSON ...] [out=DIR] [result=last|best]``.

Reads the runs of one or more training sweeps (Hydra multirun dirs, single run dirs, or any dir
above them: every dir below that holds ``.hydra/config.yaml`` is a run) and writes into ``out``
(default: the first SWEEP_DIR)

  report.md             the tables below, the figures, the runs left out and why
  report.json           the same numbers (and each seed's values), NaN written as null
  learning_curves.png   evaluation return against frames, mean and CI band over seeds, one panel
                        per task x reward
  pareto.png            (with optimum=) every agent's final evaluation on the optimizer's apex
                        vs sum-p front
  traces_<task>.png     the best agent's height, actuator position and power beside the optimal
                        command's, one column per reward
  leg_curves.png        (leg runs) evaluation return against training episodes per target,
                        successes marked, paper A's 250-episode mark
  leg_foot_paths.png    (leg runs) each seed's final foot path (x-z, from its <task>.rrd)
                        against the target and the obstacles, one panel per target
  leg_goal_grid.png     (leg_goal runs) the one policy's miss at every target of its grid

Pogo table, per task x reward, over the seeds' result evaluations (one deterministic episode
each: the last row of each metrics.csv, or with ``algo.result=best`` the best; see below):
return, apex, sum p (``eval_cumulative_power``, paper B's denominator) and apex per power as mean
and Student-t confidence interval, and, given the optimizer's JSON for that task and reward
(``hydraulic_hop.tools.optimize``), return and apex as % of the optimal command's.

Efficiency gain, per task: mean apex-per-power of the efficiency-rewarded agents over the
height-rewarded ones, minus 1, with a bootstrap interval over seeds (fixed RNG seed: the same
runs give the same report) and Welch's t-test p-value, beside paper B's figure.

A run is left out of the statistics, and listed with the reason, when it has no (or an empty)
metrics.csv, stopped short of its config's ``algo.total_frames``, has a NaN evaluation return,
lacks a needed column, or its job log (``*.log`` in the run dir) shows an error; scripted runs
(``algo=scripted``, nothing trained) are listed the same way. Runs pooled as seeds of one
task x reward that differ in other config values are flagged under the table. Leg runs get
paper A's table per task x target x reward (analysis/leg_report.py: successes, misses, first
success, oil, energy and peak pressure per jump), ``leg_curves.png`` (return against episodes)
and a row per run (final return, apex, landing, success). leg_goal runs (one policy for every
target) get their own section (analysis/goal_report.py): grid targets hit per seed, and the misses
at paper A's targets beside the per-target policies'.

Each run is scored at its result evaluation (``algo.result``: its last, or its best).
``result=last|best`` scores every run at that one instead: training does not depend on
``algo.result`` (it only picks the evaluation a run delivers, and every run saves both
policies), so the same sweep gives both tables. Figures drawn from a run's recording, which holds
its own result's episode, then replay the matching checkpoint (pogo traces) or leave the run out
(leg foot paths).

A missing dir, a dir without runs, a malformed optimizer JSON or a bad argument stops with a
one-line message naming it and exit status 2.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.config import RESULTS
from hydraulic_hop.analysis import goal_report, leg_report
from hydraulic_hop.validation import JOB_ERROR_FILE, UserError

__all__ = ["ReportError", "Run", "Optimum", "find_runs", "load_run", "load_optima",
           "t_interval", "efficiency_gain", "write_report", "parse_cli", "main"]

# Two-sided level of every interval in the report (Student t over seeds, bootstrap percentiles).
CONFIDENCE = 0.95
# Bootstrap resamples for the efficiency gain's interval: 10k puts the percentile estimates'
# own Monte-Carlo error well below the interval's width at these sample sizes.
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0  # fixed so that the same runs give the same report
# Paper B's gain in apex per power of its efficiency reward over its height reward (as quoted
# in issue 10), the number our gain is set beside.
PAPER_B_GAIN = {"pogo_single": 0.154, "pogo_stutter": 0.236}
# The optimal command is replayed on this env seed (the pogo starts at rest, so it matters little).
REPLAY_SEED = 0
# A replayed optimal command whose apex or return differs from the JSON's by more than this
# (relative) is flagged in the report: the runs' task config differs from the optimizer's.
REPLAY_RTOL = 0.01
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
# Traces of the best agent and of the optimal command: recording entity key, label, factor.
TRACES = (("height", "height [mm]", 1e3), ("actuator_position", "actuator position [mm]", 1e3),
          ("power", "power p [W]", 1.0))
OPTIMIZER_JSON = "optimize.json"  # what tools.optimize writes into its (Hydra) run dir
OPTIMUM_KEYS = ("task", "reward_kind", "return", "apex", "sum_p", "command")
CLI_KEYS = ("optimum", "out", "result")
USAGE = ("usage: python -m hydraulic_hop.report SWEEP_DIR [SWEEP_DIR ...] "
         "[optimum=DIR_OR_JSON ...] [out=DIR] [result=last|best]")
DPI = 120
# Issue 10's bar for a learned jump: this share of the optimal return (and apex), per seed.
TARGET_PCT_OF_OPTIMUM = 95.0
# Learning-curve panels label each seed's line up to this many seeds; beyond, one "seeds" entry
# (a legend of dozens of seeds would squeeze the axes away).
MAX_SEED_LABELS = 10


class ReportError(UserError):
    """A bad argument or input file; the message names it."""


# ----------------------------------------------------------------------------------------------
# Runs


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
        ``algo.result=best`` the first with the highest return, or validation return where there
        is one (train.py's best_checkpoint.pt)."""
        if not self.metrics or column not in self.metrics or not self.metrics[column].size:
            return math.nan
        return float(self.metrics[column][self.result_row])

    @property
    def own_result(self) -> str:
        """Which evaluation the run delivered (``algo.result``; runs from before it: last): the
        one its recording holds."""
        return str((self.config.get("algo") or {}).get("result", "last"))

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
    from omegaconf import OmegaConf

    node = OmegaConf.load(path)
    try:
        return OmegaConf.to_container(node, resolve=True)
    except Exception:  # an interpolation we cannot resolve outside Hydra (${now:...}, ...)
        return OmegaConf.to_container(node, resolve=False)


def _first_line(err: BaseException) -> str:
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
        run.problems.append(f"unreadable .hydra/config.yaml: {_first_line(err)}")
        return run
    task = run.config.get("task") or {}
    run.task = str(task.get("name", "?"))
    run.system = str(task.get("system") or ("leg" if run.task.startswith("leg") else "pogo"))
    if run.system == "pogo":
        run.reward = (task.get("reward") or {}).get("kind")
    run.seed = _int_or_none(run.config.get("seed"))
    algo = run.config.get("algo") or {}
    run.total_frames = _int_or_none(algo.get("total_frames"))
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
                run.problems.append("config has no algo.total_frames: cannot tell if finished")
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


def _config_differences(runs: Sequence[Run]) -> list[str]:
    """Config keys (other than the seed) whose values differ within a group of runs: pooling
    runs of different recipes as seeds of one would be a silent mistake."""
    from hydraulic_hop.learn.evaluate import flatten_keys  # lazy: evaluate pulls in torch

    flat = [flatten_keys(r.config) for r in runs]
    keys = sorted(set().union(*flat) - {"seed"}) if flat else []
    return [k for k in keys if len({json.dumps(f.get(k), sort_keys=True, default=str)
                                    for f in flat}) > 1]


# ----------------------------------------------------------------------------------------------
# Statistics


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float
    high: float
    n: int

    def as_dict(self, values: Sequence[float] | None = None) -> dict[str, Any]:
        out = {"mean": self.mean, "low": self.low, "high": self.high, "n": self.n}
        if values is not None:
            out["values"] = [float(v) for v in values]
        return out


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> Interval:
    """Mean and two-sided Student-t interval (n - 1 degrees of freedom, sample sd); NaN bounds
    for fewer than two values."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def efficiency_gain(efficiency: Sequence[float], height: Sequence[float], *,
                    confidence: float = CONFIDENCE, resamples: int = BOOTSTRAP_RESAMPLES,
                    seed: int = BOOTSTRAP_SEED) -> dict[str, Any]:
    """``mean(efficiency) / mean(height) - 1`` with a percentile bootstrap interval (each group
    resampled with replacement on its own, ``resamples`` times, RNG ``seed``) and Welch's t-test
    p-value of the two means (``scipy.stats.ttest_ind(equal_var=False)``)."""
    from scipy import stats

    a = np.asarray(efficiency, dtype=float)
    b = np.asarray(height, dtype=float)
    out: dict[str, Any] = {"gain": math.nan, "low": math.nan, "high": math.nan,
                           "p_value": math.nan, "n_efficiency": int(a.size),
                           "n_height": int(b.size)}
    if not a.size or not b.size or b.mean() == 0:
        return out
    out["gain"] = float(a.mean() / b.mean() - 1)
    rng = np.random.default_rng(seed)
    ma = a[rng.integers(0, a.size, (resamples, a.size))].mean(axis=1)
    mb = b[rng.integers(0, b.size, (resamples, b.size))].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = ma / mb - 1
    ratio = ratio[np.isfinite(ratio)]
    if ratio.size:
        out["low"], out["high"] = (float(q) for q in np.quantile(
            ratio, [0.5 - confidence / 2, 0.5 + confidence / 2]))
    if a.size >= 2 and b.size >= 2:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # zero variance in both -> NaN
            out["p_value"] = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
    return out


# ----------------------------------------------------------------------------------------------
# The optimizer's results


@dataclass
class Optimum:
    path: Path
    data: dict[str, Any]

    @property
    def key(self) -> tuple[str, str]:
        return self.data["task"], self.data["reward_kind"]


def _check_optimum(path: Path, data: Any) -> Optimum:
    if not isinstance(data, dict):
        raise ReportError(f"optimum file {str(path)!r}: expected a JSON object, got "
                          f"{type(data).__name__}")
    missing = [k for k in OPTIMUM_KEYS if k not in data]
    if missing:
        raise ReportError(f"optimum file {str(path)!r} lacks {missing}")
    for key in ("task", "reward_kind"):
        if not isinstance(data[key], str):
            raise ReportError(f"optimum file {str(path)!r}: {key}={data[key]!r} is not a string")
    for key in ("return", "apex", "sum_p"):
        value = data[key]
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value)):
            raise ReportError(f"optimum file {str(path)!r}: {key}={value!r} is not a finite number")
    command = data["command"]
    if not isinstance(command, list) or not command:
        raise ReportError(f"optimum file {str(path)!r}: command must be a non-empty list")
    try:
        if not np.all(np.isfinite(np.asarray(command, dtype=float))):
            raise ValueError
    except (TypeError, ValueError):
        raise ReportError(f"optimum file {str(path)!r}: command must hold finite numbers "
                          "(one action per step)") from None
    pareto = data.get("pareto", [])
    if not isinstance(pareto, list) or not all(
            isinstance(p, dict) and "apex" in p and "sum_p" in p for p in pareto):
        raise ReportError(f"optimum file {str(path)!r}: pareto must be a list of objects with "
                          "apex and sum_p")
    return Optimum(path, data)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except OSError as err:
        raise ReportError(f"cannot read optimum file {str(path)!r}: {err.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ReportError(f"optimum file {str(path)!r} is not valid JSON: {err}") from None


def load_optima(specs: Iterable[str | Path]) -> dict[tuple[str, str], list[Optimum]]:
    """The optimizer's results by (task, reward_kind), from JSON files or dirs of them (searched
    recursively: ``outputs/optimize`` holds one ``optimize.json`` per run). Several results for
    one task and reward (objective return and apex, say) are all kept.

    A named file must be an optimizer result. In a dir, JSON objects without ``task`` and
    ``reward_kind`` (a report.json, say) are skipped, and the dir must hold at least one result.
    """
    optima: dict[tuple[str, str], list[Optimum]] = {}
    seen: set[Path] = set()
    for spec in specs:
        path = Path(spec)
        if path.is_dir():
            found = []
            for file in sorted(path.rglob("*.json")):
                data = _read_json(file)
                if isinstance(data, dict) and "task" in data and "reward_kind" in data:
                    found.append(_check_optimum(file, data))
            if not found:
                raise ReportError(f"optimum={str(spec)!r}: no optimizer JSON (with task and "
                                  "reward_kind) in that directory")
        elif path.is_file():
            found = [_check_optimum(path, _read_json(path))]
        else:
            raise ReportError(f"optimum={str(spec)!r}: no such file or directory")
        for opt in found:
            if opt.path.resolve() not in seen:
                seen.add(opt.path.resolve())
                optima.setdefault(opt.key, []).append(opt)
    return optima


def _best(optima: Sequence[Optimum], key: str) -> Optimum:
    """The result with the highest ``key`` ("return" or "apex"): the optimum of that measure."""
    return max(optima, key=lambda o: o.data[key])


def _opt_label(opt: Optimum) -> str:
    objective = opt.data.get("objective")
    return f"objective {objective}" if objective else opt.path.name


# ----------------------------------------------------------------------------------------------
# Traces (best agent, optimal command)


def _pogo_task_config(task: str, reward: str, runs: Sequence[Run]):
    """The runs' own task config (so the optimal command is replayed on their physics and
    reward), or conf/task/<task>.yaml with the reward kind if no run's config composes."""
    from hydraulic_hop.config import ConfigError, load_task_config

    for run in runs:
        try:
            return load_task_config(task, run.config.get("task") or {}), "the runs' task config"
        except ConfigError:
            continue
    return load_task_config(task, {"reward": {"kind": reward}}), f"conf/task/{task}.yaml"


class _CommandPolicy:
    """Plays a fixed per-step action list into ``env.rollout``."""

    def __init__(self, command: Sequence[Any], action_shape: Sequence[int]):
        import torch

        actions = torch.as_tensor(np.asarray(command, dtype=float), dtype=torch.float32)
        try:
            self.actions = actions.reshape(len(command), *action_shape)
        except RuntimeError:
            raise ReportError(f"the command's actions have shape {tuple(actions.shape[1:])}, the "
                              f"env's action has shape {tuple(action_shape)}") from None
        self.step = 0

    def __call__(self, td):
        td.set("action", self.actions[self.step])  # rollout stops after len(command) steps
        self.step += 1
        return td


def replay_command(task_cfg, command: Sequence[Any]) -> tuple[dict[str, np.ndarray],
                                                              dict[str, float]]:
    """Step the task's env with the command (until it ends or the command does): its traces
    (``rollouts.pogo_episode_arrays``) and episode figures (``pogo_episode_metrics``)."""
    import torch

    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.rollouts import pogo_episode_arrays, pogo_episode_metrics

    env = make_env_from_config(task_cfg, seed=REPLAY_SEED)
    policy = _CommandPolicy(command, env.action_spec.shape)
    with torch.no_grad():
        episode = env.rollout(len(command), policy, break_when_any_done=True)
    return (pogo_episode_arrays(episode, task_cfg.pogo.control_timestep),
            pogo_episode_metrics(episode))


def agent_traces(run: Run) -> tuple[dict[str, np.ndarray] | None, str]:
    """The run's result evaluation episode: from its recording ``<task>.rrd`` (train.py records
    its own result's evaluation there) where that is the result scored, else replayed from the
    result's checkpoint: the final ``checkpoint.pt`` (``best_checkpoint.pt`` if there is no final
    one), or with result best ``best_checkpoint.pt``. ``(None, why)`` if neither works."""
    rrd = run.path / f"{run.task}.rrd"
    why = f"no {rrd.name}"
    if run.result != run.own_result:
        why = f"{rrd.name} holds the {run.own_result} evaluation"
    elif rrd.is_file():
        try:
            from hydraulic_hop.recording.reader import read_recording

            entities = [f"eval/signals/{k}" for k, _, _ in TRACES]
            series = read_recording(rrd, entities)["series"]
            time = series[entities[0]][0]
            arrays = {"time": np.asarray(time, dtype=float)}
            for (key, _, _), entity in zip(TRACES, entities):
                arrays[key] = np.asarray(series[entity][1], dtype=float)
            return arrays, f"recording {rrd.name}"
        except (KeyError, ValueError, OSError, RuntimeError) as err:
            why = f"{rrd.name} unreadable or incomplete ({_first_line(err)})"
    names = ("best_checkpoint.pt",) if run.result == "best" else ("checkpoint.pt",
                                                                    "best_checkpoint.pt")
    for name in names:
        ckpt = run.path / name
        if not ckpt.is_file():
            continue
        try:
            from hydraulic_hop.learn.evaluate import EVAL_SEED_OFFSET, load_policy
            from hydraulic_hop.learn.rollouts import pogo_episode_arrays, run_episode

            seed = None if run.seed is None else run.seed + EVAL_SEED_OFFSET
            task_cfg, env, actor, _, _ = load_policy(ckpt, seed=seed)
            episode = run_episode(env, actor)
            return (pogo_episode_arrays(episode, task_cfg.pogo.control_timestep),
                    f"{why}; replayed {name}")
        except Exception as err:  # any failure here costs one figure, not the report
            why = f"{why}; replaying {name} failed ({_first_line(err)})"
    return None, why


# ----------------------------------------------------------------------------------------------
# Figures


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)  # no display needed
    import matplotlib.pyplot as plt

    return plt


def _reward_rank(reward: str | None) -> int:
    return REWARD_ORDER.index(reward) if reward in REWARD_ORDER else len(REWARD_ORDER)


def _reward_sort(rewards: Iterable[str | None]) -> list[str]:
    """Height (the baseline) first, then efficiency, then anything else by name."""
    return sorted({r for r in rewards if r is not None}, key=lambda r: (_reward_rank(r), r))


def _common_curve(runs: Sequence[Run], column: str) -> tuple[np.ndarray, np.ndarray]:
    """``(frames, values[run, frame])`` on the evaluation frames all runs share or, when their
    schedules differ, on all their frames within the span every run covers (interpolated).
    Empty when the runs do not overlap in two or more frames."""
    frames = [r.metrics["frames"] for r in runs]
    common = frames[0]
    for f in frames[1:]:
        common = np.intersect1d(common, f)
    if common.size < 2:
        lo, hi = max(f[0] for f in frames), min(f[-1] for f in frames)
        union = np.unique(np.concatenate(frames))
        common = union[(union >= lo) & (union <= hi)]
    if common.size < 2:
        return np.array([]), np.empty((len(runs), 0))
    values = np.array([np.interp(common, r.metrics["frames"], r.metrics[column]) for r in runs])
    return common, values


def learning_curves_figure(groups: Mapping[tuple[str, str], Sequence[Run]],
                           optima: Mapping[tuple[str, str], Sequence[Optimum]],
                           path: Path) -> Path:
    """Evaluation return vs frames: each seed thin, the mean bold with its t band."""
    plt = _pyplot()
    tasks = sorted({t for t, _ in groups})
    rewards = _reward_sort(r for _, r in groups)
    fig, axes = plt.subplots(len(tasks), len(rewards), figsize=(5.5 * len(rewards),
                                                                3.8 * len(tasks)),
                             squeeze=False, constrained_layout=True)
    for i, task in enumerate(tasks):
        for j, reward in enumerate(rewards):
            ax = axes[i, j]
            runs = groups.get((task, reward), [])
            ax.set_title(f"{task}, {reward} reward (n = {len(runs)})")
            ax.set_xlabel("environment frames")
            ax.set_ylabel("evaluation return (sum of rewards)")
            ax.grid(alpha=0.3)
            if not runs:
                ax.text(0.5, 0.5, "no finished runs", ha="center", va="center",
                        transform=ax.transAxes)
                continue
            for k, run in enumerate(runs):  # each seed on its own evaluation schedule
                label = (f"seed {run.seed}" if len(runs) <= MAX_SEED_LABELS
                         else f"{len(runs)} seeds" if k == 0 else None)
                ax.plot(run.metrics["frames"], run.metrics["eval_return"], lw=0.8, alpha=0.45,
                        label=label, color=None if len(runs) <= MAX_SEED_LABELS else "tab:blue")
            frames, values = _common_curve(runs, "eval_return")
            if frames.size:
                ax.plot(frames, values.mean(axis=0), color="k", lw=2, label="mean")
            if len(runs) >= 2 and frames.size:
                bands = [t_interval(values[:, k]) for k in range(frames.size)]
                ax.fill_between(frames, [b.low for b in bands], [b.high for b in bands],
                                color="k", alpha=0.15, lw=0,
                                label=f"{CONFIDENCE:.0%} CI (Student t)")
            if optima.get((task, reward)):
                ax.axhline(_best(optima[(task, reward)], "return").data["return"],
                           color="tab:red", ls="--", lw=1.2, label="optimal command")
            ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def pareto_figure(runs: Sequence[Run], optima: Mapping[tuple[str, str], Sequence[Optimum]],
                  path: Path) -> Path:
    """Per task: the optimizer's apex vs sum-p front(s), its optima, every agent's final
    evaluation (colour: reward)."""
    plt = _pyplot()
    tasks = sorted({t for t, _ in optima} | {r.task for r in runs})
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.5 * len(tasks), 4.2), squeeze=False,
                             constrained_layout=True)
    colours = {"height": "tab:blue", "efficiency": "tab:green"}
    markers = {"height": "o", "efficiency": "^"}
    for ax, task in zip(axes[0], tasks):
        here = [(reward, opt) for reward in _reward_sort(r for t, r in optima if t == task)
                for opt in optima[(task, reward)]]
        fronts: list[np.ndarray] = []
        # Stars shrink one after the other, so that optima at the same point all show.
        for k, (reward, opt) in enumerate(here):
            pareto = opt.data.get("pareto") or []
            if pareto:
                pts = np.array([[p["sum_p"], 1e3 * p["apex"]] for p in pareto], dtype=float)
                pts = pts[np.argsort(pts[:, 0])]
                if not any(f.shape == pts.shape and np.allclose(f, pts) for f in fronts):
                    fronts.append(pts)
                    ax.plot(pts[:, 0], pts[:, 1], "-" if len(fronts) == 1 else "--",
                            color=colours.get(reward, "tab:red"), alpha=0.7, lw=1.2,
                            marker=".", ms=4,
                            label=f"optimal front ({reward} reward, {_opt_label(opt)})")
            ax.plot(opt.data["sum_p"], 1e3 * opt.data["apex"], "*", ms=max(6, 16 - 4 * k),
                    mec="k", color=colours.get(reward, "tab:red"),
                    label=f"optimum: {reward} reward, {_opt_label(opt)}")
        for reward in _reward_sort(r.reward for r in runs if r.task == task):
            mine = [r for r in runs if r.task == task and r.reward == reward]
            ax.scatter([r.final("eval_cumulative_power") for r in mine],
                       [1e3 * r.final("eval_apex") for r in mine], s=30, alpha=0.8,
                       color=colours.get(reward), marker=markers.get(reward, "s"),
                       label=f"agents, {reward} reward (n = {len(mine)})")
        ax.set_title(task if here else f"{task} (no optimum given)")
        ax.set_xlabel("sum p over the episode [W]")
        ax.set_ylabel("apex [mm]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def traces_figure(task: str, columns: Sequence[dict[str, Any]], path: Path) -> Path:
    """Rows: height, actuator position, power over time; one column per reward, each with the
    best agent's final evaluation and the optimal command's replay."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(TRACES), len(columns), figsize=(5.5 * len(columns), 7.5),
                             squeeze=False, sharex="col", constrained_layout=True)
    for j, col in enumerate(columns):
        for i, (key, label, factor) in enumerate(TRACES):
            ax = axes[i, j]
            for arrays, style, name in ((col["agent"], "-", col["agent_label"]),
                                        (col["optimum"], "--", col["optimum_label"])):
                if arrays is not None:
                    ax.plot(arrays["time"], factor * arrays[key], style, lw=1.3, label=name)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"{task}, {col['reward']} reward")
                if col["agent"] is None and col["optimum"] is None:
                    ax.text(0.5, 0.5, "no traces", ha="center", va="center",
                            transform=ax.transAxes)
                else:
                    ax.legend(fontsize=7, loc="best", framealpha=0.8)
        axes[-1, j].set_xlabel("time [s]")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------------------
# The report


def _fmt(value: float, digits: int) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _fmt_interval(iv: Mapping[str, Any], digits: int) -> str:
    if iv["n"] == 0:
        return "n/a"
    if iv["n"] < 2:
        return f"{_fmt(iv['mean'], digits)} (n = 1)"
    return f"{_fmt(iv['mean'], digits)} [{_fmt(iv['low'], digits)}, {_fmt(iv['high'], digits)}]"


def _digits(values: Sequence[float]) -> int:
    """Enough decimals for three significant digits of the largest magnitude."""
    finite = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    if not finite:
        return 2
    return int(min(4, max(0, 2 - math.floor(math.log10(max(finite))))))


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, Path):
        return str(value)
    return value


def _pogo_group(task: str, reward: str, runs: Sequence[Run],
                optima: Mapping[tuple[str, str], Sequence[Optimum]],
                names: Mapping[Path, str]) -> dict[str, Any]:
    """The table row: each measure's mean and interval over the seeds and, given optimizer
    results, return as % of the best return of this task and reward's results, apex as % of
    the best apex of the task's results of either reward (the apex does not depend on the
    reward; a return-optimal command need not jump highest)."""
    group: dict[str, Any] = {"task": task, "reward": reward, "n": len(runs),
                             "seeds": [r.seed for r in runs],
                             "runs": [names[r.path] for r in runs], "metrics": {},
                             "results": sorted({r.result for r in runs}),
                             "config_differences": _config_differences(runs)}
    for key, column, _, factor in POGO_METRICS:
        values = [factor * r.final(column) for r in runs]
        group["metrics"][key] = t_interval(values).as_dict(values)
    same_task = [o for (t, _), opts in optima.items() if t == task for o in opts]
    for key, column, pool in (("return", "eval_return", optima.get((task, reward), [])),
                              ("apex", "eval_apex", same_task)):
        if not pool:
            continue
        best = _best(pool, key).data[key]
        group[f"optimum_{key}"] = {"value": best, "file": str(_best(pool, key).path)}
        values = [100 * r.final(column) / best if best else math.nan for r in runs]
        group["metrics"][f"{key}_pct_of_optimum"] = t_interval(values).as_dict(values)
        group[f"{key}_seeds_at_target"] = sum(v >= TARGET_PCT_OF_OPTIMUM for v in values)
    return group


def _optimum_entry(opt: Optimum, runs: Sequence[Run]) -> tuple[dict[str, Any], dict | None]:
    """The optimizer's figures, and the command replayed on the runs' task config (a check that
    the two agree, and the traces for the figure)."""
    from hydraulic_hop.config import ConfigError

    task, reward = opt.key
    d = opt.data
    entry = {"task": task, "reward_kind": reward, "file": str(opt.path),
             "objective": d.get("objective"), "parameterization": d.get("parameterization"),
             "return": d["return"], "apex": d["apex"], "sum_p": d["sum_p"],
             "apex_per_power": d.get("apex_per_power"), "steps": d.get("steps"),
             "pareto_points": len(d.get("pareto") or [])}
    try:
        task_cfg, source = _pogo_task_config(task, reward, runs)
        arrays, metrics = replay_command(task_cfg, d["command"])
    except (ConfigError, ReportError, ValueError, RuntimeError) as err:
        entry["replay"] = {"error": _first_line(err)}
        return entry, None
    agrees = all(math.isclose(metrics[k], d[k], rel_tol=REPLAY_RTOL, abs_tol=1e-9)
                 for k in ("return", "apex"))
    entry["replay"] = {"config": source, "return": metrics["return"], "apex": metrics["apex"],
                       "sum_p": metrics["cumulative_power"], "steps": metrics["steps"],
                       "agrees": agrees}
    return entry, arrays


def _markdown(report: Mapping[str, Any], roots: Sequence[Path]) -> str:
    """report.md from the report dict."""
    lines = ["# Sweep report", ""]
    lines.append("Sweeps: " + ", ".join(f"`{r}`" for r in roots) + ".")
    c = report["counts"]
    lines.append(f"Runs found: {c['runs']} ({c['pogo']} pogo, {c['leg']} leg, {c['other']} "
                 f"unreadable); left out as failed or unfinished: {c['failed']}.")
    lines.append("")

    lines += ["## Pogo: final deterministic evaluation", ""]
    scored = sorted({r for g in report["pogo"] for r in g.get("results", [])})
    if report["result"] is not None:
        lines += [f"Every run scored at its {report['result']} evaluation (`result="
                  f"{report['result']}`), whatever its own `algo.result`.", ""]
    elif scored:
        lines += ["Each run scored at its own result evaluation (`algo.result`: "
                  + " and ".join(scored) + ").", ""]
    conf = f"{report['confidence']:.0%}"
    if report["pogo"]:
        has_opt = any("optimum_apex" in g for g in report["pogo"])
        head = ["task", "reward", "n"] + [h for _, _, h, _ in POGO_METRICS]
        if has_opt:
            head += ["return [% of optimum]", "apex [% of optimum]",
                     f"seeds at >= {TARGET_PCT_OF_OPTIMUM:.0f}% (return, apex)"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for g in report["pogo"]:
            cells = [g["task"], g["reward"], str(g["n"])]
            for key, _, _, _ in POGO_METRICS:
                iv = g["metrics"][key]
                cells.append(_fmt_interval(iv, _digits(iv["values"])))
            if has_opt:
                for key in ("return_pct_of_optimum", "apex_pct_of_optimum"):
                    iv = g["metrics"].get(key)
                    cells.append(_fmt_interval(iv, 1) if iv else "no optimum given")
                cells.append(" / ".join(f"{g[k]} of {g['n']}" if k in g else "-"
                                        for k in ("return_seeds_at_target",
                                                  "apex_seeds_at_target")))
            lines.append("| " + " | ".join(cells) + " |")
        if has_opt:
            lines += ["", "Optima used (% of optimum):"]
            for g in report["pogo"]:
                ret = g.get("optimum_return")
                parts = [f"return {_fmt(ret['value'], 3)} (`{ret['file']}`)" if ret
                         else "no return optimum for this reward"]
                if "optimum_apex" in g:
                    parts.append(f"apex {_fmt(1e3 * g['optimum_apex']['value'], 1)} mm "
                                 f"(`{g['optimum_apex']['file']}`)")
                lines.append(f"- {g['task']} / {g['reward']}: " + "; ".join(parts))
        from scipy import stats

        t_values = ", ".join(
            f"t = {stats.t.ppf(0.5 + report['confidence'] / 2, n - 1):.2f} for n = {n}"
            for n in sorted({g["n"] for g in report["pogo"]}) if n >= 2)
        lines += ["", f"Mean [{conf} confidence interval] over seeds, the interval Student t "
                  "with n - 1 degrees of freedom (mean +- t * s / sqrt(n), s the sample standard "
                  f"deviation; {t_values or 'no group has two seeds'}). Each run's result "
                  "evaluation (one deterministic episode; which one: above the table). sum p "
                  "is the actuator power p_t = |m_a xa'' xa'| summed over the episode's steps "
                  "(metrics.csv eval_cumulative_power, paper B's denominator)."]
        for g in report["pogo"]:
            if g["config_differences"]:
                lines.append(f"\n**Note:** the {g['task']} / {g['reward']} runs differ in more "
                             f"than the seed: {', '.join(g['config_differences'][:8])}.")
        lines += ["", "Per seed:", "",
                  "| task | reward | seed | " + " | ".join(h for _, _, h, _ in POGO_METRICS)
                  + " | run |", "|" + "---|" * (4 + len(POGO_METRICS))]
        for g in report["pogo"]:
            for k, (seed, run) in enumerate(zip(g["seeds"], g["runs"])):
                cells = [g["task"], g["reward"], str(seed)]
                for key, _, _, _ in POGO_METRICS:
                    values = g["metrics"][key]["values"]
                    cells.append(_fmt(values[k], _digits(values)))
                lines.append("| " + " | ".join(cells) + f" | `{run}` |")
    else:
        lines.append("No finished pogo runs.")
    lines.append("")

    lines += ["## Efficiency gain: efficiency reward over height reward", ""]
    if report["efficiency_gain"]:
        lines += ["| task | n (efficiency / height) | apex / sum p, height [mm/W] | "
                  "apex / sum p, efficiency [mm/W] | gain | " + conf + " CI (bootstrap) | "
                  "Welch p | paper B |", "|---|---|---|---|---|---|---|---|"]
        for e in report["efficiency_gain"]:
            paper = e["paper_b"]
            lines.append(
                f"| {e['task']} | {e['n_efficiency']} / {e['n_height']} | "
                f"{_fmt(e['height_mean'], 2)} | {_fmt(e['efficiency_mean'], 2)} | "
                f"{_pct(e['gain'])} | [{_pct(e['low'])}, {_pct(e['high'])}] | "
                f"{_fmt(e['p_value'], 3)} | {_pct(paper) if paper is not None else 'n/a'} |")
        b = report["bootstrap"]
        # A group of n seeds has C(2n - 1, n) distinct resamples (multisets): few for small n.
        sizes = sorted({n for e in report["efficiency_gain"]
                        for n in (e["n_efficiency"], e["n_height"])})
        distinct = ", ".join(f"{math.comb(2 * n - 1, n)} for n = {n}" for n in sizes)
        lines += ["", "gain = mean(apex / sum p, efficiency) / mean(apex / sum p, height) - 1. "
                  f"CI: percentile bootstrap, each reward's seeds resampled with replacement on "
                  f"their own, {b['resamples']} resamples, RNG seed {b['seed']} (so the report "
                  "is reproducible; a group of n seeds has only C(2n - 1, n) distinct resamples, "
                  f"{distinct}, so with few seeds the interval is coarse). p: Welch's two-sided "
                  "t-test of the two means "
                  "(scipy.stats.ttest_ind, equal_var=False). Paper B: its efficiency agents' "
                  "apex per power over its height agents'."]
    else:
        lines.append("Needs finished runs of both rewards on a task.")
    lines.append("")

    if report["optima"]:
        lines += ["## Optimal open-loop command (hydraulic_hop.tools.optimize)", "",
                  "| task | reward | objective | return | apex [mm] | sum p [W] | "
                  "apex / sum p [mm/W] | replayed here: return, apex [mm] | file |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for o in report["optima"]:
            r = o["replay"]
            if "error" in r:
                replay = f"failed: {r['error']}"
            else:
                replay = (f"{_fmt(r['return'], 3)}, {_fmt(1e3 * r['apex'], 1)}"
                          + ("" if r["agrees"] else " **differs from the file**"))
            app = o.get("apex_per_power")
            lines.append(f"| {o['task']} | {o['reward_kind']} | {o['objective'] or ''} | "
                         f"{_fmt(o['return'], 3)} | {_fmt(1e3 * o['apex'], 1)} | "
                         f"{_fmt(o['sum_p'], 1)} | "
                         f"{_fmt(1e3 * app, 2) if isinstance(app, (int, float)) else 'n/a'} | "
                         f"{replay} | `{o['file']}` |")
        lines += ["", "Return [% of optimum]: of the highest return among these results for "
                  "the task and reward. Apex [% of optimum]: of the highest apex among the "
                  "task's results of either reward (the apex does not depend on the reward, and "
                  "a return-optimal command need not jump highest; an objective=apex result "
                  "gives the true optimum). The replay steps the "
                  "command through the runs' own task config (make_env, seed "
                  f"{REPLAY_SEED}); a difference over {REPLAY_RTOL:.0%} means the runs' config "
                  "is not the optimizer's.", ""]

    lines += ["## Figures", ""]
    for name, caption in report["figures"].items():
        lines += [f"**{caption}**", "", f"![{caption}]({name})", ""]
    for t in report["traces"]:
        for col in t["columns"]:
            lines.append(f"- {t['task']} / {col['reward']}: agent traces from "
                         f"{col['agent_source']}; optimal command: {col['optimum_source']}")
    if report["traces"]:
        lines.append("")

    lines += ["## Failed or unfinished runs (left out of the tables)", ""]
    if report["failed"]:
        lines += ["| run | task | reward | seed | reason |", "|---|---|---|---|---|"]
        for f in report["failed"]:
            lines.append(f"| `{f['run']}` | {f['task']} | {f['reward'] or ''} | "
                         f"{'' if f['seed'] is None else f['seed']} | "
                         f"{'; '.join(f['reasons'])} |")
    else:
        lines.append("None.")
    lines.append("")

    lines += leg_report.paper_a_markdown(report["paper_a"])
    lines += leg_report.course_markdown(report["course"])
    lines += goal_report.goal_markdown(report["leg_goal"], leg_report._cm)
    if report["leg"]:
        lines += ["## Leg runs", "", "Each run's final deterministic evaluation (metrics.csv).",
                  "",
                  "| run | task | seed | frames | return | apex [m] | landing x [m] | success | "
                  "successes (all evaluations) |", "|---|---|---|---|---|---|---|---|---|"]
        for r in report["leg"]:
            failed = "" if r["ok"] else " (failed: see above)"
            seed = "" if r["seed"] is None else r["seed"]
            success = "yes" if r["success"] == 1 else "no"
            successes = f"{r['successes']} / {r['evaluations']}"
            if r["task"] == goal_report.GOAL_TASK:  # a mean over the grid's episodes
                success = f"{_fmt(100 * r['success'], 0)}% of the grid"
                successes += " hit the whole grid"
            lines.append(f"| `{r['run']}`{failed} | {r['task']} | {seed}"
                         f" | {_fmt(r['frames'], 0)} | {_fmt(r['return'], 3)} | "
                         f"{_fmt(r['apex'], 3)} | {_fmt(r['landing_x'], 3)} | {success} | "
                         f"{successes} |")
        lines.append("")
    return "\n".join(lines)


def _pct(value: float | None) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{100 * value:+.1f}%"


def _gain_rows(groups: Mapping[tuple[str, str], Sequence[Run]]) -> list[dict[str, Any]]:
    """The efficiency gain (apex per power, mm/W) for each task with runs of both rewards."""
    rows = []
    for task in sorted({t for t, _ in groups}):
        eff, hei = groups.get((task, "efficiency"), []), groups.get((task, "height"), [])
        if eff and hei:
            a = [1e3 * r.final("eval_apex_per_power") for r in eff]
            b = [1e3 * r.final("eval_apex_per_power") for r in hei]
            rows.append({"task": task, **efficiency_gain(a, b),
                         "efficiency_mean": float(np.mean(a)), "height_mean": float(np.mean(b)),
                         "paper_b": PAPER_B_GAIN.get(task)})
    return rows


def _leg_row(run: Run, name: str) -> dict[str, Any]:
    """A leg run's last evaluation and how many evaluations succeeded."""
    success = run.metrics.get("eval_success", np.array([]))
    return {"run": name, "task": run.task, "seed": run.seed, "frames": run.final("frames"),
            "return": run.final("eval_return"), "apex": run.final("eval_apex"),
            "landing_x": run.final("eval_landing_x"), "success": run.final("eval_success"),
            "successes": int(np.count_nonzero(success == 1)), "evaluations": int(success.size),
            "ok": run.ok}


def _trace_columns(task: str, groups: Mapping[tuple[str, str], Sequence[Run]],
                   optima: Mapping[tuple[str, str], Sequence[Optimum]],
                   optimum_traces: Mapping[tuple[str, str], tuple[Optimum, dict | None]],
                   names: Mapping[Path, str]) -> list[dict[str, Any]]:
    """One traces-figure column per reward of ``task``: the best agent (highest final return)
    and the optimal command, each with where its traces came from."""
    columns = []
    for reward in _reward_sort({w for t, w in groups if t == task}
                               | {w for t, w in optima if t == task}):
        key = (task, reward)
        opt, arrays = optimum_traces.get(key, (None, None))
        col = {"reward": reward, "agent": None, "agent_label": "", "agent_source": "no runs",
               "optimum": arrays,
               "optimum_label": (f"optimal command ({_opt_label(opt)}, return "
                                 f"{opt.data['return']:.3g})" if opt else ""),
               "optimum_source": ("no optimum given" if opt is None
                                  else f"`{opt.path}` replayed" if arrays is not None
                                  else f"`{opt.path}`: replay failed")}
        if groups.get(key):
            best = max(groups[key], key=lambda r: r.final("eval_return"))
            col["agent"], source = agent_traces(best)
            col["agent_source"] = f"`{names[best.path]}` ({source})"
            col["agent_label"] = (f"best agent: seed {best.seed}, return "
                                  f"{best.final('eval_return'):.3g}")
        columns.append(col)
    return columns


def write_report(sweeps: Sequence[str | Path], optimum: Sequence[str | Path] = (),
                 out: str | Path | None = None, result: str | None = None) -> dict[str, Any]:
    """Read the sweeps, write report.md, report.json and the figures into ``out``; returns the
    report dict (``report["files"]``: what was written). ``result`` ("last" or "best") scores
    every run at that evaluation instead of its own ``algo.result``."""
    if not sweeps:
        raise ReportError(USAGE)
    if result is not None and result not in RESULTS:
        raise ReportError(f"result={result!r}: expected one of {list(RESULTS)}")
    roots, run_dirs = find_runs(sweeps)
    optima = load_optima(optimum)
    out_dir = Path(out) if out is not None else Path(sweeps[0])
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReportError(f"out={str(out_dir)!r}: cannot create it ({err.strerror})") from None

    runs = [load_run(d) for d in run_dirs]
    for run in runs:
        run.result_override = result
    runs.sort(key=lambda r: (r.system, r.task, _reward_rank(r.reward), str(r.reward),
                             -1 if r.seed is None else r.seed, str(r.path)))
    names = {r.path: r.name(roots) for r in runs}
    pogo = [r for r in runs if r.system == "pogo" and r.ok]
    leg = [r for r in runs if r.system == "leg"]
    groups: dict[tuple[str, str], list[Run]] = {}
    for r in pogo:
        groups.setdefault((r.task, str(r.reward)), []).append(r)

    report: dict[str, Any] = {
        "sweeps": [str(r) for r in roots], "result": result, "confidence": CONFIDENCE,
        "interval": "Student t over seeds (n - 1 degrees of freedom)",
        "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED,
                      "method": "percentile, groups resampled independently"},
        "counts": {"runs": len(runs), "pogo": sum(r.system == "pogo" for r in runs),
                   "leg": len(leg), "other": sum(r.system not in ("pogo", "leg") for r in runs),
                   "failed": sum(not r.ok for r in runs)},
        "pogo": [_pogo_group(t, w, rs, optima, names)
                 for (t, w), rs in groups.items()],
        "efficiency_gain": [], "optima": [], "figures": {}, "traces": [],
        "failed": [{"run": names[r.path], "path": str(r.path), "task": r.task,
                    "reward": r.reward, "seed": r.seed, "reasons": r.problems}
                   for r in runs if not r.ok],
    }
    report["efficiency_gain"] = _gain_rows(groups)
    report["leg"] = [_leg_row(r, names[r.path]) for r in leg if r.metrics is not None]
    report["paper_a"] = leg_report.paper_a_rows(leg, t_interval)
    report["leg_goal"] = goal_report.goal_rows(leg, t_interval, report["paper_a"])
    report["course"] = leg_report.course_rows(leg)

    # Each result replayed; the figure shows the command of each reward's best return.
    optimum_traces: dict[tuple[str, str], tuple[Optimum, dict[str, np.ndarray] | None]] = {}
    for key in sorted(optima, key=lambda k: (k[0], _reward_rank(k[1]), k[1])):
        best = _best(optima[key], "return")
        for opt in optima[key]:
            entry, arrays = _optimum_entry(opt, groups.get(key, []))
            report["optima"].append(entry)
            if opt is best:
                optimum_traces[key] = (opt, arrays)

    files = []
    if groups:
        files.append(learning_curves_figure(groups, optima, out_dir / "learning_curves.png"))
        report["figures"]["learning_curves.png"] = (
            f"Evaluation return vs frames: seeds, mean, {CONFIDENCE:.0%} Student-t band")
    if optima:
        files.append(pareto_figure(pogo, optima, out_dir / "pareto.png"))
        report["figures"]["pareto.png"] = ("Agents' result evaluations on the optimal apex vs "
                                           "sum p front")
    for task in sorted({t for t, _ in groups} | {t for t, _ in optima}):
        columns = _trace_columns(task, groups, optima, optimum_traces, names)
        if any(c["agent"] is not None or c["optimum"] is not None for c in columns):
            name = f"traces_{task}.png"
            files.append(traces_figure(task, columns, out_dir / name))
            has_opt = any(c["optimum"] is not None for c in columns)
            report["figures"][name] = (f"{task}: the best agent's result evaluation (highest "
                                       "return)" + (" and the optimal command" if has_opt
                                                    else ""))
        report["traces"].append({"task": task, "columns": [
            {k: c[k] for k in ("reward", "agent_source", "optimum_source")} for c in columns]})

    if report["paper_a"]:
        files.append(leg_report.leg_curves_figure(leg, out_dir / "leg_curves.png"))
        report["figures"]["leg_curves.png"] = (
            "Leg: evaluation return vs training episodes per target, successes marked, "
            f"paper A's {leg_report.PAPER_A_EPISODES}-episode mark")
        files.append(leg_report.foot_paths_figure(leg, out_dir / "leg_foot_paths.png"))
        report["figures"]["leg_foot_paths.png"] = (
            "Leg: each seed's final foot path (x-z) against its target and the obstacles")

    if report["leg_goal"]:
        files.append(goal_report.goal_grid_figure(leg, out_dir / "leg_goal_grid.png"))
        report["figures"]["leg_goal_grid.png"] = (
            "leg_goal: one policy's larger miss at every target of the grid, seeds hitting it")

    md = out_dir / "report.md"
    md.write_text(_markdown(report, roots))
    js = out_dir / "report.json"
    report["files"] = [str(p) for p in (md, js, *files)]
    js.write_text(json.dumps(_json_safe(report), indent=2))
    return report


# ----------------------------------------------------------------------------------------------
# Command line


def parse_cli(argv: Sequence[str]) -> dict[str, Any]:
    """``[SWEEP_DIR ..., optimum=PATH ..., out=DIR, result=last|best]`` -> keyword arguments of
    write_report."""
    args = list(argv)
    if not args or any(a in ("-h", "--help") for a in args):
        raise ReportError(USAGE)
    kwargs: dict[str, Any] = {"sweeps": [], "optimum": [], "out": None, "result": None}
    for item in args:
        key, sep, value = item.partition("=")
        if not sep:
            kwargs["sweeps"].append(item)
            continue
        if key not in CLI_KEYS:
            raise ReportError(f"unknown key {key!r} in {item!r}; known: {list(CLI_KEYS)}")
        if not value:
            raise ReportError(f"{item!r}: {key}= needs a value")
        if key == "result":  # checked by write_report
            kwargs["result"] = value
        elif key == "optimum":
            kwargs["optimum"].append(value)
        elif kwargs["out"] is not None:
            raise ReportError(f"out= given twice ({kwargs['out']!r} and {value!r})")
        else:
            kwargs["out"] = value
    if not kwargs["sweeps"]:
        raise ReportError(f"no SWEEP_DIR given; {USAGE}")
    return kwargs


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        report = write_report(**parse_cli(argv))
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    c = report["counts"]
    print(f"{c['runs']} runs ({c['failed']} failed or unfinished); wrote:")
    for path in report["files"]:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
