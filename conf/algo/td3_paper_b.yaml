# Paper B (Stable-Baselines3 TD3): lr 1e-3, buffer 5e5, learning starts 1e4, batch 100,
# tau 0.005, gamma 0.99, policy delay 2, target noise 0.2 clipped at 0.5, 5e5 steps; i.i.d.
# Gaussian exploration, one-step targets, and paper B's observation (the four states, no clock).
# Its four-state observation is conf/algo_task/td3_paper_b.yaml (merged after the task's); what
# it does not set is the default recipe's (config/algo.py).
collector:
  total_frames: 500000
  init_random_frames: 10000
optim:
  actor_lr: 0.001
loss:
  tau: 0.005
  action_search_samples: 0
  actor_preactivation_penalty: 0.0  # the papers' plain TD3
network:
  hidden_sizes: [400, 300]
exploration:
  kind: gaussian
eval:
  every_frames: 10000
  result: last
