"""The leg's physics between decisions: :class:`LegSubstepRecorder`, :func:`replay_leg_substeps`.

The leg env reports its signals once per decision (50 ms by default); :class:`LegSubstepRecorder`
samples its physics between decisions (every 1 ms by default) without changing the episode, and
:func:`replay_leg_substeps` does so for an episode that has already run, by replaying its
actions. :func:`~hydraulic_hop.recording.leg.leg_episode_arrays` takes their samples.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from hydraulic_hop.physics.leg_kernel import M3S_TO_LPS as _M3S_TO_LPS
from hydraulic_hop.physics.leg_kernel import RECORD
from hydraulic_hop.recording.leg import LEG_STATE_KEYS

# the kernel's recorded columns (leg_kernel.RECORD) behind each recorded signal
_RECORDED_PAIRS = {"hip_position": ("hip_x", "hip_z"), "joint_angles": ("q1", "q2"),
                   "foot_position": ("foot_x", "foot_height"),
                   "reference_position": ("reference_x", "reference_z"),
                   "cylinder_length": ("length_hip", "length_knee"),
                   "cylinder_velocity": ("velocity_hip", "velocity_knee"),
                   "pressure_a": ("pressure_a_hip", "pressure_a_knee"),
                   "pressure_b": ("pressure_b_hip", "pressure_b_knee"),
                   "valve_command": ("command_hip", "command_knee"),
                   "supply_flow": ("supply_hip", "supply_knee"),
                   "cylinder_force": ("force_hip", "force_knee")}


class LegSubstepRecorder:
    """Samples a leg env's physics every ``every`` physics substeps while episodes run.

    The leg env reports its signals once per decision (every 50 ms by default); this records
    them between decisions too, without changing what the env computes::

        with LegSubstepRecorder(env, every=2) as recorder:   # every 2 x 0.5 ms
            rollout = run_episode(env, policy)
        arrays = leg_episode_arrays(rollout, decision_period, substeps=recorder.arrays())

    While installed it wraps the env's dm_control ``Environment.reset`` / ``step`` (to mark
    episodes and decisions) and sets ``HydraulicLegPhysics.record_every``: the compiled tracking
    loop (physics/leg_kernel.py) then writes a sample after every ``every``-th substep. It only
    observes, so the observations, rewards and metrics are bit-identical to an unrecorded
    rollout (tests check it). Substeps outside ``Environment.step`` (the settling in the first
    reset) are not sampled. Samples restart at every reset; :meth:`arrays` holds those of the
    last episode: ``time`` (s since its reset, from MuJoCo's clock), the :data:`LEG_STATE_KEYS`
    (instantaneous supply flows), ``cylinder_force`` (the force applied to MuJoCo, friction
    included) and ``decision_time`` (the end of each decision: an episode ends at the substep
    where a rule fires, so the last one is short).
    """

    def __init__(self, env: Any, every: int = 2) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every={every!r} must be a positive number of physics substeps")
        self.every = every
        self.environment = _dm_environment(env)
        self.physics = self.environment.physics
        for name in ("cylinders", "record_every", "recorded", "reference", "foot_height"):
            if not hasattr(self.physics, name):
                raise TypeError(f"{type(self.physics).__name__} is not the hydraulic leg's physics"
                                f" (no {name!r})")
        self._installed = False
        self._originals: tuple[Any, Any] | None = None
        self._clear(0.0)

    # -- install / remove ------------------------------------------------------------------------
    def __enter__(self) -> LegSubstepRecorder:
        self.install()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.remove()

    def install(self) -> None:
        if self._installed:
            return
        env = self.environment
        self._originals = (env.reset, env.step)
        env.reset, env.step = self._reset, self._step
        self._installed = True

    def remove(self) -> None:
        if not self._installed:
            return
        for name in ("reset", "step"):
            self.environment.__dict__.pop(name, None)
        self.physics.record_every = 0
        self._installed = False

    # -- the shadowing methods ---------------------------------------------------------------------
    def _reset(self, *args: Any, **kwargs: Any) -> Any:
        self.physics.record_every = 0  # not the settling of the first reset
        timestep = self._originals[0](*args, **kwargs)
        self._clear(float(self.physics.data.time))
        self.physics.record_count = 0
        self.physics.record_t0 = self._t0
        self._sample()
        return timestep

    def _step(self, action: Any) -> Any:
        self.physics.record_every = self.every
        try:
            timestep = self._originals[1](action)
        finally:
            self.physics.record_every = 0
        for row in self.physics.recorded():
            self._append(dict(zip(RECORD, row)))
        now = float(self.physics.data.time) - self._t0
        if not self._samples["time"] or self._samples["time"][-1] != now:
            self._sample()
        self._decision_time.append(now)
        return timestep

    # -- samples -----------------------------------------------------------------------------------
    def _clear(self, t0: float) -> None:
        self._t0 = t0
        self._samples: dict[str, list[Any]] = {k: [] for k in ("time", *LEG_STATE_KEYS,
                                                               "cylinder_force")}
        self._decision_time: list[float] = []

    def _sample(self) -> None:
        """A sample of the physics now (at resets and decision ends), as the kernel records."""
        p = self.physics
        foot, hip, q = p.foot_position(), p.hip_position(), p.joint_angles()
        ref, lengths, rates = p.reference()[0], p.cylinder_lengths(), p.cylinder_velocities()
        pa, pb, command = p.cylinders.pressure_a, p.cylinders.pressure_b, p.valve_command
        supply = np.maximum(p.cylinders.supply_flow, 0.0) * _M3S_TO_LPS
        force = p.cylinder_forces()
        self._append(dict(zip(RECORD, (
            float(p.data.time) - self._t0, hip[0], hip[1], q[0], q[1], foot[0] - p.start_x,
            p.foot_height(), ref[0], ref[1], lengths[0], lengths[1], rates[0], rates[1], pa[0],
            pa[1], pb[0], pb[1], command[0], command[1], supply[0], supply[1], force[0],
            force[1]))))

    def _append(self, values: dict[str, float]) -> None:
        s = self._samples
        s["time"].append(float(values["time"]))
        for key, (first, second) in _RECORDED_PAIRS.items():
            s[key].append(np.array([values[first], values[second]], dtype=np.float64))

    def arrays(self) -> dict[str, np.ndarray]:
        """The last episode's samples (see the class docstring)."""
        out = {"time": np.array(self._samples["time"], dtype=np.float64)}
        for key, values in self._samples.items():
            if key != "time":
                out[key] = np.array(values, dtype=np.float64).reshape(-1, 2)
        out["decision_time"] = np.array(self._decision_time, dtype=np.float64)
        return out


def _dm_environment(env: Any) -> Any:
    """The dm_control ``Environment`` under a TorchRL env (``TransformedEnv`` /
    ``DMControlWrapper``)."""
    from dm_control.rl.control import Environment

    seen = env
    for _ in range(16):
        if isinstance(seen, Environment):
            return seen
        inner = getattr(seen, "base_env", None)  # TransformedEnv
        if inner is None or inner is seen:
            inner = getattr(seen, "_env", None)  # DMControlWrapper
        if inner is None:
            break
        seen = inner
    raise TypeError(f"{type(env).__name__} does not wrap a dm_control environment")


def replay_leg_substeps(task_cfg: Any, episode: Any, every: int = 2
                        ) -> dict[str, np.ndarray] | None:
    """Substep samples (:meth:`LegSubstepRecorder.arrays`) of a finished leg episode, by replaying
    its actions in a fresh env of ``task_cfg`` (a ``TaskConfig``): leg episodes start from the
    same settled state, so the replay repeats the episode exactly. An env's first episode
    starts with the MuJoCo data its settling left (warm start, time), its later ones from the
    reset data (on the course the same actions end with the foot about 5e-10 m apart): the
    replay runs as a first episode, then, if that is not the episode, as a later one. Returns
    ``None``, with a ``RuntimeWarning``, when neither reproduces the episode's observations and
    rewards, or the replay fails (then record at the decision rate).
    """
    import torch

    from hydraulic_hop.envs.make import make_env_from_config, pin_targets
    from hydraulic_hop.learn.rollouts import episode_target, run_episode

    actions = episode["action"].reshape(-1, episode["action"].shape[-1]).clone()

    def replay(td: Any) -> Any:
        k = int(td["step_count"].reshape(-1)[0])
        return td.set("action", actions[min(k, actions.shape[0] - 1)])

    try:
        env = make_env_from_config(task_cfg)
        target = episode_target(episode, task_cfg)
        if target:  # the episode's own (leg_goal draws one per episode)
            pin_targets(env, target)
        keys = [("next", k) for k in ("foot_position", "pressure_a", "pressure_b", "reward")]
        try:
            for _ in ("first episode", "later episode"):
                with LegSubstepRecorder(env, every=every) as recorder:
                    again = run_episode(env, replay, max_steps=int(actions.shape[0]))
                if again.shape == episode.shape and all(torch.equal(again[k], episode[k])
                                                        for k in keys):
                    return recorder.arrays()
        finally:
            env.close()
    except Exception as err:  # the recording must not cost the run: fall back, say why
        warnings.warn(f"replaying the leg episode failed ({type(err).__name__}: {err}); "
                      "recording it at the decision rate", RuntimeWarning, stacklevel=2)
        return None
    warnings.warn("replaying the leg episode did not reproduce it; recording it at the "
                  "decision rate", RuntimeWarning, stacklevel=2)
    return None
