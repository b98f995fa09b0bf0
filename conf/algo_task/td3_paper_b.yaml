# @package _global_
# What algo=td3_paper_b changes in the task, merged after the task's own config (config.yaml's
# defaults): paper B's observation, the four states without the clock the default recipe adds,
# and paper B's one simulation.
task:
  observation: [height, height_velocity, actuator_position, actuator_velocity]
  observation_scale: [0.01, 0.5, 0.0125, 0.5]
env:
  num_envs: 1
