# Paper A: clear boxes 0.35, 0.45, 0.60 m tall at x = 0.4, 1.6, 3.2 m and reach past the last,
# jumping as low as possible: R1* + R2 + R3 with R1* = k1* z, k1* = -2. A collision ends it.
defaults:
  - override /algo@_global_.algo: td3_leg  # the leg recipe (conf/algo/td3_leg.yaml)
  - _self_
name: leg_obstacles
system: leg
leg:
  # the leg recipe's 0.25 s quintic segments (README, "Leg, TD3"), 6 s for the course
  decision_period: 0.25
  max_decisions: 24
  observe_apex: true  # as in the leg recipe; the course's reward does not use it
  height_term: absolute
  use_distance_term: true
  obstacles: [[0.4, 0.35, 0.1], [1.6, 0.45, 0.1], [3.2, 0.60, 0.1]]
  course_end: 3.6
