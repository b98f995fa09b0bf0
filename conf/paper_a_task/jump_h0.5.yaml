# @package _global_
# Paper A's leg_jump: apex 0.5 m (one cell of experiment=paper_a).
defaults:
  - override /task: leg_jump
task:
  preset: h0.5
