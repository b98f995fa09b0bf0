"""How far a trained agent's critic lags the true value of its own (or another run's) jump.

    python -m hydraulic_hop.analysis.value_lag CHECKPOINT [CHECKPOINT ...]

Each CHECKPOINT (a run dir, its checkpoint.pt or best_checkpoint.pt) gives a policy and a
critic. For every policy, its deterministic episode from the task's fixed start; for every
critic, along that episode, Q(s_t, a_t) (Q_1, which the actor climbs, and min(Q_1, Q_2), which
the targets use) against the discounted return-to-go G_t = sum_k gamma^k r_{t+k} at the run's
gamma. From the pogo's fixed start the physics is deterministic, so G_t is the deployed
policy's exact value there, if the episode terminated: an episode cut by the time limit
(``"terminated": false``) bootstraps past it in training, so its G_t leaves that value out.

A one-step TD critic learns the value of a state T steps before the episode's rewards only as
fast as its target network follows it (tau, every policy_delay updates): a long jump's early
states stay underestimated longer than a short jump's, and the actor, which climbs Q at the
start, prefers the jump whose value has arrived (docs/results.md). It prints one JSON object.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import torch

from hydraulic_hop.validation import OneLineArgumentParser, UserError, exit_on_user_error_in

REPORTED_STEPS = (0, 5, 10, 20, 30, 40, 50)


def returns_to_go(rewards: torch.Tensor, gamma: float) -> torch.Tensor:
    """G_t = r_t + gamma G_{t+1} for a (T,) reward sequence ending the episode (G_T = 0)."""
    out = torch.zeros(rewards.shape[0], dtype=torch.float64)
    acc = 0.0
    for t in range(rewards.shape[0] - 1, -1, -1):
        acc = float(rewards[t]) + gamma * acc
        out[t] = acc
    return out


def load_agent(checkpoint: str | Path):
    """(label, task config, env, deployed actor, TD3Agent with the checkpoint's critics, gamma)."""
    from hydraulic_hop.learn.evaluate import load_agent as load

    task_cfg, env, agent, _, path = load(checkpoint)
    label = f"{Path(path).parent.name}/{Path(path).name}"
    return label, task_cfg, env, agent.deployed, agent, agent.cfg.loss.gamma


def critic_values(agent, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """(2, T): Q_1 and min(Q_1, Q_2) of ``agent``'s critics at each (s_t, a_t)."""
    from hydraulic_hop.learn.agent import _twin_q

    with torch.no_grad():
        q = _twin_q(agent.losses.critics, torch.cat([observation, action], -1))[..., 0]
    return torch.stack([q[0], q.min(0).values]).double()


def probe(checkpoints: Sequence[str | Path]) -> dict[str, Any]:
    from hydraulic_hop.learn.rollouts import run_episode

    if not checkpoints:
        raise UserError("give at least one checkpoint")
    loaded = [load_agent(c) for c in checkpoints]
    tasks = {(task.name, task.reward.kind) for _, task, *_ in loaded}
    if len(tasks) > 1:
        raise UserError(f"the checkpoints are of different tasks or rewards: {sorted(tasks)}")
    gammas = {gamma for *_, gamma in loaded}
    if len(gammas) > 1:
        raise UserError(f"the checkpoints were trained with different gammas: {sorted(gammas)}")
    gamma = gammas.pop()
    episodes = []
    for label, _, env, actor, _, _ in loaded:
        with torch.no_grad():
            episode = run_episode(env, actor)
        rewards = episode["next", "reward"].reshape(-1)
        g = returns_to_go(rewards, gamma)
        steps = [t for t in REPORTED_STEPS if t < rewards.shape[0]] + [rewards.shape[0] - 1]
        critics = {}
        for critic_label, _, _, _, agent, _ in loaded:
            q1, qmin = critic_values(agent, episode["observation"], episode["action"])
            critics[critic_label] = {
                "q1_start": float(q1[0]), "min_q_start": float(qmin[0]),
                "min_q_over_value_start": float(qmin[0] / g[0]) if g[0] != 0 else None,
                "min_q_minus_value": {str(t): round(float(qmin[t] - g[t]), 4) for t in steps}}
        terminated = bool(episode["next", "terminated"].reshape(-1)[-1])
        episodes.append({"policy": label, "steps": int(rewards.shape[0]),
                         "terminated": terminated,
                         "return": float(rewards.sum()), "value_start": float(g[0]),
                         "critics": critics})
    task, kind = tasks.pop()
    return {"task": task, "reward_kind": kind, "gamma": gamma, "episodes": episodes}


@exit_on_user_error_in
def main(argv: Sequence[str] | None = None) -> None:
    parser = OneLineArgumentParser(prog="python -m hydraulic_hop.analysis.value_lag",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="+",
                        help="run dirs, checkpoint.pt or best_checkpoint.pt files")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        result = probe(args.checkpoints)
    except (UserError, OSError) as err:
        raise UserError(str(err)) from err
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
