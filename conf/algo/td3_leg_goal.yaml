# @package _global_
# td3_leg for the goal-conditioned leg_goal: one policy learns the whole target range, so it
# trains for longer; each evaluation runs the whole target grid (25 episodes), so less often.
# 64k frames against 40k: the last evaluation hits 23, 23, 24, 16 and 22 of the 25 grid targets
# (5 seeds) against 16, 17, 22, 9 and 22 (docs/how_the_recipes_were_found.md).
defaults:
  - td3_leg
  - _self_

algo:
  total_frames: 64000
  eval_every_frames: 2000
  # the run's result is the evaluation its validation targets (task.validation_grid) score
  # best: the same mean as the last (5 seeds, 108 of 125 either way), but a late collapse
  # (seed 4 hit 25, then 1 at 50k frames) no longer becomes the result by landing last
  result: best
