"""Shared fixtures."""

import pytest

from hydraulic_hop.config import (AlgoConfig, EnvConfig, LoggerConfig, TrainConfig,
                                  load_task_config)


@pytest.fixture(scope="session")
def train_pogo():
    """``train_pogo(run_dir, seed=0, logger="rerun", num_envs=1, **algo)``: a short real TD3 run on
    pogo_single with the given AlgoConfig fields; returns its summary."""
    from hydraulic_hop.learn.train import run_training

    def run(run_dir, *, seed: int = 0, logger: str = "rerun", num_envs: int = 1, **algo):
        cfg = TrainConfig(task=load_task_config("pogo_single"), algo=AlgoConfig(**algo),
                          logger=LoggerConfig(kind=logger), env=EnvConfig(num_envs=num_envs),
                          seed=seed, progress=False)
        return run_training(cfg, run_dir)

    return run
