# @package _global_
# Sizing the leg's pump: paper A's six targets, each training episode's supply pressure drawn
# per simulation from 6.4 to 16 MPa (the nominal supply and 60% below it) and told to the
# policy, so that one policy per target jumps on every pump in that range; evaluations on the
# nominal 16 MPa. Each cell is its task's default recipe otherwise.
#   python -m hydraulic_hop.train -m experiment=size_leg
#   python -m hydraulic_hop.sizing outputs/multirun/<date>/<time>_<id>
# One run of it: python -m hydraulic_hop.train task=leg_jump task.preset=h0.6 with the
# task.randomize.* lines below.
defaults:
  - _self_  # first: a cell's own keys win over the shared ones below
  - /paper_a_task: jump_h0.5
  - override /hydra/launcher: parallel  # conf/hydra/launcher/: joblib, one job per core

hydra:
  sweeper:
    params:
      paper_a_task: distance_h0.5_d1.0,distance_h0.6_d1.2,distance_h0.7_d1.4,jump_h0.5,jump_h0.6,jump_h0.7  # the longest first
      seed: 1,2,3,4,5

task:
  randomize:
    supply_pressure: [-0.6, 0.0]
    observe: true

progress: false  # one bar per job would interleave
