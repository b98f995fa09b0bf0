# Paper B's stutter jump: a preparatory hop, then the high jump; ends at the second landing.
name: pogo_stutter
system: pogo
jumps: 2
reward:
  kind: height        # or: efficiency
  # The preparatory hop pumps the spring: trained agents clear 0.1 m, so full reward at 0.15 m
  # (single jumps reach about 0.02 m; their default 0.05 m is never saturated).
  height_max: 0.15
