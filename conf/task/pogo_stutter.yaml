# Paper B's stutter jump: a preparatory hop, then the high jump; ends at the second landing.
name: pogo_stutter
system: pogo
jumps: 2
reward:
  # the height reward (the default), or task.reward.kind=efficiency
  # Paper B's normalization, computed by the open-loop optimizer in this physics:
  # x_max = the highest reachable jump, the second jump's apex:
  #   python -m hydraulic_hop.optimize task=pogo_stutter objective=apex seed=2 'pareto.weights=[]'
  # (paper B's round value: task.reward.height_max=0.05)
  height_max: 0.138925
  # e_max = the highest e_t = x_t / sum_{0..t} p found (a 62.5 mm second jump): paper B's 0.002
  # is below it, so its reward saturated (paper B's value: task.reward.efficiency_max=0.002)
  #   python -m hydraulic_hop.optimize task=pogo_stutter objective=efficiency task.reward.kind=efficiency seed=1 'pareto.weights=[]'
  efficiency_max: 0.003387
