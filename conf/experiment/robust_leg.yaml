# @package _global_
# The leg trained on perturbed models: paper A's six targets, each episode's supply pressure
# (+-15%), valve bandwidth (+-30%), cylinder friction (+-50%), rig mass (+-15%) and actuation
# delay (0 or 1 decision) drawn per simulation, the policy not told them (config/perturb.py's
# axes) but told the action its delay still holds back; evaluations on the nominal model. Each
# cell is its task's default recipe otherwise. Over 5 seeds a target its policies land within
# 5 cm on 478 of 600 perturbed models, the default recipe's on 488, and one decision late on 13
# of 30 against 5 (docs/results.md, "The leg's six targets at five seeds").
#   python -m hydraulic_hop.train -m experiment=robust_leg
#   python -m hydraulic_hop.robustness nominal=<a target's runs of experiment=paper_a> \
#     randomized=<its runs of this sweep> scripted \
#     perturb=supply_pressure,valve_bandwidth,friction,rig_mass,delay seeds=1
# One run of it: python -m hydraulic_hop.train task=leg_jump task.preset=h0.6 with the
# task.randomize.* lines below and task.observed_pending_actions=1.
defaults:
  - _self_  # first: a cell's own keys win over the shared ones below
  - /paper_a_task: jump_h0.5
  - override /hydra/launcher: parallel  # conf/hydra/launcher/: joblib, one job per core

hydra:
  sweeper:
    params:
      paper_a_task: jump_h0.5,jump_h0.6,jump_h0.7,distance_h0.5_d1.0,distance_h0.6_d1.2,distance_h0.7_d1.4
      seed: 1,2,3,4,5

task:
  randomize:
    supply_pressure: [-0.15, 0.15]
    valve_bandwidth: [-0.3, 0.3]
    friction: [-0.5, 0.5]
    rig_mass: [-0.15, 0.15]
    delay: [0, 1]
  # a delayed policy that sees only the leg cannot tell a push on its way from none, and pushes
  # again: without this, one seed's randomized policies held 49% of the model levels
  observed_pending_actions: 1

progress: false  # one bar per job would interleave
