"""Public name of ``hydraulic_hop.physics.trajectory`` (the same module object)."""
import sys

from hydraulic_hop.physics import trajectory as _module

sys.modules[__name__] = _module
