"""The robustness command's controllers: what meets the perturbed models.

A *controller* is a trained policy (one run, or the runs of a sweep dir: one member per training
seed), the optimizer's command replayed unchanged (pogo), the scripted jump replayed unchanged
(leg: an ``algo=scripted`` run's, or aimed here on the nominal model), or the ceiling: the
optimizer re-run on each perturbed model (pogo). Controllers compared together must meet the
same model: their task configs may differ only in how a policy observes it (``model_keys``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hydraulic_hop.config import TaskConfig, load_task_config, to_task_config
from hydraulic_hop.config.robustness import RobustnessConfig
from hydraulic_hop.files import OPTIMIZER_JSON, read_optimizer_result
from hydraulic_hop.tools.open_loop import OpenLoopPolicy
from hydraulic_hop.validation import UserError

SCRIPTED = "scripted"
CEILING = "ceiling (re-optimized)"
# keys that may differ between controllers evaluated together: how a policy observes the task,
# what its training drew and the command a guided policy corrects, not the model it meets
_OBSERVATION_KEYS = {"randomize", "observation", "observation_scale", "residual",
                     "observed_pending_actions"}
_LEG_OBSERVATION_KEYS = {"bare_state", "observe_apex", "position_scale", "velocity_scale",
                         "cylinder_velocity_scale", "start_ranges", "target_jitter"}


class RobustnessError(UserError):
    """A bad controller, axis or level; the message names it."""


# ----------------------------------------------------------------------------------------------
# Controllers


@dataclass
class Member:
    """One policy of a controller: a training seed's run, or the one command."""

    name: str
    task: TaskConfig  # its own config: the observation layout it was trained with
    policy_for: Callable[[Any], Any]  # (env of the perturbed model) -> TorchRL policy
    source: str = ""
    scripted: Any = None  # the scripted jump's ScriptedJumpConfig: it decides at its own period


@dataclass
class Controller:
    label: str
    kind: str  # "trained", "optimum", "scripted" or "ceiling"
    members: list[Member]
    sources: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # runs of another task in a sweep dir


def is_run_dir(path: Path) -> bool:
    return (path / "checkpoint.pt").is_file()


@functools.lru_cache(maxsize=None)
def _trained_member(run_dir: Path) -> Member:
    from hydraulic_hop.learn.evaluate import load_agent

    task, env, agent, _, path = load_agent(run_dir)
    env.close()
    actor = agent.deployed
    return Member(run_dir.name, task, lambda env: actor, str(path))


def run_task(run_dir: Path) -> TaskConfig:
    """The task config a training run (its dir, holding checkpoint.pt) was trained on."""
    return _trained_member(run_dir).task


def named_runs(specs: Sequence[str], tasks: Sequence[str],
               purpose: str) -> list[tuple[Path, TaskConfig]]:
    """The training run dirs named by ``specs`` (a run dir, or a sweep dir holding run dirs),
    each with its task config; no spec, a path that is neither, or a run of a task not in
    ``tasks`` is a one-line error (``purpose`` says what needs those tasks)."""
    wanted = " or ".join(tasks)
    if not specs:
        raise RobustnessError(f"no run: name {wanted} run dirs or sweep dirs")
    found = []
    for spec in specs:
        path = Path(spec)
        if not path.is_dir():
            raise RobustnessError(f"run {spec!r}: no such directory")
        runs = [path] if is_run_dir(path) else sorted(p for p in path.iterdir() if is_run_dir(p))
        if not runs:
            raise RobustnessError(f"{spec!r} is neither a run dir (checkpoint.pt) nor a sweep "
                                  "dir holding run dirs")
        for run in runs:
            task = run_task(run)
            if task.name not in tasks:
                raise RobustnessError(f"{str(run)!r} is a run of {task.name}: {purpose} takes "
                                      f"runs of {wanted}")
            found.append((run, task))
    return found


def labelled(runs: Sequence[Path]) -> list[str]:
    """``LABEL=PATH`` controller specs: each run dir's name, with its parent's where two names
    clash."""
    names = [r.name for r in runs]
    return [f"{r.parent.name + '/' if names.count(r.name) > 1 else ''}{r.name}={r}"
            for r in runs]


def _run_task_name(run_dir: Path) -> str:
    from hydraulic_hop.learn.checkpoint import load_checkpoint

    task = load_checkpoint(run_dir).get("task", {})
    return task.get("name", "?") if isinstance(task, Mapping) else "?"


def _read_optimum(path: Path) -> dict[str, Any]:
    try:
        file, data = read_optimizer_result(path, needs=("command", "task_config"))
    except ValueError as err:
        raise RobustnessError(str(err)) from None
    data["_path"] = str(file)
    return data


def _optimum_member(data: Mapping[str, Any]) -> Member:
    task = to_task_config(dict(data["task_config"]))
    policy = OpenLoopPolicy(data["command"])
    return Member("command", task, lambda env: policy, data["_path"])


def _scripted_member(task: TaskConfig, run_dir: Path | None = None) -> Member:
    """The scripted jump replayed unchanged (its actions depend on the decision index only):
    an ``algo=scripted`` run's (its constants and the push its aim found), or, for the literal
    ``scripted``, ``algo.scripted``'s defaults aimed here on the nominal model."""
    from hydraulic_hop.config import ScriptedJumpConfig
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.scripted import (
        aim_scripted_jump,
        aim_target,
        scripted_policy_for,
        scripted_task_config,
    )

    if task.system != "leg":
        raise RobustnessError(f"{SCRIPTED}: the scripted jump is a leg controller, not one for "
                              f"{task.name}")
    if run_dir is None:
        jump, source = ScriptedJumpConfig(), "algo.scripted aimed on the nominal model"
    else:
        jump, source = _scripted_run_jump(run_dir), str(run_dir)
    nominal = make_env_from_config(scripted_task_config(task, jump))  # aim_scripted_jump: one env
    target = aim_target(task)
    if run_dir is None and jump.aim and target is not None:
        jump = aim_scripted_jump(nominal, jump, target).jump
    policy = scripted_policy_for(nominal, jump)
    nominal.close()
    return Member(SCRIPTED, task, lambda env: policy, source, scripted=jump)


def _is_scripted_run(path: Path) -> bool:
    try:
        return json.loads((path / "metrics.json").read_text()).get("algo") == "scripted"
    except (OSError, ValueError):
        return False


def _scripted_run_task(run_dir: Path) -> TaskConfig:
    from omegaconf import OmegaConf

    return to_task_config(OmegaConf.load(run_dir / ".hydra" / "config.yaml").task)


def _scripted_run_jump(run_dir: Path):
    """An ``algo=scripted`` run's jump: its algo.scripted with the push its aim found."""
    from omegaconf import OmegaConf

    from hydraulic_hop.config import ScriptedJumpConfig

    node = OmegaConf.load(run_dir / ".hydra" / "config.yaml").algo.get("scripted", {})
    jump = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ScriptedJumpConfig), node))
    summary = json.loads((run_dir / "metrics.json").read_text())
    if "aim_push_depth" in summary:
        jump = dataclasses.replace(jump, push_depth=summary["aim_push_depth"],
                                   push_x=summary["aim_push_x"])
    return jump


class CeilingPolicies:
    """The ceiling's ``policy_for``: the optimizer on each perturbed model (the env it is
    handed), started from the optimum controllers' commands (``warm``) and from every command
    the other controllers played on that model (``offered``, set by :func:`measure`), so that it
    is at least the best of them; one search per model, cached."""

    def __init__(self, task: TaskConfig, cfg: RobustnessConfig, warm: Sequence[str]):
        self.ceiling, self.warm = cfg.ceiling, list(warm)
        self.objective = self.ceiling.objective or (
            "apex" if task.reward.kind == "height" else "return")
        self.offered: list[tuple[str, list[float]]] = []
        self._found: dict[str, OpenLoopPolicy] = {}

    def __call__(self, env) -> OpenLoopPolicy:
        from hydraulic_hop.config import OptimizeConfig
        from hydraulic_hop.tools.optimize import optimize

        model, ceiling = env.task_config, self.ceiling
        key = json.dumps(asdict(model), sort_keys=True, default=str)
        if key not in self._found:
            opt = OptimizeConfig(task=model, objective=self.objective, parameterization="free",
                                 seed=ceiling.seed, warm_start=self.warm, progress=False)
            opt.bang_bang = dataclasses.replace(
                opt.bang_bang, random_samples=ceiling.random_samples,
                evaluations=ceiling.bang_bang_evaluations, restarts=0)
            opt.held = dataclasses.replace(opt.held, samples=ceiling.held_samples)
            opt.free = dataclasses.replace(opt.free, evaluations=ceiling.free_evaluations)
            opt.pareto = dataclasses.replace(opt.pareto, weights=[])
            result = optimize(opt, progress=False, warm_commands=self.offered)
            self._found[key] = OpenLoopPolicy(result["command"])
        return self._found[key]


def load_controllers(specs: Sequence[str], cfg: RobustnessConfig) -> tuple[TaskConfig,
                                                                          list[Controller]]:
    """The evaluation task and the controllers named by ``specs`` (``[LABEL=]PATH`` or
    ``scripted``): a run dir, a sweep dir (its runs of the evaluation task), an optimizer
    result (its ``optimize.json`` or the dir holding it)."""
    if not specs:
        raise RobustnessError("no controller: name a run dir, a sweep dir, an optimize.json "
                              f"(or its dir) or {SCRIPTED}")
    parsed = []
    for spec in specs:
        label, sep, path = spec.partition("=")
        label, path = (label, path) if sep else ("", spec)
        parsed.append((label, path))
    task = _evaluation_task(parsed, cfg)
    controllers = []
    warm = []
    for label, spec in parsed:
        controller = _controller(label, spec, task)
        if controller.kind == "optimum":
            warm.append(controller.sources[0])
        controllers.append(controller)
    if cfg.ceiling.enabled:
        if task.system != "pogo":
            raise RobustnessError("ceiling.enabled=true: the ceiling re-runs the pogo's "
                                  f"optimizer; {task.name} has none")
        policies = CeilingPolicies(task, cfg, warm)
        # open loop, it observes no levels: it meets each perturbation as a config override,
        # so the model it is optimized on (its env's task_config) is the perturbed one
        blind = dataclasses.replace(task, randomize=type(task.randomize)())
        member = Member("re-optimized", blind, policies,
                        f"optimize objective={policies.objective}")
        controllers.append(Controller(CEILING, "ceiling", [member]))
    labels = [c.label for c in controllers]
    if len(set(labels)) != len(labels):
        raise RobustnessError(f"two controllers share a label in {labels}: name them "
                              "LABEL=PATH")
    return task, controllers


def _evaluation_task(parsed: Sequence[tuple[str, str]], cfg: RobustnessConfig) -> TaskConfig:
    if cfg.task is not None:
        return load_task_config(cfg.task)
    for _, spec in parsed:
        path = Path(spec)
        if spec == SCRIPTED:
            continue
        if not path.exists():
            raise RobustnessError(f"controller {spec!r}: no such file or directory")
        if is_run_dir(path):
            return _trained_member(path).task
        if _is_scripted_run(path):
            return _scripted_run_task(path)
        if path.is_dir() and not (path / OPTIMIZER_JSON).is_file():
            runs = sorted(p for p in path.iterdir() if is_run_dir(p))
            names = sorted({_run_task_name(p) for p in runs})
            if len(names) > 1:
                raise RobustnessError(f"{spec!r} holds runs of {names}: give task=NAME to "
                                      "choose one")
            if runs:
                return _trained_member(runs[0]).task
        else:
            return to_task_config(dict(_read_optimum(path)["task_config"]))
    raise RobustnessError("no controller names its task: give task=NAME")


def _controller(label: str, spec: str, task: TaskConfig) -> Controller:
    if spec == SCRIPTED:
        return Controller(label or SCRIPTED, "scripted", [_scripted_member(task)], [spec])
    path = Path(spec)
    if not path.exists():
        raise RobustnessError(f"controller {spec!r}: no such file or directory")
    if is_run_dir(path):
        member = _trained_member(path)
        _check_same_model(member, task)
        return Controller(label or path.name, "trained", [member], [str(path)])
    if _is_scripted_run(path):
        member = _scripted_member(_scripted_run_task(path), path)
        _check_same_model(member, task)
        return Controller(label or SCRIPTED, "scripted", [member], [str(path)])
    if path.is_file() or (path / OPTIMIZER_JSON).is_file():
        data = _read_optimum(path)
        member = _optimum_member(data)
        _check_same_model(member, task)
        return Controller(label or "optimal command", "optimum", [member], [data["_path"]])
    runs = sorted((p for p in path.iterdir() if is_run_dir(p)), key=lambda p: p.name)
    if not runs:
        raise RobustnessError(f"controller {spec!r}: neither a run dir (checkpoint.pt), a sweep "
                              f"dir holding run dirs, nor an optimizer result ({OPTIMIZER_JSON})")
    members, skipped = [], []
    for run in runs:
        if _run_task_name(run) != task.name:
            skipped.append(str(run))
            continue
        member = _trained_member(run)
        _check_same_model(member, task)
        members.append(member)
    if not members:
        raise RobustnessError(f"controller {spec!r}: no run of {task.name} among its "
                              f"{len(runs)} runs")
    return Controller(label or path.name, "trained", members, [str(p) for p in runs], skipped)


def model_keys(task: TaskConfig) -> dict[str, Any]:
    """The task config less how a policy observes it: what must agree for two controllers to
    meet the same model."""
    from hydraulic_hop.learn.evaluate import flatten_keys

    tree = {k: v for k, v in asdict(task).items() if k not in _OBSERVATION_KEYS}
    if tree.get("leg"):
        tree["leg"] = {k: v for k, v in tree["leg"].items() if k not in _LEG_OBSERVATION_KEYS}
    return flatten_keys(tree)


def _check_same_model(member: Member, task: TaskConfig) -> None:
    if member.task.name != task.name:
        raise RobustnessError(f"{member.source!r} is a controller of {member.task.name}, not of "
                              f"the evaluation task {task.name}")
    mine, theirs = model_keys(member.task), model_keys(task)
    for key in sorted(set(mine) | set(theirs)):
        if mine.get(key) != theirs.get(key):
            raise RobustnessError(
                f"{member.source!r} has task.{key}={mine.get(key)!r} where the evaluation task "
                f"has {theirs.get(key)!r}: controllers compared on one model must share it")
