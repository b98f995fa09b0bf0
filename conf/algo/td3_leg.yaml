# @package _global_
# The leg recipe (README, Results): paper A's TD3 (gamma 0.99, soft update 0.01, lr 1e-3 for
# actor and critic, batch 256, target policy noise 0.2) with exploration noise 0.2 and 1.25
# gradient steps per collected frame over 8000 frames (about 2,500 jumps, 2-3 minutes), action
# search (the best of 16 random actions under Q also pulls the actor) and the Polyak-averaged
# actor deployed. Over paper A's six targets, 5 seeds each, final evaluation within 5 cm: 24 of
# 30 (leg_jump 14 of 15); without action search and with the actor deployed, 16 of 30; the
# first recipe (1000 frames, 10 updates a frame, noise 0.1) 1 of 5 on (0.5, 1.0). The leg tasks
# select it or a preset built on it (conf/task/leg_*.yaml: leg_distance td3_leg_distance,
# leg_goal td3_leg_goal, leg_obstacles td3_leg_course); the global package lets it set
# env.num_envs too.
algo:
  name: td3
  total_frames: 8000
  frames_per_batch: 80
  init_random_frames: 800
  updates_per_batch: 100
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
  eval_every_frames: 400
  eval_episodes: 1
  # leg_jump: 14 of 15 with it, 8 of 15 without; leg_distance 10 of 15 either way (README)
  action_search_samples: 16
  action_search_weight: 1.0
  # TD3's actor swings between evaluations near the target; its Polyak average (tau) steadies
  # it: 18 of 30 final evaluations succeed against the actor's 16, none lost (README)
  deployed_policy: target

env:
  num_envs: 8  # each batch's 80 frames come from 8 simulations stepped together
