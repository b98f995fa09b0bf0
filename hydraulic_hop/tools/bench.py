"""Throughput benchmark: ``python -m hydraulic_hop.bench [seconds=2.0] [num_envs=1,4,16,64,256]
[memory_frames=500000] [race=false] [out=PATH] [compare=REV [repeats=3]]``.

Prints, for the pogo and the leg, the rates that bound training speed and their ratios:
  raw       mj_step of the same MuJoCo model, nothing else (the physics limit), substeps/s
  dm        the dm_control environment (our Physics/Task, forces every substep), substeps/s
  torchrl   the TorchRL env with its transform stack (what training steps), substeps/s
  stack     what the transform stack adds to a control step at N=1 on the batched engine, in
            microseconds and as a ratio to the step without it (``transform_stack_n1``)
then the batched engine (envs/batched.py on the compiled kernels, the fastest env at any N):
control steps/s and substeps/s at several N, as ratios to
raw mj_step at equal substeps and to TorchRL's DMControlWrapper at N=1 (both without the
transform stack, plus the full stack at N=1 and at the best N); TD3 steps per second at the
configured network sizes (lean vs full replay buffer, TorchRL's loss vs the same step in plain
torch); the peak RSS of a training process with a 500k-transition buffer; and, with
``race=true`` (the ``bench`` extra), the wall time to a fixed return vs Stable-Baselines3
(bench_training.py). Ratios are measured in one run on one machine; quote them, not the absolute
rates, from shared machines. A JSON of the figures goes to ``out`` (default
outputs/bench/<date-time>.json).

``compare=REV`` (any git revision: HEAD, HEAD~1, a branch, a commit) makes every speed claim a
side-by-side measurement: REV is checked out into a temporary git worktree (removed afterwards),
and the benchmark of this tree (uncommitted changes included) and REV's run in fresh
interpreters, alternately, ``repeats`` times each (default 3), with the other arguments given;
the table lists every figure both report: this tree's median, REV's median and their ratio
(this tree / REV), then the figures only one of them has. The JSON (``out``, default
outputs/bench/compare_<date-time>.json) holds the medians and every run.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import mujoco
import numpy as np
import torch
from torchrl.envs import DMControlWrapper, TransformedEnv

from hydraulic_hop.config import AlgoConfig, load_task_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.tasks.leg import make_leg_environment
from hydraulic_hop.tasks.pogo import make_pogo_environment
from hydraulic_hop.tools import bench_training
from hydraulic_hop.tools.timing import interleaved_rates, rate
from hydraulic_hop.validation import UserError, exit_on_user_error_in, unknown_name


def raw_mj_step_rate(physics, seconds: float) -> float:
    model, data = physics.model.ptr, physics.data.ptr
    batch = 100

    def hundred_steps():
        for _ in range(batch):
            mujoco.mj_step(model, data)
        if not np.isfinite(data.qpos).all():
            mujoco.mj_resetData(model, data)

    return batch * rate(hundred_steps, seconds)


def dm_env_rate(env, seconds: float, substeps: int, action) -> float:
    env.reset()

    def step():
        if env.step(action).last():
            env.reset()

    return substeps * rate(step, seconds)


def torchrl_env_rate(env, seconds: float, substeps: int) -> float:
    td = env.reset()
    action = torch.zeros(env.action_spec.shape)
    state = {"td": td}

    def step():
        td = state["td"]
        td["action"] = action
        out = env.step(td)
        state["td"] = env.reset() if out["next", "done"].any() else out["next"]

    return substeps * rate(step, seconds)


def td3_update_rates(env, seconds: float, cfg: AlgoConfig) -> dict[str, float]:
    """TD3 steps per second (sample + update) at ``cfg``'s sizes, with the buffer holding every
    signal of the env or only ``train.REPLAY_KEYS`` (what training does); the update alone as
    the agent runs it (agent.py's fused losses) and written in plain torch with separate
    critics (the floor). TorchRL's TD3Loss, the reference the fused losses are tested against,
    lives in tests/test_agent.py only."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from hydraulic_hop.learn.train import REPLAY_KEYS

    torch.set_num_threads(1)
    agent = TD3Agent(env.action_spec, env.observation_spec["observation"].shape[-1], cfg)
    with torch.no_grad():
        data = env.rollout(2 * cfg.optim.batch_size, break_when_any_done=False).reshape(-1)
    rates = {}
    for name, stored in (("all_keys", data), ("replay_keys", data.select(*REPLAY_KEYS))):
        buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(stored.numel()),
                                        batch_size=cfg.optim.batch_size)
        buffer.extend(stored)
        rates[f"sample_and_update_{name}_per_s"] = rate(
            lambda buffer=buffer: agent.update(buffer.sample()), seconds)
        rates[f"sample_{name}_per_s"] = rate(buffer.sample, seconds / 4)
    batch = buffer.sample()
    rates["update_only_per_s"] = rate(lambda: agent.update(batch), seconds)
    rates["plain_torch_update_per_s"] = rate(_plain_td3_step(cfg, batch), seconds)
    return rates


def _plain_td3_step(cfg: AlgoConfig, batch):
    """The same TD3 step written directly in torch, no TorchRL: the floor of the update's cost
    (its matrix work), to say how much TorchRL's loss machinery adds. Benchmark only."""
    obs, act = batch["observation"], batch["action"]
    nobs, rew = batch["next", "observation"], batch["next", "reward"]
    alive = (~batch["next", "terminated"]).float()

    def mlp(n_in, n_out, tanh=False):
        sizes = [n_in, *cfg.network.hidden_sizes]
        layers = [m for a, b in zip(sizes, sizes[1:]) for m in (torch.nn.Linear(a, b),
                                                                 torch.nn.ReLU())]
        return torch.nn.Sequential(*layers, torch.nn.Linear(sizes[-1], n_out),
                                   *([torch.nn.Tanh()] if tanh else []))

    actor, q1, q2 = (mlp(obs.shape[-1], act.shape[-1], True), mlp(obs.shape[-1] + act.shape[-1], 1),
                     mlp(obs.shape[-1] + act.shape[-1], 1))
    nets = [actor, q1, q2]
    targets = [mlp(obs.shape[-1], act.shape[-1], True), mlp(obs.shape[-1] + act.shape[-1], 1),
               mlp(obs.shape[-1] + act.shape[-1], 1)]
    params = [p for n in nets for p in n.parameters()]
    target_params = [p for n in targets for p in n.parameters()]
    actor_opt = torch.optim.Adam(actor.parameters(), cfg.optim.actor_lr)
    critic_opt = torch.optim.Adam([*q1.parameters(), *q2.parameters()], cfg.optim.critic_lr)
    loss = cfg.loss
    count = [0]

    def step():
        with torch.no_grad():
            noise = (torch.randn_like(act) * loss.target_policy_noise).clamp(
                -loss.target_noise_clip, loss.target_noise_clip)
            next_sa = torch.cat([nobs, (targets[0](nobs) + noise).clamp(-1, 1)], -1)
            y = rew + loss.gamma * alive * torch.min(targets[1](next_sa), targets[2](next_sa))
        sa = torch.cat([obs, act], -1)
        critic_loss = (q1(sa) - y).pow(2).mean() + (q2(sa) - y).pow(2).mean()
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()
        count[0] += 1
        if count[0] % loss.policy_delay == 0:
            actor_loss = -q1(torch.cat([obs, actor(obs)], -1)).mean()
            actor_opt.zero_grad()
            actor_loss.backward()
            actor_opt.step()
            with torch.no_grad():
                torch._foreach_lerp_(target_params, params, loss.tau)

    return step


def peak_rss_of_a_training_run(frames: int = 500_000, task: str = "pogo_single") -> float:
    """Peak resident memory (MB) of a TD3 training process whose replay buffer holds ``frames``
    transitions: a fresh interpreter builds what run_training builds (envs, agent, buffer,
    Rerun logger), fills the buffer to ``frames`` with copies of a real rollout (memory does
    not depend on the values; collecting 500k real frames would take an hour), runs updates and
    reports ru_maxrss. The buffer is the only thing in a run that grows with its length."""
    code = f"""
import resource, tempfile, torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from hydraulic_hop.learn.agent import TD3Agent
from hydraulic_hop.config import AlgoConfig, ReplayBufferConfig, load_task_config
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.recording import RerunLogger
from hydraulic_hop.learn.train import REPLAY_KEYS
torch.set_num_threads(1)
cfg = AlgoConfig(replay_buffer=ReplayBufferConfig(size={frames}))
task = load_task_config({task!r})
env, eval_env = make_env_from_config(task, seed=0), make_env_from_config(task, seed=1)
agent = TD3Agent(env.action_spec, env.observation_spec["observation"].shape[-1], cfg)
logger = RerunLogger("memory", tempfile.mkdtemp())
chunk = env.rollout(1000, break_when_any_done=False).select(*REPLAY_KEYS)
buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.replay_buffer.size),
                                batch_size=cfg.optim.batch_size)
for _ in range({frames} // 1000):
    buffer.extend(chunk)
for _ in range(200):
    agent.update(buffer.sample())
logger.close()
print(len(buffer), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert int(out[-2]) == frames, out
    return int(out[-1]) / 1024  # ru_maxrss is in KiB on Linux


# -- the batched engine (batched.py) -----------------------------------------------------------
BATCH_SIZES = (1, 4, 16, 64, 256)


def _stepper(env, action: torch.Tensor):
    """One control step of a TorchRL env (any batch size) under a fixed ``action`` per call;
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

    return step


def env_step_rate(env, seconds: float, action: torch.Tensor) -> float:
    """Control steps per second of a TorchRL env under a fixed ``action`` (``_stepper``)."""
    return rate(_stepper(env, action), seconds)


def transform_stack_cost(name: str, task_cfg, seconds: float) -> dict:
    """What the transform stack adds to a control step at N = 1 (batched engine), in us.

    Three copies of the env, stepped in turns (``interleaved_rates``, ``seconds`` each): the
    full env, its base env alone and the base env in a TransformedEnv with no transforms.
    ``stack_us`` = full - base is the stack's whole cost, ``stack_over_env_step`` its ratio to
    the base env's step; ``wrapper_us`` = empty TransformedEnv - base is the part that is
    TorchRL's per-step machinery (inverse pass's copy, done-key completion, ...) whatever the
    transforms, ``transforms_us`` = full - empty TransformedEnv the part that is the transforms'.
    The microseconds do not depend on the engine under the stack; the ratio does.
    """
    def make():
        env = make_env_from_config(task_cfg, num_envs=1, seed=0, engine="batched")
        if name == "pogo":  # as batched_rates: the pogo hops on and on
            env.base_env.engine.jumps = 100
        return env

    env, base, wrapped = make(), make().base_env, TransformedEnv(make().base_env)
    action = _leg_hold_policy_action(env) if name == "leg" else torch.zeros(env.action_spec.shape)
    rates = interleaved_rates({"full": _stepper(env, action),
                               "base": _stepper(base, _hold_action(name, base)),
                               "wrapped": _stepper(wrapped, _hold_action(name, wrapped.base_env))},
                              3 * seconds)
    us = {k: 1e6 / r for k, r in rates.items()}
    return {"env_step_us": us["base"], "full_step_us": us["full"],
            "stack_us": us["full"] - us["base"],
            "stack_over_env_step": (us["full"] - us["base"]) / us["base"],
            "wrapper_us": us["wrapped"] - us["base"], "transforms_us": us["full"] - us["wrapped"]}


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
    n1 = per_n.get("1")
    return {"dm_wrapper_substeps_per_s": dm_rate, "per_num_envs": per_n, "best_num_envs": int(best),
            # N = 1 is the batched engine's kernels for one simulation
            "n1_path": "batched engine, compiled kernels (engine='batched', num_envs=1)",
            "n1_substeps_per_s": n1["substeps_per_s"] if n1 else None,
            "full_stack_substeps_per_s": full,
            "n1_over_dm_wrapper": per_n[str(sizes[0])]["over_dm_wrapper_n1"] if sizes[0] == 1
            else None,
            "best_over_raw": per_n[best]["over_raw"]}


def _leg_hold_policy_action(env) -> torch.Tensor:
    """Normalized decoder action whose end point is, at rest, the reference position a reset
    settles the foot at (the hold segment's)."""
    leg = env.task_config.leg
    foot = env.reset()["reference_position"].reshape(-1, 2)[0]
    low, high = torch.tensor(leg.action_low), torch.tensor(leg.action_high)
    end = torch.cat([foot, torch.zeros(2)])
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
        if f.get("n1_substeps_per_s"):
            print(f"  N=1 runs the {f['n1_path']}: {f['n1_substeps_per_s']:.0f} substeps/s, "
                  f"{f['n1_over_dm_wrapper']:.2f}x DMControlWrapper; with the transform stack "
                  f"{f['full_stack_n1_over_dm_full_stack']:.2f}x the dm env's")


def run(seconds: float = 2.0, batch_sizes=BATCH_SIZES, memory_frames: int = 500_000,
        race: bool = False) -> dict:
    """Every figure of the benchmark; ``memory_frames=0`` skips the memory probe, ``race=True``
    adds the training race against SB3 (bench_training.py, needs the ``bench`` extra)."""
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
                         "torchrl_control_steps_per_s": trl / substeps,
                         "transform_stack_n1": transform_stack_cost(name, task_cfg, seconds)}
        if batch_sizes:
            b = figures[name]["batched"] = batched_rates(name, task_cfg, substeps, raw, seconds,
                                                         batch_sizes)
            b["full_stack_n1_over_dm_full_stack"] = b["full_stack_substeps_per_s"].get(
                "1", float("nan")) / trl
    figures["td3"] = td3_update_rates(make_env_from_config(pogo_task, seed=0), seconds, algo)
    figures["td3_updates_per_s"] = figures["td3"]["sample_and_update_replay_keys_per_s"]
    figures["td3_hidden_sizes"] = list(algo.network.hidden_sizes)
    if memory_frames:
        figures["peak_rss_mb"] = {"frames": memory_frames,
                                  "mb": peak_rss_of_a_training_run(memory_frames)}
    if race:
        figures["training_race"] = bench_training.training_race()
    return figures


def _print(figures: dict) -> None:
    print(f"{'system':<6} {'raw mj_step/s':>14} {'dm_control':>12} {'TorchRL env':>12} "
          f"{'dm/raw':>7} {'TorchRL/raw':>12} {'control steps/s':>16} {'stack us':>9} "
          f"{'stack/step':>11}")
    for name in ("pogo", "leg"):
        f, stack = figures[name], figures[name]["transform_stack_n1"]
        print(f"{name:<6} {f['raw_mj_step_per_s']:>14.0f} {f['dm_control_substeps_per_s']:>12.0f} "
              f"{f['torchrl_substeps_per_s']:>12.0f} {f['dm_over_raw']:>7.3f} "
              f"{f['torchrl_over_raw']:>12.3f} {f['torchrl_control_steps_per_s']:>16.1f} "
              f"{stack['stack_us']:>9.1f} {stack['stack_over_env_step']:>11.3f}")
    print("stack us, stack/step: what the transform stack adds to a control step at N=1 (batched "
          "engine), and its ratio to the step without it; of it, TorchRL's TransformedEnv "
          "itself: " + ", ".join(f"{name} {figures[name]['transform_stack_n1']['wrapper_us']:.1f} "
                                 "us" for name in ("pogo", "leg")))
    t, batch = figures["td3"], AlgoConfig().optim.batch_size
    print(f"TD3 steps/s (hidden {figures['td3_hidden_sizes']}, batch {batch}): "
          f"sample+update {t['sample_and_update_replay_keys_per_s']:.0f} (buffer of every "
          f"signal: {t['sample_and_update_all_keys_per_s']:.0f}); update alone "
          f"{t['update_only_per_s']:.0f}, plain torch with separate critics "
          f"{t['plain_torch_update_per_s']:.0f}")
    if "peak_rss_mb" in figures:
        m = figures["peak_rss_mb"]
        print(f"peak RSS of a TD3 process with {m['frames']} transitions in its buffer: "
              f"{m['mb']:.0f} MB")
    _print_batched(figures)
    if "training_race" in figures:
        bench_training._print(figures["training_race"])


# -- compare=REV: the same figures for another revision, side by side ---------------------------
def numeric_figures(figures: dict, prefix: str = "") -> dict[str, float]:
    """Every finite number in ``figures`` by its dotted path, e.g.
    "pogo.batched.per_num_envs.16.over_raw" (lists, strings and booleans are left out)."""
    out = {}
    for key, value in figures.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(numeric_figures(value, path + "."))
        elif isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value):
            out[path] = float(value)
    return out


def median_figures(runs: list[dict]) -> dict[str, float]:
    """The median over ``runs`` of each figure found in any of them."""
    flat = [numeric_figures(r) for r in runs]
    keys = dict.fromkeys(k for f in flat for k in f)  # first-seen order
    return {k: statistics.median(f[k] for f in flat if k in f) for k in keys}


def _run_bench(root: Path, args: list[str], out: Path | None) -> dict:
    """One ``python -m hydraulic_hop.bench`` of the tree at ``root``, in a fresh interpreter
    that imports that tree's package (PYTHONPATH and the working directory; the installed
    package is an editable one of the main checkout). ``out`` None: the revision may predate
    ``out=``, its figures are the newest JSON it wrote to its outputs/bench/."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    found = subprocess.run([sys.executable, "-c",
                            "import hydraulic_hop; print(hydraulic_hop.__file__)"],
                           cwd=root, env=env, capture_output=True, text=True, check=True)
    if not Path(found.stdout.strip()).is_relative_to(root):
        raise RuntimeError(f"{root} imports hydraulic_hop from {found.stdout.strip()}")
    cmd = [sys.executable, "-m", "hydraulic_hop.bench", *args, *([f"out={out}"] if out else [])]
    done = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{' '.join(cmd)} in {root} failed:\n{done.stdout[-2000:]}"
                           f"{done.stderr[-4000:]}")
    if out is None:
        out = max((root / "outputs" / "bench").glob("*.json"), key=lambda p: p.stat().st_mtime)
    figures = json.loads(out.read_text())
    out.unlink()  # the next run's JSON is then the only one
    return figures


def compare(rev: str, args: list[str], repeats: int = 3) -> dict:
    """This tree's figures (uncommitted changes included) and ``rev``'s, each the median of
    ``repeats`` runs, the two trees run alternately (REV first) so that a drifting machine load
    falls on both. ``rev`` is checked out into a temporary git worktree, removed afterwards."""
    this_root = Path(__file__).resolve().parents[2]
    commit = subprocess.run(["git", "rev-parse", "--verify", f"{rev}^{{commit}}"], cwd=this_root,
                            capture_output=True, text=True, check=True).stdout.strip()
    runs: dict[str, list[dict]] = {"this_tree": [], "rev_tree": []}
    with tempfile.TemporaryDirectory(prefix="bench_compare_") as tmp:
        rev_root = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(rev_root), commit],
                       cwd=this_root, capture_output=True, text=True, check=True)
        try:
            for i in range(repeats):
                for side, root, out in (("rev_tree", rev_root, None),
                                        ("this_tree", this_root, Path(tmp) / "this.json")):
                    start = time.perf_counter()
                    runs[side].append(_run_bench(root, args, out))
                    print(f"run {i + 1}/{repeats} of {rev if side == 'rev_tree' else 'this tree'}"
                          f": {time.perf_counter() - start:.0f} s", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(rev_root)],
                           cwd=this_root, capture_output=True, text=True)
    return {"rev": rev, "rev_commit": commit, "repeats": repeats, "args": args,
            "this_tree": median_figures(runs["this_tree"]),
            "rev_tree": median_figures(runs["rev_tree"]), "runs": runs}


def _figure(value: float) -> str:
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.4g}"


def _print_compare(result: dict) -> None:
    this, other, rev = result["this_tree"], result["rev_tree"], result["rev"]
    print(f"\nthis tree vs {rev} ({result['rev_commit'][:10]}): the median of "
          f"{result['repeats']} runs each, run alternately; ratio = this tree / {rev}")
    common = [k for k in this if k in other]
    width = max(map(len, common), default=6)
    print(f"{'figure':<{width}} {'this tree':>12} {rev[:12]:>12} {'ratio':>7}")
    for k in common:
        ratio = f"{this[k] / other[k]:.3f}" if other[k] else "-"
        print(f"{k:<{width}} {_figure(this[k]):>12} {_figure(other[k]):>12} {ratio:>7}")
    for side, mine, theirs in (("this tree", this, other), (rev, other, this)):
        only = [k for k in mine if k not in theirs]
        if only:
            print(f"only in {side} (not compared): {', '.join(only)}")


_USAGE = ("usage: python -m hydraulic_hop.bench [seconds=2.0] [num_envs=1,4,16,64,256] "
          "[memory_frames=500000] [race=false] [out=PATH] [compare=REV [repeats=3]]")


class BenchError(UserError):
    """A bad bench argument: one line, exit status 2 (exit_on_user_error_in)."""


def _parse(argv: list[str]) -> dict:
    args = {"seconds": 2.0, "num_envs": BATCH_SIZES, "memory_frames": 500_000, "race": False,
            "out": None, "compare": None, "repeats": None}
    for arg in argv:
        key, _, value = arg.partition("=")
        if key not in args or not value:
            raise BenchError(f"{arg!r}: {unknown_name('argument', key, args)}; {_USAGE}")
        if key == "race":
            if value not in ("true", "false"):
                raise BenchError(f"race={value!r} must be true or false")
            args[key] = value == "true"
        elif key in ("memory_frames", "repeats"):
            if not value.isdigit() or (key == "repeats" and int(value) < 1):
                raise BenchError(f"{key}={value!r} must be a whole number"
                                 + (" (0: skip)" if key == "memory_frames" else " >= 1"))
            args[key] = int(value)
        elif key == "num_envs":
            try:
                sizes = tuple(int(v) for v in value.split(","))
            except ValueError:
                sizes = (0,)
            if min(sizes) < 1:
                raise BenchError(f"num_envs={value!r} must be positive integers")
            args[key] = sizes
        elif key == "seconds":
            try:
                args[key] = float(value)
            except ValueError:
                args[key] = math.nan
            if not args[key] > 0:
                raise BenchError(f"seconds={value!r} must be > 0")
        else:
            args[key] = value
    if args["repeats"] is not None and args["compare"] is None:
        raise BenchError(f"repeats= goes with compare=REV; {_USAGE}")
    return args


@exit_on_user_error_in
def main(argv: list[str]) -> None:
    args = _parse(argv)
    stamp = f"{datetime.now():%Y-%m-%d_%H-%M-%S}"
    if args["compare"]:
        bench_args = [a for a in argv if a.partition("=")[0] not in ("compare", "repeats", "out")]
        result = compare(args["compare"], bench_args, args["repeats"] or 3)
        _print_compare(result)
        out = Path(args["out"] or Path("outputs") / "bench" / f"compare_{stamp}.json")
    else:
        result = run(args["seconds"], args["num_envs"], args["memory_frames"], args["race"])
        _print(result)
        out = Path(args["out"] or Path("outputs") / "bench" / f"{stamp}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"figures written to {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
