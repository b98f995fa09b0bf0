# @package _global_
# Beyond paper A: one policy for every target of h 0.4-0.8 m, d 0.8-1.6 m, scored on a 5 x 5
# grid (one cell of experiment=paper_a).
defaults:
  - override /task: leg_goal
