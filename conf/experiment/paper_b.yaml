# @package _global_
# Paper B's experiment: 2 tasks x 2 rewards x 10 seeds, the jobs in parallel on every core.
#   python -m hydraulic_hop.train -m experiment=paper_b
#   python -m hydraulic_hop.report outputs/multirun/<date>/<time>_<id>
# Any key still overrides, e.g. `seed=0,1` for a smaller grid or algo=td3_paper_b for paper B's
# exact TD3 settings and budget.
defaults:
  - override /hydra/launcher: joblib

hydra:
  sweeper:
    params:
      task: pogo_single,pogo_stutter
      task.reward.kind: height,efficiency
      seed: range(10)
  launcher:
    n_jobs: -1  # one job per core (each trains on one torch thread)

progress: false  # one bar per job would interleave
