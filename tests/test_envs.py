"""make_env: specs, transform stack, rewards against paper B's formulas, batching, bad input."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from hydraulic_hop import make_env
from hydraulic_hop.config import ConfigError

TASKS = ["pogo_single", "pogo_stutter"]


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("reward", ["height", "efficiency"])
def test_check_env_specs(task, reward):
    check_env_specs(make_env(task, seed=0, reward={"kind": reward}))


def test_check_env_specs_batched():
    env = make_env("pogo_single", num_envs=3, seed=0)
    check_env_specs(env)
    assert env.batch_size == torch.Size([3])


def test_observation_is_scaled_physical_state():
    env = make_env("pogo_single", seed=0)
    td = env.rollout(20)
    physical = torch.cat([td["next", k] for k in
                          ("height", "height_velocity", "actuator_position", "actuator_velocity")],
                         -1)
    scale = torch.tensor(env.task_config.observation_scale)
    torch.testing.assert_close(td["next", "observation"], physical / scale)


def test_height_reward_is_papers_normalised_height():
    env = make_env("pogo_single", seed=1, reward={"height_max": 0.02})
    td = env.rollout(500)
    height = td["next", "height"]
    expected = (height / 0.02).clamp(0.0, 1.0)  # x_min = 0: reward only off the ground
    torch.testing.assert_close(td["next", "reward"], expected)


def test_efficiency_reward_is_height_over_cumulative_power():
    env = make_env("pogo_stutter", seed=2, reward={"kind": "efficiency", "efficiency_max": 0.01})
    td = env.rollout(500)
    nxt = td["next"]
    # Cumulative power is the running sum of per-step power (paper B's sum over t of p_t).
    torch.testing.assert_close(nxt["cumulative_power"].squeeze(-1),
                               nxt["power"].squeeze(-1).cumsum(0), rtol=1e-5, atol=1e-7)
    e = torch.where(nxt["cumulative_power"] > 0, nxt["height"] / nxt["cumulative_power"],
                    torch.zeros_like(nxt["height"]))
    torch.testing.assert_close(nxt["reward"], (e / 0.01).clamp(0, 1), rtol=1e-5, atol=1e-6)
    assert (nxt["reward"] > 0).any()  # the random hops earned something: the test is not vacuous


@pytest.mark.parametrize("task,jumps", [("pogo_single", 1), ("pogo_stutter", 2)])
def test_episode_ends_at_the_papers_landing(task, jumps):
    env = make_env(task, seed=0)
    # Saturated pushes: the pogo hops within a few steps.
    policy = lambda td: td.set("action", torch.ones(1) * (1 if int(td["step_count"]) % 20 < 8
                                                          else -1))
    td = env.rollout(500, policy)
    nxt = td["next"]
    airborne = nxt["height"].squeeze(-1) > 0
    landings = int((airborne[:-1] & ~airborne[1:]).sum())
    assert bool(nxt["terminated"][-1]) and not bool(nxt["truncated"][-1])
    assert landings == jumps
    assert td.shape[-1] < 500


def test_time_limit_truncates_at_500_steps():
    env = make_env("pogo_single", seed=0)
    td = env.rollout(600, lambda td: td.set("action", torch.zeros(1)), break_when_any_done=True)
    assert td.shape[-1] == 500
    assert bool(td["next", "truncated"][-1]) and not bool(td["next", "terminated"][-1])


def test_batched_envs_match_single_envs():
    batched = make_env("pogo_single", num_envs=2, seed=5)
    actions = torch.rand(30, 2, 1) * 2 - 1
    i = iter(range(30))
    td_b = batched.rollout(30, lambda td: td.set("action", actions[next(i)]),
                           break_when_any_done=False)
    for k in range(2):
        single = make_env("pogo_single", seed=5 + k)
        j = iter(range(30))
        td_s = single.rollout(30, lambda td: td.set("action", actions[next(j), k]),
                              break_when_any_done=False)
        torch.testing.assert_close(td_b["next", "height"][k], td_s["next", "height"])


def test_unknown_task_names_it():
    with pytest.raises(ConfigError, match="'pogo_triple'"):
        make_env("pogo_triple")


@pytest.mark.parametrize("overrides,name", [
    ({"pogo": {"stroke": -0.01}}, "pogo.stroke"),
    ({"pogo": {"damping_ratio": 5.0}}, "pogo.damping_ratio"),
    ({"pogo": {"physics_timestep": 0.003}}, "pogo.control_timestep"),
    ({"reward": {"kind": "speed"}}, "task.reward.kind"),
    ({"jumps": 0}, "task.jumps"),
    ({"reward": {"height_max": -1.0}}, "task.reward.height_min"),
    ({"wings": 2}, "wings"),
])
def test_bad_config_values_name_themselves(overrides, name):
    with pytest.raises(ConfigError, match=name.replace(".", r"\.")):
        make_env("pogo_single", **overrides)


def test_bad_num_envs():
    with pytest.raises(ValueError, match="num_envs=0"):
        make_env("pogo_single", num_envs=0)
