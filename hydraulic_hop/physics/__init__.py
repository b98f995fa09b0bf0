"""The physics: kinematics, the quintic planner, hydraulics, the MuJoCo models and the compiled
kernels that step them (one implementation of every law, shared by every engine)."""
