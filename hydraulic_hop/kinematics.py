"""Public name of ``hydraulic_hop.physics.kinematics`` (the same module object)."""
import sys

from hydraulic_hop.physics import kinematics as _module

sys.modules[__name__] = _module
