# Beyond paper A: one policy for every target. Each episode draws its target (h, d) from
# target_range and the policy sees it (the observation's context); the reward is leg_distance's
# with the episode's own target. Evaluations run one episode at each point of the
# target_grid x target_grid grid over the range, paper A's three (h, d) targets among them.
# task.target=[h,d] pins one target for every episode (the policy evaluated there).
defaults:
  - override /algo@_global_.algo: td3_leg_goal  # the leg recipe, for longer
  - _self_
name: leg_goal
system: leg
target_range: [[0.4, 0.8], [0.8, 1.6]]
# Training episodes draw their targets from target_range widened by these [h, d] margins (m) on
# each side, half a grid cell, so the grid's edges are not the training draws' edges. [] trains
# on target_range (docs/how_the_recipes_were_found.md, "a wider training range").
training_target_margin: [0.05, 0.1]
# 16 targets between the grid's points pick the result evaluation (algo.eval.result=best in
# td3_leg_goal), so the grid that scores the policy does not also pick it
validation_grid: true
leg:
  # leg_distance's recipe and goal-directed reward (conf/task/leg_distance.yaml says why)
  decision_period: 0.25
  max_decisions: 8
  observe_apex: true
  use_distance_term: true
  close_shaping: true
  # leg_distance's weight
  goal_weight: -30.0
  overshoot_penalty: -2.0
  overshoot_reset: false
