# Paper A's TD3 for the leg: gamma 0.99, soft update 0.01, lr 1e-3 (actor and critic), batch 256,
# target policy noise 0.2, Gaussian exploration, about 400 episodes (leg episodes last 10-20
# decisions); what it does not set is the default recipe's (config/algo.py).
collector:
  total_frames: 6000
  frames_per_batch: 20
  init_random_frames: 500
replay_buffer:
  size: 100000
optim:
  batch_size: 256
  updates_per_batch: 20
  actor_lr: 0.001
loss:
  tau: 0.01
  action_search_samples: 0
  actor_preactivation_penalty: 0.0  # the papers' plain TD3
exploration:
  kind: gaussian
  noise: 0.2
eval:
  every_frames: 500
  result: last
