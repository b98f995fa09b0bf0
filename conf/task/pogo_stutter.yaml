# Paper B's stutter jump: a preparatory hop, then the high jump; ends at the second landing.
name: pogo_stutter
system: pogo
jumps: 2
reward:
  kind: height        # or: efficiency
