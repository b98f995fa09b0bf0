# Paper A: jump the hydraulic leg's foot to a target apex height h (m); R1 + R3.
# Ends at the landing after the apex, or when the foot passes h + 0.05 (paper A's reset rule).
name: leg_jump
system: leg
target: [0.5]
presets: {h0.5: [0.5], h0.6: [0.6], h0.7: [0.7]}
leg:
  height_term: delta
  use_distance_term: false
