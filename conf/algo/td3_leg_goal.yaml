# @package _global_
# td3_leg for the goal-conditioned leg_goal: one policy learns the whole target range, so it
# trains for longer; each evaluation runs the whole target grid (25 episodes), so less often.
defaults:
  - td3_leg
  - _self_

algo:
  total_frames: 40000
  eval_every_frames: 2000
