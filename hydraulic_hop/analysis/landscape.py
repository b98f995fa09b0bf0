"""Where a trained pogo agent stands among open-loop commands, in the project's own physics.

    python -m hydraulic_hop.analysis.landscape RUN_DIR OPTIMIZE_JSON [--samples 4096] [--seed 0]

From paper B's fixed start the physics is deterministic, so the agent's deterministic episode
is one open-loop command (its actions replayed open loop give its return exactly). This probe
asks why TD3 stops short of the optimizer's command (``python -m hydraulic_hop.optimize``):

  interpolation   returns along (1 - a) * agent + a * optimum, a = 0, 0.05, ..., 1: a valley
                  between the two means they lie in different basins of the return
  neighbourhood   per sigma, the best of ``samples`` Gaussian perturbations of the agent's
                  command: the best its own basin offers a local improver
  held_takeoffs   random +-1 commands held 1..max_hold steps (the optimizer's held stage): how
                  many leave the ground in each window of steps, and their best return: how
                  often undirected exploration even visits the late take-offs of a pumped jump

It prints one JSON object. Both commands run through ``open_loop.PopulationEvaluator``, the
batched engine of the task's env (the one physics).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from hydraulic_hop.config import TaskConfig
from hydraulic_hop.tools.open_loop import PopulationEvaluator, random_held
from hydraulic_hop.validation import OneLineArgumentParser, UserError, exit_on_user_error_in

INTERPOLATION_POINTS = 21
SIGMAS = (0.1, 0.3, 1.0)
TAKEOFF_WINDOWS = ((0, 13), (13, 18), (18, 30), (30, None))  # control steps


def agent_command(run: str | Path) -> tuple[TaskConfig, list[float], float]:
    """(task config, actions, return) of the run's deployed policy's deterministic episode."""
    from hydraulic_hop.learn.evaluate import load_policy
    from hydraulic_hop.learn.rollouts import run_episode

    task_cfg, env, actor, _, _ = load_policy(run)
    if task_cfg.system != "pogo":
        raise UserError(f"{str(run)!r} is a {task_cfg.name} run; the probe is for the pogo")
    with torch.no_grad():
        episode = run_episode(env, actor)
    actions = episode["action"].reshape(-1).tolist()
    return task_cfg, actions, float(episode["next", "reward"].sum())


def _padded(commands: Sequence[Sequence[float]], steps: int) -> np.ndarray:
    out = np.zeros((len(commands), steps))
    for i, c in enumerate(commands):
        out[i, : min(len(c), steps)] = c[:steps]
    return out


def interpolation(evaluator: PopulationEvaluator, start: Sequence[float], end: Sequence[float],
                  points: int = INTERPOLATION_POINTS) -> list[float]:
    """Returns of (1 - a) start + a end for ``points`` values of a from 0 to 1 (each summed in
    float32 as the env's episode return is)."""
    a, b = _padded([start, end], evaluator.max_steps)
    weights = np.linspace(0.0, 1.0, points)[:, None]
    batch = evaluator((1 - weights) * a + weights * b)
    return [batch.exact_return(i) for i in range(points)]


def neighbourhood(evaluator: PopulationEvaluator, command: Sequence[float],
                  sigmas: Sequence[float], samples: int, rng: np.random.Generator,
                  extra_steps: int = 20) -> dict[str, float]:
    """Per sigma, the best return of ``samples`` commands ``clip(command + N(0, sigma))`` over
    the command's steps and ``extra_steps`` more."""
    steps = min(len(command) + extra_steps, evaluator.max_steps)
    base = _padded([command], steps)
    return {str(s): float(evaluator(np.clip(base + rng.normal(0.0, s, (samples, steps)),
                                           -1.0, 1.0)).returns.max()) for s in sigmas}


def held_takeoffs(evaluator: PopulationEvaluator, samples: int, max_hold: int,
                  rng: np.random.Generator, steps: int = 60) -> list[dict[str, Any]]:
    """Random held +-1 commands binned by the step the foot first rises above the ground (the
    first positive reward): count and best return per window of ``TAKEOFF_WINDOWS``."""
    batch = evaluator(random_held(rng, samples, steps, max_hold))
    rose = batch.rewards > 0  # (T, P)
    takeoff = np.where(rose.any(0), rose.argmax(0), -1)
    rows = []
    for low, high in TAKEOFF_WINDOWS:
        inside = (takeoff >= low) & ((takeoff < high) if high is not None else True)
        rows.append({"takeoff_steps": [low, high], "count": int(inside.sum()),
                     "best_return": float(batch.returns[inside].max()) if inside.any() else None})
    return rows


def probe(run: str | Path, optimum_json: str | Path, *, samples: int = 4096, seed: int = 0,
          max_hold: int = 6) -> dict[str, Any]:
    optimum = json.loads(Path(optimum_json).read_text())
    task_cfg, command, agent_return = agent_command(run)
    if optimum.get("task") != task_cfg.name or optimum.get("reward_kind") != task_cfg.reward.kind:
        raise UserError(f"{str(optimum_json)!r} is the optimum of {optimum.get('task')} / "
                         f"{optimum.get('reward_kind')}, the run is {task_cfg.name} / "
                         f"{task_cfg.reward.kind}")
    evaluator = PopulationEvaluator(task_cfg, max_envs=min(samples, 1024))
    rng = np.random.default_rng(seed)
    line = interpolation(evaluator, command, optimum["command"])
    return {
        "run": str(run), "task": task_cfg.name, "reward_kind": task_cfg.reward.kind,
        "agent_return": agent_return, "agent_open_loop_return": line[0],  # equal: one physics
        "optimum_return": optimum["return"], "agent_steps": len(command),
        "interpolation": [round(r, 3) for r in line],
        "interpolation_min": min(line),
        "neighbourhood_best": neighbourhood(evaluator, command, SIGMAS, samples, rng),
        "held_takeoffs": held_takeoffs(evaluator, samples, max_hold, rng),
        "samples": samples, "max_hold": max_hold, "seed": seed,
    }


@exit_on_user_error_in
def main(argv: Sequence[str] | None = None) -> None:
    parser = OneLineArgumentParser(prog="python -m hydraulic_hop.analysis.landscape",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("run", help="a pogo training run directory (or its checkpoint.pt)")
    parser.add_argument("optimum", help="optimize.json of the same task and reward")
    parser.add_argument("--samples", type=int, default=4096)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-hold", type=int, default=6)
    args = parser.parse_args(argv)
    if args.samples < 1 or args.max_hold < 1:
        parser.error(f"--samples={args.samples} and --max-hold={args.max_hold} must be >= 1")
    torch.set_num_threads(1)
    try:
        result = probe(args.run, args.optimum, samples=args.samples, seed=args.seed,
                       max_hold=args.max_hold)
    except (UserError, OSError) as err:  # a leg run, another task's optimum, a missing file
        raise UserError(str(err)) from err
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
