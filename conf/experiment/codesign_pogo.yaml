# @package _global_
# Learned co-design (config/codesign.py): one policy, conditioned on its spring, trained while
# the spring's distribution moves toward the springs on which it jumps best (CEM over the
# deployed policy's episodes, learn/design_search.py). The spring is drawn between 0.1 and 1.2
# times paper B's k (about 3.5-12.2 Hz) against a 50 mm end stop (the design sweep's,
# restitution 0.5), and the height reward's x_max is raised to 0.1 m so that a jump higher than
# paper B's optimum still earns more (at 0.0386 m every higher jump earns the same).
#   python -m hydraulic_hop.train experiment=codesign_pogo [task=pogo_stutter] [seed=1]
#   python -m hydraulic_hop.train -m experiment=codesign_pogo seed=1,2,3,4,5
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
