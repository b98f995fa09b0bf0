"""The Gymnasium adapter (hydraulic_hop.envs.gym): API checks, equality with the TorchRL env,
errors."""

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from hydraulic_hop import make_env
from hydraulic_hop.config import ConfigError
from hydraulic_hop.envs.gym import ENV_IDS, HydraulicHopEnv


@pytest.mark.parametrize("env_id", ["hydraulic_hop/PogoSingle-v0", "hydraulic_hop/LegDistance-v0"])
def test_gymnasium_check_env_passes(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # Only the (true) unbounded observation box is worth a warning.
    messages = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not messages, messages
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
    assert "apex" in info and "step_count" in info
    env.close()


def _torchrl_trajectory(task, seed, actions, **overrides):
    env = make_env(task, seed=seed, **overrides)
    td = env.reset()
    observations, rewards, flags, apex = [td["observation"].numpy().copy()], [], [], []
    for a in actions:
        td["action"] = torch.as_tensor(a)
        nxt = env.step(td)["next"]
        observations.append(nxt["observation"].numpy().copy())
        rewards.append(float(nxt["reward"]))
        flags.append((bool(nxt["terminated"]), bool(nxt["truncated"])))
        apex.append(float(nxt["apex"]))
        if flags[-1][0] or flags[-1][1]:
            break
        td = nxt
    return observations, rewards, flags, apex


def _gym_trajectory(task, seed, actions, **overrides):
    env = HydraulicHopEnv(task, **overrides)
    obs, _ = env.reset(seed=seed)
    observations, rewards, flags, apex = [obs], [], [], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        flags.append((terminated, truncated))
        apex.append(info["apex"])
        if terminated or truncated:
            break
    return observations, rewards, flags, apex


@pytest.mark.parametrize("task,steps,overrides", [
    ("pogo_single", 500, {}),
    ("pogo_single", 500, {"reward": {"kind": "efficiency"}}),
    ("leg_distance", 6, {}),
])
def test_same_observations_and_rewards_as_torchrl_env(task, steps, overrides):
    rng = np.random.default_rng(3)
    dim = 1 if task.startswith("pogo") else 4
    # A push-heavy random command so that the pogo actually leaves the ground and lands.
    actions = np.clip(rng.normal(0.3, 0.8, size=(steps, dim)), -1, 1).astype(np.float32)
    ref = _torchrl_trajectory(task, 7, actions, **overrides)
    got = _gym_trajectory(task, 7, actions, **overrides)
    assert len(got[0]) == len(ref[0])
    np.testing.assert_array_equal(np.stack(got[0]), np.stack(ref[0]))
    assert got[1] == ref[1] and got[2] == ref[2] and got[3] == ref[3]
    if task == "pogo_single":
        assert max(ref[1]) > 0 and ref[2][-1] in [(True, False), (False, True)]


def test_reset_seed_is_reproducible_and_episode_end_needs_reset():
    env = HydraulicHopEnv("pogo_single")
    first = env.reset(seed=5)[0]
    env.step(np.array([1.0], np.float32))
    np.testing.assert_array_equal(env.reset(seed=5)[0], first)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.array([1.0], np.float32))
    assert info["step_count"] <= 500
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], np.float32))


def test_bad_input_is_a_clear_error():
    with pytest.raises(ConfigError, match="unknown task 'pogo_triple'"):
        HydraulicHopEnv("pogo_triple")
    with pytest.raises(ConfigError, match="damping_ratio"):
        HydraulicHopEnv("pogo_single", pogo={"damping_ratio": -1.0})
    env = HydraulicHopEnv("pogo_single")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\) does not match the action space \(1,\)"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match=r"action \[nan\] of env 0 \(of 1\) is not finite"):
        env.step(np.array([np.nan], np.float32))
    # out of range: clipped, as in TorchRL, so 1.5 steps exactly as 1.0 does
    clipped = HydraulicHopEnv("pogo_single")
    clipped.reset(seed=0)
    env.reset(seed=0)
    terminated = False
    while not terminated:  # a hop and its landing
        a, b = env.step(np.array([1.5], np.float32)), clipped.step(np.array([1.0], np.float32))
        assert a[0].tolist() == b[0].tolist() and a[1:4] == b[1:4]
        terminated = a[2]
    with pytest.raises(ValueError, match="render"):
        HydraulicHopEnv("pogo_single", render_mode="human")


def test_registered_ids_pass_overrides():
    env = gymnasium.make("hydraulic_hop/PogoStutter-v0", reward={"kind": "efficiency"})
    assert env.unwrapped.task_config.jumps == 2
    assert env.unwrapped.task_config.reward.kind == "efficiency"
    assert set(ENV_IDS.values()) == {"pogo_single", "pogo_stutter", "leg_jump", "leg_distance",
                                     "leg_obstacles"}



def test_stable_baselines3_accepts_and_trains_on_it():
    """SB3's own env checker accepts the adapter, and its TD3 trains on it: a few updates move
    the policy's action away from what the untrained network chose."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = HydraulicHopEnv("pogo_single", seed=0)
    sb3_check_env(env, warn=True)
    torch.set_num_threads(1)
    model = sb3.TD3("MlpPolicy", env, learning_starts=50, train_freq=25, gradient_steps=5,
                    batch_size=16, policy_kwargs={"net_arch": [16, 16]}, seed=0)
    obs = env.reset(seed=0)[0]
    before, _ = model.predict(obs, deterministic=True)
    model.learn(200)
    after, _ = model.predict(obs, deterministic=True)
    assert after.shape == (1,) and model.num_timesteps == 200
    assert float(after[0]) != float(before[0])  # the 30 gradient steps reached the actor
