# Paper A: jump to a target apex height h and landing distance d (m); R1 + R2 + R3.
# Ends at landing, or when the foot passes x > d + 0.05 or z > h + 0.05.
defaults:
  - override /algo@_global_.algo: td3_leg_distance  # the leg recipe, 2x the updates; algo=... wins
  - _self_
name: leg_distance
system: leg
target: [0.5, 1.0]
presets: {h0.5_d1.0: [0.5, 1.0], h0.6_d1.2: [0.6, 1.2], h0.7_d1.4: [0.7, 1.4]}
leg:
  # the recipe (README, Results): a jump in 3-4 quintic segments of 0.25 s, and the apex so
  # far observed, since the goal term pays its miss
  decision_period: 0.25
  max_decisions: 8
  observe_apex: true
  use_distance_term: true
  # Paper A's R1 (+ R2) as printed reward the overshoot reset over any landed jump; closed as
  # potential-based shaping plus a miss-at-the-end goal term they are goal-directed (README,
  # "Leg rewards"). close_shaping=false goal_weight=0 overshoot_penalty=0 is paper A as printed.
  close_shaping: true
  # -30, with the target jitter below, is what was measured on all three targets (README,
  # Results); with the jitter, -10 did as well on (0.7, 1.4). The recipe before: -10.
  goal_weight: -30.0
  overshoot_penalty: -2.0
  # Paper A's reset at z > h + 0.05 (x > d + 0.05) ends a jump in mid-air, where its miss is
  # only a lower bound, and seeds settle on the wrong side of that cliff (README, "Leg rewards").
  # task.leg.overshoot_reset=true restores it (then overshoot_penalty applies).
  overshoot_reset: false
  # each training episode's target drawn within 5 cm (the success line) of the task's, observed:
  # on (0.7, 1.4) 5 of 5 final successes against 3 of 5 without it (README, Results)
  target_jitter: 0.05
