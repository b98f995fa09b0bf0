"""Per-simulation models in the batched leg engine (domain randomization, LegEngine.use_task).

A simulation given a perturbed task config runs exactly what a dm_control env built from that
config runs (equality is exact, as in tests/test_batched.py); the others keep running the
engine's own model, bit for bit; a saved runtime state carries each simulation's config. A
training engine with task.randomize draws each simulation's levels per episode
(envs/randomization.py, the pogo's rule) and runs ``perturbed_task(task, levels)``.
"""

import pickle

import numpy as np
import pytest
import torch
from test_randomize import _assert_first_episode_equal, _levels_of, _steps

from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.config.perturb import perturbed_task
from hydraulic_hop.envs.leg_engine import LegEngine
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.envs.randomization import LEVELS_KEY
from hydraulic_hop.physics.hydraulics import HydraulicConfig, HydraulicCylinders

# two sets of leg axes at once: hydraulics and masses; posture, oil, valve, rig and flow
LEVELS = ({"supply_pressure": -0.15, "leg_mass": 0.1, "friction": 0.5, "piston_area": 0.2},
          {"start_posture": 4.0, "bulk_modulus": -0.3, "valve_bandwidth": 0.3, "rig_mass": -0.1,
           "flow_gain": 0.2})
SEED, STEPS = 5, 6
# four decisions: the window holds a truncation and the resets after it
SHORT = {"leg": {"max_decisions": 4}}


@pytest.fixture(scope="module")
def tasks():
    """The nominal leg_jump config and the two perturbed ones."""
    task = load_task_config("leg_jump", SHORT)
    return (task,) + tuple(perturbed_task(task, levels) for levels in LEVELS)


def _actions(steps, n, seed):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(steps, n, 4, generator=g) * 2 - 1


def _rollout(env, actions):
    it = iter(actions)
    return env.rollout(len(actions), lambda td: td.set("action", next(it)),
                       break_when_any_done=False)


def _randomized_env(tasks, seed=SEED):
    """A batched env of three simulations: 0 nominal, 1 and 2 the perturbed configs."""
    env = make_env_from_config(tasks[0], num_envs=3, seed=seed, engine="batched")
    engine = env.base_env.engine
    engine.use_task(1, tasks[1])
    engine.use_task(2, tasks[2])
    return env


@pytest.fixture(scope="module")
def dm_rollouts(tasks):
    """Simulation k's reference: a dm_control env of config k, seeded as the batch seeds env k."""
    actions = _actions(STEPS, 3, SEED)
    return [_rollout(make_env_from_config(cfg, seed=SEED + k, engine="dm"), actions[:, k])
            for k, cfg in enumerate(tasks)]


def test_perturbed_simulations_equal_dm_envs_of_their_configs(tasks, dm_rollouts):
    env = _randomized_env(tasks)
    td_b = _rollout(env, _actions(STEPS, 3, SEED))
    keys = sorted(dm_rollouts[0].keys(True, True), key=str)
    assert keys == sorted(td_b.keys(True, True), key=str)
    for key in [("next", "foot_position"), ("next", "pressure_a"), ("next", "pressure_b"),
                ("next", "cylinder_velocity"), ("next", "reward"), ("next", "hydraulic_energy")]:
        assert key in keys
    for k, td_s in enumerate(dm_rollouts):
        for key in keys:
            got, want = td_b[key][k], td_s[key]
            assert got.dtype == want.dtype and got.shape == want.shape, key
            assert torch.equal(got, want), (k, key, (got.double() - want.double()).abs().max())
    # the perturbations change the physics (else the comparison proves nothing), from the
    # settled start on (start posture, masses, pressures)
    for td_s in dm_rollouts[1:]:
        assert not torch.equal(td_s["pressure_a"][0], dm_rollouts[0]["pressure_a"][0])
        assert not torch.equal(td_s["next", "reward"], dm_rollouts[0]["next", "reward"])
    # the episodes ended and restarted inside the window, in the perturbed models too
    assert all(int(td["next", "done"].sum()) >= 1 for td in dm_rollouts)
    engine = env.base_env.engine
    assert [engine.task_of(i) for i in range(3)] == list(tasks)


def _continue(env, td, actions):
    """``len(actions)`` steps from ``td``, resetting done envs (what a collector does); the
    steps' tensordicts stacked."""
    out = []
    for action in actions:
        td["action"] = action
        step, td = env.step_and_maybe_reset(td)
        out.append(step.clone())
    return torch.stack(out)


def test_runtime_state_round_trip_with_perturbed_simulations(tasks):
    actions = _actions(7, 3, 1)
    env = _randomized_env(tasks)
    td = env.reset()
    _continue(env, td, actions[:2])
    engine = env.base_env.engine
    # switches still pending at the save: simulation 1 back to nominal, 0 to config 2
    engine.use_task(1, tasks[0])
    engine.use_task(0, tasks[2])
    saved, saved_td = env.base_env.runtime_state(), td.clone()
    want = _continue(env, td, actions[2:])
    # a fresh nominal env (other seed) continues from the saved state exactly
    other = make_env_from_config(tasks[0], num_envs=3, seed=SEED + 100, engine="batched")
    other.base_env.set_runtime_state(saved)
    got = _continue(other, saved_td, actions[2:])
    for key in want.keys(True, True):
        assert torch.equal(got[key], want[key]), key
    # every simulation reset in that window (the truncation), so the pending switches happened
    restored = other.base_env.engine
    assert [restored.task_of(i) for i in range(3)] == [tasks[2], tasks[0], tasks[2]]
    assert np.array_equal(restored.params, engine.params)
    assert np.array_equal(restored.cylinders.constants, engine.cylinders.constants)


def _hold(engine):
    return engine.segment.reshape(engine.num_envs, 12)


def test_back_to_nominal_is_the_nominal_engine_bit_for_bit(tasks):
    """A simulation that ran a perturbed model and is given the nominal config again (an equal
    config, not the same object) runs what an engine that never switched runs."""
    nominal_copy = perturbed_task(tasks[0], {"supply_pressure": 0.0})
    plain, switched = LegEngine(tasks[0], 2), LegEngine(tasks[0], 2)
    switched.use_task(0, tasks[2])
    switched.reset(None)
    assert not np.array_equal(switched.observation_array(["pressure_a"])[0],
                              plain.observation_array(["pressure_a"])[0])
    switched.step(_hold(switched))
    switched.use_task(0, nominal_copy)
    for engine in (plain, switched):
        engine.reset(None)
        for _ in range(2):
            engine.step(_hold(engine))
    assert np.array_equal(switched.state, plain.state, equal_nan=True)  # landing_x: NaN
    assert np.array_equal(switched.cylinders.state, plain.cylinders.state)
    assert np.array_equal(switched.cylinders.outputs, plain.cylinders.outputs)
    assert np.array_equal(switched.params, plain.params)
    assert np.array_equal(switched.cylinders.constants, plain.cylinders.constants)
    assert np.array_equal(switched.observation_array(list(plain.observation())),
                          plain.observation_array(list(plain.observation())))
    assert switched._models.keys() == {switched._nominal.key}  # the perturbed model is dropped


def test_use_task_refuses_another_layout(tasks):
    engine = LegEngine(tasks[0], 1)
    with pytest.raises(ValueError, match="step limit"):
        engine.use_task(0, load_task_config("leg_jump", {"leg": {"max_decisions": 5}}))
    assert engine._pending == [None]


def test_cylinders_with_their_own_configs_step_as_separate_batches():
    """HydraulicCylinders.use_config: rows with another config step as a batch of that config
    does, bit for bit, and reset to its rest pressures; the others are untouched."""
    nominal = HydraulicConfig()
    other = HydraulicConfig(supply_pressure=12e6, bulk_modulus=1.0e9, spool_frequency_hz=80.0,
                            rated_flow=1.5e-4, viscous_friction=900.0, coulomb_friction=30.0,
                            relief_pressure=20e6)
    mixed, alone = HydraulicCylinders(nominal, (2, 2)), HydraulicCylinders(nominal, (2, 2))
    reference = HydraulicCylinders(other, (2, 2))
    dt = 5e-4
    mixed.plan(dt)  # a plan held before the change is updated in place
    held = mixed.plan(dt)
    mixed.use_config(other, 1)
    load = np.array([[100.0, -50.0], [300.0, 20.0]])
    for cyl in (mixed, alone, reference):
        cyl.reset(np.full((2, 2), 0.03), load_force=load)
    rng = np.random.default_rng(0)
    for _ in range(50):
        command, velocity = rng.uniform(-1, 1, (2, 2)), rng.uniform(-0.2, 0.2, (2, 2))
        for cyl in (mixed, alone, reference):
            cyl.step(command, np.full((2, 2), 0.03), velocity, dt)
    assert held is mixed.plan(dt)
    assert np.array_equal(mixed.state[:2], alone.state[:2])
    assert np.array_equal(mixed.outputs[:2], alone.outputs[:2])
    assert np.array_equal(mixed.state[2:], reference.state[2:])
    assert np.array_equal(mixed.outputs[2:], reference.outputs[2:])
    high = np.full((2, 2, 2), 20.5e6)  # [pA, pB] of every cylinder: past other's relief only
    assert np.array_equal(mixed.relief_flows(high)[:, 1], reference.relief_flows(high)[:, 1])
    assert not mixed.relief_flows(high)[:, 0].any()
    with pytest.raises(ValueError, match="sub-steps"):
        mixed.use_config(HydraulicConfig(max_substep=1e-4), 0)


# -- levels drawn per episode (task.randomize) -------------------------------------------------
# Three leg axes: the hydraulics, the masses (the MJCF) and the start posture (the settled start)
RANDOMIZE = {"supply_pressure": [-0.15, 0.1], "leg_mass": [-0.1, 0.15],
             "start_posture": [-4.0, 4.0]}


def _randomized_task(observe=False, randomize=None):
    return load_task_config("leg_jump", {**SHORT, "randomize": {**(randomize or RANDOMIZE),
                                                                 "observe": observe}})


def _batched(task, n, seed, training):
    return make_env_from_config(task, num_envs=n, seed=seed, engine="batched", training=training)


def test_drawn_simulations_equal_dm_envs_of_their_perturbed_tasks():
    task = _randomized_task()
    env = _batched(task, 3, SEED, training=True)
    td = env.reset()
    drawn = [_levels_of(env, i) for i in range(3)]
    assert [list(d) for d in drawn] == [list(RANDOMIZE)] * 3  # AXES order, the draw order
    actions = _actions(3, 3, SEED)
    out = _steps(env, td, actions)
    engine = env.base_env.engine
    for i, levels in enumerate(drawn):
        model = perturbed_task(task, levels)
        assert engine.task_of(i) == model
        reference = _rollout_first(make_env_from_config(model, seed=SEED + i, engine="dm"),
                                   actions[:, i])
        assert reference.shape[0] >= 2
        _assert_first_episode_equal(out, i, reference)
    # three models, none the nominal one: the draws really change the physics
    assert len(set(engine.model_addresses.tolist()) - {engine.model._address}) == 3
    assert len({tuple(row) for row in engine.params}) == 3  # the supply pressures


def _rollout_first(env, actions):
    it = iter(actions)
    return env.rollout(len(actions), lambda td: td.set("action", next(it)))


def test_leg_levels_lie_in_their_ranges_differ_and_repeat_with_the_seed():
    randomize = {"friction": [-0.5, 0.5], "delay": [0, 3], "observation_noise": [0.0, 0.05]}
    task = _randomized_task(randomize=randomize)
    env = _batched(task, 4, seed=1, training=True)
    td = env.reset()
    first = env.base_env.episode_levels
    assert list(first) == list(randomize)
    for name, (low, high) in randomize.items():
        assert ((first[name] >= low) & (first[name] <= high)).all(), name
    assert len(set(first["friction"])) == 4 and len(set(first["observation_noise"])) == 4
    assert (first["delay"] == np.round(first["delay"])).all()
    # the transforms' axes change no model: only friction's draws do
    engine = env.base_env.engine
    assert [engine.task_of(i) for i in range(4)] == \
        [perturbed_task(task, {"friction": v}) for v in first["friction"]]
    # a partial reset draws anew for the reset simulations only
    td["_reset"] = torch.tensor([[True], [False], [True], [False]])
    env.reset(td)
    second = env.base_env.episode_levels
    for name in ("friction", "observation_noise"):
        assert (second[name] != first[name]).tolist() == [True, False, True, False], name
    # the same seed draws the same levels, another seed others
    again = _batched(task, 4, seed=1, training=True)
    again.reset()
    for name in randomize:
        assert np.array_equal(again.base_env.episode_levels[name], first[name]), name
    other = _batched(task, 4, seed=2, training=True)
    other.reset()
    assert not np.array_equal(other.base_env.episode_levels["friction"], first["friction"])


def test_leg_evaluation_env_is_nominal():
    task = _randomized_task()
    env = _batched(task, 2, SEED, training=False)
    out = _rollout(env, _actions(6, 2, SEED))  # through a truncation and its resets
    assert int(out["next", "done"].sum()) >= 2
    base = env.base_env
    assert {k: v.tolist() for k, v in base.episode_levels.items()} == \
        {name: [0.0, 0.0] for name in RANDOMIZE}
    engine = base.engine
    assert [engine.task_of(i) for i in range(2)] == [task, task]
    assert (engine.model_addresses == engine.model._address).all()
    assert engine._models.keys() == {engine._nominal.key}


def test_leg_pinned_levels_run_one_perturbed_model_on_every_simulation():
    task = _randomized_task(observe=True)
    env = _batched(task, 2, SEED, training=False)
    base, engine = env.base_env, env.base_env.engine
    with pytest.raises(ConfigError, match="stiffness"):
        base.pin_levels({"stiffness": 0.1})  # a pogo axis
    pinned = {"friction": 0.5, "supply_pressure": -0.1}
    base.pin_levels(pinned)
    td = env.reset()
    assert {k: v.tolist() for k, v in base.episode_levels.items()} == \
        {"supply_pressure": [-0.1, -0.1], "friction": [0.5, 0.5], "leg_mass": [0.0, 0.0],
         "start_posture": [0.0, 0.0]}  # AXES order
    assert engine.observation()[LEVELS_KEY].tolist() == [[-0.1 / 0.15, 0.0, 0.0]] * 2
    model = perturbed_task(task, {"supply_pressure": -0.1, "friction": 0.5})
    assert [engine.task_of(i) for i in range(2)] == [model, model]
    assert len(engine._models) == 2  # one model for both simulations
    actions = _actions(3, 2, SEED)
    out = _steps(env, td, actions)
    for i in range(2):
        reference = _rollout_first(make_env_from_config(model, seed=SEED + i, engine="dm"),
                                   actions[:, i])
        _assert_first_episode_equal(out, i, reference, skip=(LEVELS_KEY, "observation"))
    base.pin_levels(None)
    td = env.reset()
    assert {k: v.tolist() for k, v in base.episode_levels.items()} == \
        {name: [0.0, 0.0] for name in RANDOMIZE}
    assert [engine.task_of(i) for i in range(2)] == [task, task]
    assert not td[LEVELS_KEY].any()


def test_leg_observed_levels_are_the_normalized_draws_and_zeros_in_evaluation():
    task = _randomized_task(observe=True)
    train = _batched(task, 3, SEED, training=True)
    td = train.reset()
    levels = train.base_env.episode_levels
    scale = {name: max(abs(low), abs(high)) for name, (low, high) in RANDOMIZE.items()}
    expected = np.stack([levels[name] / scale[name] for name in RANDOMIZE], axis=1)
    observed = train.base_env.engine.observation()[LEVELS_KEY]  # the base env's float64 entry
    assert observed.dtype == np.float64 and np.array_equal(observed, expected)
    assert (np.abs(expected) <= 1).all() and np.abs(expected).min() > 0
    # the policy's observation ends with them (scale 1), on the reset and on every step
    as_float = torch.from_numpy(expected).float()
    assert torch.equal(td[LEVELS_KEY], as_float)
    assert torch.equal(td["observation"][:, -3:], as_float)
    step = train.step(td.set("action", torch.zeros(3, 4)))
    assert torch.equal(step["next", "observation"][:, -3:], as_float)
    # evaluations, batched or dm, see zeros of the same size
    plain = _batched(load_task_config("leg_jump", SHORT), 3, SEED, training=False)
    size = plain.observation_spec["observation"].shape[-1]
    assert train.observation_spec["observation"].shape[-1] == size + 3
    evaluation = _batched(task, 3, SEED, training=False)
    td_eval = evaluation.reset()
    assert td_eval["observation"].shape == (3, size + 3)
    assert torch.equal(td_eval[LEVELS_KEY], torch.zeros(3, 3))
    assert not td_eval["observation"][:, -3:].any()
    dm = make_env_from_config(task, seed=SEED, engine="dm")
    td_dm = dm.reset()
    assert dm.base_env.observation_spec[LEVELS_KEY].shape == (3,)
    assert dm.base_env.observation_spec[LEVELS_KEY].dtype == torch.float64
    assert td_dm["observation"].shape == (size + 3,) and not td_dm[LEVELS_KEY].any()
    assert torch.equal(td_dm["observation"], td_eval["observation"][0])
    # without observe, no entry
    assert LEVELS_KEY not in _batched(_randomized_task(), 2, SEED, True).reset().keys()


def test_leg_runtime_state_round_trip_continues_identically():
    # two model axes and one of the transforms' (its queue is in the TaskEnv's state)
    randomize = {"leg_mass": [-0.1, 0.15], "bulk_modulus": [-0.3, 0.3], "delay": [0, 2]}
    task = _randomized_task(observe=True, randomize=randomize)
    actions = _actions(10, 3, 2)
    first = _batched(task, 3, seed=2, training=True)
    td = first.reset()
    for t in range(5):
        _, td = first.step_and_maybe_reset(td.set("action", actions[t]))
    saved = pickle.loads(pickle.dumps(first.runtime_state()))  # as a resume file holds it
    at_save, levels_at_save = td.clone(), first.base_env.episode_levels
    want = _continue(first, td, actions[5:])
    assert int(want["next", "done"].sum()) >= 3  # draws after the save are compared too
    resumed = _batched(task, 3, seed=99, training=True)
    resumed.set_runtime_state(saved)
    for name, values in levels_at_save.items():
        assert np.array_equal(resumed.base_env.episode_levels[name], values), name
    got = _continue(resumed, at_save, actions[5:])
    for key in want.keys(True, True):
        assert torch.equal(got[key], want[key]), key
    for name in randomize:
        assert np.array_equal(resumed.base_env.episode_levels[name],
                              first.base_env.episode_levels[name]), name
    assert np.array_equal(resumed.base_env.engine.params, first.base_env.engine.params)
