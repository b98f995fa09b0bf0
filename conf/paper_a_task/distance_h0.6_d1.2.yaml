# @package _global_
# Paper A's leg_distance: apex 0.6 m, landing 1.2 m (one cell of experiment=paper_a).
defaults:
  - override /task: leg_distance
task:
  preset: h0.6_d1.2
