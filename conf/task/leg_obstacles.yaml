# Paper A: clear boxes 0.35, 0.45, 0.60 m tall at x = 0.4, 1.6, 3.2 m and reach past the last,
# jumping as low as possible: R1* + R2 + R3 with R1* = k1* z, k1* = -2. A collision ends it.
# Beyond paper A (docs/results.md, "The obstacle course"): training episodes start before any of the
# boxes (start_ranges) and a collision or a fall costs 10. Paper A's course as printed:
#   task.leg.start_ranges=[] task.leg.collision_penalty=0 task.leg.fall_penalty=0
defaults:
  - override /algo@_global_.algo: td3_leg_course  # the leg recipe, for 16k frames
  - _self_
name: leg_obstacles
system: leg
leg:
  # the leg recipe's 0.25 s quintic segments, 6 s for the course
  decision_period: 0.25
  max_decisions: 24
  observe_apex: true  # as in the leg recipe; the course's reward does not use it
  height_term: absolute
  use_distance_term: true
  obstacles: [[0.4, 0.35, 0.1], [1.6, 0.45, 0.1], [3.2, 0.60, 0.1]]
  course_end: 3.6
  # a third of the training episodes start 0.3-0.8 m before each box (evaluations at 0), so
  # that every hop is practised from the stance: from the start alone, no policy cleared it
  start_ranges: [[0.0, 0.0], [0.85, 1.25], [2.35, 2.85]]
  collision_penalty: -10.0  # paper A's R2 has already paid for the metres before the box
  fall_penalty: -10.0
