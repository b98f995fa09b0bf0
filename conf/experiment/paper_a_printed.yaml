# @package _global_
# Paper A's reward and reset exactly as printed (docs/models.md, "Leg rewards and resets"), one seed on
# each of paper A's tasks, so that the report keeps a printed row beside the goal-directed ones:
#   python -m hydraulic_hop.train -m experiment=paper_a_printed  # 3 runs, 11.5 min on 2 cores
#   python -m hydraulic_hop.report <the paper_a sweep> <this sweep>
# The leg recipe otherwise (decision period, algo preset); the course also without its
# curriculum and its collision and fall penalties, leg_distance without its target jitter.
# seed=0,1,2 gives a row more seeds.
defaults:
  - _self_  # first: a cell's own keys (its task and target) win over the shared ones below
  - /paper_a_task: jump_h0.5
  - override /hydra/launcher: parallel  # conf/hydra/launcher/: joblib, one job per core

task:
  leg:
    close_shaping: false
    goal_weight: 0.0
    overshoot_penalty: 0.0
    fall_penalty: 0.0
    collision_penalty: 0.0
    overshoot_reset: true
    landing_weight: 0.0
    start_ranges: []
    target_jitter: 0.0

hydra:
  sweeper:
    params:
      paper_a_task: obstacles,distance_h0.5_d1.0,jump_h0.5  # the longest first
      seed: "0"

progress: false  # one bar per job would interleave
