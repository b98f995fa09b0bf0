"""learn/collector_state.py: TorchRL's Collector still has the private attributes a resume
point saves, and restoring them makes a new collector go on with the saved one's next batch."""

import torch
from tensordict import TensorDictBase

from hydraulic_hop.config import load_task_config, to_algo_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.collector_state import (
    PRIVATE_ATTRIBUTES,
    collector_state,
    set_collector_state,
)
from hydraulic_hop.learn.train import make_collector

ALGO = to_algo_config(overrides={"collector.frames_per_batch": 40,
                                 "collector.total_frames": 400})


def _collector():
    """A training run's env (two simulations, the batched engine) and collector, random actions."""
    env = make_env_from_config(load_task_config("pogo_single"), num_envs=2, seed=0,
                               engine="batched", training=True)
    return env, make_collector(env, None, ALGO)


def test_the_collector_has_the_attributes_a_resume_point_saves():
    _, collector = _collector()
    assert all(hasattr(collector, name) for name in PRIVATE_ATTRIBUTES)
    assert isinstance(collector._frames, int) and isinstance(collector._iter, int)
    assert isinstance(collector._carrier, TensorDictBase)
    assert collector_state(collector)["carrier"] is not collector._carrier  # a copy


def _without_ids(batch):
    return batch.exclude(("collector", "traj_ids"))


def test_a_restored_collector_collects_the_saved_ones_next_batch():
    env, collector = _collector()
    batches = iter(collector)
    for _ in range(3):  # episodes under way: step counts, returns and observations carried
        next(batches)
    state = collector_state(collector)
    runtime, rng = env.base_env.runtime_state(), torch.get_rng_state()
    expected = next(batches)

    def restored(with_collector: bool):
        env, collector = _collector()
        env.base_env.set_runtime_state(runtime)
        if with_collector:
            set_collector_state(collector, state)
        torch.set_rng_state(rng)
        return collector, next(iter(collector))

    collector, batch = restored(with_collector=True)
    assert (_without_ids(batch) == _without_ids(expected)).all()
    assert collector._frames == 160 and collector._iter == 3
    # without the carried tensordict the next batch is another one: the state is needed
    _, batch = restored(with_collector=False)
    assert not (_without_ids(batch) == _without_ids(expected)).all()
