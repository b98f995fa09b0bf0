# @package _global_
# td3_leg for leg_distance: twice the gradient steps per collected frame (2.5). The jump's apex
# and landing must both fall within 5 cm, and with td3_leg the policy flickers across that line
# from one evaluation to the next: over paper A's three targets (5 seeds each, README,
# Results) 48% of the last 8 evaluations succeed, with twice the steps 68%; final
# evaluations 11 of 15 against 10. 266-289 s a run, two at a time on 2 cores (td3_leg: ~180);
# 280-316 s in experiment=paper_a, beside the other cells; 288-350 s with the target jitter
# (conf/task/leg_distance.yaml). 180 steps lowered the late rate and still ran 242-305 s.
defaults:
  - td3_leg
  - _self_

algo:
  updates_per_batch: 200
