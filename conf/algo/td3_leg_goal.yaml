# @package _global_
# td3_leg for the goal-conditioned leg_goal: one policy learns the whole target range, so it
# trains for longer; each evaluation runs the whole target grid (25 episodes), so less often
# (docs/how_the_recipes_were_found.md, "leg_goal").
defaults:
  - td3_leg
  - _self_

algo:
  collector:
    total_frames: 64000
  eval:
    every_frames: 2000
    # the run's result (td3_leg's best) is the evaluation its validation targets
    # (task.validation_grid) score best, so that a late collapse does not become the result by
    # landing last
