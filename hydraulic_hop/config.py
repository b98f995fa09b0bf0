"""Typed configuration schemas (Hydra structured configs) and their range checks.

Every number the simulation or the learner uses lives here or in conf/*.yaml, which fill these
schemas. Range checks run in ``__post_init__``, i.e. when a composed config is turned into these
dataclasses with ``OmegaConf.to_object``; a bad value fails with a ``ConfigError`` naming it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from omegaconf import MISSING, DictConfig, OmegaConf

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


class ConfigError(ValueError):
    """A configuration value is missing, unknown or out of range."""


def check_range(name: str, value: float, low: float = -math.inf, high: float = math.inf,
                *, low_open: bool = False, high_open: bool = False) -> None:
    """Raise ConfigError naming ``name`` unless ``low <(=) value <(=) high``."""
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high or (isinstance(value, float) and math.isnan(value)):
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ConfigError(f"{name}={value!r} is out of range {left}{low}, {high}{right}")


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name}={value!r} is not one of {list(choices)}")


# --------------------------------------------------------------------------------------------
# Pogo stick (DESIGN 1b, paper B)


@dataclass
class PogoConfig:
    rod_mass: float = 0.175  # kg, m_l
    actuator_mass: float = 1.003  # kg, m_a
    natural_frequency_hz: float = 11.13  # of the linear spring with the total mass
    damping_ratio: float = 0.01  # zeta; c = 2 zeta wn m_t
    spring: str = "linear"  # "linear" (k from the frequency) or "cubic" (MECC paper)
    cubic_stiffness: float = 2.0e5  # N/m^3, used when spring == "cubic"
    stroke: float = 0.025  # m, actuator travel along the rod
    actuator_speed_limit: float = 2.0  # m/s
    actuator_accel_limit: float = 10.0  # m/s^2; the action in [-1, 1] is scaled by this
    gravity: float = 9.81  # m/s^2
    physics_timestep: float = 0.0005  # s; spring and actuator forces are updated every substep
    control_timestep: float = 0.01  # s (100 Hz, paper B)
    max_steps: int = 500  # control steps per episode (5 s)
    # Drawing only: the equations treat rod and actuator as point masses.
    rod_length: float = 0.4  # m

    def __post_init__(self) -> None:
        for name in ("rod_mass", "actuator_mass", "natural_frequency_hz", "stroke",
                     "actuator_speed_limit", "actuator_accel_limit", "rod_length"):
            check_range(f"pogo.{name}", getattr(self, name), 0.0, low_open=True)
        check_range("pogo.damping_ratio", self.damping_ratio, 0.0, 2.0)
        check_range("pogo.cubic_stiffness", self.cubic_stiffness, 0.0, low_open=True)
        check_range("pogo.gravity", self.gravity, 0.0, 100.0)
        check_choice("pogo.spring", self.spring, ("linear", "cubic"))
        check_range("pogo.physics_timestep", self.physics_timestep, 1e-6, 0.01)
        check_range("pogo.control_timestep", self.control_timestep, self.physics_timestep, 1.0)
        ratio = self.control_timestep / self.physics_timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                f"pogo.control_timestep={self.control_timestep} must be a whole multiple of "
                f"pogo.physics_timestep={self.physics_timestep}")
        check_range("pogo.max_steps", self.max_steps, 1, 10**7)

    @property
    def total_mass(self) -> float:
        return self.rod_mass + self.actuator_mass

    @property
    def stiffness(self) -> float:
        """Linear spring constant k = m_t (2 pi f)^2 (about 5761 N/m)."""
        return self.total_mass * (2.0 * math.pi * self.natural_frequency_hz) ** 2

    @property
    def damping(self) -> float:
        """c = 2 zeta wn m_t."""
        return 2.0 * self.damping_ratio * 2.0 * math.pi * self.natural_frequency_hz * self.total_mass

    @property
    def static_deflection(self) -> float:
        """Spring compression at rest (positive number, m): m_t g / k, or cube root for cubic."""
        weight = self.total_mass * self.gravity
        if self.spring == "linear":
            return weight / self.stiffness
        return (weight / self.cubic_stiffness) ** (1.0 / 3.0)


@dataclass
class RewardConfig:
    """Paper B's two rewards, both normalised and clipped to [clip_low, clip_high]."""

    kind: str = "height"  # "height": (x - x_min)/(x_max - x_min); "efficiency": e_t / e_max
    height_min: float = 0.0  # m; the ground: reward is earned only in flight
    height_max: float = 0.05  # m, height that earns full reward
    efficiency_min: float = 0.0  # m / W (paper B: e_min = 0)
    efficiency_max: float = 0.002  # paper B: e_max = 0.002
    clip_low: float = 0.0
    clip_high: float = 1.0

    def __post_init__(self) -> None:
        check_choice("task.reward.kind", self.kind, ("height", "efficiency"))
        if self.height_min >= self.height_max:
            raise ConfigError(f"task.reward.height_min={self.height_min} must be below "
                              f"task.reward.height_max={self.height_max}")
        if self.efficiency_min >= self.efficiency_max:
            raise ConfigError(f"task.reward.efficiency_max={self.efficiency_max} must exceed "
                              f"task.reward.efficiency_min={self.efficiency_min}")
        if self.clip_low >= self.clip_high:
            raise ConfigError(f"task.reward.clip_high={self.clip_high} must exceed "
                              f"task.reward.clip_low={self.clip_low}")


@dataclass
class TaskConfig:
    name: str = MISSING
    system: str = "pogo"
    jumps: int = 1  # landings that end the episode: 1 single jump, 2 stutter jump
    reward: RewardConfig = field(default_factory=RewardConfig)
    pogo: PogoConfig = field(default_factory=PogoConfig)
    # Observation scales (physical units per unit of network input); the policy sees obs / scale.
    observation_scale: list[float] = field(default_factory=lambda: [0.01, 0.5, 0.0125, 0.5])

    def __post_init__(self) -> None:
        check_choice("task.system", self.system, ("pogo",))
        check_range("task.jumps", self.jumps, 1, 10)
        if len(self.observation_scale) != 4 or min(self.observation_scale) <= 0:
            raise ConfigError(f"task.observation_scale={self.observation_scale} must be 4 "
                              "positive numbers (height, height velocity, actuator position, "
                              "actuator velocity)")


# --------------------------------------------------------------------------------------------
# Learner, logging, run


@dataclass
class AlgoConfig:
    name: str = "td3"
    total_frames: int = 10_000
    frames_per_batch: int = 100  # env steps collected between rounds of updates
    init_random_frames: int = 2_000  # uniform random actions before learning starts
    updates_per_batch: int = 100  # gradient steps per collected batch (update-to-data 1)
    buffer_size: int = 500_000
    batch_size: int = 100
    gamma: float = 0.99
    tau: float = 0.005  # soft target update
    # 1e-4, not the papers' 1e-3: at 1e-3 the tanh actor saturates at +1 within a few thousand
    # steps and freezes in an 8.5 mm hop; at 1e-4 it reaches 20 mm (README, "Results").
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    policy_delay: int = 2
    exploration_noise: float = 0.1  # std of Gaussian noise on the normalised action
    target_policy_noise: float = 0.2
    target_noise_clip: float = 0.5
    hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    eval_every_frames: int = 1_000
    eval_episodes: int = 1

    def __post_init__(self) -> None:
        check_choice("algo.name", self.name, ("td3",))
        for name in ("total_frames", "frames_per_batch", "buffer_size", "batch_size",
                     "eval_every_frames", "eval_episodes", "policy_delay"):
            check_range(f"algo.{name}", getattr(self, name), 1, 10**9)
        check_range("algo.init_random_frames", self.init_random_frames, 0, 10**9)
        check_range("algo.updates_per_batch", self.updates_per_batch, 0, 10**6)
        check_range("algo.gamma", self.gamma, 0.0, 1.0, high_open=True)
        check_range("algo.tau", self.tau, 0.0, 1.0, low_open=True)
        for name in ("actor_lr", "critic_lr"):
            check_range(f"algo.{name}", getattr(self, name), 0.0, 1.0, low_open=True)
        for name in ("exploration_noise", "target_policy_noise", "target_noise_clip"):
            check_range(f"algo.{name}", getattr(self, name), 0.0, 10.0)
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ConfigError(f"algo.hidden_sizes={self.hidden_sizes} must be positive widths")


@dataclass
class LoggerConfig:
    kind: str = "rerun"  # "rerun" (default, writes <run>/<name>.rrd) or "csv" (TorchRL's)
    flush_every: int = 50  # scalars between flushes of the recording to disk

    def __post_init__(self) -> None:
        check_choice("logger.kind", self.kind, ("rerun", "csv"))
        check_range("logger.flush_every", self.flush_every, 1, 10**6)


@dataclass
class TrainConfig:
    task: TaskConfig = field(default_factory=TaskConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    seed: int = 0
    device: str = "cpu"
    torch_threads: int = 1  # the networks are tiny: more threads only add overhead
    progress: bool = True  # show a progress bar

    def __post_init__(self) -> None:
        check_range("seed", self.seed, 0, 2**32 - 1)
        check_range("torch_threads", self.torch_threads, 1, 256)


def register_configs() -> None:
    """Make the schemas known to Hydra (conf/config.yaml lists ``train_schema`` first)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)


def load_task_config(task: str, overrides: dict[str, Any] | None = None) -> TaskConfig:
    """Compose ``conf/task/<task>.yaml`` onto the schema, apply nested ``overrides``, validate."""
    path = CONF_DIR / "task" / f"{task}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml"))
        raise ConfigError(f"unknown task {task!r}; known tasks: {known}")
    return to_task_config(OmegaConf.load(path), overrides)


def to_task_config(node: DictConfig | dict, overrides: dict[str, Any] | None = None) -> TaskConfig:
    """Validate a task config node (from Hydra or a file) into a ``TaskConfig``."""
    schema = OmegaConf.structured(TaskConfig)
    try:
        merged = OmegaConf.merge(schema, node, OmegaConf.create(overrides or {}))
        return OmegaConf.to_object(merged)
    except ConfigError:
        raise
    except Exception as err:  # omegaconf's errors name the key; re-raise as ours
        raise ConfigError(f"invalid task config: {err}") from err
