"""Every default lives in one place: the schemas' defaults are what the command line trains, and
no YAML file restates a value it already gets from what it builds on."""

import dataclasses
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from hydraulic_hop.config import (
    CONF_DIR,
    AlgoConfig,
    EnvConfig,
    LegTaskConfig,
    PogoConfig,
    TaskConfig,
    TrainConfig,
    compose_train_config,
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


def _preset_values(name: str) -> tuple[dict, dict]:
    """(algo values, env values) that conf/algo/<name>.yaml sets, its own and its parents'
    (its defaults list), parents first."""
    node, is_global = _yaml(CONF_DIR / "algo" / f"{name}.yaml")
    algo, env = {}, {}
    for parent in node.pop("defaults", []):
        if parent != "_self_":
            parent_algo, parent_env = _preset_values(parent)
            algo.update(parent_algo)
            env.update(parent_env)
    algo.update(node.get("algo", {}) if is_global else node)
    env.update(node.get("env", {}) if is_global else {})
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
            base_algo.update(parent_algo)
            base_env.update(parent_env)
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
