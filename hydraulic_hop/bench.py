"""Throughput benchmark: ``python -m hydraulic_hop.bench [seconds=2.0] [num_envs=1,4,16,64,256]``.

Prints, for the pogo and the leg, the rates that bound training speed and their ratios:
  raw       mj_step of the same MuJoCo model, nothing else (the physics limit), substeps/s
  dm        the dm_control environment (our Physics/Task, forces every substep), substeps/s
  torchrl   the TorchRL env with its transform stack (what training steps), substeps/s
and, for the batched engine (batched.py), control steps/s and substeps/s at several N as ratios
to raw mj_step at equal substeps and to TorchRL's DMControlWrapper at N=1 (both without the
transform stack, plus the full stack at N=1 and at the best N); and TD3 updates per second at the configured network sizes. Ratios are measured in one run on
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
from torchrl.envs import DMControlWrapper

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


# -- the batched engine (batched.py) -----------------------------------------------------------
BATCH_SIZES = (1, 4, 16, 64, 256)


def env_step_rate(env, seconds: float, action: torch.Tensor) -> float:
    """Control steps per second of a TorchRL env (any batch size) under a fixed ``action``;
    finished envs are reset through the "_reset" mask, as a collector does."""
    state = {"td": env.reset()}

    def step():
        td = state["td"]
        td["action"] = action
        nxt = env.step(td)["next"]
        done = nxt["done"]
        if done.any():
            nxt["_reset"] = done
            nxt = env.reset(nxt)
        state["td"] = nxt

    return _rate(step, seconds)


def _hold_action(name: str, env) -> torch.Tensor:
    """The base action: pogo: no push; leg: hold the settled reference segment."""
    if name == "pogo":
        return torch.zeros(env.action_spec.shape, dtype=env.action_spec.dtype)
    engine = getattr(env, "engine", None)
    if engine is not None:
        return torch.as_tensor(engine.segment.reshape(engine.num_envs, 12).copy())
    env.reset()
    return torch.as_tensor(env._env.physics.segment.reshape(-1).copy())


def batched_rates(name: str, task_cfg, substeps: int, raw: float, seconds: float,
                  sizes=BATCH_SIZES) -> dict:
    """Batched engine at each N (base env, TorchRL level) vs raw mj_step and DMControlWrapper.

    Each N's ratio to raw uses a raw mj_step rate measured right after it (``raw`` is the
    figure from the start of the run, kept for reference).
    DMControlWrapper runs the same task at N=1 without transforms; the full transform stack is
    timed at N=1 and at the best N (compare it with ``torchrl_substeps_per_s``).
    """
    if name == "pogo":  # jumps=100: as the dm case above, the pogo hops on and on
        dm_env = make_pogo_environment(task_cfg.pogo, jumps=100)
    else:
        dm_env = make_leg_environment(task_cfg)
    wrapper = DMControlWrapper(dm_env)
    dm_rate = env_step_rate(wrapper, seconds, _hold_action(name, wrapper)) * substeps
    per_n = {}
    for n in sizes:
        env = make_env_from_config(task_cfg, num_envs=n, seed=0, engine="batched").base_env
        if name == "pogo":
            env.engine.jumps = 100
        control = env_step_rate(env, seconds, _hold_action(name, env)) * n
        # shared machines drift: raw mj_step again, right after, for this N's ratio
        raw_now = raw_mj_step_rate(dm_env.physics.copy(), seconds / 2)
        per_n[str(n)] = {"control_steps_per_s": control, "substeps_per_s": control * substeps,
                         "raw_mj_step_per_s": raw_now, "over_raw": control * substeps / raw_now,
                         "over_dm_wrapper_n1": control * substeps / dm_rate}
    best = max(per_n, key=lambda k: per_n[k]["substeps_per_s"])
    full = {}
    for n in sorted({1, int(best)}):
        env = make_env_from_config(task_cfg, num_envs=n, seed=0, engine="batched")
        action = torch.zeros(env.action_spec.shape)
        if name == "leg":  # the decoder's action that holds the foot where it stands
            action = _leg_hold_policy_action(env)
        full[str(n)] = env_step_rate(env, seconds, action) * n * substeps
    return {"dm_wrapper_substeps_per_s": dm_rate, "per_num_envs": per_n, "best_num_envs": int(best),
            "full_stack_substeps_per_s": full,
            "n1_over_dm_wrapper": per_n[str(sizes[0])]["over_dm_wrapper_n1"] if sizes[0] == 1
            else None,
            "best_over_raw": per_n[best]["over_raw"]}


def _leg_hold_policy_action(env) -> torch.Tensor:
    """Normalized decoder action whose end point is the settled foot position at rest."""
    leg = env.task_config.leg
    foot = torch.as_tensor(env.base_env.engine._settled_reference)
    low, high = torch.tensor(leg.action_low), torch.tensor(leg.action_high)
    end = torch.cat([foot.float(), torch.zeros(2)])
    a = (2 * (end - low) / (high - low) - 1).clamp(-1, 1)
    return a.expand(*env.batch_size, 4).clone()


def _print_batched(figures: dict) -> None:
    for name in ("pogo", "leg"):
        f = figures.get(name, {}).get("batched")
        if not f:
            continue
        raw = figures[name]["raw_mj_step_per_s"]
        print(f"\n{name}: batched engine (TorchRL env, no transforms); raw mj_step {raw:.0f}/s "
              "at the start, "
              f"DMControlWrapper (N=1) {f['dm_wrapper_substeps_per_s']:.0f} substeps/s")
        print(f"{'N':>5} {'control steps/s':>16} {'substeps/s':>12} {'raw then':>10} "
              f"{'/raw':>6} {'/DMControlWrapper':>18}")
        for n, r in f["per_num_envs"].items():
            print(f"{n:>5} {r['control_steps_per_s']:>16.1f} {r['substeps_per_s']:>12.0f} "
                  f"{r['raw_mj_step_per_s']:>10.0f} {r['over_raw']:>6.3f} "
                  f"{r['over_dm_wrapper_n1']:>18.2f}")
        full = ", ".join(f"N={n}: {v:.0f}" for n, v in f["full_stack_substeps_per_s"].items())
        print(f"  with the transform stack, substeps/s: {full} (dm N=1: "
              f"{figures[name]['torchrl_substeps_per_s']:.0f})")


def run(seconds: float = 2.0, batch_sizes=BATCH_SIZES) -> dict:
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
        if batch_sizes:
            figures[name]["batched"] = batched_rates(name, task_cfg, substeps, raw, seconds,
                                                     batch_sizes)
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
    _print_batched(figures)


def main(argv: list[str]) -> None:
    seconds, sizes = 2.0, BATCH_SIZES
    usage = "usage: python -m hydraulic_hop.bench [seconds=2.0] [num_envs=1,4,16,64,256]"
    for arg in argv:
        key, _, value = arg.partition("=")
        if key not in ("seconds", "num_envs") or not value:
            raise SystemExit(f"unknown argument {arg!r}; {usage}")
        if key == "num_envs":
            sizes = tuple(int(v) for v in value.split(","))
            if min(sizes) < 1:
                raise SystemExit(f"num_envs={value!r} must be positive integers")
            continue
        seconds = float(value)
        if not seconds > 0:
            raise SystemExit(f"seconds={value!r} must be > 0")
    figures = run(seconds, sizes)
    _print(figures)
    out = Path("outputs") / "bench" / f"{datetime.now():%Y-%m-%d_%H-%M-%S}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(figures, indent=2))
    print(f"figures written to {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
