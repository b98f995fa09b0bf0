"""The batched engine (batched.py) against the dm_control reference envs: equal, step by step.

Equality is exact (torch.equal): the batched engine runs MuJoCo's own substeps (mujoco.batch,
same stage order) and the same numpy arithmetic, elementwise over the batch, as the dm tasks; at
N = 1 the same operations in Python floats. Every task's default config at N = 1 is compared in
tests/test_conformance.py; here N > 1, and at N = 1 what the defaults leave out (paper A's reset).
"""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from hydraulic_hop import make_env
from hydraulic_hop.envs.batched import BatchedEnv

LEG_SHORT = {"leg": {"max_decisions": 4}}


def _random_actions(steps, n, dim, seed):
    g = torch.Generator().manual_seed(seed)
    actions = torch.rand(steps, n, dim, generator=g) * 2 - 1
    # half of them saturated: the pogo then hops and lands, so episodes end early
    saturated = torch.rand(steps, n, 1, generator=g) < 0.5
    return torch.where(saturated, torch.sign(actions), actions)


def _rollout(env, actions):
    it = iter(actions)
    return env.rollout(len(actions), lambda td: td.set("action", next(it)),
                       break_when_any_done=False)


def _assert_equal_to_single_envs(task, steps, seed, overrides, min_ends, n=3):
    # n = 1 runs the engines' scalar (Python float) paths, n > 1 their numpy paths
    batched = make_env(task, num_envs=n, seed=seed, engine="batched", **overrides)
    assert isinstance(batched.base_env, BatchedEnv)
    dim = batched.action_spec.shape[-1]
    actions = _random_actions(steps, n, dim, seed)
    td_b = _rollout(batched, actions)
    ends, singles = 0, []
    for k in range(n):
        single = make_env(task, seed=seed + k, engine="dm", **overrides)
        td_s = _rollout(single, actions[:, k])
        keys = sorted(td_s.keys(True, True), key=str)
        assert keys == sorted(td_b.keys(True, True), key=str)
        for key in keys:
            got, want = td_b[key][k], td_s[key]
            assert got.dtype == want.dtype and got.shape == want.shape, key
            assert torch.equal(got, want), (task, k, key,
                                            (got.double() - want.double()).abs().max())
        ends += int(td_s["next", "done"].sum())
        singles.append(td_s)
        assert torch.isfinite(td_b["next", "observation"]).all()
    # the episodes really ended (and restarted) inside the compared window
    assert ends >= min_ends
    return singles


@pytest.mark.parametrize("task", ["pogo_single", "pogo_stutter"])
def test_pogo_equals_single_envs(task):
    _assert_equal_to_single_envs(task, steps=300, seed=11, overrides={}, min_ends=6)


def test_pogo_equals_single_envs_through_truncation():
    # A zero push never lands: every env is truncated at its 30-step limit, then reset.
    overrides = {"pogo": {"max_steps": 30}}
    n = 3
    batched = make_env("pogo_single", num_envs=n, seed=0, **overrides)
    actions = torch.zeros(70, n, 1)
    actions[:, 1] = 0.01  # a different (gentle) action per env
    td_b = _rollout(batched, actions)
    truncated = td_b["next", "truncated"].squeeze(-1)
    assert truncated[:, [29, 59]].all() and int(truncated.sum()) == 2 * n
    assert not td_b["next", "terminated"].any()
    for k in range(n):
        td_s = _rollout(make_env("pogo_single", seed=k, **overrides), actions[:, k])
        for key in td_s.keys(True, True):
            assert torch.equal(td_b[key][k], td_s[key]), key


def test_leg_distance_equals_single_envs():
    _assert_equal_to_single_envs("leg_distance", steps=14, seed=3, overrides=LEG_SHORT,
                                 min_ends=6)


def test_leg_goal_equals_single_envs_target_draws_included():
    # each env draws its episodes' targets with its own seed, as env k of seed + k does
    singles = _assert_equal_to_single_envs("leg_goal", steps=14, seed=3, overrides=LEG_SHORT,
                                           min_ends=6)
    targets = torch.cat([td["next", "context"] for td in singles])
    assert len(torch.unique(targets[:, 0])) > 3  # new targets after the resets


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("task", ["leg_distance", "leg_jump"])
def test_leg_with_the_overshoot_reset_equals_single_envs(task, n):
    # Paper A's reset (off in the tasks' configs), with low targets, so that random pushes pass
    # h + 0.05 (and d + 0.05) and the reset bites.
    overrides = {"target": [0.15, 0.2][: 2 if task == "leg_distance" else 1],
                 "leg": {"max_decisions": 4, "overshoot_reset": True}}
    singles = _assert_equal_to_single_envs(task, steps=14, seed=3, overrides=overrides,
                                           min_ends=2 * n, n=n)
    apex = torch.cat([td["next", "apex"] for td in singles])
    # some episode was ended by the reset in mid-air, above h + 0.05
    assert (apex > overrides["target"][0] + 0.05).any()


def test_leg_obstacles_equals_single_envs_incl_collisions_and_hops():
    # Boxes right in front of the foot: random pushes hit them (contacts read per env) or land
    # between them (the next hop starts: LegJumpTask.get_termination's side effect).
    overrides = {"leg": {"max_decisions": 5, "obstacles": [[0.05, 0.3, 0.1], [0.3, 0.2, 0.1]],
                         "course_end": 0.5, "start_ranges": []}}
    singles = _assert_equal_to_single_envs("leg_obstacles", steps=14, seed=3,
                                           overrides=overrides, min_ends=3)
    collided = torch.cat([td["next", "collided"] for td in singles])
    assert (collided > 0).any()


def test_partial_reset_resets_only_masked_envs():
    env = make_env("pogo_single", num_envs=4, seed=0)
    td = env.reset()
    start = td["height"].clone()
    for _ in range(15):
        td["action"] = torch.ones(4, 1)
        td = env.step(td)["next"]
    moved = td["height"].clone()
    assert (moved != start).all()
    mask = torch.tensor([[True], [False], [True], [False]])
    td["_reset"] = mask
    out = env.reset(td)
    m = mask.squeeze(-1)
    torch.testing.assert_close(out["height"][m], start[m], rtol=0, atol=0)
    torch.testing.assert_close(out["height"][~m], moved[~m], rtol=0, atol=0)
    assert (out["step_count"][m] == 0).all() and (out["step_count"][~m] == 15).all()
    # the reset envs continue exactly like freshly reset ones
    td = out
    td["action"] = torch.ones(4, 1)
    nxt = env.step(td)["next"]
    fresh = make_env("pogo_single", seed=0)
    ftd = fresh.reset()
    ftd["action"] = torch.ones(1)
    want = fresh.step(ftd)["next", "height"]
    assert torch.equal(nxt["height"][0], want) and torch.equal(nxt["height"][2], want)


def test_leg_partial_reset_uses_settled_state():
    env = make_env("leg_jump", num_envs=2, seed=0, **LEG_SHORT)
    td = env.reset()
    start = td["pressure_a"].clone()
    td["action"] = torch.full((2, 4), 0.5)
    td = env.step(td)["next"]
    td["_reset"] = torch.tensor([[False], [True]])
    out = env.reset(td)
    assert torch.equal(out["pressure_a"][1], start[1])
    assert not torch.equal(out["pressure_a"][0], start[0])


@pytest.mark.parametrize("task", ["pogo_single", "leg_distance"])
def test_check_env_specs_batched_engine(task):
    # N = 1: test_conformance.py
    env = make_env(task, num_envs=4, seed=0, engine="batched", **(LEG_SHORT if "leg" in task
                                                                   else {}))
    check_env_specs(env)
    assert env.batch_size == torch.Size([4])


@pytest.mark.parametrize("task", ["pogo_single", "leg_jump"])
def test_divergence_one_env(task):
    env = make_env(task, num_envs=1, seed=0, engine="batched",
                   **(LEG_SHORT if "leg" in task else {}))
    td = env.reset()
    env.base_env.engine.datas[0].qvel[0] = np.nan
    td["action"] = torch.zeros(env.action_spec.shape)
    with pytest.warns(RuntimeWarning, match=r"diverged.*\[0\]"):
        nxt = env.step(td)["next"]
    assert nxt["terminated"].squeeze(-1).tolist() == [True]
    for key in nxt.keys(True, True):
        if nxt[key].is_floating_point():
            assert torch.isfinite(nxt[key]).all(), key


@pytest.mark.parametrize("task", ["pogo_single", "leg_jump"])
def test_divergence_ends_only_that_env_with_a_warning(task):
    env = make_env(task, num_envs=2, seed=0, **(LEG_SHORT if "leg" in task else {}))
    td = env.reset()
    engine = env.base_env.engine
    engine.datas[1].qvel[0] = np.nan  # a non-finite state in env 1: MuJoCo resets it, counting it
    td["action"] = torch.zeros(env.action_spec.shape)
    with pytest.warns(RuntimeWarning, match=r"diverged.*\[1\]"):
        nxt = env.step(td)["next"]
    assert nxt["terminated"].squeeze(-1).tolist() == [False, True]
    for key in nxt.keys(True, True):
        if nxt[key].is_floating_point():
            assert torch.isfinite(nxt[key]).all(), key
    # the reset env starts afresh and continues without a warning
    nxt["_reset"] = nxt["done"].clone()
    td = env.reset(nxt)
    td["action"] = torch.zeros(env.action_spec.shape)
    assert not env.step(td)["next", "done"].any()


def test_bad_engine_name():
    with pytest.raises(ValueError, match="engine='gpu'"):
        make_env("pogo_single", engine="gpu")
