"""TorchRL transforms built from the reference code's bounds, given or running."""

from torchrl_mbae.transforms.bounds import (
    bounds_to_loc_scale,
    discount_scale,
    observation_norm_from_bounds,
    reward_scaling_from_bounds,
)
from torchrl_mbae.transforms.running_reward_scaling import RunningRewardScaling

__all__ = [
    "bounds_to_loc_scale", "discount_scale", "observation_norm_from_bounds", "reward_scaling_from_bounds",
    "RunningRewardScaling",
]
