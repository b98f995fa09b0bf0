# python -m hydraulic_hop.train [task=pogo_stutter] [task.reward.kind=efficiency] [seed=1] ...
# Schema (types, ranges and defaults): hydraulic_hop/config/
defaults:
  - train_schema
  - _self_  # before the groups: a preset may set top-level keys (algo=td3_leg sets env.num_envs)
  - algo: td3  # before task: a task may choose its own (the leg tasks choose td3_leg)
  - task: pogo_single
  - optional algo_task: ${algo}  # conf/algo_task/<algo>.yaml: what a preset changes in the task
  - logger: rerun
  - experiment: null  # experiment=paper_b: a whole sweep (conf/experiment/)
  - override hydra/job_logging: stdout  # Hydra's messages on the console, no empty train.log

# Everything else (seed, device, torch_threads, progress, debug, resume, env) has its default in
# the schema: hydraulic_hop/config/train.py. `python -m hydraulic_hop.train --cfg job` prints it all.

hydra:
  # ${run_id:} is random per launch (config.run_id): runs started in the same second, or two
  # sweeps, never share a directory
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task.name}_${run_id:}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_${run_id:}
    subdir: ${hydra.job.num}_${task.name}_seed${seed}
  job:
    chdir: false
