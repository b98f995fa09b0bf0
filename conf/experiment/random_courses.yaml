# @package _global_
# The obstacle course learned on courses drawn per episode and simulation (task.leg.course=
# random: 2-4 boxes 0.2-0.65 m tall, 0.08-0.15 m wide, 0.8-1.8 m apart, config/courses.py),
# the policy seeing the next two boxes' distance, height and width (course_view=two), with a
# curriculum of 5 levels (course_levels: each simulation's courses get harder as it clears them;
# it took 12 and 14 of 100 held-out courses to 1-2 without, docs/results.md).
# Evaluations run paper A's course; courses it never trained on are measured after:
#   python -m hydraulic_hop.train experiment=random_courses [seed=1]
#   python -m hydraulic_hop.courses <run dir>                 # 100 held-out courses
#   python -m hydraulic_hop.courses <run dir> set=moved       # paper A's course, boxes moved
defaults:
  - override /task: leg_obstacles

task:
  leg:
    course: random
    course_view: two
    course_levels: 5
    start_ranges: []  # positions on the fixed course: a drawn course starts at 0
    # the longest course the ranges allow (6.4 m) at paper A's 24 decisions for 3.6 m
    max_decisions: 43

algo:
  eval:
    result: last  # the final policy: no evaluation on paper A's course picks it
