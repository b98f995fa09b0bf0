"""dm_control tasks (pogo, leg), paper A's and paper B's rewards, the quintic action decoder."""
