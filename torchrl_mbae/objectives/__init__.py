"""Loss modules: CACLA, world-model losses and DYNA."""

from torchrl_mbae.objectives.cacla import CACLALoss
from torchrl_mbae.objectives.cgan import ConditionalGANLoss
from torchrl_mbae.objectives.dyna import DynaValueLoss
from torchrl_mbae.objectives.world_model import (
    check_reduction,
    prediction_error,
    run_with_params,
    squared_error,
    WorldModelLoss,
)
from torchrl_mbae.objectives.reward_model import RewardModelLoss

__all__ = [
    "CACLALoss",
    "ConditionalGANLoss",
    "DynaValueLoss",
    "RewardModelLoss",
    "WorldModelLoss",
    "check_reduction",
    "prediction_error",
    "run_with_params",
    "squared_error",
]
