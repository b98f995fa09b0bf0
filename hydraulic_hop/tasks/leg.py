"""Paper A's jumping tasks on the hydraulic leg as dm_control Physics/Task (one simulation).

Every physics substep runs the compiled tracking loop of physics/leg_kernel.py (the batched
engine runs the same code for N simulations):
  quintic foot reference (relative to the hip) -> inverse kinematics -> joint references
  -> cylinder length references (and rates, through the moment arms) -> valve commands
  u = kp (l_ref - l) + kff l_ref'   (position servo with velocity feed-forward)
  -> servo valves and cylinders (hydraulics) -> forces along the cylinder tendons -> MuJoCo.
The policy only chooses the quintic segments, one per decision period (decoder.py).
"""

from __future__ import annotations

import collections
import copy

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from hydraulic_hop.config import LegTaskConfig, TaskConfig
from hydraulic_hop.physics import hydraulics_kernel as hk
from hydraulic_hop.physics import kinematics as kin
from hydraulic_hop.physics import leg_kernel as K
from hydraulic_hop.physics.divergence import INSTABILITY_IDS, warn_diverged
from hydraulic_hop.physics.hydraulics import HydraulicCylinders
from hydraulic_hop.physics.leg_model import _TOUCH_TOLERANCE as TOUCH_TOLERANCE
from hydraulic_hop.physics.leg_model import LegPhysics, Obstacle
from hydraulic_hop.physics.mjc import DataPointers
from hydraulic_hop.tasks.pogo import LEVELS_KEY, observed_levels_size

M3S_TO_LPS = K.M3S_TO_LPS  # supply flows are reported in litres per second
# task.leg.course_view -> the kernel's boxes_seen: paper A's next box (distance, height), or
# the next two boxes' distance, height and width
BOXES_SEEN = {"next": 0, "two": 2}


def hold_segment(position: np.ndarray) -> np.ndarray:
    """Coefficients (2, 6) of a segment that stays at ``position``."""
    coeffs = np.zeros((2, 6))
    coeffs[:, 0] = position
    return coeffs


def kernel_parameters(task: TaskConfig) -> np.ndarray:
    """The task's numbers in leg_kernel.PARAMETERS' order."""
    cfg, leg = task.leg, task.leg.model
    hip, knee = leg.hip_cylinder, leg.knee_cylinder
    kind = KINDS[task.name]
    values = {"dt": leg.physics_timestep, "decision_period": cfg.decision_period,
              "thigh": leg.thigh_length, "shank": leg.shank_length,
              "hip_low": leg.hip_range[0], "hip_high": leg.hip_range[1],
              "knee_low": leg.knee_range[0], "knee_high": leg.knee_range[1],
              "hip_a": hip.a, "hip_b": hip.b, "hip_phi0": hip.phi0, "knee_a": knee.a,
              "knee_b": knee.b, "knee_phi0": knee.phi0,
              "position_gain": cfg.servo.position_gain,
              "velocity_feedforward": cfg.servo.velocity_feedforward,
              "stroke_min": cfg.hydraulics.stroke_min,
              "supply_pressure": cfg.hydraulics.supply_pressure, "foot_radius": leg.foot_radius,
              "takeoff_height": cfg.takeoff_height, "fall_hip_height": cfg.fall_hip_height,
              "touch_tolerance": TOUCH_TOLERANCE, "kind": kind,
              "overshoot_reset": float(cfg.overshoot_reset and kind != K.LEG_OBSTACLES),
              "overshoot_margin": cfg.overshoot_margin, "course_end": cfg.course_end,
              "min_clamp_radius": kin._MIN_CLAMP_RADIUS,
              "min_determinant": kin._MIN_DETERMINANT,
              "boxes_seen": BOXES_SEEN[cfg.course_view]}
    return np.array([values[name] for name in K.PARAMETERS], dtype=np.float64)


def _signal(column: int, kind=float, size: int = 1):
    """A property reading (and writing) one column, or ``size`` columns, of the kernel state."""
    if size == 1:
        return property(lambda self: kind(self.state[0, column]),
                        lambda self, value: self.state.__setitem__((0, column), value))
    return property(lambda self: self.state[0, column:column + size].copy(),
                    lambda self, value: self.state.__setitem__((0, slice(column, column + size)),
                                                               value))


class HydraulicLegPhysics(LegPhysics):
    """The leg with its two servo-valve cylinders and the tracking loop (physics/leg_kernel.py),
    stepped at the physics rate."""

    task_cfg: LegTaskConfig

    @classmethod
    def from_task_config(cls, task: TaskConfig) -> "HydraulicLegPhysics":
        cfg = task.leg
        obstacles = [Obstacle(*box) for box in cfg.obstacles]
        physics = cls.from_config(cfg.model, obstacles=obstacles)
        physics.task_cfg = cfg
        physics.params = kernel_parameters(task)
        physics.ids = kernel_ids(physics)
        physics.obstacle_geoms = np.array(sorted(physics._obstacle_geoms), dtype=np.int64)
        physics.obstacle_boxes = np.array(cfg.obstacles, dtype=np.float64).reshape(1, -1, 3)
        physics.pointers = DataPointers([physics.data.ptr])
        physics.state = np.zeros((1, K.STATE_SIZE))
        physics.cylinders = HydraulicCylinders(cfg.hydraulics, batch_shape=(2,))
        physics.check_end = False  # the task's end rules; off while the servos settle
        physics.record_every = 0  # > 0: samples every that many substeps (recordings)
        physics.samples = np.zeros((0, len(K.RECORD)))
        physics.record_count = 0
        physics.record_t0 = 0.0
        physics.set_segment(hold_segment(physics.foot_position_relative_to_hip()))
        physics.reset_signals()
        return physics

    # the kernel's signals (tasks and recordings read them)
    segment_time = _signal(K.SEGMENT_TIME)  # s into the current segment
    valve_command = _signal(K.VALVE_COMMAND, size=2)
    supply_flow = _signal(K.SUPPLY_FLOW, size=2)  # m^3/s per cylinder, mean over the last step
    supply_volume = _signal(K.SUPPLY_VOLUME, size=2)  # m^3 since the episode start
    hydraulic_energy = _signal(K.HYDRAULIC_ENERGY)  # J, integral of supply pressure x flow
    peak_pressure = _signal(K.PEAK_PRESSURE)
    took_off = _signal(K.TOOK_OFF, bool)
    landed = _signal(K.LANDED, bool)
    apex = _signal(K.APEX)
    landing_x = _signal(K.LANDING_X)
    start_x = _signal(K.START_X)
    collided = _signal(K.COLLIDED, bool)
    diverged = _signal(K.DIVERGED, bool)
    target = _signal(K.TARGET, size=2)  # this episode's (h, d); unused entries 0

    # -- the reference ---------------------------------------------------------------------------
    def set_segment(self, coeffs: np.ndarray) -> None:
        """Track the quintic with ``coeffs`` (x's k0..k5, then z's: the decoder's layout)."""
        self.state[0, K.SEGMENT:K.SEGMENT + 12] = np.asarray(coeffs, dtype=np.float64).reshape(12)
        self.segment_time = 0.0

    @property
    def segment(self) -> np.ndarray:
        """The current segment's coefficients (2, 6)."""
        return self.state[0, K.SEGMENT:K.SEGMENT + 12].reshape(2, 6).copy()

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Foot reference position, velocity, acceleration (each (2,)) now."""
        ref = K.reference(self.state[0, K.SEGMENT:K.SEGMENT + 12], self.segment_time,
                          self.task_cfg.decision_period)
        return ref[0:2], ref[2:4], ref[4:6]

    # -- signals ---------------------------------------------------------------------------------
    def reset_signals(self) -> None:
        s = self.state[0]
        s[K.VALVE_COMMAND:] = 0.0
        self.apex = self.foot_height()
        self.landing_x = float("nan")
        self.start_x = float(self.foot_position()[0])

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics substeps of tracking loop, hydraulics and rigid bodies (fewer when
        ``check_end`` and the episode ends first)."""
        cyl = self.cylinders
        plan = cyl.plan(self.model.opt.timestep)
        cyl._match_substeps(int(plan[0, hk.L_N]))
        if self.record_every and len(self.samples) < nstep:
            self.samples = np.zeros((nstep, len(K.RECORD)))
        self.state[0, K.SAMPLES] = 0.0
        self.record_count = K.control_step(
            self.kernel_models(), self.pointers.table, _ACTIVE, self.state, cyl.state,
            cyl.outputs, cyl.constants, plan, self.kernel_params(), self.ids,
            self.obstacle_geoms, self.pointers.contact_stride, nstep, self.check_end,
            _INSTABILITY_IDS, self.record_every, self.record_count, self.samples,
            self.record_t0)

    def kernel_models(self) -> np.ndarray:
        """The kernels' per-simulation model addresses: this one simulation's."""
        return np.array([self.model.ptr._address], dtype=np.int64)

    def kernel_params(self) -> np.ndarray:
        """The kernels' per-simulation parameter rows: ``params`` as the one row (a view)."""
        return self.params.reshape(1, -1)

    def recorded(self) -> np.ndarray:
        """The substeps recorded by the last ``step`` (rows of leg_kernel.RECORD)."""
        return self.samples[:int(self.state[0, K.SAMPLES])].copy()

    def episode_over(self) -> bool:
        return bool(K.end_of_step(self.pointers.table, self.state, self.ids,
                                  self.kernel_params(), _ACTIVE)[0])


def kernel_ids(physics: LegPhysics) -> np.ndarray:
    """The model ids in leg_kernel.IDS' order."""
    m = physics.model.ptr
    values = {"hip_tendon": physics._tendons[0], "knee_tendon": physics._tendons[1],
              "hip_actuator": physics._actuators[0], "knee_actuator": physics._actuators[1],
              "hip_qpos": physics._qpos_leg[0], "knee_qpos": physics._qpos_leg[1],
              "foot_site": physics._foot_site, "hip_site": physics._hip_site,
              "foot_geom": physics._foot_geom, "ground_geom": physics._ground_geom,
              "nq": m.nq, "nv": m.nv, "ntendon": m.ntendon, "nu": m.nu, "nsite": m.nsite}
    return np.array([int(values[name]) for name in K.IDS], dtype=np.int64)


_ACTIVE = np.ones(1, dtype=np.bool_)
_INSTABILITY_IDS = np.array(INSTABILITY_IDS, dtype=np.int64)


class EpisodeTargets:
    """Which target each episode of one simulation gets: the task's own (``task.target``), a
    draw from ``task.target_range`` (leg_goal), or one pinned by ``pin`` (an evaluation grid).
    In the env that collects training data (``training``), a fixed target is drawn each
    episode within ``task.leg.target_jitter`` of itself, and leg_goal draws from
    ``task.training_range``. The dm_control task and the batched engine both draw through it,
    one per simulation."""

    def __init__(self, task: TaskConfig, training: bool = False):
        self.fixed = np.array(list(task.target), dtype=np.float64)
        self.draw_range = [list(r) for r in (task.training_range if training
                                             else task.target_range)]
        self.sampled = task.samples_targets
        self.jitter = task.leg.target_jitter if training else 0.0  # 0 on leg_goal (config)
        self.pinned: np.ndarray | None = None

    def pin(self, target) -> None:
        """Every later episode gets ``target`` (None: back to the task's rule)."""
        self.pinned = None if target is None else np.asarray(target, dtype=np.float64)

    def next(self, rng: np.random.RandomState) -> np.ndarray:
        """The (h, d) columns of the next episode's target (unused ones 0)."""
        if self.pinned is not None:
            values = self.pinned
        elif self.sampled:
            values = [rng.uniform(low, high) for low, high in self.draw_range]
        elif self.jitter:  # no draw without it: runs without jitter keep their random stream
            values = self.fixed + rng.uniform(-self.jitter, self.jitter, len(self.fixed))
        else:
            values = self.fixed
        out = np.zeros(2)
        out[:len(values)] = values
        return out


class EpisodeStarts:
    """Where each training episode of one simulation starts on the course: an offset of the
    whole settled stance along x, drawn from ``task.leg.start_ranges`` (an interval picked
    uniformly, then a point in it), or 0 for every episode (evaluations, and no ranges). The
    dm_control task and the batched engine both draw through it, after the target."""

    def __init__(self, task: TaskConfig, training: bool):
        self.ranges = [list(r) for r in task.leg.start_ranges] if training else []

    def next(self, rng: np.random.RandomState) -> float:
        if not self.ranges:
            return 0.0
        low, high = self.ranges[rng.randint(len(self.ranges))]
        return float(rng.uniform(low, high))


class LegJumpTask(base.Task):
    """leg_jump, leg_distance, leg_goal and leg_obstacles (docs/design.md, 2); which one is set by
    the config.

    The action is the 12 quintic coefficients of the next foot-reference segment (what
    ``QuinticActionDecoder`` produces). ``get_reward`` is 0: paper A's reward terms are TorchRL
    transforms (rewards.py) computed from the signals observed here. With task.randomize.observe
    the observation ends with "randomized_levels" (one per randomized axis): zeros, this single
    env runs its own config, so that it has the size the batched training env fills with its
    drawn levels (envs/randomization.py).
    """

    def __init__(self, task: TaskConfig, random=None, training: bool = False):
        super().__init__(random=random)
        self.cfg = task.leg
        self.kind = task.name
        self.targets = EpisodeTargets(task, training)
        self.starts = EpisodeStarts(task, training)
        size = observed_levels_size(task)
        self.observed_levels = np.zeros(size) if size else None
        self._settled = None  # (MuJoCo state, cylinders): every episode starts from it

    def initialize_episode(self, physics: HydraulicLegPhysics) -> None:
        if self._settled is None:
            leg = self.cfg.model
            physics.check_end = False
            physics.set_stance(leg.initial_hip_angle, leg.initial_knee_angle)
            physics.cylinders.reset(physics.cylinder_lengths() - self.cfg.hydraulics.stroke_min)
            physics.set_segment(hold_segment(physics.foot_position_relative_to_hip()))
            # The servos take the weight and the pressures settle before the first decision;
            # the result is the same every time, so it is computed once and restored after.
            physics.step(int(round(self.cfg.settle_time / leg.physics_timestep)))
            self._settled = (physics.get_state().copy(), copy.deepcopy(physics.cylinders),
                             physics.reference()[0])
        state, cylinders, reference = self._settled
        target = self.targets.next(self.random)
        offset = self.starts.next(self.random)
        physics.set_state(state)
        physics.data.qpos[physics._qpos_rig[0]] += offset  # the carriage moves the whole leg
        physics.forward()  # step() relies on position/velocity quantities being current
        physics.cylinders = copy.deepcopy(cylinders)
        physics.set_segment(hold_segment(reference))
        physics.reset_signals()
        physics.start_x -= offset  # course positions stay measured from the unshifted start
        physics.target = target
        physics.check_end = True  # episodes end at the substep where a rule fires

    def action_spec(self, physics):
        return specs.Array((12,), np.float64, name="foot_segment")

    def before_step(self, action, physics: HydraulicLegPhysics) -> None:
        physics.set_segment(np.asarray(action, dtype=np.float64))

    def get_observation(self, physics: HydraulicLegPhysics) -> collections.OrderedDict:
        """leg_kernel.observe's signals: paper A's state, the task context (target, or the next
        obstacle's distance and height), the reference, and what rewards and logs use."""
        values = np.empty((1, sum(n for _, n in self._sizes)))
        K.observe(physics.kernel_models(), physics.pointers.table, physics.state,
                  physics.cylinders.state, physics.kernel_params(), physics.ids,
                  physics.obstacle_boxes, values)
        obs, start = collections.OrderedDict(), 0
        for key, size in self._sizes:
            obs[key] = values[0, start:start + size].copy()
            start += size
        if self.observed_levels is not None:
            obs[LEVELS_KEY] = self.observed_levels.copy()
        return obs

    @property
    def _sizes(self) -> list[tuple[str, int]]:
        return K.observation_sizes(KINDS[self.kind], BOXES_SEEN[self.cfg.course_view])

    def get_reward(self, physics) -> float:
        return 0.0

    def get_termination(self, physics: HydraulicLegPhysics):
        if physics.diverged:
            warn_diverged("leg")
            return 0.0
        # the end rules (docs/design.md, 2; leg_kernel.end_of_step): on the obstacle course a
        # landing before the end starts the next hop
        return 0.0 if physics.episode_over() else None


# leg_goal is leg_distance with a target drawn for each episode.
KINDS = {"leg_jump": K.LEG_JUMP, "leg_distance": K.LEG_DISTANCE, "leg_goal": K.LEG_DISTANCE,
         "leg_obstacles": K.LEG_OBSTACLES}


def make_leg_environment(task_cfg: TaskConfig, seed: int | None = None,
                         training: bool = False) -> control.Environment:
    """``training``: the env that collects training data, whose episodes start where
    ``task.leg.start_ranges`` says and draw targets within ``task.leg.target_jitter``;
    otherwise every episode starts at 0 at the task's target."""
    cfg = task_cfg.leg
    physics = HydraulicLegPhysics.from_task_config(task_cfg)
    task = LegJumpTask(task_cfg, random=seed, training=training)
    n_sub_steps = int(round(cfg.decision_period / cfg.model.physics_timestep))
    time_limit = (cfg.max_decisions - 0.5) * cfg.decision_period
    return control.Environment(physics, task, time_limit=time_limit, n_sub_steps=n_sub_steps)
