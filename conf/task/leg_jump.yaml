# Paper A: jump the hydraulic leg's foot to a target apex height h (m); R1 + R3.
# Ends at the landing after the apex, or when the foot passes h + 0.05 (paper A's reset rule).
name: leg_jump
system: leg
target: [0.5]
presets: {h0.5: [0.5], h0.6: [0.6], h0.7: [0.7]}
leg:
  height_term: delta
  use_distance_term: false
  # Paper A's R1 (+ R2) as printed reward the overshoot reset over any landed jump; closed as
  # potential-based shaping plus a miss-at-the-end goal term they are goal-directed (README,
  # "Leg rewards"). close_shaping=false goal_weight=0 overshoot_penalty=0 is paper A as printed.
  close_shaping: true
  goal_weight: -10.0
  overshoot_penalty: -2.0
  # Paper A's reset at z > h + 0.05 (x > d + 0.05) ends a jump in mid-air, where its miss is
  # only a lower bound: TD3 learned 1 of 3 seeds with it, 3 of 3 without (README, "Leg, TD3").
  # task.leg.overshoot_reset=true restores it (then overshoot_penalty applies).
  overshoot_reset: false
