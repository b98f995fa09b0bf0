"""disturbances.py: the actuation delay and the observation noise, on both systems and engines.

A delayed env driven by a_t must step exactly as an undelayed one driven by the neutral command
d times, then a_t; the noise must be N(0, std) on "observation" alone, reproducible from the
seed and blind to the actions; per-simulation levels (a BatchedEnv's ``episode_levels``) must
change only the simulations that reset; level 0 must leave every value as it is without them.
"""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import step_mdp

from hydraulic_hop import make_env
from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.envs.disturbances import ActionDelay, LegActionDelay, ObservationNoise
from hydraulic_hop.envs.make import make_env_from_config

RANDOMIZED = {"randomize": {"delay": [0, 2], "observation_noise": [0.0, 0.5]}}
_BITS = {torch.float32: torch.int32, torch.float64: torch.int64}


def _rollout(env, actions):
    it = iter(actions)
    return env.rollout(len(actions), lambda td: td.set("action", next(it)),
                       break_when_any_done=False)


def _actions(steps, shape, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(steps, *shape, generator=g) * 2 - 1


def _assert_bit_equal(x, y, what):
    assert x.dtype == y.dtype and x.shape == y.shape, what
    if x.dtype in _BITS:
        x, y = x.view(_BITS[x.dtype]), y.view(_BITS[y.dtype])
    assert torch.equal(x, y), what


def _names(env):
    return [type(t).__name__ for t in env.transform]


def _first_episode(td):
    """Each row's steps up to and including its first done."""
    done = td["next", "done"].any(-1)
    return [int(row.float().argmax()) + 1 if row.any() else len(row) for row in done]


# -- the delay ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pogo_plain():
    return {"batched": make_env("pogo_single", num_envs=3, seed=0, engine="batched"),
            "dm": make_env("pogo_single", num_envs=1, seed=0, engine="dm")}


@pytest.mark.parametrize("engine,num_envs", [("batched", 3), ("dm", 1)])
@pytest.mark.parametrize("delay", [1, 2])
def test_pogo_delay_is_the_undelayed_env_driven_late(pogo_plain, engine, num_envs, delay):
    delayed = make_env("pogo_single", num_envs=num_envs, seed=0, engine=engine,
                       action_delay=delay)
    assert _names(delayed) == ["TaskSignals", "ActionDelay", "StepCounter", "RewardSum",
                               "ActionGuard"]  # ActionGuard last: it acts first on actions
    shape = delayed.action_spec.shape
    actions = _actions(80, shape)
    late = torch.cat([torch.zeros(delay, *shape), actions[:-delay]])  # neutral first
    got, want = _rollout(delayed, actions), _rollout(pogo_plain[engine], late)
    rows, ref = (td if num_envs > 1 else td.unsqueeze(0) for td in (got, want))
    lengths = _first_episode(rows)
    assert min(lengths) > delay + 5  # the delayed actions really drove the compared window
    for k, length in enumerate(lengths):
        for key in ("height", "actuator_position", "actuator_acceleration", "reward"):
            _assert_bit_equal(rows[k, :length]["next", key], ref[k, :length]["next", key],
                              (key, k))
    # what the policy chose stays in the rollout
    assert torch.equal(got["action"], actions.transpose(0, 1) if num_envs > 1 else actions)


@pytest.fixture(scope="module")
def leg_envs():
    overrides = {"target": [0.5], "leg": {"max_decisions": 8}}
    return (make_env("leg_jump", num_envs=2, seed=0, engine="batched", action_delay=1,
                     **overrides),
            make_env("leg_jump", num_envs=2, seed=0, engine="batched", **overrides))


def _hold(td, cfg):
    """The normalised action whose segment ends at the start reference with velocity 0."""
    low, high = (torch.tensor(v, dtype=torch.float64) for v in (cfg.action_low,
                                                                 cfg.action_high))
    start = td["reference_position"].to(torch.float64)
    end = torch.cat([start, torch.zeros_like(start)], -1)
    return (2.0 * (end - low) / (high - low) - 1.0).clamp(-1.0, 1.0).to(torch.float32)


def test_leg_delay_holds_the_foot_then_applies_the_actions_late(leg_envs):
    delayed, plain = leg_envs
    # the delay acts on the policy's action before the decoder builds the segment from it
    assert _names(delayed) == ["QuinticActionDecoder", "TaskSignals", "LegActionDelay",
                               "StepCounter", "RewardSum", "ActionGuard"]
    cfg = load_task_config("leg_jump").leg
    actions = _actions(4, delayed.action_spec.shape, seed=1)
    actions[0] = torch.tensor([0.8, -0.8, 0.5, -0.5])  # far from the hold, in both rows
    start = delayed.reset()
    neutral = _hold(start, cfg)
    got = _rollout(delayed, actions)
    moved = (got["next", "foot_position"][:, 0] - start["foot_position"]).norm(dim=-1)
    want_first = _rollout(plain, actions[:1])
    moved_plain = (want_first["next", "foot_position"][:, 0] - start["foot_position"]
                   ).norm(dim=-1)
    assert (moved < 0.001).all() and (moved_plain > 0.05).all(), (moved, moved_plain)
    want = _rollout(plain, torch.cat([neutral[None], actions[:-1]]))
    assert not want["next", "done"][:, :-1].any()  # one episode (it may end at the last step)
    for key in want["next"].keys(True, True):
        _assert_bit_equal(got["next", key], want["next", key], key)


# -- the noise ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pogo_noisy():
    return make_env("pogo_single", num_envs=3, seed=0, engine="batched", observation_noise=0.1)


def test_noise_is_gaussian_on_the_observation_alone(pogo_plain, pogo_noisy):
    actions = _actions(300, pogo_noisy.action_spec.shape)
    pogo_noisy.set_seed(0)
    noisy, clean = _rollout(pogo_noisy, actions), _rollout(pogo_plain["batched"], actions)
    assert noisy["next", "done"].sum() >= 6  # resets are noisy too
    noise = torch.cat([(noisy["observation"] - clean["observation"]).flatten(),
                       (noisy["next", "observation"] - clean["next", "observation"]).flatten()])
    assert noise.numel() > 10000
    assert abs(float(noise.std()) - 0.1) < 0.005 and abs(float(noise.mean())) < 0.003
    for key in noisy.keys(True, True):
        if key not in ("observation", ("next", "observation")):
            _assert_bit_equal(noisy[key], clean[key], key)


def test_noise_follows_the_seed_not_the_actions(pogo_plain, pogo_noisy):
    def noise_of(actions, seed):
        pogo_noisy.set_seed(seed)
        noisy, clean = _rollout(pogo_noisy, actions), _rollout(pogo_plain["batched"], actions)
        return noisy["next", "observation"] - clean["next", "observation"], noisy

    a = _actions(60, pogo_noisy.action_spec.shape, seed=1)
    b = torch.sign(_actions(60, pogo_noisy.action_spec.shape, seed=2))  # other episode lengths
    noise_a, td_a = noise_of(a, 5)
    noise_b, td_b = noise_of(b, 5)
    again, td_again = noise_of(a, 5)
    assert torch.equal(td_a["next", "observation"], td_again["next", "observation"])
    # the same noise on the first episodes, whatever the controller did (to the rounding of
    # noisy - clean, which differ between the controllers)
    for k, length in enumerate(np.minimum(_first_episode(td_a), _first_episode(td_b))):
        torch.testing.assert_close(noise_a[k, :length], noise_b[k, :length], rtol=0, atol=1e-5)
    other, _ = noise_of(a, 6)
    assert not torch.equal(other, noise_a)


def test_each_episode_draws_its_own_seeded_noise():
    """A simulation's episode j gets the same noise whatever its earlier episodes' lengths; the
    dm engine at N = 1 draws what the batched engine's first simulation does."""
    def reset_noises(env, action):
        env.set_seed(3)
        # each rollout is an episode: a reset, then the constant action until the landing
        return torch.stack([env.rollout(500, lambda td: td.set("action", action))[..., 0]
                            ["observation"].reshape(-1) - clean for _ in range(2)])

    clean = make_env("pogo_single", seed=3, engine="dm").reset()["observation"]
    dm = make_env("pogo_single", seed=3, engine="dm", observation_noise=0.2)
    batched = make_env("pogo_single", seed=3, engine="batched", observation_noise=0.2)
    half = torch.full(dm.action_spec.shape, 0.5)
    long_jumps = reset_noises(dm, half)  # 14 steps per episode, against 6 at -1
    assert torch.equal(long_jumps, reset_noises(dm, -2 * half))
    assert not torch.equal(long_jumps[0], long_jumps[1])
    assert torch.equal(reset_noises(batched, half.expand(batched.action_spec.shape)), long_jumps)


# -- per-simulation levels ---------------------------------------------------------------------
def test_episode_levels_change_only_the_simulations_that_reset():
    faked, plain = (make_env("pogo_single", num_envs=3, seed=0, engine="batched", **RANDOMIZED)
                    for _ in range(2))
    actions = 0.3 * _actions(30, faked.action_spec.shape)  # gentle: no episode ends
    tds = {}
    for name, env in (("faked", faked), ("plain", plain)):
        td = env.reset()
        for a in actions[:10]:
            td = step_mdp(env.step(td.set("action", a)))
        if name == "faked":  # every later reset runs these levels: here only row 1's
            env.base_env.pin_levels({"delay": 2.0, "observation_noise": 0.3})
        td["_reset"] = torch.tensor([[False], [True], [False]])
        td = env.reset(td)
        keys = ("observation", "height", "actuator_position", "actuator_acceleration",
                "episode_reward", "done")
        steps = [td.select(*keys)]
        for i, a in enumerate(actions[10:]):
            if name == "plain":  # the faked row 1's delay: the neutral command twice first
                a = a.clone()
                a[1] = 0.0 if i < 2 else actions[10 + i - 2, 1]
            td = step_mdp(env.step(td.set("action", a)))
            steps.append(td.select(*keys))
        tds[name] = torch.stack(steps)
    faked_td, plain_td = tds["faked"], tds["plain"]
    assert not faked_td["done"].any()
    for key in ("observation", "height", "actuator_position", "episode_reward"):
        for k in (0, 2):
            _assert_bit_equal(faked_td[key][:, k], plain_td[key][:, k], (key, k))
    for key in ("height", "actuator_position", "actuator_acceleration"):
        _assert_bit_equal(faked_td[key][:, 1], plain_td[key][:, 1], key)
    noise = faked_td["observation"][:, 1] - plain_td["observation"][:, 1]
    assert 0.15 < float(noise.std()) < 0.5
    # unpinned, the next full reset goes back to the configured 0
    faked.base_env.pin_levels(None)
    _assert_bit_equal(faked.reset()["observation"], plain.reset()["observation"], "reset")


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_a_policy_may_observe_the_actions_its_delay_has_not_applied(delay):
    kwargs = dict(num_envs=2, seed=0, engine="batched", randomize={"delay": [0, 2]})
    observing = make_env("pogo_single", observed_pending_actions=2, **kwargs)
    plain = make_env("pogo_single", **kwargs)
    assert observing.observation_spec["observation"].shape[-1] == (
        plain.observation_spec["observation"].shape[-1] + 2 * (1 + 1))  # 2 slots of (a, flag)
    for env in (observing, plain):
        env.base_env.pin_levels({"delay": float(delay)})
    actions = 0.3 * _actions(6, plain.action_spec.shape)
    td, ref = observing.reset(), plain.reset()
    flags = [1.0 if slot < delay else 0.0 for slot in range(2)]
    for step in range(len(actions) + 1):
        size = ref["observation"].shape[-1]
        _assert_bit_equal(td["observation"][:, :size], ref["observation"], step)
        chosen = [actions[step - 1 - slot] if step - 1 - slot >= 0 else torch.zeros(2, 1)
                  for slot in range(2)]  # the neutral command before the first
        want = torch.cat([torch.cat([flag * a, torch.full_like(a, flag)], -1)
                          for flag, a in zip(flags, chosen)], -1)
        torch.testing.assert_close(td["observation"][:, size:], want, rtol=0, atol=0)
        if step < len(actions):
            td = step_mdp(observing.step(td.set("action", actions[step])))
            ref = step_mdp(plain.step(ref.set("action", actions[step])))
    # an evaluation that pins a longer delay keeps the observation the policy learned on
    longer = make_env_from_config(load_task_config("pogo_single", {
        "observed_pending_actions": 2, "randomize": {"delay": [0, 2]}, "action_delay": 2}),
        num_envs=2, engine="batched", longest_delay=4)
    assert (longer.observation_spec["observation"].shape
            == observing.observation_spec["observation"].shape)


@pytest.mark.parametrize("overrides", [{}, {"randomize": {"delay": [0, 1]}}])
def test_more_pending_actions_than_the_longest_delay_are_a_clear_error(overrides):
    with pytest.raises(ConfigError, match=r"observed_pending_actions=2 must be in \[0, "):
        load_task_config("leg_jump", {"observed_pending_actions": 2, **overrides})


# -- level 0 -----------------------------------------------------------------------------------
@pytest.mark.parametrize("task,overrides,num_envs,engine", [
    ("pogo_single", {}, 3, "batched"), ("pogo_stutter", {}, 1, "dm"),
    ("leg_jump", {"target": [0.5], "leg": {"max_decisions": 6}}, 2, "batched")])
def test_level_zero_is_the_undisturbed_env_bit_for_bit(task, overrides, num_envs, engine):
    kwargs = dict(num_envs=num_envs, seed=0, engine=engine, **overrides)
    disturbed, plain = make_env(task, **kwargs, **RANDOMIZED), make_env(task, **kwargs)
    delay = LegActionDelay if task.startswith("leg") else ActionDelay
    added = [type(t) for t in disturbed.transform if type(t) in (ObservationNoise, delay)]
    assert added == [ObservationNoise, delay]
    assert _names(disturbed) == _names(plain)[:-3] + [
        "ObservationNoise", delay.__name__, "StepCounter", "RewardSum", "ActionGuard"]
    steps = 120 if task.startswith("pogo") else 14
    actions = _actions(steps, plain.action_spec.shape)
    got, want = _rollout(disturbed, actions), _rollout(plain, actions)
    assert want["next", "done"].any()  # through resets too
    assert set(got.keys(True, True)) == set(want.keys(True, True))
    for key in want.keys(True, True):
        _assert_bit_equal(got[key], want[key], key)


def test_a_restored_runtime_state_continues_exactly():
    """TaskEnv.runtime_state holds the delay queues and noise streams with the simulations: a
    fresh env given it steps on exactly as the saved one does (a resumed run, learn/resume.py)."""
    overrides = {"action_delay": 1, "observation_noise": 0.1, **RANDOMIZED}
    actions = _actions(40, (3, 1), seed=1)

    def steps(env, td, chunk):
        out = []
        for action in chunk:
            td, root = env.step_and_maybe_reset(td.set("action", action))
            out.append(td["next", "observation"].clone())
            td = root
        return td, torch.stack(out)

    first = make_env("pogo_single", num_envs=3, seed=4, engine="batched", **overrides)
    root, _ = steps(first, first.reset(), actions[:25])  # past a landing, delayed actions queued
    saved, carried = first.runtime_state(), root.clone()
    _, expected = steps(first, root, actions[25:])
    second = make_env("pogo_single", num_envs=3, seed=99, engine="batched", **overrides)
    second.reset()
    second.set_runtime_state(saved)
    _, got = steps(second, carried, actions[25:])
    _assert_bit_equal(got, expected, "observations after the restore")
