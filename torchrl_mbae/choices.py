"""The allowed values of every option that names a choice, for the components that take them and for the config.

This module imports nothing, so that the config schema (``torchrl_mbae.pipeline.config``) reads the
choices without importing torch. A component checks its argument against the tuple here; a builder
that maps a name to an object (a learner to its builder, an activation to its class) keeps that
mapping, and a test checks that its names are these.

Examples:
    >>> from torchrl_mbae import choices
    >>> choices.LEARNERS
    ('cacla', 'cacla_on_policy', 'ppo', 'sac', 'td3')
"""
from __future__ import annotations

__all__ = [
    "LEARNERS",
    "CACLA_WEIGHTINGS",
    "LOSS_FUNCTIONS",
    "TARGET_UPDATES",
    "ACTIVATIONS",
    "MEAN_OUTPUTS",
    "EXPLORATION_GATES",
    "TEMPERATURE_SCHEDULES",
    "MBAE_SCHEDULES",
    "NORMALIZATIONS",
    "START_FROM",
    "STEP_SCALES",
    "WORLD_MODELS",
    "COLLECTOR_KINDS",
    "ENV_BACKENDS",
    "LOGGER_BACKENDS",
    "WANDB_MODES",
]

# the learners (conf/algo/<name>.yaml; torchrl_mbae.pipeline.builders.LEARNERS builds each)
LEARNERS = ("cacla", "cacla_on_policy", "ppo", "sac", "td3")
# CACLA's actor weighting: classic (none), by the TD error (td), CACLA+Var (var)
CACLA_WEIGHTINGS = ("none", "td", "var")
# the distance a loss takes between its prediction and its target
LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")
# hard: copy every target_update_interval updates; soft: Polyak averaging with tau
TARGET_UPDATES = ("hard", "soft")
# the networks' activations (torchrl_mbae.pipeline.builders.common.ACTIVATIONS maps them to classes)
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu")
# the Gaussian policy mean's last layer: squashed into the action bounds, or linear with the action clipped
MEAN_OUTPUTS = ("tanh", "linear")
# always: every action is the policy's sample; temperature: the sample with probability τ, else the mean
EXPLORATION_GATES = ("always", "temperature")
# τ's schedules: the reference code's annealing_schedule "log", and what it ran when a settings file named none
TEMPERATURE_SCHEDULES = ("log", "inverse_log")
# MBAE's step size: annealed linearly, or by the reference code's τ
MBAE_SCHEDULES = ("linear", "temperature")
# how MBAE normalises the action gradient: by its elements' std (the reference code), to unit length, or not
NORMALIZATIONS = ("std", "l2", "none")
# where MBAE's step starts: the policy's sample or its mean
START_FROM = ("sample", "mean")
# MBAE's step in units of the policy's std (the reference code) or of the action half-range
STEP_SCALES = ("policy_std", "range")
# gan: SMBAE's conditional GAN with a discriminator; mse: a deterministic model trained by MSE
WORLD_MODELS = ("gan", "mse")
# TorchRL's collectors: one process, worker processes in step or asynchronous, or Ray actors
COLLECTOR_KINDS = ("single", "multi_sync", "multi_async", "ray")
# particle: the batched torch particle world; gym: a gymnasium id (the project's envs included); dmc: dm_control
ENV_BACKENDS = ("particle", "gym", "dmc")
# csv needs nothing; tensorboard and wandb need their package (the [tensorboard], [wandb] extras)
LOGGER_BACKENDS = ("csv", "tensorboard", "wandb")
# W&B's mode: offline (`wandb sync` later) or online
WANDB_MODES = ("offline", "online")
