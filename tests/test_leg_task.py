"""The hydraulic leg tasks: tracking loop, decoder, paper A's rewards and rules, feasibility."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from hydraulic_hop import make_env
from hydraulic_hop.config import ConfigError, ScriptedJumpConfig, load_task_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.rollouts import leg_episode_metrics
from hydraulic_hop.learn.scripted import scripted_policy_for, scripted_task_config
from hydraulic_hop.physics import leg_kernel as K
from hydraulic_hop.physics.trajectory import QuinticSegment, minimum_jerk_blend
from hydraulic_hop.tasks.decoder import QuinticActionDecoder
from hydraulic_hop.tasks.leg import hold_segment
from hydraulic_hop.tasks.rewards import LegJumpReward

# Scripted jumps: a high one and a far one (what they reach: test_feasibility_* below).
HIGH_JUMP = ScriptedJumpConfig(push_x=-0.2)
FAR_JUMP = ScriptedJumpConfig(push_x=-0.4, push_time=0.3, landing_x=0.4)


def scripted_env(task, seed=None, **overrides):
    """``make_env`` at the scripted jumps' decision period (0.05 s), the task's time limit."""
    cfg = scripted_task_config(load_task_config(task, overrides), ScriptedJumpConfig())
    return make_env_from_config(cfg, seed=seed)


def evaluate_segment(coeffs, s, duration):
    """(p, v, a) of the decoder's 12 coefficients, as (2, 6), at s = t / T."""
    return QuinticSegment.from_coefficients(coeffs.T, duration).evaluate(s * duration)


def physics_of(env):
    return env.base_env._env.physics


def foot_on_the_ground(physics) -> bool:
    """The compiled kernel's own contact rule (leg_kernel.contacts) on MuJoCo's contact list."""
    on_ground, _ = K.contacts(physics.pointers.table[0], physics.ids, physics.obstacle_geoms,
                              physics.params[K.P_TOUCH], physics.pointers.contact_stride)
    return on_ground


def test_bare_state_is_papers_six_numbers():
    env = make_env("leg_jump", seed=0, leg={"bare_state": True})
    assert env.observation_spec["observation"].shape[-1] == 6


@pytest.mark.parametrize("engine", ["dm", "batched"])
def test_observed_apex_is_the_highest_foot_height_so_far(engine):
    leg = {"observe_apex": True, "decision_period": 0.25, "max_decisions": 8}
    env = make_env("leg_distance", seed=0, engine=engine, leg=leg)
    plain = make_env("leg_distance", seed=0, engine=engine, leg={**leg, "observe_apex": False})
    scale = env.task_config.leg.position_scale
    td = env.reset()
    heights = [td["foot_position"][..., 1].item()]
    for action in ([-1.0, -1.0, 1.0, -1.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]):
        td["action"] = torch.tensor(action).reshape(env.action_spec.shape)
        td = step_mdp(env.step(td))
        heights.append(td["foot_position"][..., 1].item())
        obs = td["observation"].reshape(-1)
        # one column more than without it: the apex, scaled like the other positions
        assert obs.shape[-1] == plain.observation_spec["observation"].shape[-1] + 1
        assert obs[-1].item() == pytest.approx(td["apex"].item() / scale, rel=1e-6)
        # the apex is a running maximum: never below any height seen at a decision
        assert td["apex"].item() >= max(heights) - 1e-6
        if td["done"].item():
            break
    assert td["apex"].item() > heights[0] + 0.05  # the push left the ground


@pytest.mark.parametrize("fall_penalty", [-5.0, 0.0])
def test_a_fall_pays_the_fall_penalty_once_at_its_end(fall_penalty):
    # [1, 1, -1, -1] throws the foot forward and up while the hip drops: leg_jump's fall trap
    # (docs/models.md, "Leg rewards and resets"), over in one decision.
    env = make_env("leg_jump", seed=0, leg={"fall_penalty": fall_penalty})
    leg = env.task_config.leg
    td = env.reset()
    td["action"] = torch.tensor([1.0, 1.0, -1.0, -1.0])
    nxt = env.step(td)["next"]
    assert bool(nxt["done"]) and nxt["hip_position"][1].item() < leg.fall_hip_height
    assert nxt["fell"].item() == 1.0  # the kernel's fall rule, which the reward reads
    assert not physics_of(env).landed
    miss = abs(nxt["apex"].item() - env.task_config.target[0])
    offset = abs(nxt["foot_position"][0].item())  # the default's landing term ends it too
    assert nxt["reward_goal"].item() == pytest.approx(
        leg.goal_weight * miss + leg.landing_weight * offset + fall_penalty, rel=1e-5)
    # leg_jump's default prices the fall
    assert load_task_config("leg_jump").leg.fall_penalty < 0


@pytest.mark.parametrize("landing_weight", [-3.0, 0.0])
def test_a_jump_pays_for_landing_away_from_its_start(landing_weight):
    """task.leg.landing_weight: at the episode's end the goal term also pays landing_weight
    times the metres the foot ends from its start, once."""
    env = make_env("leg_jump", seed=0, leg={"landing_weight": landing_weight})
    leg = env.task_config.leg
    td = env.reset()
    goals = []
    for action in ([-1.0, -1.0, 1.0, -1.0], [0.0, 1.0, 0.0, 1.0]) + ([0.0] * 4,) * 6:
        td["action"] = torch.tensor(action)
        td = env.step(td)
        goals.append(td["next", "reward_goal"].item())
        if td["next", "done"].item():
            break
        td = step_mdp(td)
    nxt = td["next"]
    assert bool(nxt["done"]) and physics_of(env).landed and not nxt["fell"].item()
    offset = abs(nxt["foot_position"][0].item())
    assert offset > 0.01  # this push moves the foot: the term has something to price
    miss = abs(nxt["apex"].item() - env.task_config.target[0])
    assert goals[-1] == pytest.approx(leg.goal_weight * miss + landing_weight * offset,
                                      rel=1e-5)
    assert goals[:-1] == [0.0] * (len(goals) - 1)


def test_landing_weight_is_leg_jumps_and_never_positive():
    with pytest.raises(ConfigError, match=r"task.leg.landing_weight=-1.0 .* not leg_distance"):
        load_task_config("leg_distance", {"leg": {"landing_weight": -1.0}})
    with pytest.raises(ConfigError, match="task.leg.landing_weight"):
        load_task_config("leg_jump", {"leg": {"landing_weight": 1.0}})


def test_standing_still_holds_with_pressures_between_tank_and_supply():
    env = make_env("leg_jump", seed=0)
    env.reset()
    physics = physics_of(env)
    hip0 = physics.hip_position().copy()
    for _ in range(10):  # 0.5 s of holding the crouch
        physics.set_segment(hold_segment(physics.reference()[0]))
        physics.step(100)
    cfg = env.task_config.leg.hydraulics
    pressures = np.concatenate([physics.cylinders.pressure_a, physics.cylinders.pressure_b])
    assert np.all(pressures > cfg.tank_pressure) and np.all(pressures < cfg.supply_pressure)
    assert np.abs(physics.hip_position() - hip0).max() < 2e-3
    assert abs(physics.foot_height()) < 2e-3 and foot_on_the_ground(physics)
    assert np.abs(physics.foot_velocity()).max() < 1e-2


def test_decoder_boundary_conditions_and_papers_blend():
    decoder = QuinticActionDecoder([-0.4, -0.7, -4, -4], [0.4, -0.3, 4, 4], duration=0.05)
    from tensordict import TensorDict

    td = TensorDict({"reference_position": torch.tensor([[0.1, -0.45]], dtype=torch.float64),
                     "reference_velocity": torch.zeros(1, 2, dtype=torch.float64),
                     "reference_acceleration": torch.zeros(1, 2, dtype=torch.float64),
                     "action": torch.tensor([[0.5, -0.5, 0.0, 0.0]])}, batch_size=[1])
    coeffs = decoder._inv_call(td.clone())["action"].reshape(1, 2, 6)[0].numpy()
    end = np.array([0.2, -0.6])  # the action scaled: x in [-0.4, 0.4], z in [-0.7, -0.3]
    p1, v1, a1 = evaluate_segment(coeffs, 1.0, 0.05)
    np.testing.assert_allclose(p1, end, atol=1e-12)
    np.testing.assert_allclose(v1, 0.0, atol=1e-10)
    np.testing.assert_allclose(a1, 0.0, atol=1e-7)
    # From rest to rest the segment is paper A's 6s^5 - 15s^4 + 10s^3 blend.
    start = np.array([0.1, -0.45])
    for s in np.linspace(0, 1, 11):
        p, _, _ = evaluate_segment(coeffs, s, 0.05)
        np.testing.assert_allclose(p, start + minimum_jerk_blend(s) * (end - start), atol=1e-12)


def test_tracked_reference_is_c2_continuous_across_decisions():
    # short decisions: random ones of the recipe's 0.25 s end the episode in one or two
    env = make_env("leg_jump", seed=1, target=[2.0], leg={"decision_period": 0.05,
                                                          "max_decisions": 40})
    physics = physics_of(env)
    td = env.reset()
    torch.manual_seed(0)
    T = env.task_config.leg.decision_period
    previous_end, compared = None, 0
    for _ in range(6):
        td["action"] = torch.rand(4) * 1.4 - 0.7
        td = env.step(td)
        coeffs = physics.segment
        start = evaluate_segment(coeffs, 0.0, T)
        if previous_end is not None:  # the new segment starts where the last step ended
            for got, want in zip(start, previous_end):
                np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)
            compared += 1
        # Where the step ended (the segment's end, or earlier when the episode ended mid-way).
        previous_end = physics.reference()
        np.testing.assert_allclose(td["next", "reference_position"].numpy(), previous_end[0],
                                   atol=1e-6)
        if td["next", "done"].item():
            break
        td = step_mdp(td)
    assert compared >= 3


def test_reward_terms_are_papers_and_sum_to_the_reward():
    env = scripted_env("leg_distance", seed=0, target=[2.0, 3.0],
                   leg={"close_shaping": False, "goal_weight": 0.0})  # paper A as printed
    td = env.rollout(40, scripted_policy_for(env, FAR_JUMP))
    nxt, leg = td["next"], env.task_config.leg
    dz = nxt["foot_position"][:, 1:] - td["foot_position"][:, 1:]
    dx = nxt["foot_position"][:, :1] - td["foot_position"][:, :1]
    torch.testing.assert_close(nxt["reward_height"], leg.k1 * dz)
    torch.testing.assert_close(nxt["reward_distance"], leg.k2 * dx)
    torch.testing.assert_close(nxt["reward_flow"], leg.k3 * nxt["supply_flow"].sum(-1, True))
    torch.testing.assert_close(nxt["reward"], nxt["reward_height"] + nxt["reward_distance"]
                               + nxt["reward_flow"])
    assert (nxt["reward_goal"] == 0).all()
    assert (nxt["reward_flow"] < 0).all()  # the pump delivered flow in every decision


# The far jump (apex 0.88 m, landing 1.93 m) lands inside (0.85, 1.9)'s tolerance and is reset
# by the overshoot rule at z = 0.75 m for (0.7, 1.5).
@pytest.mark.parametrize("target,lands", [([0.85, 1.9], True), ([0.7, 1.5], False)])
def test_goal_directed_reward_closes_the_shaping_and_pays_the_miss(target, lands):
    # The task's default reward, with paper A's reset on.
    env = scripted_env("leg_distance", seed=0, target=target, leg={"overshoot_reset": True})
    leg = env.task_config.leg
    assert leg.close_shaping and leg.goal_weight < 0
    td = env.rollout(40, scripted_policy_for(env, FAR_JUMP))
    nxt = td["next"]
    assert physics_of(env).landed == lands and bool(nxt["done"][-1])
    # R1 and R2 telescope to minus the start state's potential: nothing is banked by the jump.
    start = td["foot_position"][0]
    assert nxt["reward_height"].sum().item() == pytest.approx(-leg.k1 * start[1].item(), abs=1e-4)
    assert nxt["reward_distance"].sum().item() == pytest.approx(-leg.k2 * start[0].item(),
                                                                abs=1e-4)
    # The goal term is paid once, at the end: goal_weight x the miss in apex and landing.
    assert (nxt["reward_goal"][:-1] == 0).all()
    end = nxt["foot_position"][-1]
    miss = abs(nxt["apex"][-1].item() - target[0]) + abs(end[0].item() - target[1])
    if lands:  # the episode ends at the landing substep: the end is the landing point
        assert end[0].item() == pytest.approx(leg_episode_metrics(td, env.task_config)
                                              ["landing_x"], abs=1e-6)
    penalty = 0.0 if lands else leg.overshoot_penalty  # the reset, not a landing, ended it
    assert leg.overshoot_penalty < 0
    assert nxt["reward_goal"][-1].item() == pytest.approx(leg.goal_weight * miss + penalty,
                                                          rel=1e-4)


def _episode_return(reward: LegJumpReward, heights, distances, target=(0.0, 0.0)) -> float:
    """Return of a foot path (no flow) under ``reward``; the last point ends the episode;
    ``target`` is the observed context the goal terms read."""
    total = 0.0
    for i in range(1, len(heights)):
        before = TensorDict({"foot_position": torch.tensor([distances[i - 1], heights[i - 1]])})
        after = TensorDict({"foot_position": torch.tensor([distances[i], heights[i]]),
                            "supply_flow": torch.zeros(2), "reward": torch.zeros(1),
                            "apex": torch.tensor([max(heights[: i + 1])]),
                            "context": torch.tensor(target, dtype=torch.float32),
                            "done": torch.tensor([i == len(heights) - 1])})
        total += reward._step(before, after)["reward"].item()
    return total


def test_papers_printed_reward_prefers_the_overshoot_the_variant_the_landed_jump():
    h, d = 0.5, 1.0
    s = np.linspace(0.0, 1.0, 41)
    landed = (4 * h * s * (1 - s), d * s)  # a parabola through the target apex, landing at d
    # A steeper jump that passes h + 0.05 early and is reset there (paper A's rule).
    rising = s[s <= 0.3]
    overshoot = (4 * 0.9 * rising * (1 - rising), 0.5 * rising / rising[-1])
    assert overshoot[0][-1] > h + 0.05 and overshoot[1][-1] < d
    printed = LegJumpReward(10.0, 10.0, -0.5, -2.0, "delta", True)
    variant = LegJumpReward(10.0, 10.0, -0.5, -2.0, "delta", True, target_size=2,
                            close_shaping=True, goal_weight=-10.0, overshoot_penalty=-2.0)
    assert _episode_return(printed, *overshoot) > _episode_return(printed, *landed) + 1.0
    assert _episode_return(variant, *landed, (h, d)) == pytest.approx(0.0, abs=1e-6)
    assert _episode_return(variant, *overshoot, (h, d)) < -5.0 - 2.0


def test_feasibility_high_jump():
    env = scripted_env("leg_jump", seed=0, target=[3.0])
    td = env.rollout(40, scripted_policy_for(env, HIGH_JUMP))
    metrics = leg_episode_metrics(td, env.task_config)
    assert metrics["apex"] >= 0.8
    assert metrics["steps"] < 40 and physics_of(env).landed


def test_feasibility_far_jump():
    env = scripted_env("leg_distance", seed=0, target=[3.0, 5.0])
    td = env.rollout(40, scripted_policy_for(env, FAR_JUMP))
    metrics = leg_episode_metrics(td, env.task_config)
    assert metrics["apex"] >= 0.75 and metrics["landing_x"] >= 1.5


def test_cylinders_stay_in_stroke_pressures_bounded_nothing_is_nan():
    env = scripted_env("leg_distance", seed=0, target=[3.0, 5.0])
    physics = physics_of(env)
    hydraulics = env.task_config.leg.hydraulics
    lengths, pressures, clips = [], [], []
    original = physics.step

    def recording_step(n=1):  # check every physics substep, not only decisions
        for _ in range(n):
            original(1)
            lengths.append(physics.cylinder_lengths().copy())
            pressures.append(np.concatenate([physics.cylinders.pressure_a,
                                             physics.cylinders.pressure_b]))
            clips.append(int(physics.cylinders.clip_count.sum()))

    physics.step = recording_step
    torch.manual_seed(0)
    tds = [env.rollout(40) for _ in range(15)]
    tds.append(env.rollout(40, scripted_policy_for(env, FAR_JUMP)))
    lengths, pressures = np.array(lengths), np.array(pressures)
    assert lengths.min() >= 0.201 and lengths.max() <= 0.261
    # Landing impacts open the relief valves (21 MPa), but the safety clip never fires.
    assert max(clips) == 0
    assert pressures.min() > 0 and pressures.max() < 1.1 * hydraulics.relief_pressure
    for td in tds:
        for key in ("observation", "reward", "pressure_a", "pressure_b", "supply_flow"):
            assert torch.isfinite(td["next", key]).all(), key


def test_overshoot_ends_the_episode():
    # Paper A's reset rule: a jump aimed far above a 0.3 m target ends once z > 0.35.
    env = scripted_env("leg_jump", seed=0, target=[0.3], leg={"overshoot_reset": True})
    td = env.rollout(40, scripted_policy_for(env, HIGH_JUMP))
    assert bool(td["next", "terminated"][-1])
    # Checked every substep: the episode ends at the crossing, not at the end of the decision.
    assert 0.35 < float(td["next", "foot_position"][-1, 1]) < 0.36
    assert not physics_of(env).landed


def test_without_the_reset_the_jump_flies_on_to_its_landing():
    env = scripted_env("leg_jump", seed=0, target=[0.3], leg={"overshoot_reset": False})
    td = env.rollout(40, scripted_policy_for(env, HIGH_JUMP))
    nxt = td["next"]
    assert physics_of(env).landed and bool(nxt["terminated"][-1])
    apex = nxt["apex"][-1].item()
    assert apex > 0.8  # the whole high jump, far past the 0.35 m reset height
    # The miss is the true one, and no overshoot penalty: nothing was reset (the landing's
    # offset is leg_jump's price for not jumping in place).
    offset = abs(nxt["foot_position"][-1, 0].item())
    leg = env.task_config.leg
    assert nxt["reward_goal"][-1].item() == pytest.approx(
        leg.goal_weight * (apex - 0.3) + leg.landing_weight * offset, rel=1e-4)


def test_obstacle_collision_ends_the_episode():
    env = scripted_env("leg_obstacles", seed=0, leg={"obstacles": [[0.25, 0.3, 0.1]],
                                                  "start_ranges": [], "course_end": 1.0})
    td = env.rollout(40, scripted_policy_for(env, ScriptedJumpConfig(push_x=-0.4)))
    assert float(td["next", "collided"][-1]) == 1.0
    assert bool(td["next", "terminated"][-1])


def test_obstacle_context_is_next_box():
    env = make_env("leg_obstacles", seed=0)
    td = env.reset()
    np.testing.assert_allclose(td["context"].numpy(), [0.4, 0.35], atol=2e-3)


COURSE_STARTS = [[0.0, 0.0], [0.85, 1.25], [2.35, 2.85]]


def test_training_starts_move_the_stance_along_the_course_and_evaluation_starts_at_0():
    cfg = load_task_config("leg_obstacles", {"leg": {"start_ranges": [[1.0, 1.0]]}})
    shifted = make_env_from_config(cfg, seed=0, training=True)
    plain = make_env_from_config(cfg, seed=0)  # what evaluations build
    tds = [env.reset() for env in (shifted, plain)]
    assert tds[0]["foot_position"][0].item() == pytest.approx(1.0, abs=1e-6)
    assert tds[1]["foot_position"][0].item() == pytest.approx(0.0, abs=1e-6)
    # the box ahead is seen from where the foot stands: box 2 at 1.6 m, box 1 at 0.4 m
    np.testing.assert_allclose(tds[0]["context"].numpy(), [0.6, 0.45], atol=2e-3)
    np.testing.assert_allclose(tds[1]["context"].numpy(), [0.4, 0.35], atol=2e-3)
    # flat ground: the shifted stance moves exactly as the unshifted one
    for _ in range(3):
        for i, env in enumerate((shifted, plain)):
            tds[i]["action"] = torch.tensor([0.2, -0.3, 0.0, 0.0])
            tds[i] = step_mdp(env.step(tds[i]))
    dx = tds[0]["foot_position"][0] - tds[1]["foot_position"][0]
    assert dx.item() == pytest.approx(1.0, abs=1e-6)
    for key in ("foot_velocity", "cylinder_velocity", "pressure_a", "pressure_b"):
        np.testing.assert_allclose(tds[0][key].numpy(), tds[1][key].numpy(), rtol=1e-6,
                                   atol=1e-6)
    assert tds[0]["foot_position"][1].item() == pytest.approx(
        tds[1]["foot_position"][1].item(), abs=1e-6)


def test_training_starts_are_drawn_from_every_range():
    cfg = load_task_config("leg_obstacles", {"leg": {"start_ranges": COURSE_STARTS}})
    env = make_env_from_config(cfg, seed=1, training=True)
    starts = np.array([env.reset()["foot_position"][0].item() for _ in range(60)])
    inside = [(starts >= lo - 1e-6) & (starts <= hi + 1e-6) for lo, hi in COURSE_STARTS]
    assert np.all(np.any(inside, axis=0))
    assert all(mask.sum() >= 8 for mask in inside)  # 20 expected each of 60


@pytest.mark.parametrize("engine", ["dm", "batched"])
def test_target_jitter_draws_training_targets_around_the_target_and_evaluations_keep_it(engine):
    cfg = load_task_config("leg_distance", {"preset": "h0.7_d1.4",
                                            "leg": {"target_jitter": 0.05}})
    training = make_env_from_config(cfg, seed=2, engine=engine, training=True)
    contexts = np.array([training.reset()["context"].reshape(-1).tolist() for _ in range(40)])
    offsets = contexts - np.array([0.7, 1.4])
    assert np.abs(offsets).max() <= 0.05 + 1e-6  # float32 contexts
    # uniform on [-0.05, 0.05], each value on its own: std 0.029, the two uncorrelated
    assert 0.02 < offsets.std(0).min() and offsets.std(0).max() < 0.04
    assert abs(np.corrcoef(offsets.T)[0, 1]) < 0.5
    # the same draws from the other engine (the same per-env RNG), none in evaluations
    other = make_env_from_config(cfg, seed=2, engine="dm" if engine == "batched" else "batched",
                                 training=True)
    assert np.allclose([other.reset()["context"].reshape(-1).tolist() for _ in range(40)],
                       contexts)
    evaluation = make_env_from_config(cfg, seed=2, engine=engine)
    for _ in range(3):
        np.testing.assert_allclose(evaluation.reset()["context"].reshape(-1).numpy(),
                                   [0.7, 1.4], atol=1e-6)


def test_target_jitter_0_draws_nothing_so_runs_without_it_keep_their_random_stream():
    cfg = load_task_config("leg_jump", {"leg": {"target_jitter": 0.0}})
    env = make_env_from_config(cfg, seed=5, engine="batched", training=True)
    env.reset()
    rng = env.base_env.engine.rngs[0]
    _, keys, position, *_ = rng.get_state()
    env.reset()
    assert np.array_equal(rng.get_state()[1], keys) and rng.get_state()[2] == position


@pytest.mark.parametrize("task,overrides,name", [
    ("leg_goal", {"leg": {"target_jitter": 0.05}}, r"target_jitter=0\.05.*leg_goal"),
    ("leg_obstacles", {"leg": {"target_jitter": 0.05}}, r"target_jitter=0\.05.*leg_obstacles"),
    ("leg_jump", {"leg": {"target_jitter": -0.1}}, r"task\.leg\.target_jitter"),
    ("leg_jump", {"leg": {"target_jitter": 0.6}}, r"target_jitter=0\.6.*below 0"),
    ("leg_jump", {"leg": {"target_jitter": 0.05, "bare_state": True}}, r"bare_state"),
    ("leg_jump", {"target": [-0.5]}, r"task\.target\[0\]"),
    ("leg_distance", {"target": [0.5]}, r"task\.target"),
    ("leg_jump", {"preset": "h9.9"}, "h9.9"),
    ("leg_jump", {"leg": {"servo": {"position_gain": -1.0}}}, "position_gain"),
    ("leg_jump", {"leg": {"decision_period": 0.0503}}, "decision_period"),
    ("leg_jump", {"leg": {"hydraulics": {"bore": -0.01}}}, "bore"),
    ("leg_jump", {"leg": {"goal_weight": 10.0}}, r"task\.leg\.goal_weight=10\.0"),
    ("leg_distance", {"leg": {"overshoot_penalty": 1.0}}, "overshoot_penalty"),
    ("leg_obstacles", {"leg": {"close_shaping": True}}, "close_shaping"),
    ("leg_obstacles", {"leg": {"start_ranges": [[0.5, 0.6]]}}, r"start_ranges\[0\].*x = 0\.4"),
    ("leg_obstacles", {"leg": {"start_ranges": [[1.2, 1.0]]}}, r"start_ranges\[0\].*low <= high"),
    ("leg_obstacles", {"leg": {"start_ranges": [[5.0, 7.0]]}}, r"start_ranges\[0\].*rail"),
])
def test_bad_leg_config_values_name_themselves(task, overrides, name):
    with pytest.raises(ConfigError, match=name):
        make_env(task, **overrides)


def test_presets_select_papers_targets():
    assert load_task_config("leg_distance", {"preset": "h0.6_d1.2"}).target == [0.6, 1.2]


@pytest.mark.parametrize("collision_penalty", [-10.0, 0.0])
def test_a_collision_pays_the_collision_penalty_once_at_its_end(collision_penalty):
    # A box 5 cm ahead of the foot and as tall as the hip: a forward push runs into it.
    leg = {"obstacles": [[0.1, 0.9, 0.1]], "course_end": 0.5, "max_decisions": 4,
           "start_ranges": [], "collision_penalty": collision_penalty}
    env = make_env("leg_obstacles", seed=0, leg=leg)
    td = env.reset()
    for _ in range(4):
        td["action"] = torch.tensor([1.0, -0.5, 1.0, 0.0])
        td = env.step(td)
        if td["next", "done"].item():
            break
        assert td["next", "reward_goal"].item() == 0.0
        td = td["next"]
    nxt = td["next"]
    assert bool(nxt["done"]) and nxt["collided"].item() == 1.0
    assert nxt["reward_goal"].item() == pytest.approx(collision_penalty)
    assert nxt["reward"].item() == pytest.approx(
        (nxt["reward_height"] + nxt["reward_distance"] + nxt["reward_flow"]).item()
        + collision_penalty, abs=1e-5)


def test_course_success_is_a_landing_past_its_end_without_a_collision():
    # a one-box course that the scripted far jump (landing 1.93 m ahead) clears: its end at 1.5 m
    course = {"obstacles": [[0.9, 0.3, 0.1]], "course_end": 1.5, "start_ranges": []}
    env = scripted_env("leg_obstacles", seed=0, leg=course)
    td = env.rollout(40, scripted_policy_for(env, FAR_JUMP))
    metrics = leg_episode_metrics(td, env.task_config)
    assert bool(td["next", "terminated"][-1]) and metrics["collided"] == 0.0
    assert metrics["success"] == 1.0
    # the same jump with the box nearer, where the rising shank hits it: no success
    env = scripted_env("leg_obstacles", seed=0, leg={**course, "obstacles": [[0.6, 0.3, 0.1]]})
    td = env.rollout(40, scripted_policy_for(env, FAR_JUMP))
    metrics = leg_episode_metrics(td, env.task_config)
    assert metrics["collided"] == 1.0 and metrics["success"] == 0.0
