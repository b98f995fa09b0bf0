"""Per-simulation models in the batched leg engine (domain randomization, LegEngine.use_task).

A simulation given a perturbed task config runs exactly what a dm_control env built from that
config runs (equality is exact, as in tests/test_batched.py); the others keep running the
engine's own model, bit for bit; a saved runtime state carries each simulation's config.
"""

import numpy as np
import pytest
import torch

from hydraulic_hop.config import load_task_config
from hydraulic_hop.config.perturb import perturbed_task
from hydraulic_hop.envs.leg_engine import LegEngine
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.physics.hydraulics import HydraulicConfig, HydraulicCylinders

# two sets of leg axes at once: hydraulics and masses; posture, oil, valve, rig and flow
LEVELS = ({"supply_pressure": -0.15, "leg_mass": 0.1, "friction": 0.5},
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
