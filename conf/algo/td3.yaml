# The default recipe: TD3 with four measured changes for the pogo, sized to finish in a few
# minutes on a 2-core CPU (README, "Results"). Paper B's exact settings: algo=td3_paper_b.
name: td3
total_frames: 20000
frames_per_batch: 100
init_random_frames: 2000
updates_per_batch: 100
buffer_size: 500000
batch_size: 100
gamma: 0.99
# 0.02, not the papers' 0.005: a one-step critic learns a state's value only as fast as its target
# networks follow (tau, every policy_delay updates), and most of the stutter's return comes in its
# second jump, 30-60 steps after the start. At 0.005 the critic rated the start of seed 8's best
# jump (20.7) at 0.82 for a true 13.57 (tools/value_lag), came to prefer a shorter 15.4 jump whose
# value had arrived, and 18 of 20 stutter runs fell back to it. At 0.02 the stutter's finals rose
# from 15.1-15.4 to 21.2-22.2 (seeds 0-9); pogo_single stayed at 7.76 / 7.95 (seeds 0, 1; 7.93 /
# 7.70 before). 0.03 (seeds 1, 5): 15.32, 21.48; 0.05 (seed 0): 15.3 until 17k frames, 19.3 at the
# end.
tau: 0.02
actor_lr: 0.0003  # papers: 1e-3, which froze the pogo actor in tanh saturation (1e-4 before)
critic_lr: 0.001
policy_delay: 2
exploration_noise: 0.1
# ez-greedy: Gaussian noise, and per step a 10% chance of a bang-bang random action held for
# 1-4 steps: the only exploration here that tries the single jump's counter-movement
exploration: ez_greedy
noise_hold_max: 4
random_segment_probability: 0.1
# pull the actor toward the best of 16 random actions under Q where it scores higher: the
# critic rated the counter-movement best while the actor sat at a local maximum of Q (agent.py)
action_search_samples: 16
action_search_weight: 1.0
n_steps: 1  # 3 gave 3.98 against 4.04 on seed 0 at 10k frames (README); not pursued
target_policy_noise: 0.2
target_noise_clip: 0.5
hidden_sizes: [256, 256]
# keeps the tanh actor out of saturation (config.py); at 0.01 one seed's bang-bang actions
# stopped at 0.93-0.98; 0.001 with lr 3e-4 reached 8.40 at 16k frames against 7.70 (seed 0)
actor_preactivation_penalty: 0.001
eval_every_frames: 1000
eval_episodes: 1
# The run delivers its best evaluation's policy (best_checkpoint.pt), as the obstacle course does:
# from paper B's fixed start the physics and the deterministic policy are deterministic, so that
# evaluation is the policy's exact return, not a lucky sample. The stutter's evaluations swing by
# about +-0.4 between checkpoints: with the height reward 5 of 10 seeds end at >= 95% of the
# optimal return at the last evaluation, 8 of 10 at the best (README, Results). Training is the
# same either way; algo.result=last delivers the last.
result: best
