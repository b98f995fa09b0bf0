"""Typed configuration schemas (Hydra structured configs) and their range checks, one module a
group: the leg (leg.py), the pogo (pogo.py), a task (task.py), the learner (algo.py, and
flat_algo.py: its flat layout from before its keys were grouped), a training run (train.py), the
optimizer (optimize.py), the soak test (soak.py), and composing them (compose.py).

The defaults of a training run are these schemas' own defaults: conf/*.yaml says only what a task
or a preset changes. Range checks run in ``__post_init__``, i.e. when a composed config is turned
into these dataclasses with ``OmegaConf.to_object``; a bad value fails with a ``ConfigError``
naming it.
"""

from hydraulic_hop.config.algo import (
                                       DEPLOYED_POLICIES,
                                       EXPLORATIONS,
                                       POPULATION_LEARNERS,
                                       RESULTS,
                                       AlgoConfig,
                                       CollectorConfig,
                                       EvalConfig,
                                       ExplorationConfig,
                                       LossConfig,
                                       NetworkConfig,
                                       OptimConfig,
                                       ReplayBufferConfig,
                                       ScriptedJumpConfig,
)
from hydraulic_hop.config.compose import (
                                       CONF_DIR,
                                       compose_train_config,
                                       load_task_config,
                                       register_configs,
                                       run_id,
                                       to_algo_config,
                                       to_task_config,
)
from hydraulic_hop.config.flat_algo import (
                                       FLAT_ALGO_KEYS,
                                       check_moved_algo_keys,
                                       regroup_flat_algo,
)
from hydraulic_hop.config.leg import HydraulicConfig, LegConfig, LegTaskConfig, ServoConfig
from hydraulic_hop.config.optimize import (
                                       BangBangConfig,
                                       FreeActionsConfig,
                                       HeldActionsConfig,
                                       OptimizeConfig,
                                       ParetoConfig,
)
from hydraulic_hop.config.pogo import PogoConfig, RewardConfig
from hydraulic_hop.config.population import PopulationConfig
from hydraulic_hop.config.soak import SoakConfig
from hydraulic_hop.config.task import (
                                       LEG_TARGET_SIZES,
                                       PAPER_B_OBSERVATION,
                                       POGO_OBSERVABLE,
                                       TaskConfig,
)
from hydraulic_hop.config.train import EnvConfig, LoggerConfig, TrainConfig
from hydraulic_hop.validation import ConfigError, check_choice, check_range

__all__ = [
    "AlgoConfig", "BangBangConfig", "CONF_DIR", "CollectorConfig", "ConfigError",
    "DEPLOYED_POLICIES", "EnvConfig", "EvalConfig", "EXPLORATIONS", "ExplorationConfig",
    "FLAT_ALGO_KEYS", "FreeActionsConfig", "HeldActionsConfig", "HydraulicConfig",
    "LEG_TARGET_SIZES", "LegConfig", "LegTaskConfig", "LoggerConfig", "LossConfig",
    "NetworkConfig", "OptimConfig", "OptimizeConfig", "PAPER_B_OBSERVATION", "POGO_OBSERVABLE",
    "ParetoConfig", "PogoConfig", "POPULATION_LEARNERS", "PopulationConfig", "RESULTS",
    "ReplayBufferConfig", "RewardConfig",
    "ScriptedJumpConfig", "ServoConfig", "SoakConfig", "TaskConfig", "TrainConfig",
    "check_choice", "check_moved_algo_keys", "check_range", "compose_train_config",
    "load_task_config",
    "regroup_flat_algo", "register_configs", "run_id", "to_algo_config", "to_task_config",
]
