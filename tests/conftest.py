"""Shared fixtures."""

import pytest


def hydra_value(value) -> str:
    """A Python value as a Hydra command-line override's value."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(hydra_value(v) for v in value) + "]"
    return "null" if value is None else str(value)


@pytest.fixture(scope="session")
def train_pogo():
    """``train_pogo(run_dir, algo, seed=0, logger="rerun", num_envs=1)``: a short real TD3 run on
    pogo_single, composed as ``python -m hydraulic_hop.train`` composes it (the default recipe)
    with ``algo``'s values by their dotted key under ``algo`` (``{"collector.total_frames": 300}``
    is ``algo.collector.total_frames=300``); returns its summary."""
    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_training

    def run(run_dir, algo: dict, *, seed: int = 0, logger: str = "rerun", num_envs: int = 1):
        overrides = [f"seed={seed}", f"logger={logger}", f"env.num_envs={num_envs}",
                     "progress=false"]
        overrides += [f"algo.{key}={hydra_value(value)}" for key, value in algo.items()]
        return run_training(compose_train_config(overrides), run_dir)

    return run


@pytest.fixture(scope="session")
def uninterrupted(tmp_path_factory):
    """The run directory of tests/test_resume.py's short run (``SHORT``), never stopped: what a
    run stopped and resumed must equal (test_resume.py, test_signals.py)."""
    from test_resume import SHORT, _train

    run_dir = tmp_path_factory.mktemp("whole") / "run"
    out = _train(*SHORT, f"hydra.run.dir={run_dir}")  # the default recipe: ez-greedy, search
    assert out.returncode == 0, out.stderr[-3000:]
    return run_dir
