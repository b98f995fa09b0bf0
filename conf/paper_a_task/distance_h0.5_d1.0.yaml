# @package _global_
# Paper A's leg_distance: apex 0.5 m, landing 1.0 m (one cell of experiment=paper_a).
defaults:
  - override /task: leg_distance
task:
  preset: h0.5_d1.0
