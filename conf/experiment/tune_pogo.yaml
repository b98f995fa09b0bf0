# @package _global_
# The TD3 recipe search for the pogo, reproducible: Optuna's TPE sampler
# (seeded) maximizes each trial's delivered deterministic evaluation return (algo.eval.result: the
# pogo's best evaluation), the value `python -m hydraulic_hop.train` returns.
#   python -m hydraulic_hop.train -m experiment=tune_pogo [task=pogo_stutter]
#       [task.reward.kind=efficiency] [hydra.sweeper.n_trials=40]
# The study's trials land in one sweep directory; python -m hydraulic_hop.report reads it.
defaults:
  - override /hydra/sweeper: optuna
  - override /hydra/launcher: parallel

hydra:
  sweeper:
    direction: maximize
    study_name: tune_pogo
    n_trials: 24
    n_jobs: 2  # trials at once (the machine's cores)
    sampler:
      seed: 0
    params:
      algo.exploration.noise: interval(0.05, 0.5)
      algo.optim.actor_lr: tag(log, interval(1e-5, 1e-3))
      algo.optim.critic_lr: tag(log, interval(1e-4, 3e-3))
      algo.loss.actor_preactivation_penalty: tag(log, interval(1e-4, 1e-1))
      algo.optim.updates_per_batch: choice(25, 50, 100, 200)  # per 100-frame batch: 0.25-2 per frame

progress: false
