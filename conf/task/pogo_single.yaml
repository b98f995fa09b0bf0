# Paper B's single jump: the episode ends at the first landing (or after 500 steps).
name: pogo_single
system: pogo
jumps: 1
reward:
  kind: height        # or: efficiency  (task.reward.kind=efficiency)
  # Paper B's normalization, computed by the open-loop optimizer in this physics:
  # x_max = the highest reachable jump, its apex: 38.638 mm, found by free actions refined from
  # random +-1 holds that pump the spring twice (the bang-bang phases alone: 34.665 mm):
  #   python -m hydraulic_hop.optimize task=pogo_single objective=apex 'pareto.weights=[]' free.evaluations=30000 held.samples=16384
  # (before: task.reward.height_max=0.034665, the bang-bang optimum; 0.05, a round value)
  height_max: 0.038638
  # e_max = the highest e_t = x_t / sum_{0..t} p found (0.0025140 m/W, a 6.6 mm hop; seeds 0-2:
  # 0.002433, 0.001206, 0.002441; with the random-hold stage, seed 0: 0.002449): paper B's 0.002
  # is below it, so its reward saturated.
  #   python -m hydraulic_hop.optimize task=pogo_single objective=efficiency task.reward.kind=efficiency seed=3 'pareto.weights=[]'
  # (paper B's value: task.reward.efficiency_max=0.002)
  efficiency_max: 0.002515
# What the policy sees: paper B's four states, then the time since the rest state and the
# landings so far, so that it can time its jump (the start is always the same; the best jump is
# a function of time). Paper B's own: algo=td3_paper_b resets it to the four states.
observation: [height, height_velocity, actuator_position, actuator_velocity, elapsed_time, landings]
# divisors: 1 cm, 0.5 m/s, half the stroke, 0.5 m/s, 2 control steps (20 ms), 1 landing
observation_scale: [0.01, 0.5, 0.0125, 0.5, 0.02, 1.0]
