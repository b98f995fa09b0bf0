# @package _global_
# td3_leg for leg_distance: twice the gradient steps per collected frame (2.5), on critics and
# actor of 128 x 128, for 12k frames (docs/how_the_recipes_were_found.md, "leg_distance: a smaller
# network for 1.5x the frames"). The jump's apex and landing must both fall within 5 cm, and a
# policy flickers across that line from one evaluation to the next: the doubled steps lifted the
# late success rate over paper A's three targets from 48% to 68%. 128 x 128 makes an update about
# a third as costly (a scratch timing) and kept the late rate of 256 x 256 (74% with the target
# jitter, 15 runs); the 12k frames it pays for give 78% and 13 of 15 finals, every target at 4 of
# 5 or more. 195-197 s a run, two at a time on 2 cores, against 284 s for the recipe before beside
# it (one pair; algo.hidden_sizes=[256,256] algo.total_frames=8000).
defaults:
  - td3_leg
  - _self_

algo:
  updates_per_batch: 200
  hidden_sizes: [128, 128]
  total_frames: 12000
