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

from hydraulic_hop.physics.hydraulics import HydraulicConfig
from hydraulic_hop.physics.leg_model import LegConfig
from hydraulic_hop.validation import ConfigError, check_choice, check_range

__all__ = ["ConfigError", "check_choice", "check_range", "HydraulicConfig", "LegConfig"]

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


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
class ServoConfig:
    """Cylinder position servo with velocity feed-forward: u = kp (l_ref - l) + kff l_ref'."""

    # Below the leg's hydraulic resonance (about 14 Hz with the link inertia reflected through
    # 20-36 mm moment arms): kp = 300 oscillates, kp = 30 settles in about 0.15 s.
    position_gain: float = 30.0  # valve command per metre of cylinder-length error
    velocity_feedforward: float = 1.0  # valve command per m/s of reference cylinder rate

    def __post_init__(self) -> None:
        check_range("task.leg.servo.position_gain", self.position_gain, 0.0, 1e5, low_open=True)
        check_range("task.leg.servo.velocity_feedforward", self.velocity_feedforward, 0.0, 100.0)


def _scaled_hydraulics() -> HydraulicConfig:
    # HyQ's class (bore 16 mm, 7.5 L/min valve) lifts the foot only 0.39 m in the scripted jump:
    # the valve and then the relief pressure cap the push. A 20 mm bore and a 30 L/min valve
    # (same 16 MPa supply) reach 0.98 m, so every target of DESIGN 2 is physically reachable.
    # Relief and anti-cavitation valves grow with the 4x valve: at HyQ's sizes landing impacts
    # still drove chambers to the 0 and 24 MPa safety clip.
    return HydraulicConfig(bore=0.020, rated_flow=30.0 / 60000.0, relief_conductance=5e-10,
                           anticavitation_conductance=4e-8)


@dataclass
class LegTaskConfig:
    """The hydraulic leg, its hydraulics and servos, the decoder ranges and paper A's rewards."""

    model: LegConfig = field(default_factory=LegConfig)
    hydraulics: HydraulicConfig = field(default_factory=_scaled_hydraulics)
    servo: ServoConfig = field(default_factory=ServoConfig)
    decision_period: float = 0.05  # s, one quintic segment per decision
    max_decisions: int = 40  # 2 s
    settle_time: float = 0.3  # s of holding the stance before the first decision
    # Decoder ranges of paper A's action [x_end, z_end, v_end1, v_end2] (foot relative to the
    # hip: m, m, m/s, m/s); -1 maps to low, +1 to high.
    action_low: list[float] = field(default_factory=lambda: [-0.40, -0.68, -4.0, -4.0])
    action_high: list[float] = field(default_factory=lambda: [0.40, -0.30, 4.0, 4.0])
    # Paper A's reward coefficients: R1 = k1 dz, R2 = k2 dx, R3 = k3 (q1 + q2), R1* = k1* z.
    k1: float = 10.0
    k2: float = 10.0
    k3: float = -0.5  # per L/s of summed supply flow (mean over the decision period)
    k1_star: float = -2.0
    height_term: str = "delta"  # "delta": R1 (leg_jump, leg_distance); "absolute": R1*
    use_distance_term: bool = False  # R2
    # Paper A's R1 + R2 telescope to 0 height reward for a landed jump but pay k1 (h + 0.05) for
    # triggering the overshoot reset (rewards.LegJumpReward). Both off is paper A as printed.
    close_shaping: bool = False  # at the episode's end R1, R2 pay -(k1 z + k2 x): pure shaping
    goal_weight: float = 0.0  # <= 0, per m of |apex - h| (+ |x_end - d|), paid at the end
    overshoot_penalty: float = 0.0  # <= 0, paid when the overshoot reset ends the episode
    overshoot_margin: float = 0.05  # m, paper A's reset rule z > h + 0.05 (x > d + 0.05)
    overshoot_reset: bool = True  # False: no reset, a jump flies on to its landing
    success_tolerance: float = 0.05  # m, apex and landing within this of the target
    takeoff_height: float = 0.005  # m of foot clearance that counts as leaving the ground
    fall_hip_height: float = 0.2  # m, the hip below this is a fall
    # Obstacles: [x, height, width] boxes (m); the course ends at course_end.
    obstacles: list[list[float]] = field(default_factory=list)
    course_end: float = 0.0
    bare_state: bool = False  # True: the policy sees exactly paper A's S, no task context
    # Observation scales: positions, velocities, cylinder velocities (m, m/s, m/s).
    position_scale: float = 0.5
    velocity_scale: float = 3.0
    cylinder_velocity_scale: float = 0.5

    def __post_init__(self) -> None:
        check_range("task.leg.decision_period", self.decision_period,
                    self.model.physics_timestep, 1.0)
        ratio = self.decision_period / self.model.physics_timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(f"task.leg.decision_period={self.decision_period} must be a whole "
                              f"multiple of the physics timestep {self.model.physics_timestep}")
        check_range("task.leg.max_decisions", self.max_decisions, 1, 10**6)
        check_range("task.leg.settle_time", self.settle_time, 0.0, 10.0)
        if len(self.action_low) != 4 or len(self.action_high) != 4 or any(
                lo >= hi for lo, hi in zip(self.action_low, self.action_high)):
            raise ConfigError(f"task.leg.action_low={self.action_low} and task.leg.action_high="
                              f"{self.action_high} must be 4 values each with low < high")
        check_choice("task.leg.height_term", self.height_term, ("delta", "absolute"))
        check_range("task.leg.goal_weight", self.goal_weight, -1e3, 0.0)
        check_range("task.leg.overshoot_penalty", self.overshoot_penalty, -1e3, 0.0)
        if ((self.close_shaping or self.goal_weight or self.overshoot_penalty)
                and self.height_term != "delta"):
            raise ConfigError("task.leg.close_shaping, goal_weight and overshoot_penalty need "
                              f"height_term='delta', not {self.height_term!r}")
        for name in ("overshoot_margin", "success_tolerance", "takeoff_height"):
            check_range(f"task.leg.{name}", getattr(self, name), 0.0, 1.0, low_open=True)
        for i, box in enumerate(self.obstacles):
            if len(box) != 3 or box[1] <= 0 or box[2] <= 0:
                raise ConfigError(f"task.leg.obstacles[{i}]={box} must be [x, height, width] "
                                  "with positive height and width")


@dataclass
class TaskConfig:
    name: str = MISSING
    system: str = "pogo"
    jumps: int = 1  # pogo: landings that end the episode: 1 single jump, 2 stutter jump
    reward: RewardConfig = field(default_factory=RewardConfig)
    pogo: Optional[PogoConfig] = None
    # Pogo observation scales (height, height velocity, actuator position, actuator velocity);
    # the policy sees obs / scale.
    observation_scale: list[float] = field(default_factory=lambda: [0.01, 0.5, 0.0125, 0.5])
    leg: Optional[LegTaskConfig] = None
    # Leg targets: [h] (leg_jump) or [h, d] (leg_distance), m; or a preset name from ``presets``.
    target: list[float] = field(default_factory=list)
    preset: Optional[str] = None
    presets: dict[str, list[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_choice("task.system", self.system, ("pogo", "leg"))
        if self.system == "pogo":
            self.pogo = self.pogo or PogoConfig()
            check_range("task.jumps", self.jumps, 1, 10)
            if len(self.observation_scale) != 4 or min(self.observation_scale) <= 0:
                raise ConfigError(f"task.observation_scale={self.observation_scale} must be 4 "
                                  "positive numbers (height, height velocity, actuator position, "
                                  "actuator velocity)")
            return
        self.leg = self.leg or LegTaskConfig()
        if self.preset is not None:
            if self.preset not in self.presets:
                raise ConfigError(f"task.preset={self.preset!r} is not one of "
                                  f"{sorted(self.presets)}")
            self.target = list(self.presets[self.preset])
        needed = {"leg_jump": 1, "leg_distance": 2}.get(self.name, 0)
        if len(self.target) < needed:
            raise ConfigError(f"task.target={self.target} needs {needed} value(s) for {self.name}")
        for i, value in enumerate(self.target):
            check_range(f"task.target[{i}]", value, 0.0, 5.0, low_open=True)


# --------------------------------------------------------------------------------------------
# Learner, logging, run


@dataclass
class ScriptedJumpConfig:
    """Paper A's stance (push) and swing (flight) formulas as a jump; see scripted.py."""

    push_time: float = 0.15  # s
    push_depth: float = -0.66  # m, foot z relative to the hip at the end of the push
    push_x: float = 0.0  # m, foot x relative to the hip at the end of the push (< 0: forward jump)
    swing_time: float = 0.30  # s
    swing_peak: float = -0.40  # m, z_p: the retracted foot in flight
    landing_x: float = 0.0  # m
    landing_z: float = -0.55  # m

    def __post_init__(self) -> None:
        check_range("algo.scripted.push_time", self.push_time, 0.0, 2.0, low_open=True)
        check_range("algo.scripted.swing_time", self.swing_time, 0.0, 2.0, low_open=True)
        for name in ("push_depth", "swing_peak", "landing_z"):
            check_range(f"algo.scripted.{name}", getattr(self, name), -0.7, -0.3)


@dataclass
class AlgoConfig:
    name: str = "td3"  # "td3", or "scripted": run the scripted jump, no learning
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
    # Weight of mean(pre-tanh activation^2) added to the actor loss. While the critic is still
    # flat, Adam walks the actor into tanh saturation, where its gradient vanishes for good:
    # without it pogo seeds 1 and 2 froze in a 1.5 mm hop, with 0.01 they reach 16-18 mm.
    actor_preactivation_penalty: float = 0.01
    eval_every_frames: int = 1_000
    eval_episodes: int = 1

    scripted: ScriptedJumpConfig = field(default_factory=ScriptedJumpConfig)

    def __post_init__(self) -> None:
        check_choice("algo.name", self.name, ("td3", "scripted"))
        for name in ("total_frames", "frames_per_batch", "buffer_size", "batch_size",
                     "eval_every_frames", "eval_episodes", "policy_delay"):
            check_range(f"algo.{name}", getattr(self, name), 1, 10**9)
        check_range("algo.init_random_frames", self.init_random_frames, 0, 10**9)
        check_range("algo.updates_per_batch", self.updates_per_batch, 0, 10**6)
        check_range("algo.gamma", self.gamma, 0.0, 1.0, high_open=True)
        check_range("algo.tau", self.tau, 0.0, 1.0, low_open=True)
        for name in ("actor_lr", "critic_lr"):
            check_range(f"algo.{name}", getattr(self, name), 0.0, 1.0, low_open=True)
        for name in ("exploration_noise", "target_policy_noise", "target_noise_clip",
                     "actor_preactivation_penalty"):
            check_range(f"algo.{name}", getattr(self, name), 0.0, 10.0)
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ConfigError(f"algo.hidden_sizes={self.hidden_sizes} must be positive widths")


@dataclass
class LoggerConfig:
    # "rerun" (default: scalars into <run>/<task>.rrd) or TorchRL's own "csv", "tensorboard",
    # "wandb" (offline) for the scalars; episodes always go to the .rrd.
    kind: str = "rerun"
    flush_every: int = 50  # scalars between flushes of the recording to disk

    def __post_init__(self) -> None:
        check_choice("logger.kind", self.kind, ("rerun", "csv", "tensorboard", "wandb"))
        check_range("logger.flush_every", self.flush_every, 1, 10**6)


@dataclass
class EnvConfig:
    """How training steps its simulations (evaluation always uses one dm_control env)."""

    num_envs: int = 1  # simulations stepped together; each collected batch is split across them
    # "batched" (batched.py: N simulations per step, Python floats at N=1) or "dm" (the
    # dm_control reference); identical numbers (tests/test_batched.py); batched is faster (bench.py).
    # "auto" is make_env's default: dm for one env, batched for more.
    engine: str = "batched"

    def __post_init__(self) -> None:
        check_range("env.num_envs", self.num_envs, 1, 4096)
        check_choice("env.engine", self.engine, ("auto", "batched", "dm"))


@dataclass
class TrainConfig:
    task: TaskConfig = field(default_factory=TaskConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    seed: int = 0
    # Where the networks and their updates run: "cpu", or "cuda" / "cuda:N" (a GPU); collection
    # and evaluation always step the CPU simulations with a CPU copy of the actor (agent.py).
    device: str = "cpu"
    torch_threads: int = 1  # the networks are tiny: more threads only add overhead
    progress: bool = True  # show a progress bar

    def __post_init__(self) -> None:
        check_range("seed", self.seed, 0, 2**32 - 1)
        check_range("torch_threads", self.torch_threads, 1, 256)
        self._check_device()
        for name in ("frames_per_batch", "init_random_frames"):
            value = getattr(self.algo, name)
            if value % self.env.num_envs:
                raise ConfigError(f"algo.{name}={value} must be a multiple of env.num_envs="
                                  f"{self.env.num_envs} (every env steps equally per batch)")

    def _check_device(self) -> None:
        """The CPU, or a CUDA GPU that is present: fail here, naming the value, not mid-run."""
        import torch

        try:
            device = torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ConfigError(f"device={self.device!r} is not a torch device ('cpu', 'cuda', "
                              "'cuda:1')") from err
        if device.type not in ("cpu", "cuda"):
            raise ConfigError(f"device={self.device!r}: training runs on 'cpu' or 'cuda'")
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"device={self.device!r} but no CUDA device is available")
        if device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count():
            raise ConfigError(f"device={self.device!r} but only {torch.cuda.device_count()} "
                              "CUDA device(s) are available")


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
