# No learning: paper A's stance/swing formulas as a jump on a leg task (learn/scripted.py), with
# ScriptedJumpConfig's defaults (config/algo.py).
# python -m hydraulic_hop.train task=leg_jump algo=scripted algo.scripted.push_time=0.2
name: scripted
