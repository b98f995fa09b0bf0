# No learning: paper A's stance/swing formulas as a jump on a leg task (learn/scripted.py), with
# ScriptedJumpConfig's defaults (config/algo.py): aimed at the task's target by a search over
# the push in the simulator; algo.scripted.aim=false flies the constants as given.
# python -m hydraulic_hop.train task=leg_jump algo=scripted algo.scripted.push_time=0.2
name: scripted
