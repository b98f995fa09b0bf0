# Paper B's single jump: the episode ends at the first landing (or after 500 steps).
name: pogo_single
system: pogo
jumps: 1
reward:
  kind: height        # or: efficiency  (task.reward.kind=efficiency)
