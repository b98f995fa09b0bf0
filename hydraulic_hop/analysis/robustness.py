"""Controllers on perturbed models: what ``python -m hydraulic_hop.robustness`` measures.

Controllers (analysis/controllers.py) meet perturbations. A *perturbation* is an axis and a
level (config/perturb.py): a config override of the evaluation task, so every controller meets
the same model, and ``seeds`` perturbation seeds give every controller the same noise streams
(the batched env's rows, seeded seed, seed + 1, ...). Start states and physics are
deterministic, so on an axis without noise the seeds repeat one episode; the intervals are then
over the controller's training seeds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import IO, Any

import torch

from hydraulic_hop.analysis.controllers import Controller, Member
from hydraulic_hop.analysis.stats import t_interval
from hydraulic_hop.config import TaskConfig, to_task_config
from hydraulic_hop.config.perturb import AXES, axes_of, axis, perturbation_overrides
from hydraulic_hop.config.robustness import RobustnessConfig
from hydraulic_hop.validation import ConfigError

# ----------------------------------------------------------------------------------------------
# Perturbations


@dataclass(frozen=True)
class Perturbation:
    axis: str
    level: float
    overrides: dict  # nested task-config overrides: the model


def sweep(task: TaskConfig, cfg: RobustnessConfig) -> list[Perturbation]:
    """Every (axis, level) of ``cfg`` for ``task``'s system, checked: unknown axes and levels
    the model cannot take are one-line errors naming them."""
    names = list(cfg.perturb) or axes_of(task.system)
    for name in names:
        axis(name, task.system)
    levels = dict(cfg.levels)
    for name in levels:
        if name not in names:
            raise ConfigError(f"levels.{name}: {name} is not among the axes swept ({names})")
    out = []
    for name in names:
        values = levels.get(name) or list(AXES[name].levels)
        for level in values:
            AXES[name].check(level, f"levels.{name}")
            overrides = perturbation_overrides(task, {name: level})
            out.append(Perturbation(name, float(level), overrides))
    return out


def apply_overrides(task: TaskConfig, overrides: Mapping[str, Any]) -> TaskConfig:
    from omegaconf import OmegaConf

    return to_task_config(OmegaConf.structured(task), dict(overrides))


# ----------------------------------------------------------------------------------------------
# Episodes


def _first_episodes(rollout) -> list:
    """Each row's first episode of a batched rollout (rows reset on their own once done)."""
    done = rollout["next", "done"].reshape(rollout.shape[0], rollout.shape[1])
    episodes = []
    for i in range(rollout.shape[0]):
        ends = torch.nonzero(done[i]).reshape(-1)
        end = int(ends[0]) + 1 if ends.numel() else rollout.shape[1]
        episodes.append(rollout[i, :end])
    return episodes


def episode_figures(episode, task: TaskConfig) -> dict[str, float]:
    """Return and apex; the leg's success, target miss (the larger of its apex and landing
    errors, m, which success bounds by the tolerance) and the oil and energy it drew."""
    from hydraulic_hop.learn.rollouts import episode_metrics, episode_target

    metrics = episode_metrics(episode, task)
    figures = {"return": metrics["return"], "apex": metrics["apex"], "steps": metrics["steps"]}
    if task.system == "leg":
        target = episode_target(episode, task)
        errors = [metrics["apex"] - target[0]] if target else []
        if len(target) > 1:
            errors.append(metrics["landing_x"] - target[1])
        for name in ("success", "landing_x", "supply_volume_l", "hydraulic_energy_j"):
            figures[name] = metrics[name]
        if errors:
            figures["miss"] = max(abs(e) for e in errors)
    else:
        figures["cumulative_power"] = metrics["cumulative_power"]
    return figures


def _observes(task: TaskConfig, axis_name: str) -> bool:
    """Whether a policy trained on ``task`` sees ``axis_name``'s level: it observes its levels
    and the axis is one the engine applies (a model axis), or one of its own randomized axes
    (the delay and noise transforms are then in its env's stack)."""
    from hydraulic_hop.config.perturb import randomized_axes
    from hydraulic_hop.envs.randomization import TRANSFORM_AXES

    randomize = task.randomize
    return randomize.observe and bool(randomized_axes(randomize)) and (
        axis_name not in TRANSFORM_AXES or axis_name in randomized_axes(randomize))


def run_member(member: Member, perturbation: Perturbation, task_overrides: Mapping[str, Any],
               cfg: RobustnessConfig) -> tuple[list[dict[str, float]], list[float]]:
    """``member``'s deterministic episodes on the perturbed model: one per perturbation seed
    (times the target grid on leg_goal), each with its figures; and the actions its first
    episode chose, flattened (a pogo command, for the ceiling to start from)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from hydraulic_hop.config.perturb import merge_overrides
    from hydraulic_hop.envs.make import make_env_from_config, pin_targets
    from hydraulic_hop.learn.rollouts import evaluation_targets, max_episode_steps

    # A policy that observes its model's levels (task.randomize.observe) is told them: its
    # env pins the level, and the engine builds the perturbed model (the same overrides, by
    # perturbed_task) and reports it. Every other axis, and any policy that does not observe,
    # meets the perturbation as a config override.
    pinned = _observes(member.task, perturbation.axis)
    overrides = json.loads(json.dumps(task_overrides))
    if not pinned:
        merge_overrides(overrides, perturbation.overrides)
    model = apply_overrides(member.task, overrides)
    if member.scripted is not None:
        from hydraulic_hop.learn.scripted import scripted_task_config

        model = scripted_task_config(model, member.scripted)
    targets = evaluation_targets(model) or [None]
    # a pinned delay past the member's trained range needs the longer queue
    longest = int(perturbation.level) if pinned and perturbation.axis == "delay" else 0
    env = make_env_from_config(model, num_envs=cfg.seeds * len(targets), seed=cfg.seed,
                               engine="batched", longest_delay=longest)
    try:
        if targets[0] is not None:
            pin_targets(env, [t for _ in range(cfg.seeds) for t in targets])
        if pinned:
            env.base_env.pin_levels({perturbation.axis: perturbation.level})
        policy = member.policy_for(env)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            rollout = env.rollout(max_episode_steps(model), policy, break_when_any_done=False,
                                  break_when_all_done=True)
    finally:
        env.close()
    episodes = _first_episodes(rollout)
    rows = [{**episode_figures(ep, model), "perturbation_seed": cfg.seed + i // len(targets)}
            for i, ep in enumerate(episodes)]
    return rows, episodes[0]["action"].reshape(-1).tolist()


def measure(controllers: Sequence[Controller], perturbations: Sequence[Perturbation],
            cfg: RobustnessConfig, task_overrides: Mapping[str, Any] | None = None,
            log: IO[str] | None = None) -> list[dict[str, Any]]:
    """Every member of every controller on every perturbation: one row per episode, also
    written to ``log`` (JSON lines) as each model is done."""
    from tqdm.auto import tqdm

    # per model, the ceiling (last) starts from what every other controller played there
    jobs = [(c, m, p) for p in perturbations
            for c in sorted(controllers, key=lambda c: c.kind == "ceiling") for m in c.members]
    rows: list[dict[str, Any]] = []
    played: dict[tuple[str, float], list] = {}
    with tqdm(total=len(jobs), unit="model", dynamic_ncols=True, desc="robustness",
              disable=not cfg.progress) as bar:
        for controller, member, perturbation in jobs:
            bar.set_postfix_str(f"{controller.label}: {perturbation.axis} "
                                f"{perturbation.level:g}", refresh=False)
            model = played.setdefault((perturbation.axis, perturbation.level), [])
            if controller.kind == "ceiling":
                member.policy_for.offered = list(model)
            episodes, command = run_member(member, perturbation, task_overrides or {}, cfg)
            model.append((f"{controller.label}/{member.name}", command))
            for episode in episodes:
                rows.append({"controller": controller.label, "member": member.name,
                             "axis": perturbation.axis, "level": perturbation.level,
                             **episode})
                if log is not None:
                    log.write(json.dumps(rows[-1]) + "\n")
            if log is not None:
                log.flush()
            bar.update(1)
    return rows


# ----------------------------------------------------------------------------------------------
# Summary


METRICS = ("return", "apex", "miss", "success")


def add_pogo_success(rows: list[dict[str, Any]], fraction: float) -> None:
    """A pogo jump succeeds when its apex reaches ``fraction`` of the best apex any controller
    reached on the same model and perturbation seed (the ceiling, where it runs)."""
    best: dict[tuple, float] = {}
    for row in rows:
        key = (row["axis"], row["level"], row["perturbation_seed"])
        best[key] = max(best.get(key, -math.inf), row["apex"])
    for row in rows:
        reference = best[(row["axis"], row["level"], row["perturbation_seed"])]
        row["success"] = float(reference > 0 and row["apex"] >= fraction * reference)


def summarize(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per controller, axis and level: each figure's mean and 95% Student-t interval over the
    controller's members (training seeds), each averaged over the perturbation seeds first,
    so that a deterministic episode repeated per seed does not count as new evidence; a
    controller of one member (a command) takes its interval over the perturbation seeds."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["controller"], row["axis"], row["level"]), []).append(row)
    out = []
    for (controller, name, level), members in groups.items():
        entry: dict[str, Any] = {"controller": controller, "axis": name, "level": level,
                                 "episodes": len(members)}
        for metric in METRICS:
            by_member: dict[str, list[float]] = {}
            for r in members:
                if r.get(metric) is not None:
                    by_member.setdefault(r.get("member", ""), []).append(float(r[metric]))
            if not by_member:
                continue
            values = ([sum(v) / len(v) for v in by_member.values()] if len(by_member) > 1
                      else next(iter(by_member.values())))
            iv = t_interval(values)
            low, high = _finite(iv.low), _finite(iv.high)
            if max(values) - min(values) <= 1e-12 * max(1.0, abs(iv.mean)):
                low = high = iv.mean  # one episode repeated: no spread, whatever rounding says
            entry[metric] = {"mean": iv.mean, "low": low, "high": high, "n": iv.n}
        out.append(entry)
    return out


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def overall(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per controller, the share of perturbed models (every axis's levels but 0, the nominal
    model) on which it succeeds: each member's share over those models and perturbation seeds,
    then their mean and 95% interval over members (training seeds), as ``summarize`` does per
    level; beside it the nominal model's success rate."""
    by_controller: dict[str, dict[bool, dict[str, list[float]]]] = {}
    for row in rows:
        if row.get("success") is None:
            continue
        members = by_controller.setdefault(row["controller"], {True: {}, False: {}})
        perturbed = float(row["level"]) != 0.0
        members[perturbed].setdefault(row.get("member", ""), []).append(float(row["success"]))
    out = []
    for controller, split in by_controller.items():
        entry: dict[str, Any] = {"controller": controller,
                                 "models": len({(r["axis"], r["level"]) for r in rows
                                                if r["controller"] == controller
                                                and float(r["level"]) != 0.0})}
        for perturbed, name in ((True, "perturbed_success"), (False, "nominal_success")):
            shares = [sum(v) / len(v) for v in split[perturbed].values()]
            if shares:
                iv = t_interval(shares)
                spread = max(shares) - min(shares) > 1e-12
                entry[name] = {"mean": iv.mean, "low": _finite(iv.low) if spread else iv.mean,
                               "high": _finite(iv.high) if spread else iv.mean, "n": iv.n}
        out.append(entry)
    return out
