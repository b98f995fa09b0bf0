"""N hydraulic legs of one leg task (tasks/leg.py) stepped together by the compiled kernel.

One MjData per simulation; ``leg_kernel.control_step`` runs every simulation's
tracking loop, hydraulics and MuJoCo substeps in compiled code, the same function the dm_control
task runs for its single simulation, so the two agree bit for bit by construction. An env whose
episode ends mid-step stops at that substep, as the dm task does. See batched.py for the TorchRL
side.

Each simulation runs the model of one task config: the engine's own, or, after ``use_task``,
another (domain randomization: perturbed masses, start posture, valves, oil, friction;
config/perturb.py). What a config's simulations share comes from a dm_control env built from that
config, one per distinct config (``_Model``): its MjModel, which the kernels reach by a per-
simulation address, its kernel parameters and hydraulic constants, which the kernels take one row
per simulation (cylinder), and its settled start. A simulation that switches keeps its MjData
(the configs' models differ in numbers, not in sizes).

Randomized training (task.randomize over leg axes): a training engine draws, at each
simulation's episode reset and before that episode's target and start, every randomized axis's
level with that simulation's RNG (randomization.py's EpisodeLevels, the pogo engine's rule) and
runs the episode on ``perturbed_task(task, levels)`` through ``use_task``; "delay" and
"observation_noise" are only recorded in ``episode_levels``, for the transforms that apply them.
A continuous draw is a config not seen before, so each such reset builds and settles one dm env
(tens of ms: see ``use_task``).

Drawn courses (task.leg.course=random, leg_obstacles): a training engine draws each episode's
course after its levels, with the same RNG, and runs the episode on that course's config; its
models hold a box slot for every box the ranges allow (a shorter course parks the rest past the
rail), so that every course has one layout, and the kernel reads each simulation's own boxes.
"""

from __future__ import annotations

import copy
import dataclasses
import json

import mujoco
import numpy as np

from hydraulic_hop.config import TaskConfig
from hydraulic_hop.config.compose import to_task_config
from hydraulic_hop.config.perturb import perturbed_task, replaced
from hydraulic_hop.envs.randomization import LEVELS_KEY, EpisodeLevels, physical
from hydraulic_hop.physics import hydraulics_kernel as hk
from hydraulic_hop.physics import leg_kernel as K
from hydraulic_hop.physics.divergence import INSTABILITY_IDS
from hydraulic_hop.physics.hydraulics import HydraulicCylinders
from hydraulic_hop.physics.mjc import DataPointers, mujoco_states, set_mujoco_states
from hydraulic_hop.tasks.course import Course, generate
from hydraulic_hop.tasks.leg import (
    BOXES_SEEN,
    KINDS,
    EpisodeStarts,
    EpisodeTargets,
    make_leg_environment,
)

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_INSTABILITY_IDS = np.array(INSTABILITY_IDS, dtype=np.int64)


def _key(config: dict) -> str:
    """Equal for equal configs: canonical JSON (floats by repr, which round-trips exactly)."""
    return json.dumps(config, sort_keys=True)


def _config_key(task: TaskConfig) -> str:
    return _key(dataclasses.asdict(task))


def _sizes(model: mujoco.MjModel) -> tuple:
    """The model's sizes: models with equal sizes lay out their MjData alike."""
    return tuple((name, getattr(model, name)) for name in dir(model)
                 if name.startswith("n") and isinstance(getattr(model, name), int))


class _Model:
    """What the simulations of one task config share, from a dm_control env of that config: its
    MjModel (kept alive here: the kernels hold its address), kernel parameters, hydraulic config
    and the settled start its resets restore."""

    def __init__(self, task: TaskConfig, key: str):
        self.task, self.key = task, key
        self.env = env = make_leg_environment(task)
        physics = env.physics
        self.model = m = physics.model.ptr
        self.address = m._address
        # dm_control's first reset settles the servos and keeps the MuJoCo data that settling
        # left (time, warm start); later resets start from mj_resetData plus the settled state.
        rows = []
        for _ in range(2):
            env.reset()
            row = np.empty(mujoco.mj_stateSize(m, _STATE))
            mujoco.mj_getState(m, physics.data.ptr, row, _STATE)
            rows.append(row)
        self.first_row, self.later_row = rows
        self.start_state = physics.state[0].copy()  # the settled hold segment and signals
        self.start_cylinders = copy.deepcopy(env.task._settled[1])
        self.params = physics.params
        self.hydraulics = task.leg.hydraulics
        self.foot_radius = task.leg.model.foot_radius

    def as_dict(self) -> dict:
        return dataclasses.asdict(self.task)

    def mismatch(self, other: "_Model") -> str | None:
        """What keeps this model's simulations from running beside ``other``'s in one batch:
        the task, the decision timing, the model's layout and ids, or the hydraulic sub-steps
        (None: nothing)."""
        a, b = self.env, other.env
        checks = {"task name": (self.task.name, other.task.name),
                  "substeps per decision": (a._n_sub_steps, b._n_sub_steps),
                  "step limit": (a._step_limit, b._step_limit),
                  "model sizes": (_sizes(self.model), _sizes(other.model)),
                  "kernel ids": (a.physics.ids.tolist(), b.physics.ids.tolist()),
                  "obstacle slots": (a.physics.obstacle_boxes.shape,
                                     b.physics.obstacle_boxes.shape),
                  "rig qpos": (int(a.physics._qpos_rig[0]), int(b.physics._qpos_rig[0])),
                  "hydraulic sub-steps": (self.start_cylinders.state.shape,
                                          other.start_cylinders.state.shape)}
        for what, (mine, theirs) in checks.items():
            if mine != theirs:
                return what
        return None


class LegEngine:
    """N hydraulic legs of one leg task; ``step`` advances one decision period for all."""

    system = "leg"

    def __init__(self, task: TaskConfig, num_envs: int, training: bool = False):
        """``training``: episodes start where ``task.leg.start_ranges`` says and draw targets
        within ``task.leg.target_jitter`` (tasks/leg.py's EpisodeStarts, EpisodeTargets) and
        models from ``task.randomize``; otherwise every episode starts at 0 at the task's
        target, on the nominal model (``pin_levels`` aside). With task.leg.course=random a
        training engine also draws each episode's course (tasks/course.py), after its levels;
        its models keep a box slot for every box the ranges allow."""
        # the most boxes a course of a training engine that draws them has (the fixed one
        # included): every model of it holds that many, so they share one layout
        self._course_slots = 0
        if training and task.leg.course == "random":
            course = Course.of_task(task)
            self._course_slots = max(task.leg.course_ranges.boxes[1], len(course.boxes))
            task = replaced(task, course.overrides(task, self._course_slots))
        self.task, self.cfg, self.num_envs = task, task.leg, num_envs
        # each simulation's curriculum level (task.leg.course_levels)
        self.course_levels = np.zeros(num_envs, dtype=np.int64)
        self._nominal = nominal = _Model(task, _config_key(task))
        # the engine's config and those a simulation runs or switches to at its next reset
        self._models = {nominal.key: nominal}
        self.reference_env = env = nominal.env
        physics = env.physics
        self.model = m = nominal.model
        self.n_sub_steps = env._n_sub_steps
        self.ids = physics.ids
        self._rig_x = int(physics._qpos_rig[0])
        self.obstacle_geoms = physics.obstacle_geoms
        # per simulation: the boxes of the course its model holds
        self.obstacle_boxes = np.repeat(physics.obstacle_boxes, num_envs, axis=0)
        self.datas = [mujoco.MjData(m) for _ in range(num_envs)]
        self.pointers = DataPointers(self.datas)
        self.state = np.zeros((num_envs, K.STATE_SIZE))
        self.cylinders = HydraulicCylinders(self.cfg.hydraulics, batch_shape=(num_envs, 2))
        self._plan = self.cylinders.plan(m.opt.timestep)
        self.cylinders._match_substeps(int(self._plan[0, hk.L_N]))
        # per simulation: its model's address, kernel parameters, config (its key) and the
        # config its next reset switches to (None: it stays)
        self.model_addresses = np.full(num_envs, nominal.address, dtype=np.int64)
        self.params = np.tile(nominal.params, (num_envs, 1))
        self._current: list[str] = [nominal.key] * num_envs
        self._pending: list[str | None] = [None] * num_envs
        self.episodes = np.zeros(num_envs, dtype=np.int64)  # resets so far, per env
        # each env's targets and starts, drawn with its own RNG (BatchedEnv seeds them)
        self.targets = [EpisodeTargets(task, training) for _ in range(num_envs)]
        self.starts = [EpisodeStarts(task, training) for _ in range(num_envs)]
        self.rngs = [np.random.RandomState(None) for _ in range(num_envs)]
        # the levels drawn (training only), pinned and observed (task.randomize.observe);
        # checks the drawn ranges
        self.randomization = EpisodeLevels(task, num_envs, training)
        self._pinned: tuple[TaskConfig, str] | None = None  # the pinned levels' config, key
        self._all = np.ones(num_envs, dtype=np.bool_)
        kernel_sizes = K.observation_sizes(KINDS[task.name], BOXES_SEEN[task.leg.course_view])
        self._kernel_keys = [k for k, _ in kernel_sizes]
        # the kernel's entries, then the observed levels (the dm task's order)
        self._obs_sizes = kernel_sizes + (
            [(LEVELS_KEY, len(self.randomization.observed))] if self.randomization.observed
            else [])
        self._keys = [k for k, _ in self._obs_sizes]
        self._kernel_size = sum(n for k, n in self._obs_sizes if k != LEVELS_KEY)
        self._no_samples = np.zeros((0, len(K.RECORD)))
        # nominal until the first reset draws (BatchedEnv seeds the RNGs before it)
        self._reset(range(num_envs), draw=False)

    @property
    def diverged(self) -> np.ndarray:
        return self.state[:, K.DIVERGED] != 0.0

    @property
    def episode_levels(self) -> dict[str, np.ndarray]:
        """The current episodes' level per simulation of every randomized (or pinned) axis,
        in config/perturb.py's AXES order; 0 where a simulation runs the nominal model."""
        return self.randomization.episode_levels

    def runtime_state(self) -> dict:
        """What ``step`` carries from one call to the next (BatchedEnv.runtime_state), each
        simulation's task config and the one its next reset switches to included: the distinct
        configs as plain dicts (``tasks``), indices into them per simulation (``current``;
        ``pending``, -1 for none), and the episodes' levels (``levels``, ``observed_levels``)."""
        keys = list(dict.fromkeys(self._current + [k for k in self._pending if k is not None]))
        return {"mujoco": mujoco_states(self.datas), "state": self.state.copy(),
                "cylinders": self.cylinders.state.copy(),
                "cylinder_outputs": self.cylinders.outputs.copy(),
                "episodes": self.episodes.copy(),
                "tasks": [self._models[k].as_dict() for k in keys],
                "current": [keys.index(k) for k in self._current],
                "pending": [-1 if k is None else keys.index(k) for k in self._pending],
                "course_levels": self.course_levels.copy(),
                **self.randomization.runtime_state()}

    def set_runtime_state(self, saved: dict) -> None:
        if "tasks" in saved:
            keys = [self._restore(task) for task in saved["tasks"]]
            current = [keys[j] for j in saved["current"]]
            pending = [None if j < 0 else keys[j] for j in saved["pending"]]
        else:  # saved before simulations had their own configs: all ran the engine's
            current, pending = [self._nominal.key] * self.num_envs, [None] * self.num_envs
        for i, key in enumerate(current):
            if key != self._current[i]:
                self._switch(i, key)
        self._pending = list(pending)
        self._drop_unused()
        if len(saved["mujoco"]) != self.num_envs:
            raise ValueError(f"{len(saved['mujoco'])} saved MuJoCo states for {self.num_envs} "
                             "simulations")
        for i, blob in enumerate(saved["mujoco"]):
            set_mujoco_states(self._models[self._current[i]].model, [self.datas[i]], [blob])
        self.state[:] = saved["state"]
        self.cylinders.state[:] = saved["cylinders"]
        self.cylinders.outputs[:] = saved["cylinder_outputs"]
        self.episodes[:] = saved["episodes"]
        if "course_levels" in saved:  # saved before the curriculum: every level was 0
            self.course_levels[:] = saved["course_levels"]
        if "levels" in saved:  # saved before the leg drew levels: none were drawn
            self.randomization.set_runtime_state(saved)

    @property
    def segment(self) -> np.ndarray:
        """(N, 2, 6) quintic coefficients of the current segments."""
        return self.state[:, K.SEGMENT:K.SEGMENT + 12].reshape(-1, 2, 6).copy()

    # -- models --------------------------------------------------------------------------------
    def use_task(self, i: int, task: TaskConfig) -> None:
        """Simulation i runs the model of ``task`` from its next reset on, exactly as a dm_control
        env built from ``task`` would (make_leg_environment): its masses, start posture,
        hydraulics and settled start. ``task`` must be this engine's task with other physical
        parameters (config/perturb.py's leg axes): the same name, observation, decision timing
        and model layout (ValueError otherwise). Episode draws stay the engine's: targets, course
        starts, and the first-or-later reset (a dm env's first reset keeps the settling's time
        and warm start, its later ones start afresh), counted per simulation over all its
        configs, so a simulation that switches after its first episode starts as a dm env of
        ``task`` does on its later resets. A config not in use yet costs one dm env's
        construction and settling (tens of ms); the engine keeps a config's model while a
        simulation runs it or is about to. A training engine that randomizes (task.randomize)
        or a pinned one (``pin_levels``) chooses each episode's config itself at the reset,
        replacing what ``use_task`` set."""
        self._use_key(i, task, self._nominal.key if task is self.task else _config_key(task))

    def _use_key(self, i: int, task: TaskConfig, key: str) -> None:
        if key not in self._models:
            self._add(task, key)
        self._pending[i] = None if key == self._current[i] else key
        self._drop_unused()

    def task_of(self, i: int) -> TaskConfig:
        """The task config simulation i runs now (``use_task``'s takes effect at its reset)."""
        return self._models[self._current[i]].task

    def _add(self, task: TaskConfig, key: str) -> None:
        model = _Model(task, key)
        problem = model.mismatch(self._nominal)
        if problem is not None:
            raise ValueError(f"use_task: {task.name!r} with other {problem} than the engine's "
                             f"{self.task.name!r}: only its physical parameters may differ")
        self._models[key] = model

    def _restore(self, saved: dict) -> str:
        """The key of a config saved by ``runtime_state``, its model rebuilt where needed."""
        key = _key(saved)
        if key not in self._models:
            task = to_task_config(saved)
            if _config_key(task) != key:
                raise ValueError("a saved simulation config does not rebuild to itself")
            self._add(task, key)
        return key

    def _switch(self, i: int, key: str) -> None:
        """Simulation i's model, parameters and hydraulics become ``key``'s."""
        model = self._models[key]
        self._current[i], self._pending[i] = key, None
        self.model_addresses[i] = model.address
        self.params[i] = model.params
        self.obstacle_boxes[i] = model.env.physics.obstacle_boxes[0]
        self.cylinders.use_config(model.hydraulics, i)

    def _drop_unused(self) -> None:
        used = {self._nominal.key, *self._current, *self._pending}
        if self._pinned is not None:
            used.add(self._pinned[1])
        for key in [k for k in self._models if k not in used]:
            del self._models[key]

    # -- perturbation levels ---------------------------------------------------------------------
    def pin_levels(self, levels: dict[str, float] | None) -> None:
        """Every later episode of every simulation runs ``levels`` ({axis: level} of the leg's
        axes, as config/perturb.py's perturbed_task takes them) instead of its own draws, in
        training or evaluation; its config is built here (a level the model cannot take raises
        ConfigError and changes nothing). The observed levels (task.randomize.observe) are then
        the pinned ones: an observed axis left out of ``levels`` reads 0, a pinned axis outside
        task.randomize has no slot. None goes back to the engine's own rule: training draws,
        otherwise every simulation's next episode runs the nominal model."""
        if levels is None:
            self.randomization.pin(None)
            self._pinned = None
            for i in range(self.num_envs):
                self.use_task(i, self.task)
            return
        pinned = self.randomization.checked(levels)
        task, key = self._task_of_levels(pinned)
        if key not in self._models:
            self._add(task, key)
        self.randomization.pin(pinned)
        self._pinned = (task, key)
        self._drop_unused()  # an earlier pin's model, unless a simulation still runs it

    def _task_of_levels(self, levels: dict[str, float]) -> tuple[TaskConfig, str]:
        """The config (and its key) of ``perturbed_task(task, levels)``, the transforms' axes
        left out: the engine's own where no physical axis is left."""
        model_levels = physical(levels)
        if not model_levels:
            return self.task, self._nominal.key
        task = perturbed_task(self.task, model_levels)
        return task, _config_key(task)

    # -- episodes --------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None) -> None:
        """LegJumpTask.initialize_episode for the envs in ``mask`` (all when None), each in its
        model: in training with task.randomize, or pinned, the model of its episode's levels,
        drawn (with its RNG, before the target and the start) or pinned; otherwise the one
        ``use_task`` gave it."""
        self._reset(range(self.num_envs) if mask is None else np.flatnonzero(mask), draw=True)

    def _reset(self, ids, draw: bool) -> None:
        switched = False
        levels_rule = self.randomization.chooses(draw)
        for i in ids:
            levels = self.randomization.next(i, self.rngs[i], draw)
            choice = None
            if levels_rule:
                choice = self._pinned if self._pinned is not None else self._task_of_levels(levels)
            if self._course_slots and draw:
                self._move_level(i)
                choice = self._task_on_course(self.task if choice is None else choice[0],
                                              self.rngs[i], int(self.course_levels[i]))
            if choice is not None:
                self._use_key(i, *choice)
            if self._pending[i] is not None:
                self._switch(i, self._pending[i])
                switched = True
            model = self._models[self._current[i]]
            settled = model.start_cylinders  # the settled single env's two cylinder rows
            data = self.datas[i]
            row = model.first_row if self.episodes[i] == 0 else model.later_row
            self.episodes[i] += 1
            target = self.targets[i].next(self.rngs[i])
            offset = self.starts[i].next(self.rngs[i])
            mujoco.mj_setState(model.model, data, row, _STATE)
            data.qpos[self._rig_x] += offset  # the carriage moves the whole leg
            mujoco.mj_forward(model.model, data)
            self.state[i] = model.start_state
            self.cylinders.state[2 * i:2 * i + 2] = settled.state
            self.cylinders.outputs[2 * i:2 * i + 2] = settled.outputs
            foot = data.site_xpos[self.ids[K.I_FOOT_SITE]]
            self.state[i, K.APEX] = foot[2] - model.foot_radius
            self.state[i, K.START_X] = foot[0] - offset  # course positions from the start
            self.state[i, K.TARGET:K.TARGET + 2] = target
        if switched:
            self._drop_unused()

    def _task_on_course(self, task: TaskConfig, rng: np.random.RandomState,
                        level: int) -> tuple[TaskConfig, str]:
        """``task`` on a course drawn from task.leg.course_ranges (at curriculum ``level``) with
        the simulation's RNG (one draw of it seeds the course's own generator), and its key."""
        ranges = self.cfg.course_ranges
        if self.cfg.course_levels:
            ranges = ranges.at_level(level, self.cfg.course_levels)
        course = generate(ranges, np.random.default_rng(rng.randint(2**31)))
        task = replaced(task, course.overrides(task, self._course_slots))
        return task, _config_key(task)

    def _move_level(self, i: int) -> None:
        """Simulation i's curriculum level after the episode it ends now: up if that cleared its
        course (leg_obstacles's end rule: landed past the end line, no collision), down
        otherwise; the reset that starts a simulation's first episode moves nothing."""
        if not self.cfg.course_levels or self.episodes[i] < 2:
            return
        s = self.state[i]
        foot_x = self.datas[i].site_xpos[self.ids[K.I_FOOT_SITE]][0] - s[K.START_X]
        cleared = (s[K.LANDED] != 0.0 and s[K.COLLIDED] == 0.0 and s[K.DIVERGED] == 0.0
                   and foot_x > self.params[i, K.P_COURSE_END])
        step = 1 if cleared else -1
        self.course_levels[i] = min(max(self.course_levels[i] + step, 0),
                                    self.cfg.course_levels - 1)

    def training_figures(self) -> dict[str, float]:
        """What the training recording logs of the engine: with a curriculum, the simulations'
        mean level and the share of them at the top level."""
        if not self.cfg.course_levels:
            return {}
        top = self.cfg.course_levels - 1
        return {"course_level_mean": float(self.course_levels.mean()),
                "course_level_top": float(np.mean(self.course_levels == top))}

    def step(self, action: np.ndarray) -> None:
        """One decision period: ``action`` (N, 12) quintic coefficients (the decoder's)."""
        self.state[:, K.SEGMENT:K.SEGMENT + 12] = action
        self.state[:, K.SEGMENT_TIME] = 0.0
        cyl = self.cylinders
        K.control_step(self.model_addresses, self.pointers.table, self._all, self.state,
                       cyl.state, cyl.outputs, cyl.constants, self._plan, self.params, self.ids,
                       self.obstacle_geoms, self.pointers.contact_stride, self.n_sub_steps,
                       True, _INSTABILITY_IDS, 0, 0, self._no_samples, 0.0)

    # -- task ------------------------------------------------------------------------------------
    def termination(self, check: np.ndarray) -> np.ndarray:
        """LegJumpTask.get_termination (without divergence) for the envs in ``check``."""
        return K.end_of_step(self.pointers.table, self.state, self.ids, self.params,
                             np.ascontiguousarray(check & ~self.diverged))

    def observation_array(self, keys: list) -> np.ndarray:
        """``observation()``'s entries side by side in ``keys``' order: the kernel's signals
        and, with task.randomize.observe, "randomized_levels"."""
        values = np.empty((self.num_envs, self._kernel_size))
        K.observe(self.model_addresses, self.pointers.table, self.state, self.cylinders.state,
                  self.params, self.ids, self.obstacle_boxes, values)
        if keys == self._kernel_keys:
            return values
        if self.randomization.observed:
            values = np.concatenate([values, self.randomization.observed_levels], axis=1)
        if keys == self._keys:
            return values
        obs = self._split(values)
        return np.concatenate([obs[k] for k in keys], axis=1)

    def _split(self, values: np.ndarray) -> dict:
        out, start = {}, 0
        for key, size in self._obs_sizes:
            out[key] = values[:, start:start + size]
            start += size
        return out

    def observation(self) -> dict:
        """LegJumpTask.get_observation for all envs, each (N, k); never NaN."""
        return self._split(self.observation_array(self._keys))
