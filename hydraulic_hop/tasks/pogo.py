"""The flexible pogo stick of paper B (docs/design.md, 1b) as a dm_control Physics/Task pair.

The rod slides vertically (joint ``height``: the foot's height x, negative while the spring is
compressed); the actuator mass slides along the rod (joint ``actuator``: x_a about mid-stroke).
The spring and damper act only while the foot is on the ground (x <= 0), and the actuator follows
the commanded acceleration exactly, within its stroke, speed and acceleration limits. Both are
applied every physics substep by the compiled kernel (physics/pogo_kernel.py, shared with the
batched engine): the actuator force is found from MuJoCo's own mass matrix so that the
actuator's joint acceleration equals the (limited) command, which reproduces paper B's
  x'' = -(k x + c x')/m_t [x <= 0] - (m_a/m_t) x_a'' - g
without writing that equation into the simulator (tests check it against an independent solver).
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.mujoco import engine
from dm_control.rl import control
from dm_control.suite import base

from hydraulic_hop.config import PogoConfig
from hydraulic_hop.config.perturb import randomized_axes
from hydraulic_hop.physics import pogo_kernel
from hydraulic_hop.physics.divergence import INSTABILITY_IDS, warn_diverged
from hydraulic_hop.physics.mjc import DataPointers
from hydraulic_hop.physics.pogo_model import pogo_mjcf, start_state


def _signal(column: int, kind=float):
    """A property reading one column of the physics' kernel state."""
    return property(lambda self: kind(self.state[0, column]),
                    lambda self, value: self.state.__setitem__((0, column), value))


class PogoPhysics(engine.Physics):
    """MuJoCo physics of the pogo stick; its substeps are ``pogo_kernel.control_step``."""

    cfg: PogoConfig

    @classmethod
    def from_config(cls, cfg: PogoConfig, min_flight_height: float = 0.0) -> "PogoPhysics":
        """``min_flight_height``: task.min_flight_height (a lower flight's landing does not
        count)."""
        physics = cls.from_xml_string(pogo_mjcf(cfg))
        physics.cfg = cfg
        physics.params = pogo_kernel.parameters(cfg, min_flight_height)[None]
        physics.state = np.zeros((1, pogo_kernel.STATE_SIZE))
        physics.pointers = DataPointers([physics.data.ptr])
        physics.models = np.array([physics.model.ptr._address], dtype=np.int64)
        physics.command = 0.0
        physics.reset_signals()
        return physics

    # the kernel's signals (tasks and recordings read them)
    command = _signal(pogo_kernel.COMMAND)  # m/s^2, commanded actuator acceleration
    power = _signal(pogo_kernel.POWER)  # W, mean |m_a x_a'' x_a'| over the last control step
    cumulative_power = _signal(pogo_kernel.CUMULATIVE_POWER)  # sum of per-step power (paper B)
    energy = _signal(pogo_kernel.ENERGY)  # J, integral of power
    actuator_acceleration = _signal(pogo_kernel.ACCELERATION)  # m/s^2, applied, last substep
    landings = _signal(pogo_kernel.LANDINGS, int)
    airborne = _signal(pogo_kernel.AIRBORNE, bool)
    apex = _signal(pogo_kernel.APEX)
    diverged = _signal(pogo_kernel.DIVERGED, bool)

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
        """Paper B's start: at rest on the static deflection, actuator at mid-stroke; moved by
        the config's start offsets (pogo_model.start_state)."""
        height, height_velocity, actuator, actuator_velocity = start_state(self.cfg)
        with self.reset_context():
            self.named.data.qpos["height"] = height
            self.named.data.qpos["actuator"] = actuator
            self.named.data.qvel["height"] = height_velocity
            self.named.data.qvel["actuator"] = actuator_velocity
        self.command = 0.0
        self.reset_signals()

    def reset_signals(self) -> None:
        command = self.command
        pogo_kernel.reset_signals(self.state[0], self.height())
        self.command = command

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` substeps (spring and actuator forces every substep)."""
        pogo_kernel.control_step(self.models, self.pointers.table, _ACTIVE, self.state,
                                 self.params, nstep, _INSTABILITY_IDS)


_ACTIVE = np.ones(1, dtype=np.bool_)
# The observation entry of the randomized axes' levels (task.randomize.observe), each divided by
# the largest magnitude of its range.
LEVELS_KEY = "randomized_levels"
_ALL_COLUMNS = np.arange(len(pogo_kernel.OBSERVATION), dtype=np.int64)
_INSTABILITY_IDS = np.array(INSTABILITY_IDS, dtype=np.int64)


class PogoJump(base.Task):
    """Jump once (``jumps=1``) or stutter-jump (``jumps=2``); the episode ends at that landing.

    The action is the actuator's commanded acceleration normalised by its limit, in [-1, 1].
    ``get_reward`` is 0: the height and efficiency rewards are TorchRL transforms (rewards.py).
    ``observed_levels``: with task.randomize.observe, the observation's "randomized_levels"
    entry (one per randomized axis); this single env runs its own model, so they stay 0 unless
    a caller sets them (the batched engine emits its drawn levels there).
    """

    def __init__(self, jumps: int = 1, random=None, observed_levels: int = 0):
        super().__init__(random=random)
        self.jumps = jumps
        self.observed_levels = np.zeros(observed_levels) if observed_levels else None

    def initialize_episode(self, physics: PogoPhysics) -> None:
        physics.set_rest_state()

    def action_spec(self, physics: PogoPhysics):
        from dm_env import specs

        return specs.BoundedArray((1,), np.float64, -1.0, 1.0, name="actuator_acceleration")

    def before_step(self, action, physics: PogoPhysics) -> None:
        physics.command = (float(np.asarray(action).reshape(-1)[0])
                           * physics.cfg.actuator_accel_limit)

    def get_observation(self, physics: PogoPhysics) -> collections.OrderedDict:
        """pogo_kernel.OBSERVATION, read by the kernel's own ``observe`` (the batched engine's
        too): the four states the policy may see; the actuator's acceleration, power, summed
        power and the apex, for rewards and logging; the time since the rest state and the
        landings, which a policy that times its jump can see (task.observation). A diverged
        state reads as 0, never as NaN."""
        values = np.empty((1, len(pogo_kernel.OBSERVATION)))
        pogo_kernel.observe(physics.pointers.table, physics.state, values, _ALL_COLUMNS)
        obs = collections.OrderedDict(
            (key, values[0, j:j + 1].copy()) for j, key in enumerate(pogo_kernel.OBSERVATION))
        if self.observed_levels is not None:
            obs[LEVELS_KEY] = self.observed_levels.copy()
        return obs

    def get_reward(self, physics: PogoPhysics) -> float:
        return 0.0

    def get_termination(self, physics: PogoPhysics):
        if physics.diverged:
            warn_diverged("pogo")
            return 0.0
        if physics.landings >= self.jumps:
            return 0.0  # terminal: discount 0
        return None


def observed_levels_size(task) -> int:
    """The size of the "randomized_levels" observation entry of a TaskConfig's pogo envs: one
    per randomized axis with task.randomize.observe, else none (0)."""
    if task is None or not task.randomize.observe:
        return 0
    return len(randomized_axes(task.randomize))


def make_pogo_environment(cfg: PogoConfig, jumps: int, seed: int | None = None, task=None
                          ) -> control.Environment:
    """The dm_control environment: 100 Hz control, substeps at the physics rate.

    ``task``: the TaskConfig, for what lies outside ``cfg``: task.min_flight_height and, with
    task.randomize.observe, the "randomized_levels" entry (zeros: this env is nominal)."""
    physics = PogoPhysics.from_config(cfg, 0.0 if task is None else task.min_flight_height)
    task = PogoJump(jumps=jumps, random=seed, observed_levels=observed_levels_size(task))
    n_sub_steps = int(round(cfg.control_timestep / cfg.physics_timestep))
    return control.Environment(physics, task, time_limit=cfg.max_steps * cfg.control_timestep
                               - 0.5 * cfg.control_timestep, n_sub_steps=n_sub_steps)
