# Paper A: jump to a target apex height h and landing distance d (m); R1 + R2 + R3.
# Ends at the landing (or, with task.leg.overshoot_reset=true, paper A's reset when the foot
# passes x > d + 0.05 or z > h + 0.05).
defaults:
  - override /algo@_global_.algo: td3_leg_distance  # the leg recipe, 2x the updates; algo=... wins
  - _self_
name: leg_distance
system: leg
target: [0.5, 1.0]
presets: {h0.5_d1.0: [0.5, 1.0], h0.6_d1.2: [0.6, 1.2], h0.7_d1.4: [0.7, 1.4]}
leg:
  # the recipe: a jump in 3-4 quintic segments of 0.25 s, and the apex so far observed, since
  # the goal term pays its miss
  decision_period: 0.25
  max_decisions: 8
  observe_apex: true
  use_distance_term: true
  # Paper A's R1 (+ R2) as printed reward the overshoot reset over any landed jump; closed as
  # potential-based shaping plus a miss-at-the-end goal term they are goal-directed
  # (docs/models.md, "Leg rewards and resets"). Paper A as printed: close_shaping=false
  # goal_weight=0 overshoot_penalty=0 overshoot_reset=true.
  close_shaping: true
  # the weight that held all three targets with the target jitter below (docs/results.md)
  goal_weight: -30.0
  overshoot_penalty: -2.0
  # Paper A's reset ends a jump in mid-air, where its miss is only a lower bound, and policies
  # settle on the wrong side of that cliff.
  overshoot_reset: false
  # each training episode's target drawn within 5 cm (the success line) of the task's, and
  # observed: the policy learns the neighbourhood of its target, not one point of it
  target_jitter: 0.05
