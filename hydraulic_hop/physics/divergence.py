"""Detecting diverged MuJoCo physics, shared by the pogo and the leg."""

import warnings

import mujoco

# MuJoCo resets a state whose position, velocity or acceleration is not finite and counts it
# here; such a step is meaningless and must end the episode.
INSTABILITY_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                        mujoco.mjtWarning.mjWARN_BADQVEL)


# For the compiled kernels (mjc.instability_count): indices into mjData.warning, its length.
INSTABILITY_IDS = tuple(int(w) for w in INSTABILITY_WARNINGS)
N_WARNINGS = int(mujoco.mjtWarning.mjNWARNING)


def warn_diverged(system: str, envs: list[int] | None = None, stacklevel: int = 3) -> None:
    """The warning every engine gives when a step diverged and its episode ends."""
    where = "" if envs is None else f" in envs {envs}"
    episodes = "the episode" if envs is None else "their episodes"
    warnings.warn(f"{system} physics diverged (non-finite state){where}; ending {episodes}",
                  RuntimeWarning, stacklevel=stacklevel)
