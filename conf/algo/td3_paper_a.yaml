# Paper A's TD3 for the leg: gamma 0.99, soft update 0.01, lr 1e-3 (actor and critic), batch 256,
# target policy noise 0.2, Gaussian exploration, about 400 episodes (leg episodes last 10-20
# decisions); what it does not set is the default recipe's (config/algo.py).
total_frames: 6000
frames_per_batch: 20
init_random_frames: 500
updates_per_batch: 20
buffer_size: 100000
batch_size: 256
tau: 0.01
actor_lr: 0.001
exploration: gaussian
exploration_noise: 0.2
action_search_samples: 0
actor_preactivation_penalty: 0.0  # the papers' plain TD3
eval_every_frames: 500
result: last
