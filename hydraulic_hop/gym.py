"""Public name of ``hydraulic_hop.envs.gym`` (the same module object)."""
import sys

from hydraulic_hop.envs import gym as _module

sys.modules[__name__] = _module
