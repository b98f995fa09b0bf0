"""The learner's schema (TD3 and its recipe, grouped by idea as TorchRL's sota-implementations
config: ``algo.collector``, ``algo.replay_buffer``, ``algo.optim``, ``algo.loss``,
``algo.network``, ``algo.exploration``, ``algo.eval``) and the scripted jump's. The flat layout
these groups replaced, which checkpoints and run dirs written before them keep: flat_algo.py."""

from __future__ import annotations

from dataclasses import dataclass, field

from hydraulic_hop.config.codesign import CoDesignConfig
from hydraulic_hop.config.guide import DemonstrationsConfig, JumpStartConfig
from hydraulic_hop.config.population import PopulationConfig
from hydraulic_hop.validation import ConfigError, check_choice, check_range


@dataclass
class ScriptedJumpConfig:
    """Paper A's stance (push) and swing (flight) formulas as a jump; see scripted.py."""

    push_time: float = 0.15  # s
    push_depth: float = -0.66  # m, foot z relative to the hip at the end of the push
    push_x: float = 0.0  # m, foot x relative to the hip at the end of the push (< 0: forward jump)
    swing_time: float = 0.30  # s
    swing_peak: float = -0.40  # m, z_p: the retracted foot in flight
    landing_x: float = 0.0  # m
    landing_z: float = -0.55  # m
    # The formulas are sampled at every decision's end, so the jump runs at its own decision
    # period in place of the task's (the leg tasks' 0.25 s for TD3 would miss a 0.15 s push);
    # the episode keeps the task's time limit (learn/scripted.py, scripted_task_config).
    decision_period: float = 0.05  # s
    # Aim (beyond paper A): the formulas alone jump where their constants send them (0.73 m
    # for any target). Aimed, the run first searches push_depth and push_x over these ranges
    # (an aim_grid x aim_grid grid, then a pattern search that halves its step aim_refinements
    # times) for the simulated jump closest to the task's target: apex h, and a landing at d
    # (leg_distance) or where the foot took off (leg_jump). false: the formulas as given.
    aim: bool = True
    aim_push_depth: list[float] = field(default_factory=lambda: [-0.7, -0.5])  # m
    aim_push_x: list[float] = field(default_factory=lambda: [-0.4, 0.1])  # m
    aim_grid: int = 11
    aim_refinements: int = 6

    def __post_init__(self) -> None:
        check_range("algo.scripted.decision_period", self.decision_period, 0.0, 1.0,
                    low_open=True)
        check_range("algo.scripted.push_time", self.push_time, 0.0, 2.0, low_open=True)
        check_range("algo.scripted.swing_time", self.swing_time, 0.0, 2.0, low_open=True)
        for name in ("push_depth", "swing_peak", "landing_z"):
            check_range(f"algo.scripted.{name}", getattr(self, name), -0.7, -0.3)
        for name, (low, high) in (("aim_push_depth", (-0.7, -0.3)), ("aim_push_x", (-0.7, 0.7))):
            span = getattr(self, name)
            if len(span) != 2 or not low <= span[0] < span[1] <= high:
                raise ConfigError(f"algo.scripted.{name}={span} must be [low, high] with "
                                  f"{low} <= low < high <= {high}")
        check_range("algo.scripted.aim_grid", self.aim_grid, 2, 50)
        check_range("algo.scripted.aim_refinements", self.aim_refinements, 0, 30)


ALGORITHMS = ("td3", "cemrl", "pga_me", "scripted")  # algo.name
POPULATION_LEARNERS = ("cemrl", "pga_me")  # config/population.py
RESULTS = ("last", "best")  # algo.eval.result
# algo.eval.deployed_policy; evaluate's deployed=
DEPLOYED_POLICIES = ("actor", "target", "average")
EXPLORATIONS = ("gaussian", "ez_greedy")  # algo.exploration.kind


@dataclass
class CollectorConfig:
    """What is collected, and when learning starts."""

    total_frames: int = 20_000  # a few minutes on a 2-core CPU
    frames_per_batch: int = 100  # env steps collected between rounds of updates
    init_random_frames: int = 2_000  # random actions before learning starts

    def __post_init__(self) -> None:
        for name in ("total_frames", "frames_per_batch"):
            check_range(f"algo.collector.{name}", getattr(self, name), 1, 10**9)
        check_range("algo.collector.init_random_frames", self.init_random_frames, 0, 10**9)


@dataclass
class ReplayBufferConfig:
    size: int = 500_000  # transitions (never more than the run's total_frames: train.py)

    def __post_init__(self) -> None:
        check_range("algo.replay_buffer.size", self.size, 1, 10**9)


@dataclass
class OptimConfig:
    """The gradient steps: how many, on how large a batch, at which learning rates."""

    batch_size: int = 100
    updates_per_batch: int = 100  # gradient steps per collected batch (update-to-data 1)
    # 3e-4, not the papers' 1e-3, which froze the pogo actor in tanh saturation
    actor_lr: float = 3e-4
    critic_lr: float = 1e-3

    def __post_init__(self) -> None:
        check_range("algo.optim.batch_size", self.batch_size, 1, 10**9)
        check_range("algo.optim.updates_per_batch", self.updates_per_batch, 0, 10**6)
        for name in ("actor_lr", "critic_lr"):
            check_range(f"algo.optim.{name}", getattr(self, name), 0.0, 1.0, low_open=True)


@dataclass
class LossConfig:
    """TD3's loss and target networks, and what this project adds to the actor's loss."""

    gamma: float = 0.99
    # Soft target update; 0.02, not the papers' 0.005: a one-step critic learns a state's value
    # only as fast as its target networks follow, and most of the stutter's return comes in its
    # second jump, 30-60 steps after the start; at 0.005 the critic's lagging values led most
    # stutter runs back to a lower jump whose value had arrived (analysis/value_lag).
    tau: float = 0.02
    policy_delay: int = 2
    target_policy_noise: float = 0.2
    target_noise_clip: float = 0.5
    # Critic targets over n steps of collected rewards, bootstrapped with gamma^n (TorchRL's
    # MultiStep); 1: TD3's one-step target.
    n_steps: int = 1
    # Weight of mean(pre-tanh activation^2) added to the actor loss. While the critic is still
    # flat, Adam walks the actor into tanh saturation, where its gradient vanishes for good;
    # this keeps it out (0: the papers' plain TD3).
    actor_preactivation_penalty: float = 0.001
    # Action search (beyond TD3): at each actor step, the best of this many uniform random
    # actions per state under Q_1 pulls the actor toward it where it beats the actor's own
    # action (agent.py): the critic can rate the counter-movement best while the actor sits at
    # a local maximum of Q. 0: TD3's actor loss alone. The weight scales that pull.
    action_search_samples: int = 16
    action_search_weight: float = 1.0

    def __post_init__(self) -> None:
        check_range("algo.loss.policy_delay", self.policy_delay, 1, 10**9)
        check_range("algo.loss.gamma", self.gamma, 0.0, 1.0, high_open=True)
        check_range("algo.loss.tau", self.tau, 0.0, 1.0, low_open=True)
        check_range("algo.loss.action_search_samples", self.action_search_samples, 0, 10**4)
        check_range("algo.loss.n_steps", self.n_steps, 1, 1000)
        for name in ("target_policy_noise", "target_noise_clip", "actor_preactivation_penalty",
                     "action_search_weight"):
            check_range(f"algo.loss.{name}", getattr(self, name), 0.0, 10.0)


@dataclass
class NetworkConfig:
    hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])  # actor's and critics'

    def __post_init__(self) -> None:
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ConfigError(f"algo.network.hidden_sizes={self.hidden_sizes} must be positive "
                              "widths")


@dataclass
class ExplorationConfig:
    # "gaussian": the papers' i.i.d. noise and uniform random warm-up; "ez_greedy": Gaussian
    # noise, and with probability random_segment_probability per step a bang-bang random action
    # held for 1..hold_max steps (learn/exploration.py), the only exploration here that tries
    # the single jump's counter-movement
    kind: str = "ez_greedy"
    noise: float = 0.1  # std of Gaussian noise on the normalised action
    hold_max: int = 4  # used by kind=ez_greedy
    random_segment_probability: float = 0.1  # used by kind=ez_greedy

    def __post_init__(self) -> None:
        check_choice("algo.exploration.kind", self.kind, EXPLORATIONS)
        check_range("algo.exploration.random_segment_probability",
                    self.random_segment_probability, 0.0, 1.0)
        check_range("algo.exploration.hold_max", self.hold_max, 1, 10**6)
        check_range("algo.exploration.noise", self.noise, 0.0, 10.0)


@dataclass
class EvalConfig:
    """The deterministic evaluations: how often, which policy, which one is the result."""

    every_frames: int = 1_000
    episodes: int = 1
    # Which evaluation's policy is the run's result (its recording, the report's row, evaluate's
    # default checkpoint): "last", the final policy's; or "best", the policy of the evaluation
    # with the highest return (best_checkpoint.pt). From a fixed start the physics and the
    # deterministic policy are deterministic, so that evaluation is its policy's exact return,
    # not a lucky sample. leg_goal picks by its validation targets' return instead
    # (task.validation_grid).
    result: str = "best"
    # The policy that is evaluated, saved as the run's result and replayed by evaluate:
    # "actor", TD3's actor as trained, or "target", its Polyak average (the target actor,
    # algo.loss.tau): the same learning, without the last updates' jitter.
    # "average", a slower Polyak average of the actor: deployed_average_tau per actor update
    # (about 1/tau updates, against the target actor's 1/algo.loss.tau), saved in the checkpoint.
    deployed_policy: str = "actor"
    deployed_average_tau: float = 0.001  # read by deployed_policy=average only
    # A resume point (learn/resume.py) at every this-many evaluations; 0: none. Each one dumps
    # the whole preallocated replay storage (min(algo.replay_buffer.size,
    # algo.collector.total_frames) transitions).
    resume_every_evals: int = 1

    def __post_init__(self) -> None:
        check_choice("algo.eval.deployed_policy", self.deployed_policy, DEPLOYED_POLICIES)
        check_choice("algo.eval.result", self.result, RESULTS)
        for name in ("every_frames", "episodes"):
            check_range(f"algo.eval.{name}", getattr(self, name), 1, 10**9)
        check_range("algo.eval.deployed_average_tau", self.deployed_average_tau, 0.0, 1.0,
                    low_open=True)
        check_range("algo.eval.resume_every_evals", self.resume_every_evals, 0, 10**6)


@dataclass
class AlgoConfig:
    """TD3 and the default recipe, the pogo's: these defaults are what ``algo=td3`` (the
    default) trains; the presets in conf/algo/ say only what they change. Why each value is what
    it is: docs/how_the_recipes_were_found.md. Paper B's exact settings: ``algo=td3_paper_b``."""

    # "td3"; "cemrl" or "pga_me", a population of actors around TD3 (algo.population); or
    # "scripted": run the scripted jump, no learning
    name: str = "td3"
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    replay_buffer: ReplayBufferConfig = field(default_factory=ReplayBufferConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    scripted: ScriptedJumpConfig = field(default_factory=ScriptedJumpConfig)
    # Guided collection (pogo; config/guide.py): an optimizer's command plays each training
    # episode's first steps, fewer as the run goes on
    jump_start: JumpStartConfig = field(default_factory=JumpStartConfig)
    # Guided replay (pogo; config/guide.py): an optimizer's command's episode mixed into every
    # update's batch
    demonstrations: DemonstrationsConfig = field(default_factory=DemonstrationsConfig)
    # Learned co-design: the design distribution trained with the policy (config/codesign.py)
    design: CoDesignConfig = field(default_factory=CoDesignConfig)
    # The population learners' (algo.name=cemrl, pga_me; config/population.py)
    population: PopulationConfig = field(default_factory=PopulationConfig)

    def __post_init__(self) -> None:
        check_choice("algo.name", self.name, ALGORITHMS)
