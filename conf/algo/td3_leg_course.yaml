# @package _global_
# td3_leg for the obstacle course (leg_obstacles): three hops in one episode of up to 24
# decisions, so it trains for twice td3_leg's frames, deploys a slower average of the actor,
# and keeps its best evaluation. With the task's training curriculum and penalties, 5 seeds
# (README, "The obstacle course"): 4 clear the course at their best evaluation (first after
# 13.2k-15.2k frames), at 16k frames as at 32k (the recipe until 2026-12-23, twice the wall
# time; algo.total_frames=32000); at the last of 32k, 2 with this average deployed, 1 with the
# target actor (the same training).
defaults:
  - td3_leg
  - _self_

algo:
  total_frames: 16000
  # the course's policy flickers between clearing it and touching a box: of the 5 seeds' last
  # 10 evaluations of 32k frames, 19 of 50 clear it with this average, 12 of 50 with the target
  # actor
  deployed_policy: average
  deployed_average_tau: 0.001
  # the run's result is its best evaluation's policy: the course starts at one point and the
  # physics is deterministic, so that evaluation is the policy's exact course; algo.result=last
  # keeps the final policy (none of 5 clears the course at 16k frames, 2 of 5 at 32k, against
  # 4 of 5 at the best)
  result: best
