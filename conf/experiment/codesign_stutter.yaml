# @package _global_
# Learned co-design of the stutter jump: experiment=codesign_single's search on pogo_stutter,
# its height reward's x_max above the design sweep's best stutter jump (168 mm).
#   python -m hydraulic_hop.train experiment=codesign_stutter [seed=1]
defaults:
  - codesign_single
  - override /task: pogo_stutter

task:
  reward:
    height_max: 0.2
