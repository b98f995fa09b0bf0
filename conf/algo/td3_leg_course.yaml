# @package _global_
# td3_leg for the obstacle course (leg_obstacles): three hops in one episode of up to 24
# decisions, so it trains for four times td3_leg's frames. With the task's training curriculum
# and penalties, 5 seeds (README, "The obstacle course"): 4 seeds clear the course at some
# evaluation (first after 12.8k-17.2k frames), 1 at the last; at 8k frames none had.
defaults:
  - td3_leg
  - _self_

algo:
  total_frames: 32000
