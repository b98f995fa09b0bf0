"""``make_env``: a task name -> the dm_control task wrapped as a TorchRL env with its transforms.

Engines: one env is the dm_control task in TorchRL's DMControlWrapper (the reference: recordings,
evaluation and tests reach its physics); several (``num_envs`` > 1) are one ``BatchedEnv``
(batched.py) that steps all N simulations per call and emits exactly the same values. The fast
single env is ``engine="batched"`` with ``num_envs=1``: the engines' Python-float path, the same
values as the dm task, ~3x (pogo) and ~7x (leg) DMControlWrapper's steps/s (bench.py). It is not
the N = 1 default because it has no dm_control Physics to reach: recording.LegSubstepRecorder
(evaluate.py, train.py's recorded episodes) hooks HydraulicLegPhysics.on_substep and tests
drive ``env.base_env._env.physics`` directly, so ``engine="auto"`` keeps dm_control at N = 1.

Transform stack for the leg tasks (docs/design.md, 3, 5), in order:
  QuinticActionDecoder     the policy's [-1, 1]^4 action -> the quintic segment the env tracks
  TaskSignals              (signals.py) in one pass:
                           float64 signals -> float32 (the decoder re-reads them in float64);
                           LegJumpReward: paper A's R1 (or R1*) + R2 + R3 [+ goal term], each in
                           the tensordict;
                           "observation" = S = foot position, velocity, cylinder velocities [+
                           task context + reference position and velocity, unless
                           task.leg.bare_state] [+ the apex so far, with
                           task.leg.observe_apex] / the configured position and velocity scales
                           [+ the episode's randomized levels, with task.randomize.observe]
  StepCounter, RewardSum
Transform stack for the pogo tasks, in order:
  TaskSignals              dm_control's float64 signals -> float32; paper B's height or
                           efficiency reward (task.reward.kind); "observation" = the signals
                           task.observation names (paper B's: height, height velocity, actuator
                           position, velocity) / task.observation_scale, so the networks see
                           O(1) inputs
  StepCounter, RewardSum   episode length and return, for logging
Both stacks, after TaskSignals, when the config sets a level or randomizes it per episode
(task.observation_noise, task.action_delay, task.randomize; disturbances.py):
  ObservationNoise         Gaussian noise on "observation" (written by TaskSignals just before)
  ActionDelay              the policy's normalised action applied that many steps late (the
                           leg: LegActionDelay, acting before the decoder builds the segment)
                           [+ the actions still on their way appended to "observation", with
                           task.observed_pending_actions]
A guided pogo (task.residual, config/guide.py) then adds
  ResidualCommand          the optimizer's command at the row's step count plus the policy's
                           scaled action (residual.py), before any delay: it is the policy's
Both stacks end with ActionGuard (actions.py): a non-finite action raises ValueError naming it
and its env, a finite one outside the action spec is clipped to it.
TaskSignals gives what DoubleToFloat, the reward transform, CatTensors and ObservationNorm gave,
bit for bit, at a fraction of their per-step cost. The physical signals (height, power,
cumulative_power, apex, ...) stay in the tensordict.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torchrl.envs import (
    DMControlWrapper,
    EnvBase,
    RewardSum,
    SerialEnv,
    StepCounter,
    TransformedEnv,
)

from hydraulic_hop.config import LEG_TARGET_SIZES, TaskConfig, load_task_config
from hydraulic_hop.config.perturb import randomized_axes
from hydraulic_hop.envs.actions import ActionGuard
from hydraulic_hop.envs.disturbances import ActionDelay, LegActionDelay, ObservationNoise
from hydraulic_hop.envs.residual import ResidualCommand
from hydraulic_hop.envs.signals import TaskSignals
from hydraulic_hop.tasks.decoder import QuinticActionDecoder
from hydraulic_hop.tasks.leg import make_leg_environment
from hydraulic_hop.tasks.pogo import LEVELS_KEY, make_pogo_environment
from hydraulic_hop.tasks.rewards import LegJumpReward, pogo_reward_transform
from hydraulic_hop.validation import ConfigError

# Paper A's S = [x, z, vx, vz, v_a1, v_a2], then the task context and the current reference.
LEG_STATE_KEYS = ["foot_position", "foot_velocity", "cylinder_velocity"]
LEG_EXTRA_KEYS = ["context", "reference_position", "reference_velocity"]


def _base_env(cfg: TaskConfig, seed: int | None, training: bool) -> EnvBase:
    if cfg.system == "leg":
        return DMControlWrapper(make_leg_environment(cfg, seed=seed,
                                                     training=training))
    return DMControlWrapper(make_pogo_environment(cfg.pogo, cfg.jumps, seed=seed, task=cfg))


def _leg_transforms(env: TransformedEnv, cfg: TaskConfig) -> None:
    """Decoder, then float32, paper A's reward and the policy's observation (docs/design.md, 3):
    with task.randomize.observe, the episode's randomized levels last (already O(1), as the
    pogo's)."""
    leg = cfg.leg
    env.append_transform(QuinticActionDecoder(leg.action_low, leg.action_high,
                                              leg.decision_period))
    float_keys = [k for k, spec in env.base_env.observation_spec.items()
                  if spec.dtype == torch.float64]
    reward = LegJumpReward(leg.k1, leg.k2, leg.k3, leg.k1_star, leg.height_term,
                           leg.use_distance_term,
                           target_size=LEG_TARGET_SIZES.get(cfg.name, 0),
                           close_shaping=leg.close_shaping, goal_weight=leg.goal_weight,
                           overshoot_penalty=leg.overshoot_penalty,
                           overshoot_margin=leg.overshoot_margin,
                           overshoot_reset=leg.overshoot_reset,
                           fall_penalty=leg.fall_penalty,
                           collision_penalty=leg.collision_penalty,
                           landing_weight=leg.landing_weight)
    keys = LEG_STATE_KEYS + ([] if leg.bare_state else LEG_EXTRA_KEYS)
    if leg.observe_apex and not leg.bare_state:
        keys = keys + ["apex"]
    sizes = {k: env.observation_spec[k].shape[-1] for k in keys}
    unit = {"foot_position": leg.position_scale, "foot_velocity": leg.velocity_scale,
            "cylinder_velocity": leg.cylinder_velocity_scale, "context": leg.position_scale,
            "reference_position": leg.position_scale, "reference_velocity": leg.velocity_scale,
            "apex": leg.position_scale}
    if cfg.randomize.observe and randomized_axes(cfg.randomize):
        keys.append(LEVELS_KEY)
        sizes[LEVELS_KEY] = len(randomized_axes(cfg.randomize))
        unit[LEVELS_KEY] = 1.0
    scale = torch.cat([torch.full((sizes[k],), unit[k]) for k in keys])
    env.append_transform(TaskSignals(reward, keys, scale, in_keys=float_keys + ["reward"]))


def _pogo_transforms(env: TransformedEnv, cfg: TaskConfig) -> None:
    """float32, paper B's reward and the policy's observation: task.observation's signals and,
    with task.randomize.observe, the episode's randomized levels (already O(1): each over the
    largest magnitude of its range)."""
    keys, scales = list(cfg.observation), list(cfg.observation_scale)
    if cfg.randomize.observe and randomized_axes(cfg.randomize):
        keys.append(LEVELS_KEY)
        scales += [1.0] * len(randomized_axes(cfg.randomize))
    env.append_transform(TaskSignals(pogo_reward_transform(cfg.reward), keys,
                                     torch.tensor(scales, dtype=torch.float32)))


def _disturbance_transforms(env: TransformedEnv, cfg: TaskConfig, longest_delay: int) -> None:
    """The world not being the model (disturbances.py), there only when a level is set or may be
    drawn per episode: at level 0 the stack, and so every value, is the undisturbed one."""
    randomize = cfg.randomize
    if cfg.observation_noise or randomize.observation_noise:
        env.append_transform(ObservationNoise(cfg.observation_noise))
    if cfg.action_delay or randomize.delay:
        max_delay = max(cfg.delay_limit, cfg.action_delay + longest_delay)
        slots = cfg.observed_pending_actions
        if cfg.system == "leg":
            env.append_transform(LegActionDelay(cfg.action_delay, max_delay,
                                                cfg.leg.action_low, cfg.leg.action_high, slots))
        else:
            env.append_transform(ActionDelay(cfg.action_delay, max_delay, slots))


class TaskEnv(TransformedEnv):
    """The TransformedEnv of a task: ``set_seed`` seeds its base env, as TorchRL's does, and the
    observation noise, whose stream TorchRL would leave unseeded; ``runtime_state`` holds the
    batched base env's and the disturbances' (learn/resume.py continues a run from it)."""

    def _disturbances(self) -> list:
        return [t for t in self.transform if isinstance(t, (ObservationNoise, ActionDelay))]

    def runtime_state(self) -> dict:
        return {"base": self.base_env.runtime_state(),
                "disturbances": [t.runtime_state() for t in self._disturbances()]}

    def set_runtime_state(self, state: dict) -> None:
        if "base" not in state:  # a resume point from before the disturbances: the base's own
            state = {"base": state, "disturbances": []}
        self.base_env.set_runtime_state(state["base"])
        for transform, saved in zip(self._disturbances(), state["disturbances"], strict=True):
            transform.set_runtime_state(saved)

    def set_seed(self, seed: int | None = None, static_seed: bool = False) -> int | None:
        for transform in self.transform:
            if isinstance(transform, ObservationNoise):
                transform.set_seed(seed)
        return super().set_seed(seed, static_seed=static_seed)


def _batched_env(cfg: TaskConfig, num_envs: int, seed: int | None,
                 training: bool) -> EnvBase:
    from hydraulic_hop.envs.batched import BatchedEnv

    if cfg.system == "leg":
        from hydraulic_hop.envs.leg_engine import LegEngine

        engine = LegEngine(cfg, num_envs, training=training)
    else:
        from hydraulic_hop.envs.pogo_engine import PogoEngine

        engine = PogoEngine(cfg.pogo, cfg.jumps, num_envs, task=cfg, training=training)
    return BatchedEnv(engine, seed=seed)


ENGINES = ("auto", "batched", "dm")


def make_env_from_config(cfg: TaskConfig, *, num_envs: int = 1, seed: int | None = None,
                         engine: str = "auto", training: bool = False,
                         longest_delay: int = 0) -> TransformedEnv:
    """Build the env for an already validated ``TaskConfig`` (what Hydra runs use).

    ``engine``: "dm" wraps the dm_control task (DMControlWrapper; N > 1 as a SerialEnv),
    "batched" steps all N simulations together (batched.py; same values, much faster, at N = 1
    too: its Python-float path), "auto" (default) is "dm" for one env -- the reference, whose
    physics recordings and tests reach through ``env.base_env._env.physics`` -- and "batched"
    for several. ``training``: the env that collects training data, whose leg episodes start
    where ``task.leg.start_ranges`` says and draw targets within ``task.leg.target_jitter``
    (curricula) or, on leg_goal, from ``task.training_range``; otherwise every one starts at 0
    at the task's target (or a draw from ``task.target_range``). ``longest_delay``: the
    longest per-episode delay level the env must take beyond ``task.randomize.delay``'s (the
    robustness command pins a policy that observes its levels past the range it trained on).
    """
    if not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} must be a positive integer")
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r} must be one of {ENGINES}")
    if engine == "auto":
        engine = "dm" if num_envs == 1 else "batched"
    if training and engine == "dm" and randomized_axes(cfg.randomize):
        # the dm task runs one fixed model; the draws are the batched engine's
        # (randomization.py), so training on it would silently run the nominal model
        raise ConfigError(f"task.randomize draws {', '.join(randomized_axes(cfg.randomize))} "
                          "per episode only in the batched engine: set env.engine=batched, "
                          f"not {engine!r}")
    if training and engine == "dm" and cfg.leg is not None and cfg.leg.course == "random":
        raise ConfigError("task.leg.course=random draws a course per episode only in the "
                          f"batched engine: set env.engine=batched, not {engine!r}")
    if engine == "batched":
        base = _batched_env(cfg, num_envs, seed, training)
    elif num_envs == 1:
        base = _base_env(cfg, seed, training)
    else:
        base = SerialEnv(num_envs, [lambda i=i: _base_env(cfg, None if seed is None else seed + i,
                                                          training)
                                    for i in range(num_envs)])
    env = TaskEnv(base)
    (_leg_transforms if cfg.system == "leg" else _pogo_transforms)(env, cfg)
    _disturbance_transforms(env, cfg, longest_delay)
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    if cfg.residual.enabled:  # the policy's correction, before any delay: it is the policy's
        env.append_transform(ResidualCommand(cfg.residual.command, cfg.residual.scale))
    spec = env.action_spec_unbatched
    env.append_transform(ActionGuard(spec.space.low, spec.space.high))  # last: acts first
    if seed is not None:
        env.set_seed(seed)
    env.task_config = cfg
    return env


def make_env(task: str, *, num_envs: int = 1, seed: int | None = None, engine: str = "auto",
             **overrides: Any) -> TransformedEnv:
    """The TorchRL env of ``task`` (a name from conf/task/) with its full transform stack.

    ``overrides`` are nested config values, e.g. ``make_env("pogo_single",
    reward={"kind": "efficiency"}, pogo={"damping_ratio": 0.0})``; unknown names or values out of
    range raise ``ConfigError`` naming them. ``engine``: see ``make_env_from_config``.
    """
    return make_env_from_config(load_task_config(task, overrides), num_envs=num_envs, seed=seed,
                                engine=engine)


def pin_targets(env: TransformedEnv, targets) -> None:
    """Every later episode of ``env`` (a leg env from ``make_env``) gets these targets: one
    [h, d] for all its simulations or one row per simulation; None goes back to the task's own
    rule (leg_goal: a target drawn per episode). An evaluation grid pins each of its points."""
    base = env.base_env
    if isinstance(base, DMControlWrapper):
        per_env = [base._env.task.targets]
    elif hasattr(base, "engine") and hasattr(base.engine, "targets"):
        per_env = base.engine.targets
    else:
        raise TypeError(f"pin_targets needs a leg env (dm or batched engine), got {type(base)}")
    if targets is None:
        rows = [None] * len(per_env)
    else:
        rows = np.atleast_2d(np.asarray(targets, dtype=np.float64))
        if len(rows) == 1:
            rows = np.repeat(rows, len(per_env), axis=0)
    if len(rows) != len(per_env):
        raise ValueError(f"pin_targets got {len(rows)} targets for {len(per_env)} simulations")
    for episode_targets, row in zip(per_env, rows):
        episode_targets.pin(row)
