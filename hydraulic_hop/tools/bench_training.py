"""Training race: wall time to a target evaluation return, this project's TD3 vs SB3's TD3.

``python -m hydraulic_hop.tools.bench_training [target=2.0] [max_frames=10000] [seed=0]
[task=pogo_single] [penalty=0.01]`` (needs the ``bench`` extra: ``pip install -e ".[bench]"``)
prints a small table and writes the figures to outputs/bench/training_race_<date-time>.json.

Both sides train on the same env: the project through ``train.run_training`` on the TorchRL env,
Stable-Baselines3 through the Gymnasium adapter (hydraulic_hop.envs.gym) around that same TorchRL env,
so the physics, observation, reward and episode ends are identical and only the learner and its
per-step machinery differ. Hyperparameters come from one ``AlgoConfig`` (conf/algo/td3.yaml
by default) and are mapped one to one onto SB3's TD3:

  hidden_sizes         -> policy_kwargs net_arch pi = qf (ReLU, tanh actor output, 2 critics)
  actor_lr, critic_lr  -> the actor's and the critics' Adam (SB3 has one learning_rate: the
                          subclass below sets the two param groups apart, as the project does)
  batch_size, tau, gamma, policy_delay, target_policy_noise, target_noise_clip: same names
  exploration_noise    -> NormalActionNoise(sigma), clipped to [-1, 1] on both sides
  init_random_frames   -> learning_starts = init_random_frames - 1: both take uniform random
                          actions for the first ~init_random_frames frames and make their first
                          gradient step at frame init_random_frames, so the update counts match
                          at every evaluation (SB3 trains only when num_timesteps > learning_starts)
  frames_per_batch, updates_per_batch -> train_freq (steps), gradient_steps
  buffer_size          -> min(buffer_size, max_frames), as run_training sizes its storage
  actor_preactivation_penalty -> the same w * mean(pre-tanh^2) term on SB3's actor, added by
                          a gradient hook (``ProjectTD3``); ``penalty=0`` races plain TD3

Evaluation protocol, identical: the deterministic actor (no exploration noise), ``eval_episodes``
episodes on a separate env seeded ``seed + 10000``, at frame 0 and every ``eval_every_frames``
env frames after that batch's gradient steps; the race ends at the first evaluation whose mean
return reaches ``target_return``. Timing: wall time from just before the first evaluation to the
end of the evaluation that reached the target, *evaluations included* on both sides
(``wall_time_s``); the time spent inside evaluations is also reported, and ``train_time_s``
(wall time minus it) gives the ratio with evaluations excluded. Building envs and networks is
outside the clock on both sides; the project's per-evaluation checkpoint, metrics.csv/json and
Rerun scalars are inside it (that is what ``run_training`` does).

Measured once (``target=2.0 max_frames=10000 seed=0``, td3.yaml, 2-core CPU shared with other
jobs, load average 3.6-4.0): the project reached 2.44 at 4000 frames in 28.4 s, SB3 2.69 at
5000 frames in 30.1 s: ratio 1.06 (1.05 without evaluations). Per step: TorchRL env 1.5 ms,
through the adapter 1.4 ms; TD3 update 10.8 ms (project, TorchRL TD3Loss) vs 8.1 ms (SB3).
At one 256x256 update per frame the updates are about 80% of the wall time, and the project's
are the slower ones: it won this race by needing one evaluation interval fewer, not by speed.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import asdict, replace
from datetime import datetime
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import torch
from omegaconf import OmegaConf

from hydraulic_hop.config import CONF_DIR, AlgoConfig, ConfigError, TrainConfig, load_task_config
from hydraulic_hop.tools.timing import rate

EVAL_SEED_OFFSET = 10_000  # as hydraulic_hop.learn.train


def race_algo_config(algo: str = "td3", **overrides: Any) -> AlgoConfig:
    """``conf/algo/<algo>.yaml`` as an ``AlgoConfig``, with ``overrides``."""
    path = CONF_DIR / "algo" / f"{algo}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown algo config {algo!r} ({path})")
    node = OmegaConf.merge(OmegaConf.structured(AlgoConfig), OmegaConf.load(path), overrides)
    cfg: AlgoConfig = OmegaConf.to_object(node)
    if cfg.name != "td3":
        raise ConfigError(f"the race needs a td3 algo config, not {algo!r}")
    return cfg


@contextmanager
def _timed_project_evaluations(clock: dict):
    """Accumulate the time run_training spends in its evaluation episodes into clock["eval"]."""
    from hydraulic_hop.learn import train

    original = train._evaluate

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            clock["eval"] += time.perf_counter() - t0
            clock["eval_at"].append(clock["eval"])

    with mock.patch.object(train, "_evaluate", timed):
        yield


def _summarise(curve: list[dict], target: float) -> dict[str, Any]:
    hit = next((row for row in curve if row["eval_return"] >= target), None)
    last = hit or curve[-1]
    return {"reached": hit is not None, "frames": last["frames"], "updates": last["updates"],
            "wall_time_s": last["wall_time_s"], "eval_time_s": last["eval_time_s"],
            "train_time_s": last["wall_time_s"] - last["eval_time_s"],
            "eval_return": last["eval_return"], "curve": curve}


def run_project(task: str, algo: AlgoConfig, *, seed: int, target_return: float,
                max_frames: int, run_dir: str | Path) -> dict[str, Any]:
    """The project's TD3 (``train.run_training``) until the target return or ``max_frames``."""
    from hydraulic_hop.learn.train import run_training

    cfg = TrainConfig(task=load_task_config(task), algo=replace(algo, total_frames=max_frames),
                      seed=seed, progress=False, torch_threads=1)
    clock = {"eval": 0.0, "eval_at": []}
    curve: list[dict] = []

    def should_stop(row: dict) -> bool:
        curve.append({"frames": int(row["frames"]), "updates": int(row["updates"]),
                      "wall_time_s": float(row["wall_time_s"]),
                      "eval_time_s": clock["eval_at"][-1],
                      "eval_return": float(row["eval_return"])})
        return row["eval_return"] >= target_return

    with _timed_project_evaluations(clock):
        run_training(cfg, run_dir, should_stop=should_stop)
    return _summarise(curve, target_return)


def _sb3_td3_class():
    from stable_baselines3 import TD3

    class ProjectTD3(TD3):
        """SB3's TD3 with the project's two learning rates and its actor pre-activation penalty.

        The penalty w * mean(z^2) on the actor's pre-tanh output z (agent.TD3Agent.update) is
        added as its gradient, 2 w z / z.numel(), by a hook on z: SB3's train() is left as is.
        Gradients flow through the online actor only in train()'s actor loss (collection and
        the target actor run without them), so that is the one place it acts."""

        def __init__(self, *args, actor_lr: float, critic_lr: float,
                     actor_preactivation_penalty: float = 0.0, **kwargs):
            self.actor_lr, self.critic_lr = actor_lr, critic_lr
            super().__init__(*args, learning_rate=critic_lr, **kwargs)
            self.actor_preactivation_penalty = actor_preactivation_penalty
            if actor_preactivation_penalty > 0:
                if not isinstance(self.actor.mu[-1], torch.nn.Tanh):
                    raise TypeError("expected SB3's actor to end in a Tanh")
                self.actor.mu[-2].register_forward_hook(self._penalise_preactivation)

        def _penalise_preactivation(self, module, inputs, z):
            if z.requires_grad:
                weight = 2.0 * self.actor_preactivation_penalty / z.numel()
                detached = z.detach()
                z.register_hook(lambda grad: grad + weight * detached)

        def _update_learning_rate(self, optimizers) -> None:
            for optimizer, lr in ((self.actor.optimizer, self.actor_lr),
                                  (self.critic.optimizer, self.critic_lr)):
                for group in optimizer.param_groups:
                    group["lr"] = lr

    return ProjectTD3


def sb3_evaluate(model, env, episodes: int) -> float:
    """Mean return of ``episodes`` deterministic episodes (as rollouts.run_episode)."""
    returns = []
    for _ in range(episodes):
        obs, _ = env.reset()
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def _sb3_model(env, algo: AlgoConfig, *, seed: int, max_frames: int):
    """SB3's TD3 with ``algo``'s hyperparameters (the mapping in the module docstring)."""
    from stable_baselines3.common.noise import NormalActionNoise

    n_actions = env.action_space.shape[-1]
    model = _sb3_td3_class()(
        "MlpPolicy", env, actor_lr=algo.actor_lr, critic_lr=algo.critic_lr,
        actor_preactivation_penalty=algo.actor_preactivation_penalty,
        buffer_size=min(algo.buffer_size, max_frames),
        learning_starts=max(algo.init_random_frames - 1, 0), batch_size=algo.batch_size,
        tau=algo.tau, gamma=algo.gamma, train_freq=(algo.frames_per_batch, "step"),
        gradient_steps=algo.updates_per_batch, policy_delay=algo.policy_delay,
        action_noise=NormalActionNoise(np.zeros(n_actions), algo.exploration_noise
                                       * np.ones(n_actions)),
        target_policy_noise=algo.target_policy_noise, target_noise_clip=algo.target_noise_clip,
        policy_kwargs={"net_arch": {"pi": list(algo.hidden_sizes),
                                    "qf": list(algo.hidden_sizes)},
                       "activation_fn": torch.nn.ReLU, "n_critics": 2},
        seed=seed, device="cpu", verbose=0)
    return model


def run_sb3(task: str, algo: AlgoConfig, *, seed: int, target_return: float,
            max_frames: int) -> dict[str, Any]:
    """SB3's TD3 on the Gymnasium adapter, same hyperparameters and evaluation protocol."""
    from stable_baselines3.common.callbacks import BaseCallback

    from hydraulic_hop.envs.gym import HydraulicHopEnv

    torch.set_num_threads(1)
    env = HydraulicHopEnv(task, seed=seed)
    eval_env = HydraulicHopEnv(task, seed=seed + EVAL_SEED_OFFSET)
    eval_env.reset(seed=seed + EVAL_SEED_OFFSET)
    model = _sb3_model(env, algo, seed=seed, max_frames=max_frames)
    curve: list[dict] = []

    class EvaluateAndStop(BaseCallback):
        """Evaluates at frame 0 and every eval_every_frames, after that batch's updates."""

        def __init__(self):
            super().__init__()
            self.next_eval, self.stop, self.eval_time = 0, False, 0.0

        def _evaluate(self) -> None:
            t0 = time.perf_counter()
            ret = sb3_evaluate(self.model, eval_env, algo.eval_episodes)
            now = time.perf_counter()
            self.eval_time += now - t0
            curve.append({"frames": int(self.num_timesteps), "updates": int(self.model._n_updates),
                          "wall_time_s": now - self.start, "eval_time_s": self.eval_time,
                          "eval_return": ret})
            self.next_eval += algo.eval_every_frames
            self.stop = ret >= target_return

        def _on_training_start(self) -> None:
            self.start = time.perf_counter()
            self._evaluate()

        def _on_rollout_start(self) -> None:  # the previous batch's gradient steps are done
            if not self.stop and self.num_timesteps >= self.next_eval:
                self._evaluate()

        def _on_step(self) -> bool:
            return not self.stop

        def _on_training_end(self) -> None:
            if not self.stop and curve[-1]["frames"] != self.num_timesteps:
                self._evaluate()

    model.learn(max_frames, callback=EvaluateAndStop())
    env.close()
    eval_env.close()
    return _summarise(curve, target_return)


def step_costs(task: str = "pogo_single", algo: AlgoConfig | None = None,
               seconds: float = 1.0) -> dict[str, float]:
    """Milliseconds per env step and per gradient step on each side: what bounds the race.

    ``torchrl_env_step``: the TorchRL env alone; ``gym_adapter_step``: the same through
    hydraulic_hop.envs.gym; ``project_update`` / ``sb3_update``: one TD3 critic step (and every
    ``policy_delay``-th an actor step and target update) on a batch of ``batch_size``."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from hydraulic_hop.learn.agent import TD3Agent
    from hydraulic_hop.envs.make import make_env
    from hydraulic_hop.envs.gym import HydraulicHopEnv

    algo = algo or race_algo_config()
    torch.set_num_threads(1)
    out: dict[str, float] = {}
    env = make_env(task, seed=0)
    state = {"td": env.reset()}
    action = torch.zeros(env.action_spec.shape)

    def torchrl_step():
        td = state["td"]
        td["action"] = action
        nxt = env.step(td)["next"]
        state["td"] = env.reset() if nxt["done"].any() else nxt

    out["torchrl_env_step_ms"] = 1e3 / rate(torchrl_step, seconds)
    gym_env = HydraulicHopEnv(task, seed=0)
    gym_env.reset()
    zero = np.zeros(gym_env.action_space.shape, np.float32)

    def gym_step():
        if any(gym_env.step(zero)[2:4]):
            gym_env.reset()

    out["gym_adapter_step_ms"] = 1e3 / rate(gym_step, seconds)

    agent = TD3Agent(env.action_spec, env.observation_spec["observation"].shape[-1], algo)
    with torch.no_grad():
        data = env.rollout(4 * algo.batch_size, break_when_any_done=False)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(data.numel()),
                                    batch_size=algo.batch_size)
    buffer.extend(data.reshape(-1))
    out["project_update_ms"] = 1e3 / rate(lambda: agent.update(buffer.sample()), seconds)

    small = replace(algo, init_random_frames=1, frames_per_batch=4 * algo.batch_size,
                    updates_per_batch=0)
    model = _sb3_model(gym_env, small, seed=0, max_frames=4 * algo.batch_size)
    model.learn(4 * algo.batch_size)  # fills the buffer, no updates
    out["sb3_update_ms"] = 1e3 / rate(lambda: model.train(gradient_steps=1,
                                                          batch_size=algo.batch_size), seconds)
    env.close()
    gym_env.close()
    return out


def training_race(target_return: float = 2.0, max_frames: int = 10_000, seed: int = 0, *,
                  task: str = "pogo_single", algo: AlgoConfig | None = None,
                  run_dir: str | Path | None = None, measure_step_costs: bool = True
                  ) -> dict[str, Any]:
    """Race the project's TD3 against SB3's TD3 to ``target_return`` (evaluation return) on
    ``task``; returns both sides' frames, wall times, curves and ``ratio`` =
    SB3 wall time / project wall time (evaluations included; ``ratio_train_only`` without them).
    A side that does not reach the target by ``max_frames`` has ``reached: False``; the ratio
    then compares the times to ``max_frames`` and is flagged ``ratio_is_bound``.
    ``step_costs_ms`` (measured after the race, ``step_costs``) says where the time goes."""
    algo = algo or race_algo_config()
    if max_frames < algo.eval_every_frames:
        raise ConfigError(f"max_frames={max_frames} is below algo.eval_every_frames="
                          f"{algo.eval_every_frames}: no evaluation would run")
    load_avg_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="race_") as tmp:
        project = run_project(task, algo, seed=seed, target_return=target_return,
                              max_frames=max_frames, run_dir=run_dir or tmp)
    sb3 = run_sb3(task, algo, seed=seed, target_return=target_return, max_frames=max_frames)
    import stable_baselines3

    costs = step_costs(task, algo, seconds=1.0) if measure_step_costs else {}
    return {
        "task": task, "seed": seed, "target_return": target_return, "max_frames": max_frames,
        "algo": asdict(algo),
        "timing": "wall time from the first evaluation to the end of the one reaching the "
                  "target, evaluations included; train_time_s excludes them",
        "project": project, "sb3": sb3,
        "ratio": sb3["wall_time_s"] / project["wall_time_s"],
        "ratio_train_only": sb3["train_time_s"] / project["train_time_s"],
        "ratio_is_bound": not (project["reached"] and sb3["reached"]),
        "frames_ratio": sb3["frames"] / max(project["frames"], 1),
        "seconds_per_frame": {side: r["wall_time_s"] / max(r["frames"], 1)
                              for side, r in (("project", project), ("sb3", sb3))},
        "step_costs_ms": costs,
        "machine": {"cpus": os.cpu_count(), "load_avg_before": load_avg_before,
                    "load_avg_after": os.getloadavg(), "python": sys.version.split()[0],
                    "torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__},
    }


def _print(result: dict) -> None:
    print(f"training race on {result['task']} (seed {result['seed']}): first evaluation return "
          f">= {result['target_return']}, at most {result['max_frames']} frames")
    print(f"{'side':<8} {'reached':>7} {'frames':>7} {'updates':>8} {'wall s':>8} "
          f"{'eval s':>7} {'train s':>8} {'return':>7}")
    for side in ("project", "sb3"):
        r = result[side]
        print(f"{side:<8} {str(r['reached']):>7} {r['frames']:>7} {r['updates']:>8} "
              f"{r['wall_time_s']:>8.1f} {r['eval_time_s']:>7.1f} {r['train_time_s']:>8.1f} "
              f"{r['eval_return']:>7.3f}")
    bound = " (a bound: a side did not reach the target)" if result["ratio_is_bound"] else ""
    print(f"SB3 / project wall time: {result['ratio']:.2f} (evaluations excluded: "
          f"{result['ratio_train_only']:.2f}){bound}")
    if result["step_costs_ms"]:
        print("ms per step: " + ", ".join(f"{k.removesuffix('_ms')} {v:.2f}"
                                          for k, v in result["step_costs_ms"].items()))


_USAGE = ("usage: python -m hydraulic_hop.tools.bench_training [target=2.0] [max_frames=10000] "
          "[seed=0] [task=pogo_single] [penalty=<td3.yaml's 0.01>]")


def main(argv: list[str]) -> dict:
    args = {"target": "2.0", "max_frames": "10000", "seed": "0", "task": "pogo_single",
            "penalty": ""}
    for arg in argv:
        key, _, value = arg.partition("=")
        if key not in args or not value:
            raise SystemExit(f"unknown argument {arg!r}; {_USAGE}")
        args[key] = value
    try:
        target, max_frames, seed = float(args["target"]), int(args["max_frames"]), int(args["seed"])
        algo = race_algo_config(**({"actor_preactivation_penalty": float(args["penalty"])}
                                   if args["penalty"] else {}))
    except (ValueError, ConfigError) as err:
        raise SystemExit(f"{err}; {_USAGE}") from err
    result = training_race(target, max_frames, seed, task=args["task"], algo=algo)
    _print(result)
    out = Path("outputs") / "bench" / f"training_race_{datetime.now():%Y-%m-%d_%H-%M-%S}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"figures written to {out}")
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
