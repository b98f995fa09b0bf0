"""The fused TD3 update does what TorchRL's TD3Loss does, on the same parameters."""

import copy

import pytest
import torch
from tensordict import TensorDict

from hydraulic_hop import make_env
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.config import AlgoConfig, ConfigError

BATCH = 64


def _batch(obs_dim: int, act_dim: int, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    terminated = torch.rand(BATCH, 1, generator=g) < 0.2  # some transitions end the episode
    return TensorDict({
        "observation": torch.randn(BATCH, obs_dim, generator=g),
        "action": torch.rand(BATCH, act_dim, generator=g) * 2 - 1,
        "next": TensorDict({"observation": torch.randn(BATCH, obs_dim, generator=g),
                            "reward": torch.randn(BATCH, 1, generator=g),
                            "terminated": terminated, "done": terminated.clone()}, [BATCH]),
    }, [BATCH])


def _agents(task: str, penalty: float):
    env = make_env(task, seed=0)
    obs_dim = env.observation_spec["observation"].shape[-1]
    torch.manual_seed(0)
    reference = TD3Agent(env.action_spec, obs_dim,
                         AlgoConfig(hidden_sizes=[32, 24], update="torchrl",
                                    actor_preactivation_penalty=penalty))
    fused = TD3Agent(env.action_spec, obs_dim,
                     AlgoConfig(hidden_sizes=[32, 24], update="fused",
                                actor_preactivation_penalty=penalty))
    fused.load_state_dict(copy.deepcopy(reference.state_dict()))  # identical starting point
    return reference, fused, obs_dim, env.action_spec.shape[-1]


@pytest.mark.parametrize("task,penalty", [("pogo_single", 0.01), ("leg_distance", 0.0)])
def test_fused_update_matches_td3loss(task, penalty):
    reference, fused, obs_dim, act_dim = _agents(task, penalty)
    for step in range(4):  # two critic-only steps, two with actor and target updates
        batch = _batch(obs_dim, act_dim, seed=step)
        torch.manual_seed(100 + step)  # the same target-policy noise for both
        out_ref = reference.update(batch.clone())
        torch.manual_seed(100 + step)
        out_fused = fused.update(batch.clone())
        assert out_fused.keys() == out_ref.keys()
        for key in out_ref:
            assert out_fused[key] == pytest.approx(out_ref[key], rel=1e-5, abs=1e-6), key
    ref_state, fused_state = reference.loss.state_dict(), fused.loss.state_dict()
    assert ref_state.keys() == fused_state.keys()
    moved = 0
    for key, value in ref_state.items():
        torch.testing.assert_close(fused_state[key], value, rtol=1e-5, atol=1e-6, msg=key)
        moved += 1
    assert moved > 10
    # ...and the updates did change the networks (targets included), so the comparison bites.
    start = _agents(task, penalty)[0].loss.state_dict()
    changed = [k for k, v in start.items() if not torch.allclose(v, ref_state[k])]
    assert any("target" in k for k in changed) and any("qvalue" in k for k in changed)


def test_fused_update_follows_loaded_parameters():
    reference, fused, obs_dim, act_dim = _agents("pogo_single", 0.0)
    batch = _batch(obs_dim, act_dim)
    for _ in range(2):
        reference.update(batch)
    fused.load_state_dict(copy.deepcopy(reference.state_dict()))  # replaces tensors in place?
    torch.manual_seed(7)
    a = reference.update(batch.clone())
    torch.manual_seed(7)
    b = fused.update(batch.clone())
    assert b["loss_critic"] == pytest.approx(a["loss_critic"], rel=1e-5)


def test_unknown_update_path_is_named():
    with pytest.raises(ConfigError, match="algo.update"):
        AlgoConfig(update="jit")
