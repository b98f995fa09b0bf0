# @package _global_
# Paper B's experiment: 2 tasks x 2 rewards x 10 seeds, the jobs in parallel on every core.
#   python -m hydraulic_hop.train -m experiment=paper_b
#   python -m hydraulic_hop.report outputs/multirun/<date>/<time>_<id>
# Any key still overrides, e.g. `seed=0,1` for a smaller grid or algo=td3_paper_b for paper B's
# exact TD3 settings and budget; hydra/launcher=slurm sends the same sweep to a SLURM cluster.
defaults:
  - override /hydra/launcher: parallel  # conf/hydra/launcher/: joblib, one job per core

hydra:
  sweeper:
    params:
      task: pogo_single,pogo_stutter
      task.reward.kind: height,efficiency
      seed: range(10)

progress: false  # one bar per job would interleave
