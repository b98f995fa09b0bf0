# Paper A's TD3 for the leg: gamma 0.99, soft update 0.01, lr 1e-3 (actor and critic), batch 256,
# target policy noise 0.2, about 400 episodes (leg episodes last 10-20 decisions).
name: td3
total_frames: 6000
frames_per_batch: 20
init_random_frames: 500
updates_per_batch: 20
buffer_size: 100000
batch_size: 256
gamma: 0.99
tau: 0.01
actor_lr: 0.001
critic_lr: 0.001
policy_delay: 2
exploration_noise: 0.2
target_policy_noise: 0.2
target_noise_clip: 0.5
actor_preactivation_penalty: 0.0  # the papers' plain TD3
hidden_sizes: [256, 256]
eval_every_frames: 500
eval_episodes: 1
