# @package _global_
# Learned co-design of the single jump (config/codesign.py): one policy, conditioned on its
# spring, trained while the spring's distribution moves toward the springs on which it jumps
# best (CEM over the deployed policy's episodes, learn/design_search.py). The spring is drawn
# between 0.1 and 1.2 times paper B's k (about 3.5-12.2 Hz) against a 50 mm end stop (the
# design sweep's, restitution 0.5). The height reward's x_max is the highest jump over these
# springs with headroom (the design sweep's best single jump: 81 mm), not paper B's spring's
# 38.6 mm, which every higher jump would saturate. experiment=codesign_stutter: the stutter's.
#   python -m hydraulic_hop.train experiment=codesign_single [seed=1]
#   python -m hydraulic_hop.train -m experiment=codesign_single seed=1,2,3,4,5
defaults:
  - override /task: pogo_single

task:
  pogo:
    spring_travel: 0.05
  reward:
    height_max: 0.1
  randomize:
    stiffness: [-0.9, 0.2]
    observe: true

algo:
  design:
    learn: true
