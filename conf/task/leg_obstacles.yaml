# Paper A: clear boxes 0.35, 0.45, 0.60 m tall at x = 0.4, 1.6, 3.2 m and reach past the last,
# jumping as low as possible: R1* + R2 + R3 with R1* = k1* z, k1* = -2. A collision ends it.
name: leg_obstacles
system: leg
leg:
  height_term: absolute
  use_distance_term: true
  max_decisions: 120
  obstacles: [[0.4, 0.35, 0.1], [1.6, 0.45, 0.1], [3.2, 0.60, 0.1]]
  course_end: 3.6
