"""Training race: wall time to a target evaluation return, this project's TD3 vs SB3's TD3.

``python -m hydraulic_hop.tools.bench_training optimum=OPTIMIZE_JSON [fraction=0.95]
[sb3_algo=td3_paper_b] [sb3_max_frames=500000] [max_frames=...] [num_envs=...] [seed=0]
[milestones=0.5,0.75,0.9]``
(needs the ``bench`` extra: ``pip install -e ".[bench]"``) is the training race: the project's
default recipe (algo=td3, the schema's defaults, on ``env.num_envs`` simulations, for its
``algo.collector.total_frames``) against SB3's TD3 with paper B's settings
(conf/algo/td3_paper_b.yaml and its four-state observation, conf/algo_task/td3_paper_b.yaml, for up
to 500k steps), to ``fraction`` of the optimal return of ``python -m hydraulic_hop.optimize ...
objective=return`` (its task and reward). ``target=RETURN [task=...] [sb3_algo=td3]`` races to a
fixed return instead; with the same ``algo`` on both sides (``sb3_algo=td3 num_envs=1``) it is the
like-for-like race below. It prints a small table (each side's first evaluation at the target, else
its last, and its best evaluation with when), the same race at each of ``milestones`` (fractions of
the optimal return, or of ``target=``: when one side never reaches the target, the levels both reach
still give a measured ratio) and writes outputs/bench/training_race_<date-time>_<pid>.json,
rewritten after each of SB3's evaluations while it runs.

Both sides train on the same physics: the project through ``train.run_training`` on the TorchRL
env, Stable-Baselines3 through the Gymnasium adapter (hydraulic_hop.envs.gym) around that same
TorchRL env, so the physics, reward and episode ends are identical (the observation too, unless
SB3's preset changes it) and only the learner and its per-step machinery differ. SB3's
hyperparameters come from an ``AlgoConfig`` (``sb3_algo``), mapped one to one onto SB3's TD3:

  network.hidden_sizes -> policy_kwargs net_arch pi = qf (ReLU, tanh actor output, 2 critics)
  optim.actor_lr, optim.critic_lr -> the actor's and the critics' Adam (SB3 has one
                          learning_rate: the subclass below sets the two param groups apart, as
                          the project does)
  optim.batch_size, loss.tau, loss.gamma, loss.policy_delay, loss.target_policy_noise,
  loss.target_noise_clip: the same names
  exploration.noise    -> NormalActionNoise(sigma), clipped to [-1, 1] on both sides
  collector.init_random_frames -> learning_starts = init_random_frames - 1: both take uniform
                          random actions for the first ~init_random_frames frames and make their
                          first gradient step at frame init_random_frames, so the update counts
                          match at every evaluation (SB3 trains only when num_timesteps >
                          learning_starts)
  collector.frames_per_batch, optim.updates_per_batch -> train_freq (steps), gradient_steps
  replay_buffer.size   -> min(size, max_frames), as run_training sizes its storage
  loss.actor_preactivation_penalty -> the same w * mean(pre-tanh^2) term on SB3's actor, added
                          by a gradient hook (``ProjectTD3``); ``penalty=0`` races plain TD3

Evaluation protocol, identical: the deterministic actor (no exploration noise),
``algo.eval.episodes`` episodes on a separate env seeded ``seed + 10000``, at frame 0 and every
``algo.eval.every_frames`` env frames after that batch's gradient steps; the race ends at the first
evaluation whose mean return reaches ``target_return``. Timing: wall time from just before the first
evaluation to the end of the evaluation that reached the target, *evaluations included* on both
sides (``wall_time_s``); the time spent inside evaluations is also reported, and ``train_time_s``
(wall time minus it) gives the ratio with evaluations excluded. Building envs and networks is
outside the clock on both sides; the project's per-evaluation checkpoint, metrics.csv/json and Rerun
scalars are inside it (that is what ``run_training`` does).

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
from typing import Any, Callable
from unittest import mock

import numpy as np
import torch
from omegaconf import OmegaConf

from hydraulic_hop.config import (
    CONF_DIR,
    AlgoConfig,
    ConfigError,
    EnvConfig,
    TrainConfig,
    compose_train_config,
    load_task_config,
    to_algo_config,
)
from hydraulic_hop.tools.timing import rate
from hydraulic_hop.validation import exit_on_user_error_in, unknown_name

EVAL_SEED_OFFSET = 10_000  # as hydraulic_hop.learn.train


def race_algo_config(algo: str = "td3", overrides: dict[str, Any] | None = None) -> AlgoConfig:
    """``algo=<algo>`` as ``python -m hydraulic_hop.train`` composes it, with ``overrides`` by
    dotted key under ``algo`` (``{"loss.actor_preactivation_penalty": 0.0}``)."""
    if not (CONF_DIR / "algo" / f"{algo}.yaml").is_file():
        raise ConfigError(f"unknown algo config {algo!r} ({CONF_DIR / 'algo'})")
    cfg = to_algo_config(asdict(compose_train_config([f"algo={algo}"]).algo), overrides)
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


def _first_at(curve: list[dict], level: float) -> dict | None:
    """The curve's first evaluation whose return reaches ``level``, or None."""
    return next((row for row in curve if row["eval_return"] >= level), None)


def _summarise(curve: list[dict], target: float) -> dict[str, Any]:
    """The first evaluation reaching ``target`` (else the last), and the best one with when."""
    hit = _first_at(curve, target)
    last = hit or curve[-1]
    best = max(curve, key=lambda row: row["eval_return"])
    return {"reached": hit is not None, "frames": last["frames"], "updates": last["updates"],
            "wall_time_s": last["wall_time_s"], "eval_time_s": last["eval_time_s"],
            "train_time_s": last["wall_time_s"] - last["eval_time_s"],
            "eval_return": last["eval_return"],
            "best": {k: best[k] for k in ("eval_return", "frames", "wall_time_s")},
            "curve": curve}


def milestones(project_curve: list[dict], sb3_curve: list[dict],
               returns: list[float]) -> list[dict[str, Any]]:
    """The race at each return in ``returns``, from the two curves of one race: each side's first
    evaluation at or above it (frames and wall time, or None where it never got there) and SB3's
    wall time over the project's where both did. A race to a target neither side reaches still
    times the levels both reach."""
    def first(curve: list[dict], level: float) -> dict | None:
        row = _first_at(curve, level)
        return None if row is None else {"frames": row["frames"],
                                         "wall_time_s": row["wall_time_s"]}

    out = []
    for level in returns:
        project, sb3 = first(project_curve, level), first(sb3_curve, level)
        ratio = (sb3["wall_time_s"] / project["wall_time_s"]
                 if project is not None and sb3 is not None else None)
        out.append({"return": level, "project": project, "sb3": sb3, "ratio": ratio})
    return out


def run_project(task: str, algo: AlgoConfig, *, seed: int, target_return: float,
                max_frames: int, run_dir: str | Path, num_envs: int = 1,
                task_overrides: dict | None = None) -> dict[str, Any]:
    """The project's TD3 (``train.run_training``) until the target return or ``max_frames``,
    collecting from ``num_envs`` simulations (the batched engine) as ``train`` does."""
    from hydraulic_hop.learn.train import run_training

    cfg = TrainConfig(task=load_task_config(task, task_overrides),
                      algo=replace(algo, collector=replace(algo.collector,
                                                           total_frames=max_frames)),
                      env=EnvConfig(num_envs=num_envs), seed=seed, progress=False,
                      torch_threads=1)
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
    collect, optim, loss = algo.collector, algo.optim, algo.loss
    hidden = list(algo.network.hidden_sizes)
    model = _sb3_td3_class()(
        "MlpPolicy", env, actor_lr=optim.actor_lr, critic_lr=optim.critic_lr,
        actor_preactivation_penalty=loss.actor_preactivation_penalty,
        buffer_size=min(algo.replay_buffer.size, max_frames),
        learning_starts=max(collect.init_random_frames - 1, 0), batch_size=optim.batch_size,
        tau=loss.tau, gamma=loss.gamma, train_freq=(collect.frames_per_batch, "step"),
        gradient_steps=optim.updates_per_batch, policy_delay=loss.policy_delay,
        action_noise=NormalActionNoise(np.zeros(n_actions), algo.exploration.noise
                                       * np.ones(n_actions)),
        target_policy_noise=loss.target_policy_noise, target_noise_clip=loss.target_noise_clip,
        policy_kwargs={"net_arch": {"pi": hidden, "qf": list(hidden)},
                       "activation_fn": torch.nn.ReLU, "n_critics": 2},
        seed=seed, device="cpu", verbose=0)
    return model


def run_sb3(task: str, algo: AlgoConfig, *, seed: int, target_return: float,
            max_frames: int, task_overrides: dict | None = None, progress: bool = False,
            on_evaluation: Callable[[list[dict]], None] | None = None) -> dict[str, Any]:
    """SB3's TD3 on the Gymnasium adapter (``task_overrides``: nested task config values, e.g.
    paper B's observation), evaluated as the project is; ``progress``: a bar over frames;
    ``on_evaluation(curve)`` after each evaluation (the CLI saves the curve so far)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    from hydraulic_hop.envs.gym import HydraulicHopEnv

    torch.set_num_threads(1)
    env = HydraulicHopEnv(task, seed=seed, **(task_overrides or {}))
    eval_env = HydraulicHopEnv(task, seed=seed + EVAL_SEED_OFFSET, **(task_overrides or {}))
    eval_env.reset(seed=seed + EVAL_SEED_OFFSET)
    model = _sb3_model(env, algo, seed=seed, max_frames=max_frames)
    curve: list[dict] = []

    class EvaluateAndStop(BaseCallback):
        """Evaluates at frame 0 and every eval.every_frames, after that batch's updates."""

        def __init__(self):
            super().__init__()
            self.next_eval, self.stop, self.eval_time = 0, False, 0.0

        def _evaluate(self) -> None:
            t0 = time.perf_counter()
            ret = sb3_evaluate(self.model, eval_env, algo.eval.episodes)
            now = time.perf_counter()
            self.eval_time += now - t0
            curve.append({"frames": int(self.num_timesteps), "updates": int(self.model._n_updates),
                          "wall_time_s": now - self.start, "eval_time_s": self.eval_time,
                          "eval_return": ret})
            self.next_eval += algo.eval.every_frames
            self.stop = ret >= target_return
            if on_evaluation is not None:
                on_evaluation(curve)

        def _on_training_start(self) -> None:
            self.start = time.perf_counter()
            self._evaluate()

        def _on_rollout_start(self) -> None:  # the previous batch's gradient steps are done
            bar.update(self.num_timesteps - bar.n)
            if not self.stop and self.num_timesteps >= self.next_eval:
                self._evaluate()
                bar.set_postfix(eval_return=f"{curve[-1]['eval_return']:.3f}")

        def _on_step(self) -> bool:
            return not self.stop

        def _on_training_end(self) -> None:
            if not self.stop and curve[-1]["frames"] != self.num_timesteps:
                self._evaluate()

    with tqdm(total=max_frames, desc="SB3 TD3", unit="frame", disable=not progress) as bar:
        model.learn(max_frames, callback=EvaluateAndStop())
    env.close()
    eval_env.close()
    return _summarise(curve, target_return)


def step_costs(task: str = "pogo_single", algo: AlgoConfig | None = None,
               seconds: float = 1.0, *, sb3_algo: AlgoConfig | None = None,
               sb3_task_overrides: dict | None = None) -> dict[str, float]:
    """Milliseconds per env step and per gradient step on each side: what bounds the race.

    ``torchrl_env_step``: the TorchRL env alone; ``gym_adapter_step``: the same through
    hydraulic_hop.envs.gym (with SB3's task overrides); ``project_update`` / ``sb3_update``: one
    TD3 critic step (and every ``loss.policy_delay``-th an actor step and target update) on a
    batch of each side's ``optim.batch_size`` with each side's networks."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from hydraulic_hop.envs.gym import HydraulicHopEnv
    from hydraulic_hop.envs.make import make_env
    from hydraulic_hop.learn.agent import TD3Agent

    algo = algo or race_algo_config()
    sb3_algo = sb3_algo or algo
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
    gym_env = HydraulicHopEnv(task, seed=0, **(sb3_task_overrides or {}))
    gym_env.reset()
    zero = np.zeros(gym_env.action_space.shape, np.float32)

    def gym_step():
        if any(gym_env.step(zero)[2:4]):
            gym_env.reset()

    out["gym_adapter_step_ms"] = 1e3 / rate(gym_step, seconds)

    agent = TD3Agent(env.action_spec, env.observation_spec["observation"].shape[-1], algo)
    with torch.no_grad():
        data = env.rollout(4 * algo.optim.batch_size, break_when_any_done=False)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(data.numel()),
                                    batch_size=algo.optim.batch_size)
    buffer.extend(data.reshape(-1))
    out["project_update_ms"] = 1e3 / rate(lambda: agent.update(buffer.sample()), seconds)

    fill = 4 * sb3_algo.optim.batch_size
    small = replace(sb3_algo, collector=replace(sb3_algo.collector, init_random_frames=1,
                                                frames_per_batch=fill),
                    optim=replace(sb3_algo.optim, updates_per_batch=0))
    model = _sb3_model(gym_env, small, seed=0, max_frames=fill)
    model.learn(fill)  # fills the buffer, no updates
    out["sb3_update_ms"] = 1e3 / rate(lambda: model.train(gradient_steps=1,
                                                          batch_size=sb3_algo.optim.batch_size),
                                      seconds)
    env.close()
    gym_env.close()
    return out


def preset_task_overrides(algo: str) -> dict[str, Any]:
    """What ``algo=<algo>`` changes in the task under Hydra: the ``task`` section of
    conf/algo_task/<algo>.yaml (td3_paper_b: paper B's four-state observation), else nothing."""
    path = CONF_DIR / "algo_task" / f"{algo}.yaml"
    if not path.is_file():
        return {}
    return OmegaConf.to_container(OmegaConf.load(path).get("task", {}))


def training_race(target_return: float = 2.0, max_frames: int = 10_000, seed: int = 0, *,
                  task: str = "pogo_single", algo: AlgoConfig | None = None,
                  sb3_algo: AlgoConfig | None = None, sb3_max_frames: int | None = None,
                  task_overrides: dict | None = None, sb3_task_overrides: dict | None = None,
                  num_envs: int = 1, run_dir: str | Path | None = None,
                  measure_step_costs: bool = True, progress: bool = False,
                  partial_path: str | Path | None = None,
                  milestone_returns: list[float] = ()) -> dict[str, Any]:
    """Race the project's TD3 (``algo``, ``num_envs`` simulations, at most ``max_frames``)
    against SB3's TD3 (``sb3_algo``, default ``algo``; at most ``sb3_max_frames``, default
    ``max_frames``) to ``target_return`` (evaluation return) on ``task``. Both sides evaluate
    on the project's schedule (``algo.eval.every_frames``, ``algo.eval.episodes``).
    ``task_overrides`` apply to both sides, ``sb3_task_overrides`` on top for SB3 (paper B's
    observation: ``preset_task_overrides("td3_paper_b")``).

    Returns both sides' frames, wall times, curves, best evaluation and ``ratio`` = SB3 wall
    time / project wall time (evaluations included; ``ratio_train_only`` without them). A side
    that does not reach the target has ``reached: False``; the ratio then compares the times
    to each side's last evaluation and is flagged ``ratio_is_bound``. ``step_costs_ms``
    (measured after the race, ``step_costs``) says where the time goes. ``partial_path``: the
    project's result and SB3's curve so far are rewritten there after each SB3 evaluation, so
    an interrupted race (SB3's side can take an hour) keeps what it measured.
    ``milestone_returns``: the race at each of those returns too (``milestones``), so a target
    that one side never reaches still leaves a measured ratio at the levels both reach."""
    algo = algo or race_algo_config()
    sb3_algo = sb3_algo or algo
    sb3_algo = replace(sb3_algo, eval=replace(sb3_algo.eval, every_frames=algo.eval.every_frames,
                                              episodes=algo.eval.episodes))
    sb3_max_frames = max_frames if sb3_max_frames is None else sb3_max_frames
    for name, frames in (("max_frames", max_frames), ("sb3_max_frames", sb3_max_frames)):
        if frames < algo.eval.every_frames:
            raise ConfigError(f"{name}={frames} is below algo.eval.every_frames="
                              f"{algo.eval.every_frames}: no evaluation would run")
    sb3_overrides = OmegaConf.to_container(OmegaConf.merge(task_overrides or {},
                                                           sb3_task_overrides or {}))
    load_avg_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="race_") as tmp:
        project = run_project(task, algo, seed=seed, target_return=target_return,
                              max_frames=max_frames, run_dir=run_dir or tmp, num_envs=num_envs,
                              task_overrides=task_overrides)

    def save_partial(curve: list[dict]) -> None:
        if partial_path is not None:
            Path(partial_path).write_text(json.dumps(
                {"finished": False, "target_return": target_return, "project": project,
                 "sb3_curve": curve}, indent=2))

    sb3 = run_sb3(task, sb3_algo, seed=seed, target_return=target_return,
                  max_frames=sb3_max_frames, task_overrides=sb3_overrides, progress=progress,
                  on_evaluation=save_partial)
    import stable_baselines3

    costs = step_costs(task, algo, seconds=1.0, sb3_algo=sb3_algo,
                       sb3_task_overrides=sb3_overrides) if measure_step_costs else {}
    return {
        "task": task, "seed": seed, "target_return": target_return, "max_frames": max_frames,
        "sb3_max_frames": sb3_max_frames, "num_envs": num_envs,
        "task_overrides": task_overrides or {}, "sb3_task_overrides": sb3_overrides,
        "algo": asdict(algo), "sb3_algo": asdict(sb3_algo),
        "timing": "wall time from the first evaluation to the end of the one reaching the "
                  "target, evaluations included; train_time_s excludes them",
        "project": project, "sb3": sb3,
        "ratio": sb3["wall_time_s"] / project["wall_time_s"],
        "ratio_train_only": sb3["train_time_s"] / project["train_time_s"],
        "ratio_is_bound": not (project["reached"] and sb3["reached"]),
        "frames_ratio": sb3["frames"] / max(project["frames"], 1),
        "milestones": milestones(project["curve"], sb3["curve"], list(milestone_returns)),
        "seconds_per_frame": {side: r["wall_time_s"] / max(r["frames"], 1)
                              for side, r in (("project", project), ("sb3", sb3))},
        "step_costs_ms": costs,
        "machine": {"cpus": os.cpu_count(), "load_avg_before": load_avg_before,
                    "load_avg_after": os.getloadavg(), "python": sys.version.split()[0],
                    "torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__},
    }


def _print(result: dict) -> None:
    print(f"training race on {result['task']} (seed {result['seed']}): first evaluation return "
          f">= {result['target_return']:.4g}, at most {result['max_frames']} frames (project), "
          f"{result['sb3_max_frames']} (SB3)")
    print(f"{'side':<8} {'reached':>7} {'frames':>7} {'updates':>8} {'wall s':>8} "
          f"{'eval s':>7} {'train s':>8} {'return':>7}   best (frames, wall s)")
    for side in ("project", "sb3"):
        r, b = result[side], result[side]["best"]
        print(f"{side:<8} {str(r['reached']):>7} {r['frames']:>7} {r['updates']:>8} "
              f"{r['wall_time_s']:>8.1f} {r['eval_time_s']:>7.1f} {r['train_time_s']:>8.1f} "
              f"{r['eval_return']:>7.3f}   {b['eval_return']:.3f} ({b['frames']}, "
              f"{b['wall_time_s']:.1f})")
    bound = " (a bound: a side did not reach the target)" if result["ratio_is_bound"] else ""
    print(f"SB3 / project wall time: {result['ratio']:.2f} (evaluations excluded: "
          f"{result['ratio_train_only']:.2f}){bound}")
    if result["milestones"]:
        print("first evaluation at each level (frames, wall s); SB3 / project wall time:")
        for m in result["milestones"]:
            sides = [f"{m[side]['frames']:>7} {m[side]['wall_time_s']:>8.1f}"
                     if m[side] else f"{'never':>16}" for side in ("project", "sb3")]
            ratio = f"{m['ratio']:.2f}" if m["ratio"] is not None else "-"
            print(f"  return {m['return']:>7.3f}: project {sides[0]}, SB3 {sides[1]}, {ratio}")
    if result["step_costs_ms"]:
        print("ms per step: " + ", ".join(f"{k.removesuffix('_ms')} {v:.2f}"
                                          for k, v in result["step_costs_ms"].items()))


_USAGE = ("usage: python -m hydraulic_hop.tools.bench_training optimum=OPTIMIZE_JSON "
          "[fraction=0.95] | target=RETURN [task=pogo_single] [algo=td3] [sb3_algo=td3_paper_b] "
          "[max_frames=<algo's collector.total_frames>] [sb3_max_frames=500000] "
          "[num_envs=<conf/config.yaml's>] "
          "[seed=0] [penalty=<algo's>] [milestones=0.5,0.75,0.9]")


def _target(args: dict[str, str]) -> tuple[float, str, dict]:
    """(target return, task, task overrides) from ``target=`` or ``optimum=`` (a
    ``python -m hydraulic_hop.optimize`` JSON: fraction x its return, on its task and reward)."""
    if bool(args["target"]) == bool(args["optimum"]):
        raise ConfigError("give exactly one of target=RETURN and optimum=OPTIMIZE_JSON (from "
                          "python -m hydraulic_hop.optimize task=pogo_single objective=return)")
    if args["target"]:
        return float(args["target"]), args["task"] or "pogo_single", {}
    path = Path(args["optimum"])
    try:
        optimum = json.loads(path.read_text())
        fraction = float(args["fraction"])
        task, kind, best = optimum["task"], optimum["reward_kind"], float(optimum["return"])
    except (OSError, ValueError, KeyError) as err:
        raise ConfigError(f"optimum={str(path)!r} is not a readable optimize.json: {err}") from err
    if optimum.get("objective", "return") != "return":
        raise ConfigError(f"optimum={str(path)!r} maximized {optimum['objective']!r}; the race "
                          "needs objective=return")
    if not 0.0 < fraction <= 1.0:
        raise ConfigError(f"fraction={fraction} must be in (0, 1]")
    if args["task"] and args["task"] != task:
        raise ConfigError(f"task={args['task']!r} but optimum={str(path)!r} is for {task!r}")
    return fraction * best, task, {"reward": {"kind": kind}}


def _milestone_returns(args: dict[str, str], target: float) -> list[float]:
    """``milestones=`` (fractions of the optimum's return, or of ``target=`` without one) as
    returns, each below the race's target: a side stops at the target, so no level above it is
    measured."""
    reference = target / float(args["fraction"]) if args["optimum"] else target
    try:
        fractions = [float(f) for f in args["milestones"].split(",")]
    except ValueError as err:
        raise ConfigError(f"milestones={args['milestones']!r} is not a comma-separated list of "
                          "fractions") from err
    top = float(args["fraction"]) if args["optimum"] else 1.0
    for fraction in fractions:
        if not 0.0 < fraction < top:
            raise ConfigError(f"milestones: {fraction} must be in (0, {top:g}), below the "
                              "race's target")
    return [fraction * reference for fraction in fractions]


@exit_on_user_error_in
def main(argv: list[str]) -> dict:
    args = {"target": "", "optimum": "", "fraction": "0.95", "task": "", "algo": "td3",
            "sb3_algo": "td3_paper_b", "max_frames": "", "sb3_max_frames": "500000",
            "num_envs": "", "seed": "0", "penalty": "", "milestones": "0.5,0.75,0.9"}
    for arg in argv:
        key, _, value = arg.partition("=")
        if key not in args or not value:
            raise ConfigError(f"{arg!r}: {unknown_name('argument', key, args)}; {_USAGE}")
        args[key] = value
    try:
        target, task, overrides = _target(args)
        levels = _milestone_returns(args, target)
        algo = race_algo_config(args["algo"], (
            {"loss.actor_preactivation_penalty": float(args["penalty"])} if args["penalty"]
            else None))
        sb3_algo = race_algo_config(args["sb3_algo"])
        max_frames = int(args["max_frames"] or algo.collector.total_frames)
        sb3_max_frames, seed = int(args["sb3_max_frames"]), int(args["seed"])
        num_envs = int(args["num_envs"] or EnvConfig().num_envs)
    except ValueError as err:
        raise ConfigError(f"{err}; {_USAGE}") from err
    # the pid too: two races started in the same second never share a file
    out = Path("outputs") / "bench" / (f"training_race_{datetime.now():%Y-%m-%d_%H-%M-%S}"
                                       f"_{os.getpid()}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    result = training_race(target, max_frames, seed, task=task, algo=algo, sb3_algo=sb3_algo,
                           sb3_max_frames=sb3_max_frames, task_overrides=overrides,
                           sb3_task_overrides=preset_task_overrides(args["sb3_algo"]),
                           num_envs=num_envs, progress=True, partial_path=out,
                           milestone_returns=levels)
    _print(result)
    out.write_text(json.dumps(result, indent=2))
    print(f"figures written to {out}")
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
