"""make_env: transform stack, rewards against paper B's formulas, bad input.

The contract every task keeps on every engine (specs, episode limits, determinism, the engines'
agreement) is tests/test_conformance.py's; batched envs against single ones, test_batched.py's.
"""

import copy
import itertools

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import (
    CatTensors,
    DoubleToFloat,
    ObservationNorm,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.utils import check_env_specs

from hydraulic_hop import make_env
from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.envs.signals import TaskSignals
from hydraulic_hop.tasks.decoder import QuinticActionDecoder

TASKS = ["pogo_single", "pogo_stutter"]


@pytest.mark.parametrize("task", TASKS)
def test_efficiency_reward_env_meets_its_specs(task):
    # the default (height) reward's env: test_conformance.py
    check_env_specs(make_env(task, seed=0, reward={"kind": "efficiency"}))


def test_observation_is_scaled_physical_state():
    env = make_env("pogo_single", seed=0)
    td = env.rollout(20)
    physical = torch.cat([td["next", k] for k in env.task_config.observation], -1)
    scale = torch.tensor(env.task_config.observation_scale)
    torch.testing.assert_close(td["next", "observation"], physical / scale)


@pytest.mark.parametrize("num_envs", [1, 2])
def test_time_and_landings_observation(num_envs):
    """task.observation adds the time since the rest state and the landings so far."""
    overrides = {"observation": ["height", "elapsed_time", "landings"],
                 "observation_scale": [0.01, 0.5, 2.0]}
    env = make_env("pogo_stutter", seed=0, num_envs=num_envs, engine="batched", **overrides)
    assert env.observation_spec["observation"].shape[-1] == 3
    push = TensorDictModule(lambda obs: torch.ones(*obs.shape[:-1], 1), in_keys=["observation"],
                            out_keys=["action"])
    td = env.rollout(200, push)  # a hop, its landing, the stutter's second hop
    n = td.shape[-1]
    steps = torch.arange(1, n + 1, dtype=torch.float32) * 0.01
    obs = td["next", "observation"].reshape(-1, n, 3)
    torch.testing.assert_close(obs[0, :, 1], steps / 0.5)
    landings = td["next", "landings"].reshape(-1, n)[0]
    assert landings[0] == 0 and landings[-1] == 2  # the episode ends at the second landing
    torch.testing.assert_close(obs[0, :, 2], landings / 2.0)
    dm = make_env("pogo_stutter", seed=0, engine="dm", **overrides)
    reference = dm.rollout(200, push)
    torch.testing.assert_close(reference["next", "observation"], obs[0])
    with pytest.raises(ConfigError, match="'apex'"):
        make_env("pogo_single", observation=["apex"], observation_scale=[1.0])
    with pytest.raises(ConfigError, match="one per task.observation entry"):
        make_env("pogo_single", observation=["height"])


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


def _separate_transforms(cfg, **kwargs):
    """The env with the stack TaskSignals replaces, one TorchRL transform per job: DoubleToFloat,
    the reward transform, CatTensors, ObservationNorm (the reward's settings, the observation
    keys and scales taken from make_env's own TaskSignals)."""
    signals = next(t for t in make_env_from_config(cfg, **kwargs).transform
                   if isinstance(t, TaskSignals))
    base = make_env_from_config(cfg, **kwargs).base_env  # a fresh base env, seeded alike
    env = TransformedEnv(base)
    if cfg.system == "leg":
        leg = cfg.leg
        env.append_transform(QuinticActionDecoder(leg.action_low, leg.action_high,
                                                  leg.decision_period))
        float_keys = [k for k, spec in base.observation_spec.items()
                      if spec.dtype == torch.float64]
        env.append_transform(DoubleToFloat(in_keys=float_keys + ["reward"]))
    else:
        env.append_transform(DoubleToFloat())
    env.append_transform(copy.deepcopy(signals.reward))
    env.append_transform(CatTensors(signals.observation_keys, "observation", del_keys=False,
                                    sort=False))
    scale = signals.scale.clone()
    env.append_transform(ObservationNorm(loc=torch.zeros_like(scale), scale=scale,
                                         in_keys=["observation"], standard_normal=True))
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    return env


_BITS = {torch.float32: torch.int32, torch.float64: torch.int64}


# Short step limits, so that every rollout goes through resets too.
_SHORT = {"pogo": {"max_steps": 100}, "leg": {"max_decisions": 12}}


@pytest.mark.parametrize("task,overrides,engine,num_envs", [
    ("pogo_single", {}, "batched", 1), ("pogo_single", {}, "batched", 2),
    ("pogo_single", {}, "dm", 1),
    ("pogo_stutter", {"reward": {"kind": "efficiency"}}, "batched", 2),
    ("leg_jump", {"target": [0.5]}, "batched", 2), ("leg_distance", {}, "batched", 2),
    ("leg_obstacles", {}, "batched", 2), ("leg_obstacles", {}, "dm", 1)])
def test_fused_stack_matches_the_separate_transforms_bit_for_bit(task, overrides, engine,
                                                                 num_envs):
    system = "leg" if task.startswith("leg") else "pogo"
    overrides = {**overrides, system: _SHORT[system]}
    steps = 250 if system == "pogo" else 30
    cfg = load_task_config(task, overrides)
    kwargs = dict(num_envs=num_envs, seed=3, engine=engine)
    fused, separate = make_env_from_config(cfg, **kwargs), _separate_transforms(cfg, **kwargs)
    assert fused.input_spec == separate.input_spec
    assert fused.output_spec == separate.output_spec
    torch.manual_seed(0)
    actions = torch.rand(steps, *fused.action_spec.shape) * 2 - 1
    rollouts = []
    for env in (fused, separate):
        # (TorchRL reads a policy's signature: one argument, the tensordict; the rollout runs
        # within this iteration, so the loop variable it reads is this one's)
        i = itertools.count()
        rollouts.append(env.rollout(steps, lambda td: td.set("action", actions[next(i)]),  # noqa: B023
                                    break_when_any_done=False))
    a, b = rollouts
    assert a["next", "done"].any()  # the reset path was taken too
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        x, y = a[key], b[key]
        assert x.dtype == y.dtype and x.shape == y.shape, key
        if x.dtype in _BITS:
            x, y = x.view(_BITS[x.dtype]), y.view(_BITS[y.dtype])
        assert torch.equal(x, y), key


@pytest.mark.parametrize("batch", [(), (1,), (7,)])
def test_decoder_coefficients_are_segment_from_states_bit_for_bit(batch):
    from tensordict import TensorDict

    from hydraulic_hop.physics.trajectory import segment_from_state

    leg = load_task_config("leg_jump").leg
    decoder = QuinticActionDecoder(leg.action_low, leg.action_high, leg.decision_period)
    g = torch.Generator().manual_seed(0)
    for _ in range(20):  # float32 reference state, as the env's tensordicts hold it
        td = TensorDict({k: torch.randn(*batch, 2, generator=g) * 3
                         for k in ("reference_position", "reference_velocity",
                                   "reference_acceleration")}, batch_size=batch)
        td["action"] = torch.rand(*batch, 4, generator=g) * 2.4 - 1.2  # some out of [-1, 1]
        p_end, v_end = decoder.end_state(td["action"])
        want = segment_from_state(*(td[k].double() for k in ("reference_position",
                                                             "reference_velocity",
                                                             "reference_acceleration")),
                                  p_end, v_end, leg.decision_period).coeffs
        want = want.transpose(-1, -2).reshape(*batch, 12)
        got = decoder.coefficients(td)
        assert got.dtype == torch.float64 and got.shape == want.shape
        assert torch.equal(got.view(torch.int64), want.view(torch.int64))


@pytest.mark.parametrize("task", ["pogo_single", "leg_jump"])
@pytest.mark.parametrize("num_envs,engine", [(1, "dm"), (1, "batched"), (3, "batched"),
                                             (2, "dm")])
def test_one_rule_for_bad_actions(task, num_envs, engine):
    """Non-finite: ValueError naming the action and its env, nothing stepped; out of range:
    clipped to the spec, so it steps exactly as the bound does."""
    env = make_env(task, num_envs=num_envs, engine=engine, seed=0)
    td = env.reset()
    before = td.clone()
    action = env.action_spec.zero()
    action.view(-1)[-1] = float("nan")
    td["action"] = action
    with pytest.raises(ValueError, match=rf"action \[.*nan\] of env {num_envs - 1} "
                                         rf"\(of {num_envs}\) is not finite"):
        env.step(td)
    assert (td["observation"] == before["observation"]).all()
    high = env.action_spec.space.high
    outs = []
    for action in (high + 3.0, high):
        td = env.reset()
        td["action"] = action.expand_as(env.action_spec.zero()).clone()
        outs.append(env.step(td)["next"])
    for key in ("observation", "reward"):
        torch.testing.assert_close(outs[0][key], outs[1][key])
