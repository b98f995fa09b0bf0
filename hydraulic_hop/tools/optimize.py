"""The best open-loop command for a pogo task: ``python -m hydraulic_hop.optimize
[task=pogo_single|pogo_stutter] [task.reward.kind=height|efficiency]
[objective=return|apex|efficiency] ...``.

From paper B's fixed start the physics is deterministic, so a policy's episode is fixed by its
actions: the best open-loop command's return is the optimal policy's return, an upper bound for
every agent. Commands are evaluated by the task's own env (``make_env_from_config``, batched
engine: a whole population steps together in compiled code, with the agent's transform stack),
so the return is exactly the agent's return for those actions (the command families and that
evaluator: tools/open_loop.py).

Objectives (``objective``):
  return      the episode return (sum of the task's reward, ``task.reward.kind``), the default;
  apex        the highest point of the foot in the episode (Vaughan 2013's criterion),
              substep-exact (the env's ``apex``);
  efficiency  the episode's highest e_t = x_t / sum_{0..t} p, the quantity the efficiency reward
              divides by ``task.reward.efficiency_max`` (e_max): its optimum checks e_max.
Parameterizations (``parameterization``), both searched with CMA-ES (the ``cma`` package):
  bang_bang  Vaughan 2013's commands: the action is +1, -1, +1, ... in ``bang_bang.switches``
             phases whose durations (0 .. ``bang_bang.max_phase`` s) are optimized, then 0 (the
             actuator coasts; its controller brakes it before the stroke end). A control step
             holding a switch gets the step's mean of the two levels, so the actuator's velocity
             at every control step is the continuous-time command's (unless a limit acts).
             CMA-ES starts from the best of ``bang_bang.random_samples`` random commands.
  free       then free per-step actions in [-1, 1] for the best command's episode steps
             (+ ``free.extra_steps``; action 0 after them), started from that command: the
             bang-bang optimum, or, where better, the best of ``held.samples`` random +-1
             commands held 1..``held.max_hold`` steps (they pump the spring for more cycles
             than the bang-bang phases reach) or a warm start.
The reported command is the best one evaluated in any stage (the Pareto sweep's included).
BIPOP restarts (``*.restarts``) start from uniform random points; each stage stops at its
``*.evaluations`` budget. Seeds of a task land within about 0.5 % of each other in apex
(pogo_single 34.64-34.66 mm, pogo_stutter 138.3-138.9 mm), less tightly in efficiency.

Pareto front (``pareto.*``): for each weight w, bang-bang CMA-ES maximizes
(1 - w) apex / apex* - w sum_p / sum_p* (apex*, sum_p*: the run's optimum) from the run's
bang-bang optimum; every command the run evaluates joins a non-dominated archive (apex up, sum p
down), and each weight's point is the archive's best command for that weight. Being optima of
one finite set, the points are monotone: more apex never comes with less sum p.

Writes into ``out`` (default ``outputs/optimize/<task>_<reward>_<objective>_<id>/``, a random id
per launch):
  optimize.json        task, reward_kind, objective, parameterization, command (per-step actions,
                       one per episode step), return, apex, apex_per_jump, sum_p, apex_per_power,
                       steps, optimizer (library, settings, evaluations, wall_time_s, stages),
                       pareto [{weight, apex, sum_p, return, command}], command_line, and the
                       replay check (replay_return, replay_matches); also peak_efficiency (the
                       command's highest e_t), best_apex_per_power (of every command evaluated),
                       pareto_archive (every non-dominated apex, sum p the run evaluated),
                       bang_bang_best, the task config
  optimal_jump.rrd     Rerun recording of the optimal command replayed through ``make_env``
                       (dm_control engine, the reference): the pogo in 3D and its signals on
                       ``sim_time``; the stages' best objective per generation on ``step``
Settings, types and ranges: ``OptimizeConfig`` in hydraulic_hop/config/optimize.py, defaults in
conf/optimize.yaml.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
import torch

from hydraulic_hop.config import CONF_DIR, OptimizeConfig, register_configs
from hydraulic_hop.files import OPTIMIZER_JSON, atomic_write_text, read_optimizer_result
from hydraulic_hop.learn.rollouts import pogo_episode_arrays, pogo_episode_metrics
from hydraulic_hop.tools.open_loop import (
    Batch,
    PopulationEvaluator,
    apex_per_jump,
    bang_bang_actions,
    random_bang_bang,
    random_held,
    replay,
)

RECORDING_NAME = "optimal_jump"
RECORDING_PREFIX = "optimal"
OBJECTIVES = ("return", "apex", "efficiency")


# ----------------------------------------------------------------------------------------------
# Search


class ParetoArchive:
    """The non-dominated commands (apex up, sum p down) of everything evaluated."""

    def __init__(self):
        self.apex = np.zeros(0)
        self.sum_p = np.zeros(0)
        self.commands: list[list[float]] = []

    def add(self, batch: Batch) -> None:
        apex = np.concatenate([self.apex, batch.apex])
        sum_p = np.concatenate([self.sum_p, batch.sum_p])
        old = len(self.commands)
        # by sum p ascending, then apex descending: keep each point that rises above all before
        order = np.lexsort((-apex, sum_p))
        keep, best = [], -np.inf
        for i in order:
            if apex[i] > best:
                keep.append(i)
                best = apex[i]
        commands = [self.commands[i] if i < old else batch.command(i - old) for i in keep]
        self.apex, self.sum_p, self.commands = apex[keep], sum_p[keep], commands

    def best(self, weight: float, apex_ref: float, sum_p_ref: float) -> int:
        score = (1.0 - weight) * self.apex / apex_ref - weight * self.sum_p / sum_p_ref
        return int(np.argmax(score))


@dataclass
class Best:
    """The best command evaluated so far (by the run's objective)."""

    value: float = -np.inf
    batch: Optional[Batch] = None
    row: int = 0
    stage: str = ""
    durations: Optional[np.ndarray] = None  # (n,) s, when a bang-bang command

    def offer(self, values: np.ndarray, batch: Batch, stage: str,
              durations: Optional[np.ndarray] = None) -> bool:
        i = int(np.argmax(values))
        if values[i] > self.value:
            self.value, self.batch, self.row, self.stage = float(values[i]), batch, i, stage
            self.durations = None if durations is None else np.array(durations[i])
            return True
        return False


@dataclass
class StageReport:
    name: str
    parameters: int
    evaluations: int = 0
    generations: int = 0
    best_value: float = -np.inf
    wall_time_s: float = 0.0
    stop: str = ""
    restarts: int = 0
    history: list[float] = field(default_factory=list)


def load_warm_start(sources: list[str]) -> list[tuple[str, np.ndarray]]:
    """The commands of earlier runs: each source an optimize.json or a directory holding one;
    also the commands of their Pareto fronts. ConfigError names a source that is neither."""
    from hydraulic_hop.config import ConfigError

    out = []
    for k, source in enumerate(sources):
        try:
            path, data = read_optimizer_result(source)
            commands = [data["command"]] + [p["command"] for p in data.get("pareto", [])]
            arrays = [np.clip(np.asarray(c, dtype=np.float64), -1.0, 1.0) for c in commands]
        except (ValueError, KeyError, TypeError) as err:
            raise ConfigError(f"warm_start[{k}]={source!r}: {err}") from err
        out += [(f"{path}" if j == 0 else f"{path}#pareto[{j - 1}]", a)
                for j, a in enumerate(arrays) if a.ndim == 1 and np.isfinite(a).all()]
    return out


# Where each objective's value sits in a result (``OpenLoopSearch.result``, optimize.json).
RESULT_KEYS = {"return": "return", "apex": "apex", "efficiency": "peak_efficiency"}


def objective_values(batch: Batch, objective: str) -> np.ndarray:
    return {"return": batch.returns, "apex": batch.apex,
            "efficiency": batch.peak_efficiency}[objective]


def cma_stage(name: str, fitness: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
              sigma: float, bounds: tuple[float, float], population: int, evaluations: int,
              restarts: int, seed: int, on_evaluations: Callable[[int], None]) -> StageReport:
    """Maximize ``fitness`` (a batch of parameter rows -> values, one batched rollout) with
    CMA-ES (``cma.fmin2``, BIPOP restarts) from ``x0`` within ``bounds``, for at most
    ``evaluations`` evaluations; a restart starts from a uniform random point."""
    import cma

    report = StageReport(name, int(x0.shape[0]))
    start = time.perf_counter()
    if evaluations <= 0:
        return report
    rng = np.random.default_rng(seed)
    first = [np.asarray(x0, dtype=np.float64)]

    def start_point() -> np.ndarray:  # cma.fmin2 asks before every run
        return first.pop() if first else rng.uniform(bounds[0], bounds[1], size=x0.shape[0])

    def parallel(xs: list) -> list:
        batch = np.clip(np.array(xs), *bounds)
        values = fitness(batch)
        report.evaluations += batch.shape[0]
        report.generations += 1
        report.best_value = max(report.best_value, float(values.max()))
        report.history.append(report.best_value)
        on_evaluations(batch.shape[0])
        return list(-values)  # cma minimizes

    options = {"popsize": population, "bounds": list(bounds), "seed": seed,
               "maxfevals": evaluations, "verbose": -9, "verb_log": 0, "verb_disp": 0}
    _, es = cma.fmin2(None, start_point, sigma, options, parallel_objective=parallel,
                      restarts=restarts, bipop=True)
    report.restarts = max(0, int(getattr(es, "_irun", 1)) - 1)
    report.stop = ", ".join(sorted(es.stop(check=False))) or "budget"
    report.wall_time_s = time.perf_counter() - start
    return report


class OpenLoopSearch:
    """One run of the search: its evaluator, the best commands so far, the Pareto archive, the
    stage reports and the progress bar, with one method per stage in the order :func:`optimize`
    runs them (each stage starts from what the ones before found)."""

    def __init__(self, cfg: OptimizeConfig, progress: Optional[bool] = None,
                 warm_commands: Sequence[tuple[str, Sequence[float]]] = ()):
        from tqdm.auto import tqdm

        self.cfg = cfg
        self.warm = load_warm_start(cfg.warm_start) + [
            (name, np.clip(np.asarray(c, dtype=np.float64), -1.0, 1.0))
            for name, c in warm_commands]
        self.warm_values: list[float] = []
        self.evaluator = PopulationEvaluator(cfg.task, seed=cfg.seed, max_envs=cfg.max_envs)
        self.steps, self.dt = self.evaluator.max_steps, self.evaluator.control_timestep
        self.rng = np.random.default_rng(cfg.seed)
        self.archive = ParetoArchive()
        self.best = Best()  # by the objective, any command
        # by the objective, bang-bang commands only (their durations start CMA-ES)
        self.bang = Best()
        self.bang_bang_best = Best()  # the bang-bang optimum: where the Pareto sweep starts
        self.pareto_reference = (0.0, 0.0)  # (apex*, sum_p*) of the weighted objective
        self.stages: list[StageReport] = []
        self.use_free = cfg.parameterization == "free"
        bb, held, free, pareto = cfg.bang_bang, cfg.held, cfg.free, cfg.pareto
        total = (bb.random_samples + bb.evaluations
                 + (held.samples + free.evaluations if self.use_free else 0)
                 + len(pareto.weights) * pareto.evaluations)
        self.bar = tqdm(total=total, unit="eval", dynamic_ncols=True,
                        desc=f"optimize {cfg.task.name} {cfg.task.reward.kind} {cfg.objective}",
                        disable=not (cfg.progress if progress is None else progress))

    # -- bookkeeping shared by the stages ----------------------------------------------------------
    def _tick(self, count: int) -> None:
        self.bar.update(count)
        label, unit = {"return": ("return", 1.0), "apex": ("apex_mm", 1e3),
                       "efficiency": ("e_peak", 1.0)}[self.cfg.objective]
        self.bar.set_postfix({label: f"{unit * self.best.value:.4g}",
                              "evals": self.evaluator.evaluations})

    def _add_stage(self, report: StageReport, budget: int) -> None:
        self.stages.append(report)
        if budget > report.evaluations:  # a stage that stopped early: the bar moves on
            self.bar.update(budget - report.evaluations)

    def _run_durations(self, durations: np.ndarray) -> Batch:
        batch = self.evaluator(bang_bang_actions(durations, self.steps, self.dt))
        self.archive.add(batch)
        return batch

    def _bang_bang_fitness(self, stage: str) -> Callable[[np.ndarray], np.ndarray]:
        def fitness(x: np.ndarray) -> np.ndarray:
            durations = x * self.cfg.bang_bang.max_phase
            batch = self._run_durations(durations)
            values = objective_values(batch, self.cfg.objective)
            self.best.offer(values, batch, stage, durations)
            self.bang.offer(values, batch, stage, durations)
            return values
        return fitness

    def _command_stage(self, name: str, actions: np.ndarray, stop: str) -> np.ndarray:
        """Whole commands evaluated once (no search): into the archive, offered as the best,
        reported as a stage; their objective values."""
        t0 = time.perf_counter()
        batch = self.evaluator(actions)
        self.archive.add(batch)
        values = objective_values(batch, self.cfg.objective)
        self.best.offer(values, batch, name)
        self.stages.append(StageReport(name, 0, actions.shape[0], 1, float(values.max()),
                                       time.perf_counter() - t0, stop,
                                       history=[float(values.max())]))
        return values

    # -- the stages --------------------------------------------------------------------------------
    def random_stage(self) -> None:
        """Random bang-bang commands; the best starts CMA-ES."""
        bb = self.cfg.bang_bang
        t0 = time.perf_counter()
        durations = random_bang_bang(self.rng, bb.random_samples, bb.switches, bb.max_phase)
        batch = self._run_durations(durations)
        values = objective_values(batch, self.cfg.objective)
        self.best.offer(values, batch, "random", durations)
        self.bang.offer(values, batch, "random", durations)
        self.stages.append(StageReport("random", bb.switches, bb.random_samples, 1,
                                       float(values.max()), time.perf_counter() - t0, "samples",
                                       history=[float(values.max())]))
        self._tick(bb.random_samples)

    def warm_start_stage(self) -> None:
        """Earlier runs' commands (``warm_start``), replayed in this task config."""
        if self.warm:
            values = self._command_stage("warm_start", np.stack(
                [np.pad(c, (0, self.steps - len(c))) for _, c in self.warm]), "commands")
            self.warm_values = [float(v) for v in values]

    def bang_bang_stage(self) -> None:
        """CMA-ES on the switch times, from the best bang-bang command so far."""
        bb = self.cfg.bang_bang
        x0 = self.bang.durations / bb.max_phase
        self._add_stage(cma_stage("bang_bang", self._bang_bang_fitness("bang_bang"), x0, bb.sigma,
                                  (0.0, 1.0), bb.population, bb.evaluations, bb.restarts,
                                  self.cfg.seed + 1, self._tick), bb.evaluations)
        self.bang_bang_best = dataclasses.replace(self.bang, durations=self.bang.durations.copy())

    def held_stage(self) -> None:
        """Random +-1 commands held a few steps (multi-cycle pumping), a start for free actions."""
        held = self.cfg.held
        if held.samples > 0:
            self._command_stage("held", random_held(self.rng, held.samples, self.steps,
                                                    held.max_hold), "samples")
            self._tick(held.samples)

    def free_stage(self) -> None:
        """CMA-ES on free per-step actions from the best command so far: bang-bang, random held
        +-1 or a warm start."""
        free, best = self.cfg.free, self.best
        horizon = min(self.steps, int(best.batch.steps[best.row]) + free.extra_steps)
        if best.durations is not None:
            start_actions = bang_bang_actions(best.durations, horizon, self.dt)[0]
        else:
            start_actions = np.zeros(horizon)
            known = min(horizon, best.batch.actions.shape[1])
            start_actions[:known] = best.batch.actions[best.row, :known]

        def fitness(x: np.ndarray) -> np.ndarray:
            batch = self.evaluator(x)
            self.archive.add(batch)
            values = objective_values(batch, self.cfg.objective)
            best.offer(values, batch, "free")
            return values

        self._add_stage(cma_stage("free", fitness, start_actions, free.sigma, (-1.0, 1.0),
                                  free.population, free.evaluations, free.restarts,
                                  self.cfg.seed + 2, self._tick), free.evaluations)

    def pareto_stage(self) -> None:
        """The Pareto sweep: bang-bang CMA-ES on each weight's objective, from the run's
        bang-bang optimum, against the reference (apex*, sum_p*) of the run's best command."""
        bb, pareto, b, i = self.cfg.bang_bang, self.cfg.pareto, self.best.batch, self.best.row
        apex_ref, sum_p_ref = float(b.apex[i]), float(b.sum_p[i])
        if apex_ref <= 0.0 or sum_p_ref <= 0.0:
            apex_ref = float(np.max(self.archive.apex))
            sum_p_ref = float(np.max(self.archive.sum_p))
        self.pareto_reference = (apex_ref, sum_p_ref)
        x0 = self.bang_bang_best.durations / bb.max_phase
        for k, weight in enumerate(pareto.weights):
            def weighted(x: np.ndarray, weight: float = weight) -> np.ndarray:
                batch = self._run_durations(x * bb.max_phase)
                self.best.offer(objective_values(batch, self.cfg.objective), batch, "pareto",
                                x * bb.max_phase)
                return ((1.0 - weight) * batch.apex / apex_ref
                        - weight * batch.sum_p / max(sum_p_ref, 1e-12))

            self._add_stage(cma_stage(f"pareto_w{weight:g}", weighted, x0, pareto.sigma,
                                      (0.0, 1.0), pareto.population, pareto.evaluations,
                                      pareto.restarts, self.cfg.seed + 3 + k, self._tick),
                            pareto.evaluations)

    # -- the result --------------------------------------------------------------------------------
    def _pareto_front(self) -> list[dict[str, Any]]:
        """Each weight's point: the archive's best command for that weight."""
        apex_ref, sum_p_ref = self.pareto_reference
        front = []
        for weight in self.cfg.pareto.weights:
            j = self.archive.best(weight, apex_ref, max(sum_p_ref, 1e-12))
            front.append({"weight": float(weight), "apex": float(self.archive.apex[j]),
                          "sum_p": float(self.archive.sum_p[j]),
                          "command": self.archive.commands[j]})
        return front

    def _optimizer_report(self, wall: float) -> dict[str, Any]:
        import cma

        cfg = self.cfg
        settings = {"objective": cfg.objective, "parameterization": cfg.parameterization,
                    "seed": cfg.seed, "bang_bang": asdict(cfg.bang_bang),
                    "pareto": asdict(cfg.pareto)}
        if self.use_free:
            settings["held"] = asdict(cfg.held)
            settings["free"] = asdict(cfg.free)
        return {"library": f"cma {cma.__version__} (CMA-ES)", "settings": settings,
                "evaluations": self.evaluator.evaluations, "wall_time_s": wall,
                "stages": [{k: v for k, v in asdict(s).items() if k != "history"}
                           for s in self.stages]}

    def result(self, wall: float) -> dict[str, Any]:
        """The JSON's content (without replay or paths) and ``_histories``, each stage's best
        value per generation; ``wall``: the search's wall time, s."""
        cfg, task, archive = self.cfg, self.cfg.task, self.archive
        b, i, best = self.best.batch, self.best.row, self.best
        bang = self.bang_bang_best
        apex, sum_p = float(b.apex[i]), float(b.sum_p[i])
        efficiency = np.where(archive.sum_p > 0,
                              archive.apex / np.maximum(archive.sum_p, 1e-12), 0.0)
        k = int(np.argmax(efficiency))
        apex_ref, sum_p_ref = self.pareto_reference
        return {
            "task": task.name,
            "reward_kind": task.reward.kind,
            "objective": cfg.objective,
            "parameterization": cfg.parameterization,
            "found_by": best.stage,
            "command": b.command(i),
            "return": b.exact_return(i),
            "apex": apex,
            "sum_p": sum_p,
            "apex_per_power": apex / sum_p if sum_p > 0 else 0.0,
            "steps": int(b.steps[i]),
            "peak_efficiency": float(b.peak_efficiency[i]),
            "bang_bang_durations": None if best.durations is None else
            [float(d) for d in best.durations],
            "bang_bang_best": {"durations": [float(d) for d in bang.durations],
                               "return": bang.batch.exact_return(bang.row),
                               "apex": float(bang.batch.apex[bang.row]),
                               "sum_p": float(bang.batch.sum_p[bang.row])},
            "optimizer": self._optimizer_report(wall),
            "pareto": self._pareto_front(),
            "warm_start": [{"source": source, cfg.objective: value}
                           for (source, _), value in zip(self.warm, self.warm_values)],
            "pareto_reference": {"apex": apex_ref, "sum_p": sum_p_ref},
            # every non-dominated (apex, sum p) of the run: the weighted sweep finds only the
            # front's convex hull, this is the whole front the run saw
            "pareto_archive": [{"apex": float(a), "sum_p": float(p)}
                               for a, p in zip(archive.apex, archive.sum_p)],
            # the most apex per sum p of every command evaluated (the archive holds the maximum)
            "best_apex_per_power": {"apex_per_power": float(efficiency[k]),
                                    "apex": float(archive.apex[k]),
                                    "sum_p": float(archive.sum_p[k])},
            "task_config": asdict(task),
            "_histories": {s.name: s.history for s in self.stages},
        }


def optimize(cfg: OptimizeConfig, *, progress: Optional[bool] = None,
             warm_commands: Sequence[tuple[str, Sequence[float]]] = ()) -> dict[str, Any]:
    """Run the search; returns the result (the JSON's content, without replay or paths).
    ``warm_commands``: (name, per-step actions) that join ``cfg.warm_start``'s commands (the
    robustness command's ceiling starts from what every controller played)."""
    search = OpenLoopSearch(cfg, progress, warm_commands)
    start = time.perf_counter()
    try:
        search.random_stage()
        search.warm_start_stage()
        search.bang_bang_stage()
        if search.use_free:
            search.held_stage()
            search.free_stage()
        search.pareto_stage()
    finally:
        search.bar.close()
    return search.result(time.perf_counter() - start)


# ----------------------------------------------------------------------------------------------
# Run: search, replay, recording, JSON


def default_out_dir(cfg: OptimizeConfig) -> Path:
    from hydraulic_hop.config import run_id

    return (Path("outputs") / "optimize"
            / f"{cfg.task.name}_{cfg.task.reward.kind}_{cfg.objective}_{run_id()}")


def default_command_line(cfg: OptimizeConfig) -> str:
    return (f"python -m hydraulic_hop.optimize task={cfg.task.name} "
            f"task.reward.kind={cfg.task.reward.kind} objective={cfg.objective}")


def run_optimization(cfg: OptimizeConfig, out_dir: str | Path | None = None, *,
                     command_line: Optional[str] = None) -> dict[str, Any]:
    """Search, replay the optimum through ``make_env`` (dm_control engine) for the recording and
    the check, and write ``optimize.json`` and ``optimal_jump.rrd`` into ``out_dir`` (default:
    ``cfg.out``, else ``default_out_dir``). Returns the JSON's content."""
    torch.set_num_threads(cfg.torch_threads)
    out = Path(out_dir or cfg.out or default_out_dir(cfg))
    out.mkdir(parents=True, exist_ok=True)
    return write_optimum(cfg, optimize(cfg), out, command_line=command_line)


def write_optimum(cfg: OptimizeConfig, result: dict[str, Any], out: Path, *,
                  command_line: Optional[str] = None) -> dict[str, Any]:
    """``optimize``'s ``result`` for ``cfg.task``: its replay through ``make_env`` (dm_control
    engine) for the recording and the check, ``optimize.json`` and ``optimal_jump.rrd`` in
    ``out``. Returns the JSON's content."""
    from hydraulic_hop.recording import (
        PogoGeometry,
        RerunLogger,
        default_blueprint,
        log_pogo_episode,
    )

    histories = result.pop("_histories")
    task = cfg.task

    episode = replay(task, result["command"], seed=cfg.seed)
    metrics = pogo_episode_metrics(episode)
    nxt = episode["next"]
    result["apex_per_jump"] = apex_per_jump(nxt["height"].numpy(), nxt["apex"].numpy())
    result["replay_return"] = metrics["return"]
    result["replay_matches"] = (metrics["return"] == result["return"]
                                and metrics["steps"] == result["steps"])
    for entry in result["pareto"]:
        entry["return"] = pogo_episode_metrics(replay(task, entry["command"], seed=cfg.seed)
                                               )["return"]
    result["command_line"] = command_line or default_command_line(cfg)

    with RerunLogger(RECORDING_NAME, str(out),
                     blueprint=default_blueprint(RECORDING_PREFIX)) as logger:
        logger.log_hparams(asdict(cfg))
        for name, history in histories.items():
            for generation, value in enumerate(history):
                measure = "weighted" if name.startswith("pareto") else cfg.objective
                logger.log_scalar(f"best_{measure}_{name}", value, step=generation)
        log_pogo_episode(logger.experiment,
                         pogo_episode_arrays(episode, task.pogo.control_timestep),
                         prefix=RECORDING_PREFIX, geometry=PogoGeometry.from_config(task.pogo))
    result["recording"] = str(logger.path)

    ordered = {key: result[key] for key in (
        "task", "reward_kind", "objective", "parameterization", "command", "return", "apex",
        "apex_per_jump", "sum_p", "apex_per_power", "steps", "optimizer", "pareto",
        "command_line")}
    ordered.update({k: v for k, v in result.items() if k not in ordered})
    path = out / OPTIMIZER_JSON
    atomic_write_text(path, json.dumps(ordered, indent=2))
    ordered["json"] = str(path)
    return ordered


# ----------------------------------------------------------------------------------------------
# Hydra entry point


def _register() -> None:
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    register_configs()  # the schemas and the ${run_id:} resolver
    ConfigStore.instance().store(name="optimize_schema", node=OptimizeConfig)
    # ${out_dir:${out},default}: the run's directory, out=DIR if given
    OmegaConf.register_new_resolver("out_dir", lambda out, default: out or default, replace=True)


_register()


def _main(cfg) -> float:
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from hydraulic_hop.validation import check_known_keys

    check_known_keys(cfg, OptimizeConfig)  # a misspelled key stops the run, naming close ones
    opt_cfg: OptimizeConfig = OmegaConf.to_object(cfg)
    hydra_cfg = HydraConfig.get()
    overrides = list(hydra_cfg.overrides.task)
    command_line = "python -m hydraulic_hop.optimize" + "".join(
        " " + shlex.quote(o) for o in overrides)
    out = opt_cfg.out or hydra_cfg.runtime.output_dir
    if opt_cfg.design.swept:  # co-design: a command optimized for every design
        from hydraulic_hop.tools.design_sweep import run_design_sweep

        sweep = run_design_sweep(opt_cfg, out, command_line=command_line)
        print(sweep["summary"])
        best = sweep["best"]["optimum"]
        return best["return"] if opt_cfg.objective == "return" else best["apex"]
    result = run_optimization(opt_cfg, out, command_line=command_line)
    print(json.dumps({k: result[k] for k in ("task", "reward_kind", "objective", "return",
                                             "apex", "apex_per_jump", "sum_p", "apex_per_power",
                                             "steps", "replay_matches", "json", "recording")},
                     indent=2))
    print(f"wall time {result['optimizer']['wall_time_s']:.1f} s, "
          f"{result['optimizer']['evaluations']} evaluations")
    return result["return"] if opt_cfg.objective == "return" else result["apex"]


def main() -> None:
    import hydra

    from hydraulic_hop.validation import exit_on_bad_command_line, exit_on_user_error

    # task=pogo_jump, seed=abc: one line, before Hydra composes
    exit_on_bad_command_line(CONF_DIR, "optimize", OptimizeConfig)
    hydra.main(version_base="1.3", config_path=str(CONF_DIR),
               config_name="optimize")(exit_on_user_error(_main))()


if __name__ == "__main__":
    main()
