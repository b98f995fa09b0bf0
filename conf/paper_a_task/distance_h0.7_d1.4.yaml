# @package _global_
# Paper A's leg_distance: apex 0.7 m, landing 1.4 m (one cell of experiment=paper_a).
defaults:
  - override /task: leg_distance
task:
  preset: h0.7_d1.4
