"""Every default lives in one place: the schemas' defaults are what the command line trains, and
no YAML file restates a value it already gets from what it builds on."""

import dataclasses
import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from hydraulic_hop.config import (
    CONF_DIR,
    FLAT_ALGO_KEYS,
    AlgoConfig,
    ConfigError,
    EnvConfig,
    LegTaskConfig,
    PogoConfig,
    ScriptedJumpConfig,
    TaskConfig,
    TrainConfig,
    check_moved_algo_keys,
    compose_train_config,
    regroup_flat_algo,
    to_algo_config,
)


def test_the_default_command_trains_the_schemas_defaults():
    """``python -m hydraulic_hop.train`` with no override runs exactly ``TrainConfig()`` on the
    default task: the schema carries the recipe, conf/ carries no competing copy."""
    composed = compose_train_config([])
    schema = TrainConfig(task=TaskConfig(name=composed.task.name))
    assert dataclasses.asdict(composed) == dataclasses.asdict(schema)


def _yaml(path: Path) -> tuple[dict, bool]:
    """A config file's values and whether it is in Hydra's global package."""
    text = path.read_text()
    return OmegaConf.to_container(OmegaConf.create(text) or OmegaConf.create({})), \
        "@package _global_" in text


def _merge(base: dict, values: dict) -> dict:
    """``base`` with ``values`` merged in, group by group (the algo config's groups)."""
    out = dict(base)
    for key, value in values.items():
        both = isinstance(value, dict) and isinstance(out.get(key), dict)
        out[key] = _merge(out[key], value) if both else value
    return out


def _preset_values(name: str) -> tuple[dict, dict]:
    """(algo values, env values) that conf/algo/<name>.yaml sets, its own and its parents'
    (its defaults list), parents first."""
    node, is_global = _yaml(CONF_DIR / "algo" / f"{name}.yaml")
    algo, env = {}, {}
    for parent in node.pop("defaults", []):
        if parent != "_self_":
            parent_algo, parent_env = _preset_values(parent)
            algo, env = _merge(algo, parent_algo), _merge(env, parent_env)
    algo = _merge(algo, node.get("algo", {}) if is_global else node)
    env = _merge(env, node.get("env", {}) if is_global else {})
    return algo, env


def _restated(values: dict, base: dict, prefix: str) -> list[str]:
    found = []
    for key, value in values.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            found += _restated(value, base[key], f"{prefix}{key}.")
        elif key in base and base[key] == value:
            found.append(f"{prefix}{key}={value!r}")
    return found


@pytest.mark.parametrize("preset", sorted(p.stem for p in (CONF_DIR / "algo").glob("*.yaml")))
def test_no_algo_preset_restates_a_value_it_already_has(preset):
    node, is_global = _yaml(CONF_DIR / "algo" / f"{preset}.yaml")
    own_algo = node.get("algo", {}) if is_global else node
    own_env = node.get("env", {}) if is_global else {}
    base_algo, base_env = dataclasses.asdict(AlgoConfig()), dataclasses.asdict(EnvConfig())
    for parent in node.get("defaults", []):
        if parent != "_self_":
            parent_algo, parent_env = _preset_values(parent)
            base_algo, base_env = _merge(base_algo, parent_algo), _merge(base_env, parent_env)
    own_algo = {k: v for k, v in own_algo.items() if k != "defaults"}
    assert _restated(own_algo, base_algo, "algo.") + _restated(own_env, base_env, "env.") == []


def _schema_defaults(schema) -> dict:
    """A schema's field defaults, without validating an instance (a task's own values, such as
    its target, have none)."""
    out = {}
    for f in dataclasses.fields(schema):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        out[f.name] = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
    return out


@pytest.mark.parametrize("task", sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml")))
def test_no_task_restates_a_schema_default(task):
    node, _ = _yaml(CONF_DIR / "task" / f"{task}.yaml")
    node.pop("defaults", None)
    base = _schema_defaults(TaskConfig)
    system = node.get("system", base["system"])
    base[system] = _schema_defaults(LegTaskConfig if system == "leg" else PogoConfig)
    identity = {"name", "system", "target"}  # what names the task, not a default it restates
    assert _restated({k: v for k, v in node.items() if k not in identity}, base, "task.") == []


def test_the_stroke_is_one_key_that_every_part_of_the_leg_follows():
    """task.leg.model.cylinder_min_length / cylinder_max_length are the cylinder's lengths: the
    hydraulics' stroke and chamber volumes, the MuJoCo tendon end stops, the joint ranges and the
    tracking kernel's piston extension all follow one change of them."""
    import mujoco

    from hydraulic_hop.config import load_task_config
    from hydraulic_hop.physics import kinematics, leg_kernel
    from hydraulic_hop.physics.hydraulics import chamber_volumes
    from hydraulic_hop.physics.leg_model import LegPhysics
    from hydraulic_hop.tasks.leg import kernel_parameters

    nominal = load_task_config("leg_jump")
    longer = load_task_config("leg_jump", {"leg": {"model": {"cylinder_max_length": 0.265}}})
    hyd = longer.leg.hydraulics
    assert (hyd.stroke_min, hyd.stroke_max) == (0.201, 0.265)
    assert (hyd.stroke == pytest.approx(0.064)
            and nominal.leg.hydraulics.stroke == pytest.approx(0.060))
    # the rod-side chamber at full retraction holds the annulus times the whole stroke
    _, vb = chamber_volumes(hyd, 0.0)
    assert vb == pytest.approx(hyd.dead_volume_b + hyd.AB * 0.064)
    physics = LegPhysics.from_config(longer.leg.model)
    for tendon in ("hip_cylinder", "knee_cylinder"):
        tid = mujoco.mj_name2id(physics.model.ptr, mujoco.mjtObj.mjOBJ_TENDON, tendon)
        assert physics.model.tendon_range[tid].tolist() == pytest.approx([0.201, 0.265])
    assert longer.leg.model.knee_range == kinematics.joint_range(longer.leg.model.knee_cylinder)
    assert longer.leg.model.knee_range != nominal.leg.model.knee_range
    params = dict(zip(leg_kernel.PARAMETERS, kernel_parameters(longer)))
    assert params["stroke_min"] == 0.201 and params["knee_high"] == longer.leg.model.knee_range[1]
    shorter = load_task_config("leg_jump", {"leg": {"model": {"cylinder_min_length": 0.199}}})
    assert shorter.leg.hydraulics.stroke_min == 0.199
    params = dict(zip(leg_kernel.PARAMETERS, kernel_parameters(shorter)))
    assert params["stroke_min"] == 0.199


# AlgoConfig's flat layout before its keys were grouped (commit 39dd358), at its defaults: what
# the checkpoints and run dirs written until then store as their "algo".
FLAT_ALGO_DEFAULTS = {
    "name": "td3", "total_frames": 20000, "frames_per_batch": 100, "init_random_frames": 2000,
    "updates_per_batch": 100, "buffer_size": 500000, "batch_size": 100, "gamma": 0.99,
    "tau": 0.02, "actor_lr": 0.0003, "critic_lr": 0.001, "policy_delay": 2,
    "exploration_noise": 0.1, "exploration": "ez_greedy", "noise_hold_max": 4,
    "random_segment_probability": 0.1, "target_policy_noise": 0.2, "target_noise_clip": 0.5,
    "hidden_sizes": [256, 256], "actor_preactivation_penalty": 0.001,
    "action_search_samples": 16, "action_search_weight": 1.0, "n_steps": 1,
    "deployed_policy": "actor", "deployed_average_tau": 0.001, "result": "best",
    "eval_every_frames": 1000, "eval_episodes": 1, "resume_every_evals": 1,
    "scripted": dataclasses.asdict(ScriptedJumpConfig()),
}


def test_an_old_flat_algo_config_regroups_into_the_default():
    """Every key of the flat layout has its place in a group, and the old defaults are the new:
    a flat algo config from before the groups is the same recipe grouped."""
    assert set(FLAT_ALGO_KEYS) == set(FLAT_ALGO_DEFAULTS) - {"name", "scripted"}
    grouped = regroup_flat_algo(FLAT_ALGO_DEFAULTS)
    # groups after the flat layout: defaults
    newer = {"jump_start", "demonstrations", "design", "population"}
    assert grouped == {k: v for k, v in dataclasses.asdict(AlgoConfig()).items()
                       if k not in newer}
    assert to_algo_config(FLAT_ALGO_DEFAULTS) == AlgoConfig()
    # a grouped one is left as it is
    assert regroup_flat_algo(grouped) == grouped
    # the flat exploration is the group's kind, a string; renamed keys land under their names
    old = {"exploration": "gaussian", "exploration_noise": 0.2, "noise_hold_max": 8,
           "buffer_size": 1000, "eval_every_frames": 400, "eval_episodes": 3, "tau": 0.01,
           "result": "last"}
    algo = to_algo_config(old)
    assert (algo.exploration.kind, algo.exploration.noise, algo.exploration.hold_max) == (
        "gaussian", 0.2, 8)
    assert (algo.replay_buffer.size, algo.eval.every_frames, algo.eval.episodes) == (1000, 400, 3)
    assert (algo.loss.tau, algo.eval.result) == (0.01, "last")
    # a key of neither layout stays where it was, for the schema to name
    assert regroup_flat_algo({"gama": 0.9}) == {"gama": 0.9}
    with pytest.raises(ConfigError, match="gama"):
        to_algo_config({"gama": 0.9})


def test_to_algo_config_sets_overrides_by_dotted_key():
    algo = to_algo_config({"loss": {"tau": 0.1}}, {"network.hidden_sizes": [8],
                                                   "eval": {"result": "last"}})
    assert (algo.loss.tau, algo.network.hidden_sizes, algo.eval.result) == (0.1, [8], "last")
    assert algo.loss.gamma == AlgoConfig().loss.gamma  # the rest keeps the schema's defaults
    with pytest.raises(ConfigError, match="taux"):
        to_algo_config(overrides={"loss.taux": 1.0})


@pytest.mark.parametrize("override, message", [
    ("algo.loss.tau=0", "algo.loss.tau=0.0 is out of range (0.0, 1.0]"),
    ("algo.collector.total_frames=0", "algo.collector.total_frames=0 is out of range"),
    ("algo.replay_buffer.size=0", "algo.replay_buffer.size=0 is out of range"),
    ("algo.optim.actor_lr=2", "algo.optim.actor_lr=2.0 is out of range"),
    ("algo.network.hidden_sizes=[]", "algo.network.hidden_sizes=[] must be positive widths"),
    ("algo.exploration.kind=held", "algo.exploration.kind='held' is not one of"),
    ("algo.exploration.hold_max=0", "algo.exploration.hold_max=0 is out of range"),
    ("algo.eval.result=first", "algo.eval.result='first' is not one of"),
    ("algo.eval.every_frames=0", "algo.eval.every_frames=0 is out of range"),
    ("algo.collector.frames_per_batch=15", "algo.collector.frames_per_batch=15 must be a "
     "multiple of env.num_envs=10"),
])
def test_a_bad_algo_value_is_named_by_its_grouped_key(override, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        compose_train_config([override])


def test_a_flat_algo_key_on_the_command_line_is_named_by_its_grouped_one():
    """Command lines written before the groups (``algo.total_frames=4000``) stop with the new
    key's name; Hydra's own message would suggest adding the old key with +."""
    check_moved_algo_keys(["algo.collector.total_frames=4000", "algo.exploration.kind=gaussian",
                           "algo.exploration={kind:gaussian}", "algo=td3_leg", "seed=1",
                           "task.reward.kind=height", "-m", "~algo.exploration"])
    for arg, new in (("algo.total_frames=4000", "algo.collector.total_frames"),
                     ("+algo.buffer_size=5", "algo.replay_buffer.size"),
                     ("algo.exploration=gaussian", "algo.exploration.kind"),
                     ("algo.eval_every_frames=400", "algo.eval.every_frames"),
                     ("algo.tau=0.01,0.02", "algo.loss.tau")):
        with pytest.raises(ConfigError, match=rf"^algo\.\w+ is {re.escape(new)} now"):
            check_moved_algo_keys(["seed=1", arg])
