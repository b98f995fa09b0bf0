"""Throughput benchmark: ``python -m hydraulic_hop.bench [seconds=2.0]``.

Prints, for the pogo and the leg, the rates that bound training speed and their ratios:
  raw       mj_step of the same MuJoCo model, nothing else (the physics limit), substeps/s
  dm        the dm_control environment (our Physics/Task, forces every substep), substeps/s
  torchrl   the TorchRL env with its transform stack (what training steps), substeps/s
and TD3 updates per second at the configured network sizes. Ratios are measured in one run on
one machine; quote them, not the absolute rates, from shared machines. A JSON of the figures
goes to outputs/bench/<date-time>.json.
"""

from __future__ import annotations

import json
import sys
import time
from datetime import datetime
from pathlib import Path

import mujoco
import numpy as np
import torch

from hydraulic_hop.agent import TD3Agent
from hydraulic_hop.config import AlgoConfig, load_task_config
from hydraulic_hop.envs import make_env_from_config
from hydraulic_hop.leg_task import make_leg_environment
from hydraulic_hop.pogo import make_pogo_environment


def _rate(fn, seconds: float) -> float:
    """Calls of ``fn`` per second, timed for about ``seconds`` after one warm-up call."""
    fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        calls += 1
    return calls / (time.perf_counter() - start)


def raw_mj_step_rate(physics, seconds: float) -> float:
    model, data = physics.model.ptr, physics.data.ptr
    batch = 100

    def hundred_steps():
        for _ in range(batch):
            mujoco.mj_step(model, data)
        if not np.isfinite(data.qpos).all():
            mujoco.mj_resetData(model, data)

    return batch * _rate(hundred_steps, seconds)


def dm_env_rate(env, seconds: float, substeps: int, action) -> float:
    env.reset()

    def step():
        if env.step(action).last():
            env.reset()

    return substeps * _rate(step, seconds)


def torchrl_env_rate(env, seconds: float, substeps: int) -> float:
    td = env.reset()
    action = torch.zeros(env.action_spec.shape)
    state = {"td": td}

    def step():
        td = state["td"]
        td["action"] = action
        out = env.step(td)
        state["td"] = env.reset() if out["next", "done"].any() else out["next"]

    return substeps * _rate(step, seconds)


def td3_update_rate(env, seconds: float, cfg: AlgoConfig) -> float:
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    torch.set_num_threads(1)
    agent = TD3Agent(env.action_spec, env.observation_spec["observation"].shape[-1], cfg)
    with torch.no_grad():
        data = env.rollout(2 * cfg.batch_size, break_when_any_done=False)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(data.numel()),
                                    batch_size=cfg.batch_size)
    buffer.extend(data.reshape(-1))
    return _rate(lambda: agent.update(buffer.sample()), seconds)


def run(seconds: float = 2.0) -> dict:
    figures: dict = {"machine": {"cpus": torch.get_num_threads(), "python": sys.version.split()[0],
                                 "mujoco": mujoco.__version__}}
    pogo_task = load_task_config("pogo_single")
    leg_task = load_task_config("leg_jump", {"target": [3.0]})
    pogo_sub = round(pogo_task.pogo.control_timestep / pogo_task.pogo.physics_timestep)
    leg_sub = round(leg_task.leg.decision_period / leg_task.leg.model.physics_timestep)
    cases = {
        "pogo": (make_pogo_environment(pogo_task.pogo, jumps=100), pogo_task, pogo_sub, [0.0]),
        "leg": (make_leg_environment(leg_task), leg_task, leg_sub, None),
    }
    algo = AlgoConfig()
    for name, (dm_env, task_cfg, substeps, action) in cases.items():
        if action is None:  # the leg's base action: hold the current reference segment
            dm_env.reset()
            action = dm_env.physics.segment.reshape(-1)
        env = make_env_from_config(task_cfg, seed=0)
        raw = raw_mj_step_rate(dm_env.physics.copy(), seconds)
        dm = dm_env_rate(dm_env, seconds, substeps, action)
        trl = torchrl_env_rate(env, seconds, substeps)
        figures[name] = {"substeps_per_control_step": substeps, "raw_mj_step_per_s": raw,
                         "dm_control_substeps_per_s": dm, "torchrl_substeps_per_s": trl,
                         "dm_over_raw": dm / raw, "torchrl_over_raw": trl / raw,
                         "torchrl_control_steps_per_s": trl / substeps}
    figures["td3_updates_per_s"] = td3_update_rate(
        make_env_from_config(pogo_task, seed=0), seconds, algo)
    figures["td3_hidden_sizes"] = list(algo.hidden_sizes)
    return figures


def _print(figures: dict) -> None:
    print(f"{'system':<6} {'raw mj_step/s':>14} {'dm_control':>12} {'TorchRL env':>12} "
          f"{'dm/raw':>7} {'TorchRL/raw':>12} {'control steps/s':>16}")
    for name in ("pogo", "leg"):
        f = figures[name]
        print(f"{name:<6} {f['raw_mj_step_per_s']:>14.0f} {f['dm_control_substeps_per_s']:>12.0f} "
              f"{f['torchrl_substeps_per_s']:>12.0f} {f['dm_over_raw']:>7.3f} "
              f"{f['torchrl_over_raw']:>12.3f} {f['torchrl_control_steps_per_s']:>16.1f}")
    print(f"TD3 updates/s (hidden {figures['td3_hidden_sizes']}, batch "
          f"{AlgoConfig().batch_size}): {figures['td3_updates_per_s']:.0f}")


def main(argv: list[str]) -> None:
    seconds = 2.0
    for arg in argv:
        key, _, value = arg.partition("=")
        if key != "seconds" or not value:
            raise SystemExit(f"unknown argument {arg!r}; usage: python -m hydraulic_hop.bench "
                             "[seconds=2.0]")
        seconds = float(value)
        if not seconds > 0:
            raise SystemExit(f"seconds={value!r} must be > 0")
    figures = run(seconds)
    _print(figures)
    out = Path("outputs") / "bench" / f"{datetime.now():%Y-%m-%d_%H-%M-%S}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(figures, indent=2))
    print(f"figures written to {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
