"""TorchRL transforms built from the reference code's given bounds."""

from torchrl_mbae.transforms.bounds import (
    bounds_to_loc_scale,
    observation_norm_from_bounds,
    reward_scaling_from_bounds,
)

__all__ = ["bounds_to_loc_scale", "observation_norm_from_bounds", "reward_scaling_from_bounds"]
