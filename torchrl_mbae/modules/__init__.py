"""TensorDict modules: actors, value networks, world models and the MBAE exploration module."""

from torchrl_mbae.modules.actor import GaussianHead, make_gaussian_actor
from torchrl_mbae.modules.densenet import DenseNetMLP
from torchrl_mbae.modules.discriminator import ConditionalGANDiscriminator
from torchrl_mbae.modules.dynamics import DeterministicDynamicsModel
from torchrl_mbae.modules.generator import ConditionalGANGenerator
from torchrl_mbae.modules.mbae import MBAEExploration
from torchrl_mbae.modules.reward_model import RewardModel
from torchrl_mbae.modules.schedules import log_temperature
from torchrl_mbae.modules.temperature_gate import TemperatureGateModule
from torchrl_mbae.modules.value import make_value_network

__all__ = [
    "ConditionalGANDiscriminator",
    "ConditionalGANGenerator",
    "DenseNetMLP",
    "DeterministicDynamicsModel",
    "GaussianHead",
    "MBAEExploration",
    "RewardModel",
    "TemperatureGateModule",
    "log_temperature",
    "make_gaussian_actor",
    "make_value_network",
]
