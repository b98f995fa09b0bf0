"""Paper A's jumping tasks on the hydraulic leg: low-level tracking loop, dm_control tasks.

Every physics substep (DESIGN 1a, "low-level tracking"):
  quintic foot reference (relative to the hip) -> inverse kinematics -> joint references
  -> cylinder length references (and rates, through the moment arms) -> valve commands
  u = kp (l_ref - l) + kff l_ref'   (position servo with velocity feed-forward)
  -> servo valves and cylinders (hydraulics.py) -> forces along the cylinder tendons -> MuJoCo.
The policy only chooses the quintic segments, one per decision period (decoder.py).
"""

from __future__ import annotations

import collections
import copy
import warnings

import mujoco
import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from hydraulic_hop.physics import kinematics as kin
from hydraulic_hop.config import LegTaskConfig, TaskConfig
from hydraulic_hop.physics.divergence import instability_warnings
from hydraulic_hop.physics.hydraulics import HydraulicCylinders
from hydraulic_hop.physics.leg_model import LegPhysics, Obstacle
from hydraulic_hop.physics.trajectory import QuinticSegment

M3S_TO_LPS = 1000.0  # supply flows are reported in litres per second


def hold_segment(position: np.ndarray) -> np.ndarray:
    """Coefficients (2, 6) of a segment that stays at ``position``."""
    coeffs = np.zeros((2, 6))
    coeffs[:, 0] = position
    return coeffs


class HydraulicLegPhysics(LegPhysics):
    """The leg with its two servo-valve cylinders and the tracking loop, stepped at the physics rate."""

    task_cfg: LegTaskConfig

    @classmethod
    def from_task_config(cls, cfg: LegTaskConfig) -> "HydraulicLegPhysics":
        obstacles = [Obstacle(*box) for box in cfg.obstacles]
        physics = cls.from_config(cfg.model, obstacles=obstacles)
        physics.task_cfg = cfg
        physics.cylinders = HydraulicCylinders(cfg.hydraulics, batch_shape=(2,))
        physics.geometries = (cfg.model.hip_cylinder, cfg.model.knee_cylinder)
        physics.joint_ranges = (cfg.model.hip_range, cfg.model.knee_range)
        physics.set_segment(hold_segment(physics.foot_position_relative_to_hip()))
        physics.stop_check = None  # set by the task: ends a step early when the episode is over
        physics.on_substep = None  # optional observer called after every substep (recordings)
        physics.reset_signals()
        return physics

    # -- the reference ---------------------------------------------------------------------------
    def set_segment(self, coeffs: np.ndarray) -> None:
        """Track the quintic with ``coeffs`` (x's k0..k5, then z's: the decoder's layout)."""
        self.segment = np.asarray(coeffs, dtype=np.float64).reshape(2, 6)
        # After its end the segment holds its end state ("clip").
        self._quintic = QuinticSegment.from_coefficients(self.segment.T,
                                                         self.task_cfg.decision_period)
        self.segment_time = 0.0

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Foot reference position, velocity, acceleration (each (2,)) now."""
        return self._quintic.evaluate(self.segment_time)

    def servo_command(self) -> np.ndarray:
        """Valve commands (2,) that make the cylinders follow the current foot reference."""
        leg, servo = self.task_cfg.model, self.task_cfg.servo
        (px, pz), (vx, vz), _ = self.reference()
        q1, q2 = kin.inverse_kinematics(px, pz, l1=leg.thigh_length, l2=leg.shank_length,
                                        clamp=True)
        dq1, dq2 = kin.joint_velocity(q1, q2, vx, vz, l1=leg.thigh_length, l2=leg.shank_length)
        lengths = self.cylinder_lengths()
        command = np.empty(2)
        for i, (q, dq, geom) in enumerate(zip((q1, q2), (dq1, dq2), self.geometries)):
            low, high = self.joint_ranges[i]
            q = min(max(q, low), high)  # a reference beyond the end stops aims at the stop
            l_ref = kin.cylinder_length(q, geom)
            rate_ref = kin.moment_arm(q, geom) * dq
            command[i] = servo.position_gain * (l_ref - lengths[i]) + servo.velocity_feedforward * rate_ref
        return np.clip(command, -1.0, 1.0)

    # -- signals ---------------------------------------------------------------------------------
    def reset_signals(self) -> None:
        self.valve_command = np.zeros(2)
        self.supply_flow = np.zeros(2)  # m^3/s per cylinder, mean over the last control step
        self.supply_volume = np.zeros(2)  # m^3 since the episode start
        self.hydraulic_energy = 0.0  # J, integral of supply pressure x supply flow
        self.peak_pressure = 0.0
        self.took_off = False
        self.landed = False
        self.apex = self.foot_height()
        self.landing_x = float("nan")
        self.start_x = float(self.foot_position()[0])
        self.collided = False
        self.diverged = False

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics substeps of tracking loop, hydraulics and rigid bodies."""
        model, data = self.model.ptr, self.data.ptr
        dt = model.opt.timestep
        lmin = self.task_cfg.hydraulics.stroke_min
        warnings_before = instability_warnings(self.data.ptr)
        flow_sum = np.zeros(2)
        done = 0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for done in range(1, nstep + 1):
                # Tendon lengths and velocities are current here (mj_step1 ran on this state);
                # with plain mj_step they lag qpos by a substep, and that one-step delay of the
                # oil-spring force acts as negative damping (k dt, far above the 700 N s/m of
                # viscous friction): the cylinders chattered at 150 Hz in flight.
                command = self.servo_command()
                force = self.cylinders.step(command, self.cylinder_lengths() - lmin,
                                            self.cylinder_velocities(), dt)
                self.set_cylinder_forces(force)
                mujoco.mj_step2(model, data)
                mujoco.mj_step1(model, data)  # positions, velocities, contacts of the new state
                self.segment_time += dt
                self.valve_command = command
                flow = np.maximum(self.cylinders.supply_flow, 0.0)  # the pump only delivers
                flow_sum += flow
                self.supply_volume += flow * dt
                self.hydraulic_energy += self.task_cfg.hydraulics.supply_pressure * flow.sum() * dt
                self.peak_pressure = max(self.peak_pressure, float(self.cylinders.pressure_a.max()),
                                         float(self.cylinders.pressure_b.max()))
                self._track_flight()
                if not np.all(np.isfinite(data.qpos)) or not np.all(np.isfinite(force)):
                    break
                if self.on_substep is not None:
                    self.on_substep()
                if self.stop_check is not None and self.stop_check():
                    break
        if (not np.all(np.isfinite(data.qpos)) or not np.all(np.isfinite(data.qvel))
                or instability_warnings(self.data.ptr) > warnings_before):
            self.diverged = True
            return
        self.supply_flow = flow_sum / max(done, 1)

    def _track_flight(self) -> None:
        height = self.foot_height()
        contact = self.foot_in_contact()
        if not self.took_off and not contact and height > self.task_cfg.takeoff_height:
            self.took_off = True
        if self.took_off:
            self.apex = max(self.apex, height)
            if contact and not self.landed:
                self.landed = True
                self.landing_x = float(self.foot_position()[0]) - self.start_x
        if self.obstacles and self.obstacle_contacts():
            self.collided = True


class LegJumpTask(base.Task):
    """leg_jump, leg_distance and leg_obstacles (DESIGN 2); which one is set by the config.

    The action is the 12 quintic coefficients of the next foot-reference segment (what
    ``QuinticActionDecoder`` produces). ``get_reward`` is 0: paper A's reward terms are TorchRL
    transforms (rewards.py) computed from the signals observed here.
    """

    def __init__(self, task: TaskConfig, random=None):
        super().__init__(random=random)
        self.cfg = task.leg
        self.kind = task.name
        self.target = list(task.target)
        self._settled = None  # (MuJoCo state, cylinders): every episode starts from it

    def initialize_episode(self, physics: HydraulicLegPhysics) -> None:
        if self._settled is None:
            leg = self.cfg.model
            physics.set_stance(leg.initial_hip_angle, leg.initial_knee_angle)
            physics.cylinders.reset(physics.cylinder_lengths() - self.cfg.hydraulics.stroke_min)
            physics.set_segment(hold_segment(physics.foot_position_relative_to_hip()))
            # The servos take the weight and the pressures settle before the first decision;
            # the result is the same every time, so it is computed once and restored after.
            physics.step(int(round(self.cfg.settle_time / leg.physics_timestep)))
            self._settled = (physics.get_state().copy(), copy.deepcopy(physics.cylinders),
                             physics.reference()[0])
        state, cylinders, reference = self._settled
        physics.set_state(state)
        physics.forward()  # step() relies on position/velocity quantities being current
        physics.cylinders = copy.deepcopy(cylinders)
        physics.set_segment(hold_segment(reference))
        physics.reset_signals()
        physics.stop_check = lambda: self.episode_over(physics)

    def action_spec(self, physics):
        return specs.Array((12,), np.float64, name="foot_segment")

    def before_step(self, action, physics: HydraulicLegPhysics) -> None:
        physics.set_segment(np.asarray(action, dtype=np.float64))

    # -- observation ---------------------------------------------------------------------------
    def context(self, physics: HydraulicLegPhysics) -> np.ndarray:
        if self.kind == "leg_jump":
            return np.array(self.target[:1], dtype=np.float64)
        if self.kind == "leg_distance":
            return np.array(self.target[:2], dtype=np.float64)
        foot_x = float(physics.foot_position()[0]) - physics.start_x
        for x, height, width in self.cfg.obstacles:
            if foot_x < x + width / 2:
                return np.array([x - foot_x, height])
        return np.array([self.cfg.course_end - foot_x, 0.0])

    def get_observation(self, physics: HydraulicLegPhysics) -> collections.OrderedDict:
        foot = physics.foot_position()
        p, v, a = physics.reference()
        obs = collections.OrderedDict()
        obs["foot_position"] = np.array([foot[0] - physics.start_x, physics.foot_height()])
        obs["foot_velocity"] = physics.foot_velocity()
        obs["cylinder_velocity"] = physics.cylinder_velocities()
        obs["context"] = self.context(physics)
        obs["reference_position"] = p
        obs["reference_velocity"] = v
        obs["reference_acceleration"] = a
        # Reported for rewards, logging and analysis.
        obs["cylinder_length"] = physics.cylinder_lengths()
        obs["pressure_a"] = physics.cylinders.pressure_a.copy()
        obs["pressure_b"] = physics.cylinders.pressure_b.copy()
        obs["valve_command"] = physics.valve_command.copy()
        obs["supply_flow"] = physics.supply_flow * M3S_TO_LPS
        obs["hydraulic_power"] = np.array([self.cfg.hydraulics.supply_pressure
                                           * physics.supply_flow.sum()])
        obs["joint_angles"] = physics.joint_angles()
        obs["hip_position"] = physics.hip_position()
        obs["supply_volume"] = physics.supply_volume * M3S_TO_LPS  # L per cylinder, so far
        obs["hydraulic_energy"] = np.array([physics.hydraulic_energy])  # J, so far
        obs["peak_pressure"] = np.array([physics.peak_pressure])
        obs["apex"] = np.array([physics.apex])
        obs["landing_x"] = np.array([physics.landing_x if physics.landed else 0.0])
        obs["collided"] = np.array([float(physics.collided)])
        return obs

    def get_reward(self, physics) -> float:
        return 0.0

    def episode_over(self, physics: HydraulicLegPhysics) -> bool:
        """DESIGN 2's end-of-episode rules; checked every physics substep, so an episode ends at
        the instant of landing, overshoot (paper A's reset rule), collision or fall."""
        cfg = self.cfg
        if physics.collided or physics.hip_position()[1] < cfg.fall_hip_height:
            return True
        x = float(physics.foot_position()[0]) - physics.start_x
        if self.kind == "leg_obstacles":
            return physics.landed and x > cfg.course_end
        if physics.landed:
            return True
        if not cfg.overshoot_reset:
            return False
        if physics.foot_height() > self.target[0] + cfg.overshoot_margin:
            return True
        return self.kind == "leg_distance" and x > self.target[1] + cfg.overshoot_margin

    def get_termination(self, physics: HydraulicLegPhysics):
        if physics.diverged:
            warnings.warn("leg physics diverged (non-finite state); ending the episode",
                          RuntimeWarning, stacklevel=2)
            return 0.0
        if self.episode_over(physics):
            return 0.0
        if self.kind == "leg_obstacles" and physics.landed:
            # Landed between obstacles: the next hop starts from here.
            physics.took_off = physics.landed = False
            physics.apex = physics.foot_height()
        return None


def make_leg_environment(task_cfg: TaskConfig, seed: int | None = None) -> control.Environment:
    cfg = task_cfg.leg
    physics = HydraulicLegPhysics.from_task_config(cfg)
    task = LegJumpTask(task_cfg, random=seed)
    n_sub_steps = int(round(cfg.decision_period / cfg.model.physics_timestep))
    time_limit = (cfg.max_decisions - 0.5) * cfg.decision_period
    return control.Environment(physics, task, time_limit=time_limit, n_sub_steps=n_sub_steps)
