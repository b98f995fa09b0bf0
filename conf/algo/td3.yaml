# TD3 sized so the default run finishes in a few minutes on a 2-core CPU.
# Paper B's full settings: algo=td3_paper_b.
name: td3
total_frames: 10000
frames_per_batch: 100
init_random_frames: 2000
updates_per_batch: 100
buffer_size: 500000
batch_size: 100
gamma: 0.99
tau: 0.005
actor_lr: 0.0001  # papers: 1e-3, which freezes the pogo actor in tanh saturation
critic_lr: 0.001
policy_delay: 2
exploration_noise: 0.1
target_policy_noise: 0.2
target_noise_clip: 0.5
hidden_sizes: [256, 256]
actor_preactivation_penalty: 0.01  # keeps the tanh actor out of saturation (config.py)
eval_every_frames: 1000
eval_episodes: 1
