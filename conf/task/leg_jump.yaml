# Paper A: jump the hydraulic leg's foot to a target apex height h (m); R1 + R3.
# Ends at the landing after the apex (or, with task.leg.overshoot_reset=true, paper A's reset
# when the foot passes h + 0.05).
defaults:
  - override /algo@_global_.algo: td3_leg  # the leg recipe; algo=... still wins
  - _self_
name: leg_jump
system: leg
target: [0.5]
presets: {h0.5: [0.5], h0.6: [0.6], h0.7: [0.7]}
leg:
  # the recipe: a jump in 3-4 quintic segments of 0.25 s, and the apex so far observed, since
  # the goal term pays its miss
  decision_period: 0.25
  max_decisions: 8
  observe_apex: true
  # Paper A's R1 (+ R2) as printed reward the overshoot reset over any landed jump; closed as
  # potential-based shaping plus a miss-at-the-end goal term they are goal-directed
  # (docs/models.md, "Leg rewards and resets"). Paper A as printed: close_shaping=false
  # goal_weight=0 overshoot_penalty=0 fall_penalty=0 landing_weight=0 overshoot_reset=true.
  close_shaping: true
  goal_weight: -10.0
  overshoot_penalty: -2.0
  # A fall ends the episode; without a price, throwing the foot up as the leg falls is a cheaper
  # way to end near the target than learning to jump. -5 is a 0.5 m miss. leg_distance needs
  # none: a fall's distance miss costs ~10.
  fall_penalty: -5.0
  # Paper A's reset at z > h + 0.05 ends a jump in mid-air, where its miss is only a lower
  # bound, and policies settle on the wrong side of that cliff.
  overshoot_reset: false
  # A single jump is a jump in place: the goal term also pays 3 per metre the foot lands from
  # its start. Without it the final jumps land 0.16-1.26 m from the start, some after loops in
  # the air; with it 237 of 240 late evaluations (10 seeds) land within 0.3 m, and on seeds 1-3
  # more of them hit the apex (docs/results.md, "A jump in place"). Paper A's jump:
  # task.leg.landing_weight=0.
  landing_weight: -3.0
