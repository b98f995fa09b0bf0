# python -m hydraulic_hop.train [task=pogo_stutter] [task.reward.kind=efficiency] [seed=1] ...
# Schema (types and ranges): hydraulic_hop/config.py
defaults:
  - train_schema
  - _self_  # before the groups: a preset may set top-level keys (algo=td3_leg sets env.num_envs)
  - algo: td3  # before task: a task may choose its own (the leg tasks choose td3_leg)
  - task: pogo_single
  - optional algo_task: ${algo}  # conf/algo_task/<algo>.yaml: what a preset changes in the task
  - logger: rerun
  - experiment: null  # experiment=paper_b: a whole sweep (conf/experiment/)
  - override hydra/job_logging: stdout  # Hydra's messages on the console, no empty train.log

seed: 0
device: cpu  # or cuda: networks and updates on the GPU, the simulations stay on the CPU
torch_threads: 1
progress: true
debug: false  # true: user errors show their traceback (HYDRA_FULL_ERROR=1 too)
resume: null  # resume=RUN_DIR continues a killed run where its last evaluation saved it
env:
  # simulations stepped together (batched engine), each batch split across them. 10 for the
  # pogo: paper B's grid gave the same returns as with 1 (pogo_single / height, 10 seeds:
  # 7.82 [7.75, 7.88], against 7.78 [7.63, 7.94] over 6 seeds with 1; README "Results") and an
  # 18% shorter training loop (5000 frames, three alternating pairs: 33.0 s against 40.4 s,
  # medians; 0.82 in each pair). algo=td3_paper_b and td3_leg set their own.
  num_envs: 10
  engine: batched  # or dm: the dm_control reference (same numbers, slower)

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
