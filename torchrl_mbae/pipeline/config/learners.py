"""The ``algo`` section: the keys every learner has, and one dataclass per learner that adds its own.

``algo=<name>`` (``conf/algo/<name>.yaml``) selects the learner's dataclass, stored in Hydra's
ConfigStore as ``algo_schema/<name>``, so that a key of another learner is an error rather than ignored.
The defaults are the learner's: CACLA's are the paper's reference code's (docs/design.md, "Learning"),
the others' TorchRL's sota-implementations'.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from torchrl_mbae.choices import CACLA_WEIGHTINGS, LEARNERS, LOSS_FUNCTIONS, TARGET_UPDATES
from torchrl_mbae.pipeline.config.rules import NON_NEGATIVE, POSITIVE, POSITIVE_INT, UNIT, OneOf, Range, key

__all__ = [
    "AlgoConfig",
    "CACLAConfig",
    "CACLAOnPolicyConfig",
    "PPOConfig",
    "SACConfig",
    "TD3Config",
    "ALGO_SCHEMAS",
    "learner_of",
    "learners_with",
]


@dataclass
class AlgoConfig:
    """The learner (``algo=<name>``, ``conf/algo/<name>.yaml``): the keys every learner has."""

    # the learner; its conf/algo/<name>.yaml selects its schema, which sets it
    name: str = key(rule=OneOf(LEARNERS))
    # the discount (the reference code used 0.8 on the particle world)
    gamma: float = key(0.99, UNIT)
    # the distance of the critic's loss (and of CACLA's actor mean to the action taken)
    loss_function: str = key("l2", OneOf(LOSS_FUNCTIONS))


@dataclass
class GaussianActorConfig(AlgoConfig):
    """The Gaussian policy of CACLA and PPO."""

    # the exploration std, as a fraction of the action half-range
    std: float = key(0.2, POSITIVE)
    # whether the actor learns its std (CACLA keeps it fixed, as the reference did)
    learn_std: bool = key(False)


@dataclass
class CACLALossConfig(GaussianActorConfig):
    """CACLA's actor update (``CACLALoss``), off- and on-policy."""

    # none | td | var (classic CACLA, δ-weighted, CACLA+Var)
    weighting: str = key("none", OneOf(CACLA_WEIGHTINGS))
    # CACLA+Var: the rate of the running variance of δ
    var_beta: float = key(0.001, Range(0, 1, open_low=True, open_high=True))
    # weighting=td only: δ divided by its batch std (the reference sets it, its A_CACLA never reads it)
    normalize_advantage: bool = key(False)
    # the actor trains only on the rows whose action explored (the reference's A_CACLA always does)
    actor_exploratory_only: bool = key(False)
    # MBAE's, the Gaussian and the greedy rows train the actor by their shares of the batch, not by how
    # many pass δ > 0 or how large their δ is: a critic optimistic about MBAE's actions cannot let them
    # dominate the actor's update (not in the reference)
    balance_row_groups: bool = key(False)
    # a second critic, initialised independently, scores the actions for the actor; the first (which MBAE
    # and DYNA climb) trains as before, so MBAE's choice of actions does not bias the δ that trains the
    # actor towards them (double Q-learning's decoupling; not in the reference)
    decoupled_scoring: bool = key(False)


@dataclass
class CACLAConfig(CACLALossConfig):
    """CACLA (van Hasselt & Wiering), off-policy, from the replay buffer, with a target value network."""

    name: str = key("cacla", OneOf(LEARNERS))
    # hard: copy every target_update_interval updates (reference: 200-500); soft: Polyak with tau
    target_update: str = key("hard", OneOf(TARGET_UPDATES))
    target_update_interval: int = key(250, POSITIVE_INT)
    tau: float = key(0.005, Range(0, 1, open_low=True))


@dataclass
class CACLAOnPolicyConfig(CACLALossConfig):
    """On-policy CACLA (the paper's appendix): CACLALoss on each collected batch, with TD(λ) advantages."""

    name: str = key("cacla_on_policy", OneOf(LEARNERS))
    # TD(λ)'s λ (on a collector's trajectories, GAE's), and the full-batch steps on each collected batch
    gae_lambda: float = key(0.95, UNIT)
    num_epochs: int = key(10, POSITIVE_INT)


@dataclass
class PPOConfig(GaussianActorConfig):
    """PPO with TorchRL's ClipPPOLoss and GAE; TorchRL's sota-implementations/ppo/config_mujoco.yaml."""

    name: str = key("ppo", OneOf(LEARNERS))
    # the initial std (a fraction of the action half-range), learned, state-independent
    std: float = key(1.0, POSITIVE)
    learn_std: bool = key(True)
    # GAE's λ, the passes over each collected batch, and their minibatches
    gae_lambda: float = key(0.95, UNIT)
    num_epochs: int = key(10, POSITIVE_INT)
    minibatch_size: int = key(64, POSITIVE_INT)
    # the ratio's clip range and the critic and entropy terms' weights
    clip_epsilon: float = key(0.2, Range(0, 1, open_low=True))
    critic_coeff: float = key(0.25, NON_NEGATIVE)
    entropy_coeff: float = key(0.0, NON_NEGATIVE)


@dataclass
class TD3Config(AlgoConfig):
    """TD3 with TorchRL's TD3Loss; TorchRL's sota-implementations/td3/config.yaml."""

    name: str = key("td3", OneOf(LEARNERS))
    # AdditiveGaussianModule's std, absolute (td3/utils.py's 0.1; the action bounds here are [-1, 1])
    std: float = key(0.1, POSITIVE)
    # Polyak averaging of the target networks (sota's target_update_polyak: 0.995)
    tau: float = key(0.005, Range(0, 1, open_low=True))
    # target policy smoothing noise and its clip, actor/target updates every policy_update_delay updates
    policy_noise: float = key(0.2, NON_NEGATIVE)
    noise_clip: float = key(0.5, NON_NEGATIVE)
    policy_update_delay: int = key(2, POSITIVE_INT)


@dataclass
class SACConfig(AlgoConfig):
    """SAC with TorchRL's SACLoss; TorchRL's sota-implementations/sac/config.yaml."""

    name: str = key("sac", OneOf(LEARNERS))
    # Polyak averaging of the target networks (sota's target_update_polyak: 0.995)
    tau: float = key(0.005, Range(0, 1, open_low=True))
    # the initial entropy temperature (learned towards the target entropy -action_dim)
    alpha_init: float = key(1.0, POSITIVE)


# each learner's algo section, in the order of torchrl_mbae.choices.LEARNERS
ALGO_SCHEMAS: dict[str, type[AlgoConfig]] = {
    "cacla": CACLAConfig,
    "cacla_on_policy": CACLAOnPolicyConfig,
    "ppo": PPOConfig,
    "sac": SACConfig,
    "td3": TD3Config,
}


def learner_of(schema: type) -> str | None:
    """The learner whose algo section ``schema`` is, or ``None``.

    Examples:
        >>> learner_of(TD3Config), learner_of(AlgoConfig)
        ('td3', None)
    """
    return next((name for name, learner_schema in ALGO_SCHEMAS.items() if learner_schema is schema), None)


def learners_with(key_name: str) -> list[str]:
    """The learners whose algo section has ``key_name``.

    Examples:
        >>> learners_with("tau"), learners_with("policy_noise")
        (['cacla', 'sac', 'td3'], ['td3'])
    """
    return [name for name, schema in ALGO_SCHEMAS.items() if key_name in {f.name for f in fields(schema)}]
