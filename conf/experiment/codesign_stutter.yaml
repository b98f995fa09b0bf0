# @package _global_
# Learned co-design of the stutter jump: experiment=codesign_single's search on pogo_stutter,
# its height reward's x_max above the design sweep's best stutter jump (168 mm), and two of the
# eight candidates a generation drawn over the whole range: without them the search settled
# on k x 0.74 within a few generations while its own policies jumped higher on k x 0.3
# (docs/results.md, "Learned co-design").
#   python -m hydraulic_hop.train experiment=codesign_stutter [seed=1]
defaults:
  - codesign_single
  - override /task: pogo_stutter

task:
  reward:
    height_max: 0.2

algo:
  design:
    scouts: 2
