"""The flexible pogo stick of paper B (DESIGN 1b) as a dm_control Physics/Task pair.

The rod slides vertically (joint ``height``: the foot's height x, negative while the spring is
compressed); the actuator mass slides along the rod (joint ``actuator``: x_a about mid-stroke).
The spring and damper act only while the foot is on the ground (x <= 0), and the actuator follows
the commanded acceleration exactly, within its stroke, speed and acceleration limits. Both are
applied every physics substep: the actuator force is found from MuJoCo's own mass matrix so that
the actuator's joint acceleration equals the (limited) command, which reproduces paper B's
  x'' = -(k x + c x')/m_t [x <= 0] - (m_a/m_t) x_a'' - g
without writing that equation into the simulator (tests check it against an independent solver).
"""

from __future__ import annotations

import collections
import warnings

import mujoco
import numpy as np
from dm_control.mujoco import engine
from dm_control.rl import control
from dm_control.suite import base

from hydraulic_hop.config import PogoConfig
from hydraulic_hop.physics.divergence import instability_warnings

# Drawing sizes only; the physics uses point masses along one axis.
_ROD_RADIUS = 0.01
_ACTUATOR_HALF_SIZE = 0.03


def pogo_mjcf(cfg: PogoConfig) -> str:
    """MJCF of the pogo stick: rod on a vertical slide joint, actuator sliding along the rod."""
    return f"""
<mujoco model="pogo_stick">
  <option timestep="{cfg.physics_timestep}" gravity="0 0 {-cfg.gravity}" integrator="Euler"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="ground" type="plane" size="0.5 0.5 0.01" rgba="0.4 0.4 0.4 1"/>
    <body name="rod">
      <joint name="height" type="slide" axis="0 0 1"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 {cfg.rod_length}" size="{_ROD_RADIUS}"
            mass="{cfg.rod_mass}"/>
      <body name="actuator" pos="0 0 {cfg.rod_length / 2}">
        <joint name="actuator" type="slide" axis="0 0 1"/>
        <geom name="actuator" type="box" size="{_ACTUATOR_HALF_SIZE} {_ACTUATOR_HALF_SIZE} 0.01"
              mass="{cfg.actuator_mass}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def limit_actuator_acceleration(command: np.ndarray | float, position: float, velocity: float,
                                dt: float, cfg: PogoConfig) -> float:
    """The acceleration the actuator really gets for ``command`` (m/s^2) over one substep.

    Clipped to the acceleration limit, then reduced so that after the substep the speed stays
    within its limit and the actuator can still stop before either end of the stroke at full
    deceleration; the last bound (distance to the end over dt) makes leaving the stroke
    impossible under MuJoCo's semi-implicit Euler update, x+ = x + dt (v + dt a).
    """
    a_max = cfg.actuator_accel_limit
    half = cfg.stroke / 2.0
    accel = float(np.clip(command, -a_max, a_max))
    room_up = max(half - position, 0.0)
    room_down = max(position + half, 0.0)
    v_up = min(cfg.actuator_speed_limit, np.sqrt(2.0 * a_max * room_up), room_up / dt)
    v_down = min(cfg.actuator_speed_limit, np.sqrt(2.0 * a_max * room_down), room_down / dt)
    next_velocity = float(np.clip(velocity + accel * dt, -v_down, v_up))
    return (next_velocity - velocity) / dt


class PogoPhysics(engine.Physics):
    """MuJoCo physics of the pogo stick with paper B's spring, damper and actuator."""

    cfg: PogoConfig

    @classmethod
    def from_config(cls, cfg: PogoConfig) -> "PogoPhysics":
        physics = cls.from_xml_string(pogo_mjcf(cfg))
        physics.cfg = cfg
        physics.command = 0.0
        physics.reset_signals()
        return physics

    # -- state ---------------------------------------------------------------------------------
    def height(self) -> float:
        return float(self.named.data.qpos["height"][0])

    def height_velocity(self) -> float:
        return float(self.named.data.qvel["height"][0])

    def actuator_position(self) -> float:
        return float(self.named.data.qpos["actuator"][0])

    def actuator_velocity(self) -> float:
        return float(self.named.data.qvel["actuator"][0])

    def set_rest_state(self) -> None:
        """Paper B's start: at rest on the static deflection, actuator at mid-stroke."""
        with self.reset_context():
            self.named.data.qpos["height"] = -self.cfg.static_deflection
            self.named.data.qpos["actuator"] = 0.0
            self.data.qvel[:] = 0.0
        self.command = 0.0
        self.reset_signals()

    def reset_signals(self) -> None:
        self.power = 0.0  # W, mean |m_a x_a'' x_a'| over the last control step
        self.cumulative_power = 0.0  # sum of per-step power (paper B's denominator)
        self.energy = 0.0  # J, integral of power
        self.actuator_acceleration = 0.0  # m/s^2, applied (limited) acceleration, last substep
        self.landings = 0
        self.airborne = False
        self.apex = self.height()
        self.diverged = False

    # -- forces ----------------------------------------------------------------------------------
    def spring_force(self, x: float, xdot: float) -> float:
        """Ground spring and damper on the rod; zero in flight (x > 0)."""
        if x > 0.0:
            return 0.0
        cfg = self.cfg
        elastic = cfg.stiffness * x if cfg.spring == "linear" else cfg.cubic_stiffness * x**3
        return -elastic - cfg.damping * xdot

    def _actuator_force(self, accel: float, spring: float) -> float:
        """Generalized force on the actuator joint that makes its acceleration equal ``accel``.

        With tau the forces other than the actuator's, M qacc = tau + f e_a, so
        qacc_a = (M^-1 tau)_a + f (M^-1)_aa; solve for f. Uses qM and qfrc_bias from mj_step1.
        """
        model, data = self.model.ptr, self.data.ptr
        tau = np.array([spring, 0.0]) + data.qfrc_passive - data.qfrc_bias
        solved = np.empty((2, 2))
        mujoco.mj_solveM(model, data, solved, np.vstack([tau, [0.0, 1.0]]))
        return (accel - solved[0, 1]) / solved[1, 1]

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` substeps, updating spring and actuator forces every substep."""
        model, data, cfg = self.model.ptr, self.data.ptr, self.cfg
        dt = model.opt.timestep
        saved = (data.qpos.copy(), data.qvel.copy(), data.time)
        warnings_before = instability_warnings(self.data.ptr)
        power_sum = 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for _ in range(nstep):
                mujoco.mj_step1(model, data)
                x, xdot = data.qpos[0], data.qvel[0]
                accel = limit_actuator_acceleration(self.command, data.qpos[1], data.qvel[1],
                                                    dt, cfg)
                spring = self.spring_force(x, xdot)
                data.qfrc_applied[0] = spring
                data.qfrc_applied[1] = self._actuator_force(accel, spring)
                mujoco.mj_step2(model, data)
                self.actuator_acceleration = accel
                step_power = abs(cfg.actuator_mass * accel * data.qvel[1])
                power_sum += step_power
                self.energy += step_power * dt
                self._track_flight(data.qpos[0])
        finite = np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
        if not finite or instability_warnings(self.data.ptr) > warnings_before:
            # MuJoCo resets a state whose acceleration is not finite; either way the step is
            # meaningless and must never reach the replay buffer: restore and flag it.
            data.qpos[:], data.qvel[:], data.time = saved
            mujoco.mj_forward(model, data)
            self.diverged = True
            return
        self.power = power_sum / nstep
        self.cumulative_power += self.power

    def _track_flight(self, x: float) -> None:
        if x > 0.0 and not self.airborne:
            self.airborne = True
        elif x <= 0.0 and self.airborne:
            self.airborne = False
            self.landings += 1
        self.apex = max(self.apex, x)


class PogoJump(base.Task):
    """Jump once (``jumps=1``) or stutter-jump (``jumps=2``); the episode ends at that landing.

    The action is the actuator's commanded acceleration normalised by its limit, in [-1, 1].
    ``get_reward`` is 0: the height and efficiency rewards are TorchRL transforms (rewards.py).
    """

    def __init__(self, jumps: int = 1, random=None):
        super().__init__(random=random)
        self.jumps = jumps

    def initialize_episode(self, physics: PogoPhysics) -> None:
        physics.set_rest_state()

    def action_spec(self, physics: PogoPhysics):
        from dm_env import specs

        return specs.BoundedArray((1,), np.float64, -1.0, 1.0, name="actuator_acceleration")

    def before_step(self, action, physics: PogoPhysics) -> None:
        physics.command = float(np.asarray(action).reshape(-1)[0]) * physics.cfg.actuator_accel_limit

    def get_observation(self, physics: PogoPhysics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        obs["height"] = np.array([physics.height()])
        obs["height_velocity"] = np.array([physics.height_velocity()])
        obs["actuator_position"] = np.array([physics.actuator_position()])
        obs["actuator_velocity"] = np.array([physics.actuator_velocity()])
        # Reported for rewards, logging and analysis; not part of the policy's input.
        obs["actuator_acceleration"] = np.array([physics.actuator_acceleration])
        obs["power"] = np.array([physics.power])
        obs["cumulative_power"] = np.array([physics.cumulative_power])
        obs["apex"] = np.array([physics.apex])
        return obs

    def get_reward(self, physics: PogoPhysics) -> float:
        return 0.0

    def get_termination(self, physics: PogoPhysics):
        if physics.diverged:
            warnings.warn("pogo physics diverged (non-finite state); ending the episode",
                          RuntimeWarning, stacklevel=2)
            return 0.0
        if physics.landings >= self.jumps:
            return 0.0  # terminal: discount 0
        return None


def make_pogo_environment(cfg: PogoConfig, jumps: int, seed: int | None = None
                          ) -> control.Environment:
    """The dm_control environment: 100 Hz control, substeps at the physics rate."""
    physics = PogoPhysics.from_config(cfg)
    task = PogoJump(jumps=jumps, random=seed)
    n_sub_steps = int(round(cfg.control_timestep / cfg.physics_timestep))
    return control.Environment(physics, task, time_limit=cfg.max_steps * cfg.control_timestep
                               - 0.5 * cfg.control_timestep, n_sub_steps=n_sub_steps)
