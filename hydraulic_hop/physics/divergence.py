"""Detecting diverged MuJoCo physics, shared by the pogo and the leg."""

import mujoco

# MuJoCo resets a state whose position, velocity or acceleration is not finite and counts it
# here; such a step is meaningless and must end the episode.
INSTABILITY_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                        mujoco.mjtWarning.mjWARN_BADQVEL)


def instability_warnings(data: mujoco.MjData) -> int:
    """How many times MuJoCo has reset this data for a non-finite state."""
    return sum(int(data.warning[w].number) for w in INSTABILITY_WARNINGS)


# The same, for the compiled kernels: indices into mjData.warning and its length.
INSTABILITY_IDS = tuple(int(w) for w in INSTABILITY_WARNINGS)
N_WARNINGS = int(mujoco.mjtWarning.mjNWARNING)
