"""The flat algo config that the keys of ``AlgoConfig`` replaced when they were grouped
(config/algo.py): where each flat key lives now, the one function that reads a flat config into
the grouped layout (checkpoints' "algo" and run dirs' .hydra/config.yaml written before the
groups), and the command-line check that names a flat key's grouped one."""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

from hydraulic_hop.validation import ConfigError

# Where each key of the flat algo config lives now: flat key -> (group, key).
FLAT_ALGO_KEYS: dict[str, tuple[str, str]] = {
    "total_frames": ("collector", "total_frames"),
    "frames_per_batch": ("collector", "frames_per_batch"),
    "init_random_frames": ("collector", "init_random_frames"),
    "buffer_size": ("replay_buffer", "size"),
    "batch_size": ("optim", "batch_size"),
    "updates_per_batch": ("optim", "updates_per_batch"),
    "actor_lr": ("optim", "actor_lr"),
    "critic_lr": ("optim", "critic_lr"),
    **{key: ("loss", key) for key in (
        "gamma", "tau", "policy_delay", "target_policy_noise", "target_noise_clip", "n_steps",
        "actor_preactivation_penalty", "action_search_samples", "action_search_weight")},
    "hidden_sizes": ("network", "hidden_sizes"),
    "exploration": ("exploration", "kind"),
    "exploration_noise": ("exploration", "noise"),
    "noise_hold_max": ("exploration", "hold_max"),
    "random_segment_probability": ("exploration", "random_segment_probability"),
    "eval_every_frames": ("eval", "every_frames"),
    "eval_episodes": ("eval", "episodes"),
    **{key: ("eval", key) for key in (
        "result", "deployed_policy", "deployed_average_tau", "resume_every_evals")},
}


def regroup_flat_algo(algo: Mapping[str, Any]) -> dict[str, Any]:
    """A flat algo config (``{"tau": 0.02, "exploration": "ez_greedy", ...}``, as checkpoints
    and run dirs written before the groups store it) in the grouped layout (``{"loss": {"tau":
    0.02}, "exploration": {"kind": "ez_greedy"}, ...}``); a grouped one comes back as it is (a
    copy), and so does a key that is neither (a retired one: the schema names it). A flat
    ``exploration`` is its kind, a string; the group is a mapping."""
    out: dict[str, Any] = {}
    for key, value in copy.deepcopy(dict(algo)).items():
        if key in FLAT_ALGO_KEYS and not isinstance(value, Mapping):
            group, name = FLAT_ALGO_KEYS[key]
            out.setdefault(group, {})[name] = value
        elif isinstance(value, Mapping):
            out.setdefault(key, {}).update(value)
        else:
            out[key] = value
    return out


def check_moved_algo_keys(argv: Sequence[str]) -> None:
    """A command line's flat algo key from before the groups (``algo.total_frames=4000``):
    ConfigError naming its grouped key (Hydra's own message would suggest adding it with +)."""
    for arg in argv:
        key, sep, value = arg.partition("=")
        old = key.lstrip("+~").removeprefix("algo.")
        if not sep or arg.startswith("-") or old == key.lstrip("+~") or old not in FLAT_ALGO_KEYS:
            continue
        if old == "exploration" and value.lstrip().startswith("{"):
            continue  # the group itself: algo.exploration={kind:gaussian}
        group, name = FLAT_ALGO_KEYS[old]
        raise ConfigError(f"algo.{old} is algo.{group}.{name} now: the algo keys are grouped "
                          "(hydraulic_hop/config/algo.py)")
