"""TensorDict modules: actors, value networks, world models, the MBAE exploration module and what
puts it under other learners (a value from Q, the behaviour log-prob, action optimisation)."""

from torchrl_mbae.modules.action_delta import action_delta
from torchrl_mbae.modules.action_noise import ClampedGaussianNoise
from torchrl_mbae.modules.action_optimization import ActionOptimization
from torchrl_mbae.modules.actor import GaussianHead, make_gaussian_actor
from torchrl_mbae.modules.behaviour_log_prob import BehaviourLogProb
from torchrl_mbae.modules.densenet import DenseNetMLP
from torchrl_mbae.modules.discriminator import ConditionalGANDiscriminator
from torchrl_mbae.modules.dynamics import DeterministicDynamicsModel
from torchrl_mbae.modules.generator import ConditionalGANGenerator
from torchrl_mbae.modules.mbae import MBAEExploration
from torchrl_mbae.modules.policy_value import PolicyStateValue
from torchrl_mbae.modules.reward_model import RewardModel
from torchrl_mbae.modules.schedules import TemperatureSchedule, log_temperature
from torchrl_mbae.modules.temperature_gate import TemperatureGateModule
from torchrl_mbae.modules.value import make_qvalue_network, make_value_network
from torchrl_mbae.modules.vmappable_distributions import VmappableIndependentNormal, VmappableTanhNormal

__all__ = [
    "ActionOptimization",
    "BehaviourLogProb",
    "ClampedGaussianNoise",
    "ConditionalGANDiscriminator",
    "ConditionalGANGenerator",
    "DenseNetMLP",
    "DeterministicDynamicsModel",
    "GaussianHead",
    "MBAEExploration",
    "PolicyStateValue",
    "RewardModel",
    "TemperatureGateModule",
    "TemperatureSchedule",
    "VmappableIndependentNormal",
    "VmappableTanhNormal",
    "action_delta",
    "log_temperature",
    "make_gaussian_actor",
    "make_qvalue_network",
    "make_value_network",
]
