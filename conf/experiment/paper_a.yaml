# @package _global_
# Paper A's experiment: its six targets, the obstacle course and one goal-conditioned policy for
# every target (conf/paper_a_task/), 5 seeds each, the jobs in parallel on every core:
#   python -m hydraulic_hop.train -m experiment=paper_a
#   python -m hydraulic_hop.report outputs/multirun/<date>/<time>_<id>
# Every cell runs its task's default, the leg recipe (docs/results.md): one quintic segment
# per 0.25 s, the apex observed, and the task's algo preset (td3_leg for leg_jump; its variants
# td3_leg_distance, td3_leg_course and td3_leg_goal). Any key still overrides, e.g. seed=0,1 or
# paper_a_task=jump_h0.6,obstacles; hydra/launcher=slurm sends the sweep to a SLURM cluster.
defaults:
  - _self_  # first: a cell's own keys win over the shared ones below
  - /paper_a_task: jump_h0.5
  - override /hydra/launcher: parallel  # conf/hydra/launcher/: joblib, one job per core

hydra:
  sweeper:
    params:
      paper_a_task: goal,jump_h0.5,jump_h0.6,jump_h0.7,distance_h0.5_d1.0,distance_h0.6_d1.2,distance_h0.7_d1.4,obstacles  # the longest first
      seed: range(5)

progress: false  # one bar per job would interleave
