"""hydraulic_hop: learning to jump with TD3 on a hydraulic leg and a flexible pogo stick."""

import os

# No rendering is needed for training; without this dm_control tries GLFW and warns on headless
# machines. Set MUJOCO_GL yourself (egl, osmesa) to render.
os.environ.setdefault("MUJOCO_GL", "disable")

__version__ = "0.1.0"
__all__ = ["make_env", "make_env_from_config"]


def __getattr__(name):
    # Lazy: importing torchrl takes seconds; kinematics and trajectory users should not pay it.
    if name in __all__:
        from hydraulic_hop.envs import make as envs

        return getattr(envs, name)
    raise AttributeError(f"module 'hydraulic_hop' has no attribute {name!r}")
