# @package _global_
# The leg recipe: paper A's TD3 (gamma 0.99, soft update 0.01, lr 1e-3 for actor and critic,
# batch 256, target policy noise 0.2, Gaussian exploration) with exploration noise 0.2 and 1.25
# gradient steps per collected frame over 8000 frames (about 2,500 jumps, 2-3 minutes), action
# search (the best of 16 random actions under Q also pulls the actor) and the Polyak-averaged
# actor deployed, its best evaluation delivered; everything else as the default recipe
# (config/algo.py). The leg tasks select it or a preset built on it (conf/task/leg_*.yaml:
# leg_distance td3_leg_distance, leg_goal td3_leg_goal, leg_obstacles td3_leg_course); the
# global package lets it set env.num_envs too.
# Why each value: docs/how_the_recipes_were_found.md.
algo:
  collector:
    total_frames: 8000
    frames_per_batch: 80
    init_random_frames: 800
  replay_buffer:
    size: 100000
  optim:
    batch_size: 256
    actor_lr: 0.001
  loss:
    tau: 0.01
    actor_preactivation_penalty: 0.0  # the papers' plain TD3
  exploration:
    kind: gaussian
    noise: 0.2
  eval:
    every_frames: 400
    # TD3's actor swings between evaluations near the target; its Polyak average (tau) steadies it
    deployed_policy: target
    # and still drifts a few cm between evaluations. The result is the schema's best evaluation
    # (config/algo.py): from the fixed start its policy's exact jump, which hits leg_jump's
    # target on 30 of 30 runs against 25 of 30 at the last (docs/results.md, "A jump in place")

env:
  num_envs: 8  # each batch's 80 frames come from 8 simulations stepped together
