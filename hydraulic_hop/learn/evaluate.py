"""Evaluate a trained policy:
``python -m hydraulic_hop.evaluate RUN_DIR_OR_CHECKPOINT [key=value ...]``.

Loads a checkpoint (a run directory's result: its ``checkpoint.pt``, or ``best_checkpoint.pt``
for a run trained with ``algo.eval.result=best``; or the file itself), rebuilds the task's env and
the TD3 actor from what the checkpoint stores (task and algo config, observation size, agent
state), runs deterministic episodes and writes

  <out>/evaluation.rrd    Rerun recording: the episodes in 3D with their signals on ``sim_time``
                          (the leg every 1 ms through ``recording.LegSubstepRecorder``, the pogo
                          every control step), played back to back (episode k starts one
                          control period after k-1 ended); the leg's or the pogo's blueprint.
                          The run's training curves stay in its own training.rrd
                          (``rerun <run>/training.rrd <out>/evaluation.rrd`` opens both)
  <out>/evaluation.json   per episode and mean: the env's own episode statistics
                          (``rollouts.episode_metrics``) plus, for the leg, jumps and hydraulic
                          energy and supply volume per jump, apex / landing errors against the
                          target, obstacles passed; for the pogo, apex, cumulative power and
                          apex per power; a run that learned its design (algo.design.learn)
                          is evaluated on that design, named under "design"

Keys (Hydra-style ``key=value``; values are parsed as YAML, e.g. lists ``[0.6,1.2]``):

  episodes=K        number of deterministic episodes (default 1; a progress bar for K > 1)
  out=DIR           output directory (default: the run directory of the checkpoint)
  seed=S            seed of the evaluation env (default: the run's seed + 10000, i.e. the env
                    stream training evaluated on, read from <run>/.hydra/config.yaml or
                    metrics.json; 10000 if neither says). Start states are deterministic, so the
                    seed rarely matters.
  progress=BOOL     show the progress bar (default true)
  record_every=N    leg: record the state every N physics substeps (default 2, i.e. 1 ms;
                    0: only at the decisions, every 50 ms); the pogo is recorded every step
  deployed=WHICH    actor, target or average: run TD3's actor, its Polyak average (the target
                    actor) or its slower average (runs trained with
                    algo.eval.deployed_policy=average)
                    (default: what the run deployed, its algo.eval.deployed_policy)
  task=NAME         evaluate on conf/task/NAME.yaml instead of the checkpoint's own task
  task.KEY=VALUE    override the task config, e.g. ``task.target=[0.6,1.2]``,
                    ``task.leg.servo.position_gain=40`` (setting ``task.target`` clears a preset)

A path without a checkpoint, a file that is not one of ours, or a task (override) whose
observation or action size differs from the policy's (a checkpoint from another task) stops with
a message naming the path or the value and exit status 2.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.config import (
    DEPLOYED_POLICIES,
    AlgoConfig,
    ConfigError,
    LegConfig,
    TaskConfig,
    load_task_config,
    to_algo_config,
    to_task_config,
)
from hydraulic_hop.config.perturb import perturbed_task
from hydraulic_hop.files import atomic_write_text
from hydraulic_hop.learn.checkpoint import CheckpointError, load_checkpoint, result_checkpoint
from hydraulic_hop.validation import UserError, unknown_name

__all__ = ["EvaluationError", "evaluate", "load_agent", "load_policy", "main", "parse_cli"]

EVAL_SEED_OFFSET = 10_000  # the same offset train.run_training gives its evaluation env
RECORDING_NAME = "evaluation"
_CHECKPOINT_KEYS = ("task", "algo", "observation_dim", "agent")
_CLI_KEYS = ("episodes", "out", "seed", "progress", "task", "record_every", "deployed")


class EvaluationError(UserError):
    """The checkpoint and the requested task do not fit together, or a bad argument."""


# ----------------------------------------------------------------------------------------------
# Loading


def _checkpoint_path(path: str | Path) -> Path:
    path = Path(path)
    return result_checkpoint(path) if path.is_dir() else path


def _task_config(ckpt: Mapping[str, Any], path: Path, task: str | None,
                 overrides: Mapping[str, Any]) -> TaskConfig:
    overrides = dict(overrides)
    if "target" in overrides and "preset" not in overrides:
        overrides["preset"] = None  # a preset would overwrite the target given here
    if task is not None:
        return load_task_config(task, overrides)  # ConfigError names an unknown task or key
    stored = _current_task(ckpt["task"], path)
    if not overrides:
        try:
            return to_task_config(stored)
        except ConfigError as err:
            raise CheckpointError(f"{str(path)!r}: the task config it stores is invalid: {err}"
                                  ) from err
    return to_task_config(stored, overrides)


def _current_task(task: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """``task`` less the leg's retired keys: oil_density, which nothing read, and the
    hydraulics' copy of the stroke, which must equal the model's (the one key now)."""
    task = copy.deepcopy(dict(task))
    hydraulics = (task.get("leg") or {}).get("hydraulics") or {}
    hydraulics.pop("oil_density", None)
    model = task["leg"].get("model", {}) if hydraulics else {}
    for old, key in (("stroke_min", "cylinder_min_length"), ("stroke_max", "cylinder_max_length")):
        if old in hydraulics and hydraulics.pop(old) != model.get(key, getattr(LegConfig, key)):
            raise CheckpointError(f"{str(path)!r} stores task.leg.hydraulics.{old} apart from "
                                  f"task.leg.model.{key}: this version has one key, the model's")
    return task


# Switches that training no longer has, each at the value that left it off: a checkpoint that
# stores one at that value was trained by a recipe this version still runs. Most predate the
# algo groups and are keys of the flat algo config those checkpoints store; a dotted one was
# retired from its group.
RETIRED_ALGO_SWITCHES = {"exploration_noise_final": None, "lr_final_fraction": None,
                         "lr_decay_start": 0.0, "random_prefix_probability": 0.0,
                         "action_search_critic": "first", "target_search_samples": 0,
                         "hindsight_goals": False, "optim.lr_final_fraction": 1.0}
RETIRED_ALGO_KEYS = ("random_prefix_max_steps",)  # read only by a retired switch


def _current_algo(algo: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """``algo`` less the retired switches; a switch that was on is an error naming it."""
    algo = copy.deepcopy(dict(algo))
    for key, off in RETIRED_ALGO_SWITCHES.items():
        group, _, name = key.rpartition(".")
        stored = algo.get(group) if group else algo
        if isinstance(stored, dict) and name in stored and stored.pop(name) != off:
            raise CheckpointError(f"{str(path)!r} was trained with algo.{key} on, a switch this "
                                  "version no longer has")
    for key in RETIRED_ALGO_KEYS:
        algo.pop(key, None)
    return algo


def _algo_config(ckpt: Mapping[str, Any], path: Path) -> AlgoConfig:
    """The checkpoint's algo config, in the grouped layout whichever it was saved in (a
    checkpoint from before the algo groups stores it flat: ``to_algo_config``)."""
    algo = _current_algo(ckpt["algo"], path)
    try:
        return to_algo_config(algo)
    except Exception as err:
        raise CheckpointError(f"{str(path)!r}: the algo config it stores is invalid: {err}"
                              ) from err


def _describe(task: str | None, overrides: Mapping[str, Any]) -> str:
    items = ([f"task={task}"] if task else []) + [f"task.{k}={v!r}" for k, v in
                                                   flatten_keys(overrides).items()]
    return ", ".join(items) if items else "its own task config"


def flatten_keys(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested mapping as {"a.b.c": value} (override and config keys as the CLI spells them)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out.update(flatten_keys(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def load_policy(checkpoint: str | Path, *, task: str | None = None,
                overrides: Mapping[str, Any] | None = None, seed: int | None = None,
                deployed: str | None = None):
    """``(task_config, env, actor, checkpoint_dict, checkpoint_path)``: :func:`load_agent`'s,
    with the agent's deployed actor in the agent's place."""
    task_cfg, env, agent, ckpt, path = load_agent(checkpoint, task=task, overrides=overrides,
                                                  seed=seed, deployed=deployed)
    return task_cfg, env, agent.deployed, ckpt, path


def load_agent(checkpoint: str | Path, *, task: str | None = None,
               overrides: Mapping[str, Any] | None = None, seed: int | None = None,
               deployed: str | None = None):
    """``(task_config, env, agent, checkpoint_dict, checkpoint_path)`` for ``checkpoint`` (a run
    dir or a ``checkpoint.pt``), on the checkpoint's task or ``task`` with nested ``overrides``
    of the task config (``{"target": [0.6, 1.2]}``). The env is seeded with ``seed``. The agent
    (a TD3Agent with the checkpoint's networks, critics included) deploys the run's deployed
    policy, or ``deployed`` ("actor", "target" or "average") of its checkpoint.

    Raises ``CheckpointError`` (missing, unreadable or incomplete checkpoint), ``ConfigError``
    (a bad override, naming it) or :class:`EvaluationError` (the task's observation or action
    size differs from the policy's).
    """
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.agent import TD3Agent

    path = _checkpoint_path(checkpoint)  # a run dir: its result checkpoint
    ckpt = load_checkpoint(path)
    missing = [k for k in _CHECKPOINT_KEYS if k not in ckpt]
    if missing:
        raise CheckpointError(f"{str(path)!r} lacks {missing}: not a training checkpoint")
    overrides = dict(overrides or {})
    task_cfg = _task_config(ckpt, path, task, overrides)
    algo = _algo_config(ckpt, path)
    if deployed is not None:
        if deployed not in DEPLOYED_POLICIES:
            raise EvaluationError(f"deployed={deployed!r} must be "
                                  f"{' or '.join(DEPLOYED_POLICIES)}")
        algo = dataclasses.replace(
            algo, eval=dataclasses.replace(algo.eval, deployed_policy=deployed))
    trained_on = ckpt["task"].get("name", "?") if isinstance(ckpt["task"], Mapping) else "?"
    design = ckpt.get("design")  # a learned design (algo.design.learn): the policy runs on it
    env = make_env_from_config(task_cfg, seed=seed, engine="batched" if design else "auto")
    if design:
        try:
            env.base_env.pin_levels(dict(design))
        except (ConfigError, TypeError, ValueError) as err:
            raise CheckpointError(f"{str(path)!r}: its learned design {design} does not fit "
                                  f"{task_cfg.name}: {err}") from err
    observation_dim = int(env.observation_spec["observation"].shape[-1])
    policy_dim = int(ckpt["observation_dim"])
    if observation_dim != policy_dim:
        raise EvaluationError(
            f"the policy in {str(path)!r} (trained on {trained_on}) takes {policy_dim} "
            f"observation values, but {task_cfg.name} with {_describe(task, overrides)} gives "
            f"{observation_dim}: a checkpoint from another task, or an override that changes "
            "the observation")
    agent = TD3Agent(env.action_spec_unbatched, policy_dim, algo)
    if algo.eval.deployed_policy == "average" and "deployed_average" not in ckpt["agent"]:
        trained = _algo_config(ckpt, path).eval.deployed_policy
        raise EvaluationError(f"deployed=average: {str(path)!r} has no averaged actor (its run "
                              f"trained with algo.eval.deployed_policy={trained})")
    try:
        agent.load_state_dict(ckpt["agent"])
    except (RuntimeError, KeyError, TypeError, ValueError) as err:
        action_dim = int(env.action_spec.shape[-1])
        raise EvaluationError(
            f"the agent state in {str(path)!r} (trained on {trained_on}) does not fit "
            f"{task_cfg.name} with {_describe(task, overrides)} (action size {action_dim}, "
            f"observation size {observation_dim}): {str(err).splitlines()[0]}") from err
    return task_cfg, env, agent, ckpt, path


def _run_seed(run_dir: Path) -> int | None:
    from omegaconf import OmegaConf

    hydra_cfg = run_dir / ".hydra" / "config.yaml"
    try:
        if hydra_cfg.is_file():
            seed = OmegaConf.load(hydra_cfg).get("seed")
            if seed is not None:
                return int(seed)
        summary = json.loads((run_dir / "metrics.json").read_text())
        if "seed" in summary:
            return int(summary["seed"])
    except (OSError, ValueError, TypeError):
        pass
    return None


# ----------------------------------------------------------------------------------------------
# Metrics


def _leg_extras(arrays: Mapping[str, np.ndarray], metrics: Mapping[str, Any], task_cfg: TaskConfig,
                target: Sequence[float]) -> dict[str, Any]:
    """Jumps, per-jump hydraulic figures, target errors, obstacles passed.

    Jumps are counted as rises of the decision-rate foot height above ``takeoff_height``, and
    at least one when the env saw a takeoff (its apex is only tracked after one): a hop that
    starts and ends between two decisions is seen by the env, not by the samples.
    """
    leg = task_cfg.leg
    height = arrays["foot_position"][:, 1]
    airborne = height > leg.takeoff_height
    jumps = int(np.count_nonzero(airborne[1:] & ~airborne[:-1]))
    if metrics["apex"] > leg.takeoff_height:
        jumps = max(jumps, 1)
    extras: dict[str, Any] = {
        "jumps": jumps,
        "hydraulic_energy_per_jump_j": metrics["hydraulic_energy_j"] / jumps if jumps else None,
        "supply_volume_per_jump_l": metrics["supply_volume_l"] / jumps if jumps else None,
    }
    target = list(target)  # the episode's own (drawn for each episode on leg_goal)
    if target:
        extras["target"] = [round(t, 6) for t in target]  # float32: 0.6 reads 0.6000000238
        extras["apex_error_m"] = metrics["apex"] - target[0]
    if len(target) > 1:
        extras["landing_error_m"] = metrics["landing_x"] - target[1]
    if leg.obstacles:
        reach = float(arrays["foot_position"][:, 0].max())
        extras["obstacles_passed"] = sum(1 for x, _, w in leg.obstacles if reach > x + w / 2)
        extras["obstacles"] = len(leg.obstacles)
    return extras


def _mean(episodes: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for key in episodes[0]:
        if isinstance(episodes[0][key], list):  # the episode's target: not averaged
            continue
        values = [float(ep[key]) for ep in episodes if isinstance(ep.get(key), (int, float, bool))
                  and ep.get(key) is not None]
        values = [v for v in values if math.isfinite(v)]
        out[key] = float(np.mean(values)) if values else None
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# ----------------------------------------------------------------------------------------------
# Evaluation


def evaluate(checkpoint: str | Path, *, episodes: int = 1, out: str | Path | None = None,
             seed: int | None = None, task: str | None = None,
             overrides: Mapping[str, Any] | None = None, progress: bool = True,
             record_every: int = 2, deployed: str | None = None) -> dict[str, Any]:
    """Run ``episodes`` deterministic episodes of the policy in ``checkpoint``; write
    ``<out>/evaluation.rrd`` and ``<out>/evaluation.json``; return what the JSON holds.

    ``overrides`` are nested task-config values; ``task`` picks another task config by name;
    ``seed=None`` takes the run's seed + 10000 (see the module docstring); ``record_every``:
    leg states are recorded every that many physics substeps (``recording.LegSubstepRecorder``,
    which leaves the episode bit-identical), 0 for the decision rate only; ``deployed``: see
    :func:`load_policy`.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise EvaluationError(f"episodes={episodes!r} must be a positive integer")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 0:
        raise EvaluationError(f"record_every={record_every!r} must be an integer >= 0")
    path = _checkpoint_path(checkpoint)
    if seed is None:
        run_seed = _run_seed(path.parent)
        seed = (run_seed or 0) + EVAL_SEED_OFFSET
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise EvaluationError(f"seed={seed!r} must be an integer in [0, 2**32)")
    overrides = dict(overrides or {})
    task_cfg, env, actor, ckpt, path = load_policy(path, task=task, overrides=overrides,
                                                   seed=seed, deployed=deployed)
    out_dir = path.parent if out is None else Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    leg = task_cfg.system == "leg"

    per_episode, arrays, targets = _run_episodes(env, actor, task_cfg, episodes, record_every,
                                                 progress)
    design = _design(ckpt, task_cfg)
    shown = task_cfg if design is None else perturbed_task(task_cfg, design["levels"])
    recording = _write_recording(out_dir, shown, arrays, targets, {
        "checkpoint": str(path), "seed": seed, "episodes": episodes, "task_override": task,
        "overrides": overrides, "task": asdict(task_cfg), "design": design}, per_episode)
    result = {
        "checkpoint": str(path),
        "task": task_cfg.name,
        "system": task_cfg.system,
        "target": list(task_cfg.target),
        "task_override": task,
        "overrides": flatten_keys(overrides),
        "deployed": deployed or _algo_config(ckpt, path).eval.deployed_policy,
        "seed": seed,
        "record_every": record_every if leg else None,
        "trained_frames": _plain(ckpt.get("frames")),
        "design": design,
        "episodes": episodes,
        "mean": _mean(per_episode),
        "per_episode": per_episode,
        "recording": str(recording),
    }
    json_path = out_dir / f"{RECORDING_NAME}.json"
    atomic_write_text(json_path, json.dumps(result, indent=2))
    result["json"] = str(json_path)
    return result


def _design(ckpt: Mapping[str, Any], task_cfg: TaskConfig) -> dict[str, Any] | None:
    """The checkpoint's learned design (algo.design.learn), its levels and physical values."""
    from hydraulic_hop.learn.design_search import design_parameters

    levels = ckpt.get("design")
    if not levels:
        return None
    return {"levels": dict(levels), **design_parameters(task_cfg, dict(levels))}


def _run_episodes(env, actor, task_cfg: TaskConfig, episodes: int, record_every: int,
                  progress: bool) -> tuple[list[dict[str, Any]], list[dict], list[list[float]]]:
    """Each episode's metrics, its arrays to record, and (the leg's) its target."""
    from tqdm.auto import tqdm

    from hydraulic_hop.learn.rollouts import (
        episode_metrics,
        episode_target,
        pogo_episode_arrays,
        run_episode,
    )
    from hydraulic_hop.recording import LegSubstepRecorder, leg_episode_arrays

    leg = task_cfg.system == "leg"
    per_episode: list[dict[str, Any]] = []
    arrays: list[dict[str, np.ndarray]] = []
    targets: list[list[float]] = []  # each leg episode's
    bar = tqdm(range(episodes), desc=f"evaluate {task_cfg.name}", unit="episode",
               disable=not progress or episodes == 1, dynamic_ncols=True)
    for _ in bar:
        substeps = None
        if leg and record_every:
            with LegSubstepRecorder(env, every=record_every) as recorder:
                rollout = run_episode(env, actor)
            substeps = recorder.arrays()
        else:
            rollout = run_episode(env, actor)
        metrics = episode_metrics(rollout, task_cfg)
        if leg:
            data = leg_episode_arrays(rollout, task_cfg.leg.decision_period, substeps=substeps)
            targets.append(episode_target(rollout, task_cfg))
            metrics.update(_leg_extras(data, metrics, task_cfg, targets[-1]))
        else:
            data = pogo_episode_arrays(rollout, task_cfg.pogo.control_timestep)
        arrays.append(data)
        per_episode.append({k: _plain(v) for k, v in metrics.items()})
        bar.set_postfix(apex=f"{metrics['apex']:.3f}", ret=f"{metrics['return']:.3f}")
    bar.close()
    return per_episode, arrays, targets


def _write_recording(out_dir: Path, task_cfg: TaskConfig, arrays: list[dict],
                     targets: list[list[float]], hparams: dict[str, Any],
                     metrics: list[dict] | None = None) -> Path:
    """evaluation.rrd: the episodes back to back, episode k one control period after k-1, each
    with its figures (``metrics``: the env's apex, landing, return) in the summary view."""
    from hydraulic_hop.recording import (
        LegGeometry,
        PogoGeometry,
        RerunLogger,
        default_blueprint,
        leg_view_eye,
        log_leg_episode,
        log_pogo_episode,
    )

    leg = task_cfg.system == "leg"
    if leg:
        geometry = LegGeometry.from_config(task_cfg.leg)
        blueprint = default_blueprint("eval", system="leg", eye=leg_view_eye(arrays, geometry))
        period = task_cfg.leg.decision_period
    else:
        blueprint = default_blueprint("eval", system="pogo")
        period = task_cfg.pogo.control_timestep

    with RerunLogger(RECORDING_NAME, str(out_dir), blueprint=blueprint) as logger:
        logger.log_hparams(hparams)
        offset = 0.0
        for i, data in enumerate(arrays):
            figures = None if metrics is None else metrics[i]
            if leg:
                log_leg_episode(logger, data, prefix="eval", geometry=geometry,
                                target=targets[i], time_offset=offset, metrics=figures)
            else:
                log_pogo_episode(logger, {**data, "time": data["time"] + offset}, prefix="eval",
                                 geometry=PogoGeometry.from_config(task_cfg.pogo),
                                 metrics=figures)
            offset += float(data["time"][-1]) + period
    return out_dir / f"{RECORDING_NAME}.rrd"


# ----------------------------------------------------------------------------------------------
# Command line


def _yaml_value(key: str, text: str) -> Any:
    from omegaconf import OmegaConf

    try:
        return OmegaConf.to_container(OmegaConf.from_dotlist([f"v={text}"]))["v"]
    except Exception as err:
        raise EvaluationError(f"{key}={text!r}: cannot parse the value: {err}") from err


def parse_cli(argv: Sequence[str]) -> dict[str, Any]:
    """``[path, key=value, ...]`` -> keyword arguments of :func:`evaluate` plus ``checkpoint``."""
    from omegaconf import OmegaConf

    args = list(argv)
    if not args or "=" in args[0] or args[0] in ("-h", "--help"):
        raise EvaluationError("usage: python -m hydraulic_hop.evaluate RUN_DIR_OR_CHECKPOINT "
                              "[episodes=K] [out=DIR] [seed=S] [progress=BOOL] "
                              "[deployed=actor|target|average] [task=NAME] "
                              "[task.KEY=VALUE ...]")
    kwargs: dict[str, Any] = {"checkpoint": args[0]}
    task_items: list[str] = []
    for item in args[1:]:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise EvaluationError(f"{item!r}: expected key=value after the checkpoint path")
        if key.startswith("task."):
            task_items.append(f"{key[len('task.'):]}={text}")
            continue
        if key not in _CLI_KEYS:
            raise EvaluationError(f"{item!r}: {unknown_name('key', key, _CLI_KEYS)}, and "
                                  "task.<key>")
        value = _yaml_value(key, text)
        if key in ("episodes", "seed", "record_every") and (isinstance(value, bool)
                                                             or not isinstance(value, int)):
            raise EvaluationError(f"{key}={text!r} must be an integer")
        if key == "progress" and not isinstance(value, bool):
            raise EvaluationError(f"progress={text!r} must be true or false")
        if key in ("out", "task", "deployed"):
            value = str(text)
        kwargs[key] = value
    try:
        kwargs["overrides"] = OmegaConf.to_container(OmegaConf.from_dotlist(task_items))
    except Exception as err:
        raise EvaluationError(f"cannot parse the task overrides {task_items}: {err}") from err
    return kwargs


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        kwargs = parse_cli(argv)
        result = evaluate(kwargs.pop("checkpoint"), **kwargs)
    except (CheckpointError, ConfigError, EvaluationError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    shown = {k: result[k] for k in ("task", "target", "episodes", "seed", "recording", "json")}
    print(json.dumps({**shown, "mean": result["mean"]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
