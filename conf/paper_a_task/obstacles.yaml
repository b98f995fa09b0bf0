# @package _global_
# Paper A's obstacle course: boxes 0.35, 0.45 and 0.60 m at 0.4, 1.6 and 3.2 m (one cell of
# experiment=paper_a).
defaults:
  - override /task: leg_obstacles
