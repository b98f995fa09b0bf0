"""Shared fixtures."""

import pytest

from hydraulic_hop.config import AlgoConfig, LoggerConfig, TrainConfig, load_task_config


@pytest.fixture(scope="session")
def train_pogo():
    """``train_pogo(run_dir, seed=0, logger="rerun", **algo)``: a short real TD3 run on
    pogo_single with the given AlgoConfig fields; returns its summary."""
    from hydraulic_hop.train import run_training

    def run(run_dir, *, seed: int = 0, logger: str = "rerun", **algo):
        cfg = TrainConfig(task=load_task_config("pogo_single"), algo=AlgoConfig(**algo),
                          logger=LoggerConfig(kind=logger), seed=seed, progress=False)
        return run_training(cfg, run_dir)

    return run
