"""Additive Gaussian action noise, clamped into the action's bounds without a data-dependent test."""
from __future__ import annotations

import torch
from torchrl.data import Bounded
from torchrl.modules import AdditiveGaussianModule

__all__ = ["ClampedGaussianNoise"]


class ClampedGaussianNoise(AdditiveGaussianModule):
    """TorchRL's :class:`~torchrl.modules.AdditiveGaussianModule` whose noisy action is clamped into its spec.

    TorchRL's module projects the action with ``spec.project``, which tests the bounds first (a data-dependent
    branch that :func:`torch.vmap` cannot run; a seed batch runs the policy under vmap) and then clamps. This one
    clamps: the same values, since a clamp leaves an action inside the bounds as it is, and the same noise draw.
    It takes ``AdditiveGaussianModule``'s arguments; its spec must be bounded.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> noise = ClampedGaussianNoise(Bounded(-1.0, 1.0, shape=(2,)), sigma_init=1.0, sigma_end=1.0, std=0.5)
        >>> action = noise(TensorDict(action=torch.full((4, 2), 0.9), batch_size=[4]))["action"]
        >>> bool((action <= 1.0).all()), bool((action != 0.9).all())
        (True, True)
    """

    def __init__(self, spec: Bounded, **kwargs) -> None:
        if not isinstance(spec, Bounded):
            raise TypeError(f"ClampedGaussianNoise clamps into a Bounded spec, got {type(spec).__name__}")
        super().__init__(spec, **kwargs)

    def _add_noise(self, action: torch.Tensor) -> torch.Tensor:
        # AdditiveGaussianModule's draw: the same random numbers
        mean, std = (value.expand(action.shape) for value in (self.mean, self.std))
        mean, std = (value if value.dtype.is_floating_point else value.to(torch.get_default_dtype())
                     for value in (mean, std))
        noise = torch.normal(mean=mean, std=std)
        space = self.spec[self.action_key].space
        return (action + noise.to(action.device) * self.sigma).clamp(space.low, space.high)
