"""A training run: its task, learner, logger, simulations, seed and device."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from hydraulic_hop.config.algo import POPULATION_LEARNERS, AlgoConfig
from hydraulic_hop.config.task import TaskConfig
from hydraulic_hop.validation import ConfigError, check_choice, check_range


@dataclass
class LoggerConfig:
    # "rerun" (default: scalars into <run>/<task>.rrd) or TorchRL's own "csv", "tensorboard",
    # "wandb" (offline) for the scalars; episodes always go to the .rrd.
    kind: str = "rerun"
    flush_every: int = 50  # scalars between flushes of the recording to disk

    def __post_init__(self) -> None:
        check_choice("logger.kind", self.kind, ("rerun", "csv", "tensorboard", "wandb"))
        check_range("logger.flush_every", self.flush_every, 1, 10**6)


@dataclass
class EnvConfig:
    """How training steps its simulations (evaluation always uses one dm_control env)."""

    # Simulations stepped together (the batched engine), each collected batch split across
    # them: for the pogo, 10 give the same returns as 1 in a shorter training loop
    # (docs/how_the_recipes_were_found.md); algo=td3_paper_b and td3_leg set their own.
    num_envs: int = 10
    # "batched" (batched.py: N simulations per step, Python floats at N=1) or "dm" (the
    # dm_control reference); identical numbers (tests/test_batched.py); batched is faster
    # (bench.py). "auto" is make_env's default: dm for one env, batched for more.
    engine: str = "batched"

    def __post_init__(self) -> None:
        check_range("env.num_envs", self.num_envs, 1, 4096)
        check_choice("env.engine", self.engine, ("auto", "batched", "dm"))


@dataclass
class TrainConfig:
    task: TaskConfig = field(default_factory=TaskConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    seed: int = 0
    # Where the networks and their updates run: "cpu", or "cuda" / "cuda:N" (a GPU); collection
    # and evaluation always step the CPU simulations with a CPU copy of the actor (agent.py).
    device: str = "cpu"
    torch_threads: int = 1  # the networks are tiny: more threads only add overhead
    progress: bool = True  # show a progress bar
    debug: bool = False  # a user error shows its traceback (as HYDRA_FULL_ERROR=1 does)
    # resume=RUN_DIR: continue that (killed) run from its last evaluation (learn/resume.py)
    resume: Optional[str] = None

    def __post_init__(self) -> None:
        check_range("seed", self.seed, 0, 2**32 - 1)
        check_range("torch_threads", self.torch_threads, 1, 256)
        self._check_device()
        max_steps = self.task.pogo.max_steps if self.task.pogo else None
        for guide in (self.algo.jump_start, self.algo.demonstrations):
            guide.check_task(self.task.name, self.task.system, max_steps)
        if self.algo.demonstrations.enabled and self.task.residual.enabled:
            raise ConfigError("algo.demonstrations with task.residual: the residual policy's "
                              "action is a correction of the command, of which the command's "
                              "own episode shows none (use one or the other)")
        self.algo.design.check_task(self.task)
        if (self.algo.eval.result == "best" and self.task.samples_targets
                and not self.task.validation_grid):
            raise ConfigError("algo.eval.result=best on leg_goal would let the grid that scores "
                              "the policy also pick it: set task.validation_grid=true to pick "
                              "it by the validation targets between the grid's points, or "
                              "algo.eval.result=last to keep the final policy")
        if self.algo.name in POPULATION_LEARNERS:
            self._check_population()
        for name in ("frames_per_batch", "init_random_frames"):
            value = getattr(self.algo.collector, name)
            if value % self.env.num_envs:
                raise ConfigError(f"algo.collector.{name}={value} must be a multiple of "
                                  f"env.num_envs={self.env.num_envs} (every env steps equally "
                                  "per batch)")

    def _check_population(self) -> None:
        """A population learner: one actor per simulation, and none of what the population
        replaces."""
        algo, name = self.algo, f"algo={self.algo.name}"
        if algo.name == "pga_me" and self.task.system != "pogo":
            raise ConfigError(f"{name}'s archive sorts the pogo's jumps by their take-off; "
                              f"task={self.task.name} has none (algo=cemrl takes any task)")
        if self.env.num_envs < 2:
            raise ConfigError(f"{name} plays one actor per simulation: env.num_envs="
                              f"{self.env.num_envs} makes no population (2 or more)")
        if algo.population.gradient_actors > self.env.num_envs:
            raise ConfigError(f"algo.population.gradient_actors={algo.population.gradient_actors}"
                              f" is more actors than the population's env.num_envs="
                              f"{self.env.num_envs}")
        if algo.loss.n_steps > 1:
            raise ConfigError(f"algo.loss.n_steps={algo.loss.n_steps}: {name} stores its "
                              "actors' episodes as played, with one-step targets (n_steps=1)")
        if algo.eval.deployed_policy != "actor":
            raise ConfigError(f"algo.eval.deployed_policy={algo.eval.deployed_policy!r}: "
                              f"{name} deploys its search's actor ('actor')")
        for flag, on in (("algo.jump_start", algo.jump_start.enabled),
                         ("algo.demonstrations", algo.demonstrations.enabled),
                         ("algo.design.learn", algo.design.learn)):
            if on:
                raise ConfigError(f"{flag} works on TD3's one actor; {name} collects and "
                                  "updates with its population")

    def _check_device(self) -> None:
        """The CPU, or a CUDA GPU that is present: fail here, naming the value, not mid-run."""
        import torch

        try:
            device = torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ConfigError(f"device={self.device!r} is not a torch device ('cpu', 'cuda', "
                              "'cuda:1')") from err
        if device.type not in ("cpu", "cuda"):
            raise ConfigError(f"device={self.device!r}: training runs on 'cpu' or 'cuda'")
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"device={self.device!r} but no CUDA device is available")
        if device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count():
            raise ConfigError(f"device={self.device!r} but only {torch.cuda.device_count()} "
                              "CUDA device(s) are available")
