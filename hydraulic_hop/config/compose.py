"""Where the YAML configs live, how Hydra knows the schemas, and composing a config in Python."""

from __future__ import annotations

import importlib.resources
import os
import secrets
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from hydraulic_hop.config.algo import AlgoConfig
from hydraulic_hop.config.flat_algo import regroup_flat_algo
from hydraulic_hop.config.soak import SoakConfig
from hydraulic_hop.config.task import TaskConfig
from hydraulic_hop.config.train import TrainConfig
from hydraulic_hop.validation import ConfigError, check_known_keys, unknown_name

# conf/ at the repository's top ships inside the package as hydraulic_hop.conf (pyproject.toml's
# package-dir): an editable install and a wheel find the same files. Hydra searches it as
# pkg://hydraulic_hop.conf.
CONF_PACKAGE = "hydraulic_hop.conf"
CONF_DIR = Path(str(importlib.resources.files(CONF_PACKAGE)))

RUN_ID_VARIABLE = "HYDRAULIC_HOP_RUN_ID"


def run_id() -> str:
    """A random id of this launch, shared with the processes it starts (a joblib sweep's
    workers inherit it through the environment): conf/config.yaml puts it in every run and
    sweep directory, so two runs started in the same second never share one."""
    if RUN_ID_VARIABLE not in os.environ:
        os.environ[RUN_ID_VARIABLE] = secrets.token_hex(3)
    return os.environ[RUN_ID_VARIABLE]


def register_configs() -> None:
    """Make the schemas known to Hydra (conf/config.yaml lists ``train_schema`` first) and the
    ``${run_id:}`` resolver its directories use."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="soak_schema", node=SoakConfig)
    OmegaConf.register_new_resolver("run_id", run_id, replace=True)


def load_task_config(task: str, overrides: dict[str, Any] | None = None) -> TaskConfig:
    """Compose ``conf/task/<task>.yaml`` onto the schema, apply nested ``overrides``, validate."""
    path = CONF_DIR / "task" / f"{task}.yaml"
    if not path.is_file():
        raise unknown_name("task", task, (p.stem for p in (CONF_DIR / "task").glob("*.yaml")))
    node = OmegaConf.load(path)
    node.pop("defaults", None)  # Hydra's defaults list (the task's algo preset), not task keys
    return to_task_config(node, overrides)


def to_task_config(node: DictConfig | dict, overrides: dict[str, Any] | None = None) -> TaskConfig:
    """Validate a task config node (from Hydra or a file) into a ``TaskConfig``."""
    schema = OmegaConf.structured(TaskConfig)
    try:
        merged = OmegaConf.merge(schema, node, OmegaConf.create(overrides or {}))
        return OmegaConf.to_object(merged)
    except ConfigError:
        raise
    except Exception as err:  # omegaconf's errors name the key; re-raise as ours
        raise ConfigError(f"invalid task config: {err}") from err


def to_algo_config(node: DictConfig | Mapping[str, Any] | None = None,
                   overrides: Mapping[str, Any] | None = None) -> AlgoConfig:
    """Validate an algo config node into an ``AlgoConfig``: grouped, or flat as checkpoints and
    run dirs from before the groups store it (``regroup_flat_algo``); unset keys keep the
    schema's defaults. ``overrides`` set values by their dotted key under ``algo``, as the
    command line's ``algo.loss.tau=0.01`` does: ``{"loss.tau": 0.01}``."""
    if isinstance(node, DictConfig):
        node = OmegaConf.to_container(node)
    try:
        merged = OmegaConf.merge(OmegaConf.structured(AlgoConfig),
                                 regroup_flat_algo(node or {}))
        for key, value in (overrides or {}).items():
            OmegaConf.update(merged, key, value, merge=True)
        return OmegaConf.to_object(merged)
    except ConfigError:
        raise
    except Exception as err:  # omegaconf's errors name the key; re-raise as ours
        raise ConfigError(f"invalid algo config: {err}") from err


def compose_train_config(overrides: Sequence[str] = ()) -> TrainConfig:
    """The training config that ``python -m hydraulic_hop.train OVERRIDES...`` runs, composed from
    conf/config.yaml with Hydra's own overrides syntax
    (``["task=leg_jump", "algo.collector.total_frames=800"]``) and validated: the tests and the
    Python API train exactly what the command line does."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        raise RuntimeError("compose_train_config runs outside a Hydra app; inside one, use the "
                           "config the app was given")
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides))
    check_known_keys(cfg, TrainConfig)
    return OmegaConf.to_object(cfg)
