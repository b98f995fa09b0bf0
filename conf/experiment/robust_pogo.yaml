# @package _global_
# The pogo trained on perturbed models: each episode's spring stiffness (+-20%), damping
# (x0.5 .. x3), actuator mass (+-20%) and actuation delay (0 or 1 step) drawn per simulation,
# the policy not told them (config/perturb.py's axes); evaluations on the nominal model.
#   python -m hydraulic_hop.train -m experiment=robust_pogo
#   python -m hydraulic_hop.robustness <a sweep's runs of one task> <its optimize.json> \
#     perturb=stiffness,damping,actuator_mass,delay ceiling.enabled=true seeds=1
# One run of it: python -m hydraulic_hop.train with the task.randomize.* lines below.
defaults:
  - override /hydra/launcher: parallel  # conf/hydra/launcher/: joblib, one job per core

hydra:
  sweeper:
    params:
      task: pogo_single,pogo_stutter
      seed: 1,2,3,4,5

task:
  randomize:
    stiffness: [-0.2, 0.2]
    damping: [-0.5, 2.0]
    actuator_mass: [-0.2, 0.2]
    delay: [0, 1]

progress: false  # one bar per job would interleave
