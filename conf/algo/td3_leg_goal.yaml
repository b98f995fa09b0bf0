# @package _global_
# td3_leg for the goal-conditioned leg_goal: one policy learns the whole target range, so it
# trains for longer; each evaluation runs the whole target grid (25 episodes), so less often.
# 64k frames (22-27 minutes a run in experiment=paper_a, two at a time on 2 cores) against 40k:
# the final policy hits 23, 23, 24, 16 and 22 of the 25 grid targets (5 seeds) against 16, 17,
# 22, 9 and 22 (README, "One policy for every target"; docs/how_the_recipes_were_found.md).
defaults:
  - td3_leg
  - _self_

algo:
  total_frames: 64000
  eval_every_frames: 2000
