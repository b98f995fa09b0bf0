# Paper B's stutter jump: a preparatory hop, then the high jump; ends at the second landing.
name: pogo_stutter
system: pogo
jumps: 2
reward:
  kind: height        # or: efficiency
  # Paper B's normalization, computed by the open-loop optimizer in this physics:
  # x_max = the highest reachable jump, the second jump's apex (138.925 mm; seeds 0 and 1:
  # 138.435, 138.270 mm):
  #   python -m hydraulic_hop.optimize task=pogo_stutter objective=apex seed=2 'pareto.weights=[]'
  # (the random-hold stage does not beat it: 138.224 mm with held.samples=16384
  # free.evaluations=30000, seed 0; the round value before: task.reward.height_max=0.05)
  height_max: 0.138925
  # e_max = the highest e_t = x_t / sum_{0..t} p found (0.0033869 m/W, a 62.5 mm second jump;
  # seeds 0, 2, 3: 0.002946, 0.002949, 0.002835; with the random-hold stage, seed 0: 0.002923):
  # paper B's 0.002 is below it, so its reward saturated.
  #   python -m hydraulic_hop.optimize task=pogo_stutter objective=efficiency task.reward.kind=efficiency seed=1 'pareto.weights=[]'
  # (paper B's value: task.reward.efficiency_max=0.002)
  efficiency_max: 0.003387
# What the policy sees: paper B's four states, then the time since the rest state and the
# landings so far, so that it can time its jump (the start is always the same; the best jump is
# a function of time). Paper B's own: algo=td3_paper_b resets it to the four states.
observation: [height, height_velocity, actuator_position, actuator_velocity, elapsed_time, landings]
# divisors: 1 cm, 0.5 m/s, half the stroke, 0.5 m/s, 2 control steps (20 ms), 1 landing
observation_scale: [0.01, 0.5, 0.0125, 0.5, 0.02, 1.0]
