"""Every task (conf/task/*.yaml) on every engine keeps the contract of a TorchRL env.

In the style of dm_control's suite_test, each check runs on every task x engine:
- reset and random actions within the action spec give exactly the spec's keys, shapes and
  dtypes, finite values and rewards, through episode ends and the resets after them;
- an episode ends within the task's limit, and one that holds still is truncated right there;
- the same seed and the same actions give the same trajectory, bit for bit;
- the dm_control reference and the batched engine give the same trajectory, bit for bit.
Rollouts are short; the random actions are half at the spec's bounds, so that the pogo hops and
lands and episodes end and restart inside them.
"""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from hydraulic_hop import make_env

TASKS = sorted(path.stem for path in (Path(__file__).parents[1] / "conf" / "task").glob("*.yaml"))
ENGINES = ["dm", "batched"]
TASKS_AND_ENGINES = list(itertools.product(TASKS, ENGINES))
SEED = 7
# Control steps of the compared rollouts: several episodes each with the random actions.
STEPS = {"pogo": 100, "leg": 12}


def _system(task: str) -> str:
    return "pogo" if task.startswith("pogo") else "leg"


def _limit(env) -> int:
    """The task's episode limit in control steps."""
    cfg = env.task_config
    return cfg.pogo.max_steps if cfg.system == "pogo" else cfg.leg.max_decisions


def _random_actions(env, steps: int, seed: int = SEED) -> torch.Tensor:
    """``steps`` actions uniform within the action spec, each at one of its bounds half the time."""
    low, high = env.action_spec.space.low, env.action_spec.space.high
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(steps, *low.shape, generator=g)
    at_bound = torch.rand(steps, *low.shape[:-1], 1, generator=g) < 0.5
    return low + torch.where(at_bound, u.round(), u) * (high - low)


def _rollout(env, actions: torch.Tensor, break_when_any_done: bool = False):
    it = iter(actions)
    return env.rollout(len(actions), lambda td: td.set("action", next(it)),
                       break_when_any_done=break_when_any_done)


def _trajectory(task: str, engine: str):
    env = make_env(task, seed=SEED, engine=engine)
    return env, _rollout(env, _random_actions(env, STEPS[_system(task)]))


@functools.lru_cache(maxsize=None)
def _cached_trajectory(task: str, engine: str):
    """One rollout per task and engine, shared by the checks that only read it."""
    return _trajectory(task, engine)


def _unbatched(td):
    """The batched engine's one simulation (batch [1]) as the dm env's unbatched rollout."""
    return td[0] if td.batch_dims == 2 else td


def _assert_matches_spec(values, spec, where: str) -> None:
    """``values`` holds exactly ``spec``'s keys, each of its shape and dtype, finite, inside it."""
    keys = set(spec.keys(True, True))
    assert set(values.keys(True, True)) == keys, (where, set(values.keys(True, True)) ^ keys)
    for key in keys:
        value, leaf = values[key], spec[key]
        assert value.shape == leaf.shape, (where, key, value.shape, leaf.shape)
        assert value.dtype == leaf.dtype, (where, key, value.dtype, leaf.dtype)
        if value.is_floating_point():
            assert torch.isfinite(value).all(), (where, key, value)
        assert leaf.is_in(value), (where, key, value)


def _assert_identical(a, b, what: str) -> None:
    keys = sorted(a.keys(True, True), key=str)
    assert keys == sorted(b.keys(True, True), key=str), what
    for key in keys:
        x, y = a[key], b[key]
        assert x.dtype == y.dtype and x.shape == y.shape, (what, key)
        assert torch.equal(x, y), (what, key, (x.double() - y.double()).abs().max())


def test_every_task_is_covered():
    # a moved conf/task would leave the parametrized checks below with nothing to run
    assert {"pogo_single", "pogo_stutter", "leg_jump", "leg_distance", "leg_goal",
            "leg_obstacles"} <= set(TASKS)


@pytest.mark.parametrize("task,engine", TASKS_AND_ENGINES)
def test_task_conforms_to_spec(task, engine):
    env = make_env(task, seed=SEED, engine=engine)
    check_env_specs(env)  # TorchRL's own contract: the specs' fake data has the real keys
    observed = env.full_observation_spec.clone().update(env.full_done_spec)
    _assert_matches_spec(env.reset(), observed, "reset")
    stepped = observed.clone().update(env.full_reward_spec)
    env, td = _cached_trajectory(task, engine)
    assert td["next", "done"].any()  # episode ends, so the resets after them are checked too
    for t, step in enumerate(td.unbind(-1)):
        # the root holds what the reset (t = 0 or after an end) or the last step observed
        _assert_matches_spec(step.exclude("action", "next"), observed, f"step {t}")
        _assert_matches_spec(step["next"], stepped, f"next of step {t}")


@pytest.mark.parametrize("task,engine", TASKS_AND_ENGINES)
def test_episode_ends_within_the_task_limit(task, engine):
    env = make_env(task, seed=SEED, engine=engine)
    limit = _limit(env)
    # random actions: the first episode ends early (a landing, a fall, ...) or at the limit
    td = _unbatched(_rollout(env, _random_actions(env, limit + 1), break_when_any_done=True))
    done = td["next", "done"].reshape(-1)
    assert done[-1] and not done[:-1].any() and len(done) <= limit
    assert td["next", "step_count"].reshape(-1).tolist() == list(range(1, len(done) + 1))
    if len(done) < limit:
        assert td["next", "terminated"][-1] and not td["next", "truncated"][-1]
    # the spec's midpoint holds still (the pogo's actuator, the leg's foot under the hip) and
    # ends nothing: the time limit truncates the episode at the limit
    midpoint = (env.action_spec.space.low + env.action_spec.space.high) / 2
    td = _unbatched(_rollout(env, midpoint.expand(limit + 1, *midpoint.shape),
                             break_when_any_done=True))
    assert td.shape[-1] == limit
    assert td["next", "truncated"][-1] and not td["next", "terminated"].any()


@pytest.mark.parametrize("task,engine", TASKS_AND_ENGINES)
def test_same_seed_and_actions_give_the_same_trajectory(task, engine):
    _, first = _cached_trajectory(task, engine)
    _, second = _trajectory(task, engine)
    assert first["next", "done"].any()  # resets (leg_goal: target draws) included
    _assert_identical(first, second, f"{task} on {engine}, twice")


@pytest.mark.parametrize("task", TASKS)
def test_engines_give_the_same_trajectory(task):
    # bit for bit: the batched engine runs the dm task's kernels and MuJoCo's own substeps, at
    # one simulation in the same Python-float arithmetic
    _, reference = _cached_trajectory(task, "dm")
    _, batched = _cached_trajectory(task, "batched")
    assert batched.batch_size == torch.Size([1, *reference.batch_size])
    _assert_identical(_unbatched(batched), reference, f"{task}: batched against dm")


def test_engines_agree_on_the_spring_end_stop():
    # a travel of 4 mm, which the random hops' landings compress past: both engines push back
    # with the same stop, bit for bit
    stop = {"pogo": {"spring_travel": 0.004}}
    rollouts = {}
    for engine in ENGINES:
        env = make_env("pogo_stutter", seed=SEED, engine=engine, **stop)
        rollouts[engine] = _rollout(env, _random_actions(env, STEPS["pogo"]))
    reference, batched = rollouts["dm"], _unbatched(rollouts["batched"])
    assert reference["next", "height"].min() < -0.004  # the stop was reached
    _assert_identical(batched, reference, "pogo_stutter with an end stop: batched against dm")
    _, free = _cached_trajectory("pogo_stutter", "dm")
    assert not torch.equal(free["next", "height"], reference["next", "height"])  # it acted
