# @package _global_
# td3_leg for leg_distance: twice the gradient steps per collected frame (2.5), on critics and
# actor of 128 x 128, for 14k frames (docs/how_the_recipes_were_found.md, "leg_distance: a smaller
# network for 1.5x the frames" and "leg_distance: 14k frames"). The jump's apex and landing must
# both fall within 5 cm, and a policy flickers across that line from one evaluation to the next:
# the doubled steps lifted the late success rate over paper A's three targets from 48% to 68%.
# 128 x 128 makes an update about a third as costly (a scratch timing) and kept the late rate of
# 256 x 256 (74% with the target jitter, 15 runs). 12k frames gave 78% late and 13 of 15 finals;
# 14k give 93% late and 15 of 15 finals, every target 5 of 5 (16k: 12 of 15), 243-270 s a run
# two at a time on 2 cores.
defaults:
  - td3_leg
  - _self_

algo:
  updates_per_batch: 200
  hidden_sizes: [128, 128]
  total_frames: 14000
