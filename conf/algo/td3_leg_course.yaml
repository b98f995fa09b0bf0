# @package _global_
# td3_leg for the obstacle course (leg_obstacles): three hops in one episode of up to 24
# decisions, so it trains for twice td3_leg's frames, deploys a slower average of the actor
# (algo.eval.deployed_average_tau), and keeps its best evaluation.
# algo.collector.total_frames=32000 (twice the wall time) gives policies that clear the course at
# more of their evaluations and on courses with the boxes moved (docs/results.md).
defaults:
  - td3_leg
  - _self_

algo:
  collector:
    total_frames: 16000
  eval:
    # the course's policy flickers between clearing it and touching a box; the slower average
    # clears it at more of the late evaluations than the target actor
    deployed_policy: average
    # the result is td3_leg's best evaluation: the course starts at one point and the physics is
    # deterministic, so it is the policy's exact course; algo.eval.result=last keeps the final
    # policy
