# @package _global_
# td3_leg for leg_distance: the jump's apex and landing must both fall within 5 cm, and a policy
# flickers across that line from one evaluation to the next; twice the gradient steps per
# collected frame (2.5), on critics and actor of 128 x 128 (a third of the update's cost), for
# 14k frames hold every target (docs/how_the_recipes_were_found.md, "leg_distance"). Its result
# is td3_leg's best evaluation: over the 21 runs read (seeds 6-10 of each target, seeds 0-4 of
# (0.7, 1.4), seed 1 of (0.6, 1.2)) it hits on 20, the last evaluation on 14 (docs/results.md,
# "leg_distance on five more seeds").
defaults:
  - td3_leg
  - _self_

algo:
  collector:
    total_frames: 14000
  optim:
    updates_per_batch: 200
  network:
    hidden_sizes: [128, 128]
