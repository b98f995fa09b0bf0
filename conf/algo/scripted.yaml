# No learning: paper A's stance/swing formulas as a jump on a leg task (hydraulic_hop/scripted.py).
# python -m hydraulic_hop.train task=leg_jump algo=scripted algo.scripted.push_time=0.2
name: scripted
eval_episodes: 1
scripted:
  push_time: 0.15
  push_depth: -0.66
  push_x: 0.0
  swing_time: 0.30
  swing_peak: -0.40
  landing_x: 0.0
  landing_z: -0.55
