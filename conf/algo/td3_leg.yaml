# Paper A's TD3 (gamma 0.99, soft update 0.01, lr 1e-3 for actor and critic, batch 256, target
# policy noise 0.2) over about 400 leg_distance episodes, with 10 gradient steps per collected
# frame and exploration noise 0.1: the setting that reached a jump within 5 cm of (0.5, 1.0) on
# 1 of 3 seeds (README, "Leg, TD3"). Use with task.leg.decision_period=0.25
# task.leg.max_decisions=8 (a jump in 3-4 decisions).
name: td3
total_frames: 1000
frames_per_batch: 10
init_random_frames: 100
updates_per_batch: 100
buffer_size: 100000
batch_size: 256
gamma: 0.99
tau: 0.01
actor_lr: 0.001
critic_lr: 0.001
policy_delay: 2
exploration_noise: 0.1
target_policy_noise: 0.2
target_noise_clip: 0.5
actor_preactivation_penalty: 0.0  # the papers' plain TD3
hidden_sizes: [256, 256]
eval_every_frames: 50
eval_episodes: 1
