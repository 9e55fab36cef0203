"""The training config's schema: one dataclass per section, registered in Hydra's ConfigStore.

Every section has one shape whatever the group choice (``mbae=off`` is ``mbae.enabled=false`` with the
same keys), so arms of a sweep share their overrides. The types are enforced by OmegaConf when the
config is composed; the ranges and the allowed choices are declared here, next to each default, and
checked by :func:`~torchrl_mbae.pipeline.config.checks.check_schema`. The choices are :mod:`torchrl_mbae.choices`'s, which the components that take them
read too.

A config key is one field: ``name: type = key(default, rule)``, with a short "why" comment above it;
the rule is its range or its choices (docs/guide.md, "How to add a config key / a learner").
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore

from torchrl_mbae.choices import (
    ACTIVATIONS,
    COLLECTOR_KINDS,
    ENV_BACKENDS,
    EXPLORATION_GATES,
    LOGGER_BACKENDS,
    MBAE_SCHEDULES,
    MEAN_OUTPUTS,
    NORMALIZATIONS,
    START_FROM,
    STEP_SCALES,
    TEMPERATURE_SCHEDULES,
    WANDB_MODES,
    WORLD_MODELS,
)
from torchrl_mbae.pipeline.config.learners import ALGO_SCHEMAS, AlgoConfig
from torchrl_mbae.pipeline.config.preflight import device_problem, serial_port_problem
from torchrl_mbae.pipeline.config.rules import (
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    UNIT,
    Bounds,
    OneOf,
    Range,
    Sizes,
    key,
)

__all__ = [
    "TrainConfig", "section_schema", "register_schema", "EVAL_MAX_NUM_ENVS", "SCHEMA_NAME", "ALGO_SCHEMA_GROUP",
]

SCHEMA_NAME = "train_schema"
# the ConfigStore group of the learners' algo sections
ALGO_SCHEMA_GROUP = "algo_schema"
# eval.num_envs defaults to min(eval.episodes, this): one batched round of episodes, within reason
EVAL_MAX_NUM_ENVS = 50


def _section(cls: type) -> Any:
    return field(default_factory=cls)


@dataclass
class PresetConfig:
    """The preset (``preset=<name>``, ``conf/preset/<name>.yaml``): the env and the learners it is for, which
    composing checks."""

    # its file's name; none: no preset, the schema's, the learner's and the env's defaults alone
    name: str = key("none")
    # the env it is for (null: any)
    env: Optional[str] = key(None)
    # the learners it is for (null: any)
    algos: Optional[List[str]] = key(None, optional=True)


@dataclass
class EnvConfig:
    """The environment (each ``conf/env/<name>.yaml`` fills it in; see docs/environments.md)."""

    # the env's name (set by its conf/env file)
    name: str = key()
    # how it is built: the pure-torch particle world, a gymnasium id, or a dm_control domain and task
    backend: str = key(rule=OneOf(ENV_BACKENDS))
    # gym: the gymnasium id
    id: Optional[str] = key(None)
    # dmc: the dm_control domain and task
    domain: Optional[str] = key(None)
    task: Optional[str] = key(None)
    # passed to the env's constructor
    kwargs: Dict[str, Any] = field(default_factory=dict)
    # episodes truncate here (StepCounter)
    max_episode_steps: int = key(rule=POSITIVE_INT)
    # an ObservationNorm, its statistics measured over obs_norm_init_steps random steps
    obs_norm: bool = key(True)
    obs_norm_init_steps: int = key(2_000, POSITIVE_INT)
    # [low, high]: the ObservationNorm maps these given bounds (every dimension) to [-1, 1] instead of
    # measuring statistics (the reference's state_normalization "given" with its state_bounds)
    state_bounds: Optional[List[float]] = key(None, Bounds(), optional=True)
    # several envs in a ParallelEnv (a process each) instead of in this process (gym: one gymnasium
    # vector env; dmc: a SerialEnv)
    parallel: bool = key(False)
    # particle: the dimension, the walls, and whether the position is appended to the observation
    # (not the paper's state; makes the walls observable)
    n_dims: int = key(10, POSITIVE_INT)
    obstacles: bool = key(True)
    observe_position: bool = key(False)
    # membrane hardware: the serial port, the camera and the tracker calibration (conf/env/membrane_hw_target.yaml)
    port: Optional[str] = key(None, serial_port_problem, optional=True)
    camera: Optional[str] = key(None)
    calibration: Optional[str] = key(None)


@dataclass
class ExplorationConfig:
    """When the actor explores. ``always``: every collected action is the policy's Gaussian sample.
    ``temperature``: with probability τ the sample, otherwise the policy mean (the reference code;
    TemperatureGateModule, which writes the bool ``exploratory`` into the replay buffer), with
    τ = clamp((1 - log(1 + k/K))^c, τ_min, 1) after k frames (``schedule=log``), or
    τ = clamp(initial_temperature / ln(⌊k / round_frames⌋ + 2), τ_min, 1) (``schedule=inverse_log``,
    what the reference code ran when a settings file named no schedule)."""

    # always: every action is the policy's sample; temperature: the sample with probability τ, else the mean
    gate: str = key("always", OneOf(EXPLORATION_GATES))
    # how τ anneals (the class docstring above has both formulas)
    schedule: str = key("log", OneOf(TEMPERATURE_SCHEDULES))
    # log only: c, and τ's floor τ_min (the reference's initial_temperature and min_epsilon)
    temperature_exponent: float = key(3.0, POSITIVE)
    temperature_min: float = key(0.35, UNIT)
    # K, in frames (null: the whole run); log only
    annealing_num_steps: Optional[int] = key(None, POSITIVE_INT, optional=True)
    # inverse_log only: the numerator, and the frames of one of the reference code's training rounds
    initial_temperature: float = key(1.25, POSITIVE)
    round_frames: int = key(1000, POSITIVE_INT)


@dataclass
class MBAEConfig:
    """Model-Based Action Exploration (docs/design.md, "MBAE, precisely"): with probability ``p``, the policy's action is
    moved along the gradient of V(world_model(s, a)) with respect to a. Ignored when ``enabled`` is false."""

    # MBAE, its world and reward models and DYNA on (false: the learner alone; p=0 keeps the models and DYNA)
    enabled: bool = key(True)
    # the probability, per action (of the exploring ones with mbae.gated), that MBAE moves it
    p: float = key(0.25, UNIT)
    # step size, annealed linearly over annealing_num_steps frames (null: the whole run)
    action_lr_init: float = key(1.0, NON_NEGATIVE)
    action_lr_end: float = key(0.1, NON_NEGATIVE)
    annealing_num_steps: Optional[int] = key(None, POSITIVE_INT, optional=True)
    # linear | temperature: action_lr_init · τ, with the exploration section's τ, the one the gate follows
    # (the reference code's)
    schedule: str = key("linear", OneOf(MBAE_SCHEDULES))
    # a trust region: each component of the step at most max_step units of its scale (null: unbounded)
    max_step: Optional[float] = key(None, POSITIVE, optional=True)
    # how the action gradient is normalised
    normalize: str = key("std", OneOf(NORMALIZATIONS))
    # multiply the step by |N(0, 1)|, one per sample ("positive Gaussian noise on the length")
    random_length: bool = key(True)
    # world-model draws the gradient is averaged over
    num_samples: int = key(1, POSITIVE_INT)
    # the delta is computed at the policy's sample or at its mean
    start_from: str = key("sample", OneOf(START_FROM))
    # the step is in units of the policy's std (the reference code) or of the action half-range
    step_scale: str = key("policy_std", OneOf(STEP_SCALES))
    # g = (1 - γ)·∂R/∂a + γ·∂V(s')/∂a with a learned reward model R(s, a)
    use_reward_model: bool = key(False)
    # differentiate the target value network instead of the online one (a reference-code option)
    value_use_target: bool = key(False)
    # MBAE chooses only among the actions the exploration gate let explore (needs exploration.gate=temperature):
    # p is then the share of the exploring actions that MBAE sets (the reference's model_based_action_omega)
    gated: bool = key(False)
    # compute MBAE's step in one torch.compile'd graph (compiles for tens of seconds at the start;
    # TORCHINDUCTOR_CACHE_DIR keeps the result for later runs); see docs/results.md, Speed
    compile: bool = key(False)


@dataclass
class WorldModelConfig:
    """The world model MBAE differentiates (docs/design.md, "Learning"); read only with ``mbae.enabled``.

    ``gan`` is SMBAE's conditional GAN G(s, a, η) with a least-squares discriminator D(s, a, s');
    ``mse`` is s' = s + f(s, a) trained by MSE, which ignores the ``gan``-only keys."""

    # gan: the cGAN generator (SMBAE); mse: a deterministic model
    type: str = key("gan", OneOf(WORLD_MODELS))
    # DenseNet-style MLP: every layer sees the inputs and all earlier layers' outputs
    hidden: List[int] = key([128, 128, 128], Sizes())
    # on the inputs, the inner layers and before the output (the paper: less bias in the action gradient)
    dropout: float = key(0.1, Range(0, 1, open_high=True))
    # Adam's learning rate of the world model
    lr: float = key(1.0e-3, POSITIVE)
    # a world-model (and reward-model) step every `every` agent updates, on `batch_size` replay
    # rows (null: replay_buffer.batch_size); every=2 batch_size=64 sees as many transitions per
    # frame as 1 and 32, in half the steps
    every: int = key(1, POSITIVE_INT)
    batch_size: Optional[int] = key(None, POSITIVE_INT, optional=True)
    # agent updates start only after this many frames; the world model trains from the start
    pretrain_frames: int = key(0, NON_NEGATIVE_INT)
    # gan only: the noise size, the discriminator, and generator loss = mse_coeff·MSE +
    # adversarial_coeff·(D(ŝ') - 1)² (reference code: λ ≈ 0.1)
    noise_dim: int = key(8, POSITIVE_INT)
    discriminator_hidden: List[int] = key([128, 128], Sizes())
    discriminator_lr: float = key(1.0e-3, POSITIVE)
    mse_coeff: float = key(1.0, NON_NEGATIVE)
    adversarial_coeff: float = key(0.1, NON_NEGATIVE)
    # reward model R(s, a), used with mbae.use_reward_model
    reward_hidden: List[int] = key([128, 128], Sizes())
    reward_lr: float = key(1.0e-3, POSITIVE)


@dataclass
class DynaConfig:
    """DYNA (docs/design.md, "Learning"): an extra critic step on world-model next states, towards the critic's own
    target network; only with ``mbae.enabled``."""

    # every `every` agent updates (the reference code: 5); 0 turns it off
    every: int = key(5, NON_NEGATIVE_INT)
    # its critic step's learning rate (the reference code: 1e-4); by default the critic's
    lr: float = key("${optim.value_lr}", POSITIVE)


@dataclass
class CollectorConfig:
    # the run's budget, in env frames
    total_frames: int = key(300_000, POSITIVE_INT)
    # frames per collected batch (over all envs); updates run after each
    frames_per_batch: int = key(1_000, POSITIVE_INT)
    # envs stepped together (per collector worker)
    num_envs: int = key(10, POSITIVE_INT)
    # uniformly random actions before the policy takes over
    init_random_frames: int = key(5_000, NON_NEGATIVE_INT)
    # TorchRL's collector: one process, worker processes in step or asynchronous, or Ray actors
    # (torchrl_mbae/pipeline/collector.py); a robot that must not pause for updates: multi_async
    kind: str = key("single", OneOf(COLLECTOR_KINDS))
    # processes (or Ray actors) stepping collector.num_envs envs each; 1 with kind=single
    num_workers: int = key(1, POSITIVE_INT)


@dataclass
class ReplayBufferConfig:
    # rows the replay buffer keeps (the oldest go first)
    size: int = key(100_000, POSITIVE_INT)
    # rows per update
    batch_size: int = key(256, POSITIVE_INT)
    # write every collected batch to <run dir>/transitions/ as it arrives (for robots: nothing
    # collected is lost if the session dies); checkpoints then point at the log instead of holding
    # the buffer, and resume rebuilds the buffer from it
    transition_log: bool = key(False)
    # [low, high]: sampled batches get their reward mapped from these bounds to [-1, 1] (the
    # reference's reward_bounds); the stored data, the logs and the returns keep the env's reward
    reward_bounds: Optional[List[float]] = key(None, Bounds(), optional=True)
    # the bounds follow the rewards stored: running mean ± 2 std of every reward stored so far, per
    # seed, read through the bounds of the moment (the reference's keep_running_mean_std_for_scaling);
    # reward_bounds, if given, are the bounds until the statistics exist
    running_reward_bounds: bool = key(False)
    # with reward_bounds or running_reward_bounds: also multiply by 1 - algo.gamma, as the
    # reference's replay memory did
    reward_discount_scale: bool = key(False)


@dataclass
class OptimConfig:
    # gradient steps per collected frame (the reference code: one per 8 env steps)
    utd_ratio: float = key(0.125, NON_NEGATIVE)
    # Adam's learning rates of the actor and of the value (or Q) networks, and its weight decay
    actor_lr: float = key(1.0e-4, POSITIVE)
    value_lr: float = key(1.0e-3, POSITIVE)
    weight_decay: float = key(0.0, NON_NEGATIVE)
    # max gradient norm, null for none
    grad_clip: Optional[float] = key(None, POSITIVE, optional=True)


@dataclass
class NetworkConfig:
    # the hidden layer sizes of the actor and of the value (or Q) networks
    actor_hidden: List[int] = key([128, 64], Sizes())
    value_hidden: List[int] = key([128, 64], Sizes())
    # their activation
    activation: str = key("relu", OneOf(ACTIVATIONS))
    # the policy mean's last layer: tanh (squashed into the action bounds) or linear (the reference's
    # last_policy_layer_activation_type; the executed action is clipped into the bounds)
    actor_mean_output: str = key("tanh", OneOf(MEAN_OUTPUTS))


@dataclass
class EvalConfig:
    # evaluate every this many frames (0: only at the start and the end)
    every_frames: int = key(20_000, NON_NEGATIVE_INT)
    # deterministic episodes per evaluation
    episodes: int = key(10, POSITIVE_INT)
    # parallel eval envs, at most `episodes`; by default min(episodes, EVAL_MAX_NUM_ENVS)
    num_envs: int = key(f"${{min:${{eval.episodes}},{EVAL_MAX_NUM_ENVS}}}", POSITIVE_INT)
    # over env.kwargs for the evaluation envs alone: a training-only curriculum or reward, evaluated on the
    # task's own (e.g. +env.kwargs.start_offset=2.0 +eval.env_kwargs.start_offset=null)
    env_kwargs: Dict[str, Any] = field(default_factory=dict)


@dataclass
class CheckpointConfig:
    # write checkpoints/last.pt every this many frames (0: only at the end and on a stop)
    every_frames: int = key(50_000, NON_NEGATIVE_INT)


@dataclass
class LoggerConfig:
    """Where scalars go: CSV files under <run dir>/logs/scalars/, TensorBoard event files or W&B."""

    # where scalars go
    backend: str = key("csv", OneOf(LOGGER_BACKENDS))
    # the folder inside the run directory they go to
    exp_name: str = key("logs")
    # wandb only; offline by default (`wandb sync` later)
    project: str = key("torchrl-mbae")
    mode: str = key("offline", OneOf(WANDB_MODES))


@dataclass
class GuardConfig:
    """The divergence guard (docs/guide.md, "Reliability"); every update's losses are checked always."""

    # check every parameter for NaN and inf every this many updates (0: never)
    check_params_every: int = key(100, NON_NEGATIVE_INT)
    # warn when the actor loss has been exactly 0 for this many updates in a row (0: never)
    collapse_updates: int = key(500, NON_NEGATIVE_INT)


@dataclass
class TrainConfig:
    """The whole training config. ``python train.py --cfg job`` prints it composed."""

    # every RNG (torch, numpy, python, the envs) starts from it; the eval env from seed + 10000
    seed: int = key(0, NON_NEGATIVE_INT)
    # where the networks and the replay buffer live
    device: str = key("cpu", device_problem)
    # a run directory (or its checkpoint file) to continue from: modules, optimisers, replay buffer,
    # frame counter, annealing and RNG state are restored; the config is the one given now
    resume: Optional[str] = key(None)
    # a checkpoint (or run directory) whose trained modules and observation statistics initialise this
    # run; optimisers, replay buffer and counters start fresh (sim-to-real transfer)
    init_from: Optional[str] = key(None)
    # resume even where the config differs from the checkpoint's outside the keys a resume may change
    resume_force: bool = key(False)
    # a tqdm bar of frames, training return and last evaluation
    progress_bar: bool = key(True)
    # torch intra-op threads; small nets run fastest on one thread
    num_threads: int = key(1, POSITIVE_INT)
    # independent agents trained in lockstep in this one process, seeds seed ... seed + num_seeds - 1, their
    # networks stacked and their updates batched (docs/guide.md); each logs under <run dir>/seed_<k>/
    num_seeds: int = key(1, POSITIVE_INT)
    preset: PresetConfig = _section(PresetConfig)
    env: EnvConfig = _section(EnvConfig)
    algo: AlgoConfig = _section(AlgoConfig)
    exploration: ExplorationConfig = _section(ExplorationConfig)
    mbae: MBAEConfig = _section(MBAEConfig)
    world_model: WorldModelConfig = _section(WorldModelConfig)
    dyna: DynaConfig = _section(DynaConfig)
    collector: CollectorConfig = _section(CollectorConfig)
    replay_buffer: ReplayBufferConfig = _section(ReplayBufferConfig)
    optim: OptimConfig = _section(OptimConfig)
    network: NetworkConfig = _section(NetworkConfig)
    eval: EvalConfig = _section(EvalConfig)
    checkpoint: CheckpointConfig = _section(CheckpointConfig)
    logger: LoggerConfig = _section(LoggerConfig)
    guard: GuardConfig = _section(GuardConfig)


def _section_type(schema_field) -> type | None:
    """The dataclass of a section field (whose default factory is the section's class)."""
    factory = schema_field.default_factory
    return factory if isinstance(factory, type) and is_dataclass(factory) else None


def section_schema(path: Sequence[str], schema: type = TrainConfig) -> type | None:
    """The dataclass of the section at ``path`` (``[]`` is the whole config), or ``None``.

    Examples:
        >>> section_schema(["mbae"]).__name__, section_schema(["mbae", "p"])
        ('MBAEConfig', None)
    """
    for name in path:
        schema_field = next((f for f in fields(schema) if f.name == name), None)
        schema = _section_type(schema_field) if schema_field is not None else None
        if schema is None:
            return None
    return schema


def register_schema() -> None:
    """Stores :class:`TrainConfig` as ``train_schema``, which ``conf/config.yaml`` starts from, and each learner's
    algo section as ``algo_schema/<learner>``, which its ``conf/algo/<learner>.yaml`` selects."""
    store = ConfigStore.instance()
    store.store(name=SCHEMA_NAME, node=TrainConfig)
    for learner, schema in ALGO_SCHEMAS.items():
        store.store(group=ALGO_SCHEMA_GROUP, name=learner, node=schema)

