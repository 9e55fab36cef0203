"""The conditional-GAN generator G(s, a, eta), the stochastic world model of SMBAE."""
from __future__ import annotations

import torch
from tensordict.utils import NestedKey
from torch import nn

from torchrl_mbae.modules._checks import check_positive_int
from torchrl_mbae.modules.dynamics import DeterministicDynamicsModel

__all__ = ["ConditionalGANGenerator"]


class ConditionalGANGenerator(DeterministicDynamicsModel):
    """A stochastic transition model ``s' = s + delta_scale * network(s, a, eta)``.

    ``eta ~ N(0, I)`` of width ``noise_dim`` is drawn afresh on every call, one
    draw per sample, whatever the exploration type: the generator is a sampler
    of next states, and both MBAE and the DYNA update need samples. Dropout in
    ``network`` (train mode) adds to that randomness, as in the paper.

    Everything else, including the default ``out_key``
    (``"predicted_next_observation"``) and the reason for it, is as in
    :class:`~torchrl_mbae.modules.DeterministicDynamicsModel`.

    Args:
        network (nn.Module): maps ``(observation, action, noise)`` to the
            observation change; it must concatenate its inputs, like
            :class:`~torchrl_mbae.modules.DenseNetMLP` does.

    Keyword Args:
        noise_dim (int): width of ``eta``. Defaults to ``8``.
        observation_key (NestedKey): Defaults to ``"observation"``.
        action_key (NestedKey): Defaults to ``"action"``.
        out_key (NestedKey): Defaults to ``"predicted_next_observation"``.
        delta_scale (float): Defaults to ``1.0``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import ConditionalGANGenerator, DenseNetMLP
        >>> generator = ConditionalGANGenerator(DenseNetMLP(4 + 2 + 3, 4), noise_dim=3).eval()
        >>> td = TensorDict({"observation": torch.zeros(5, 4), "action": torch.zeros(5, 2)}, [5])
        >>> first = generator(td.clone())["predicted_next_observation"]
        >>> second = generator(td.clone())["predicted_next_observation"]
        >>> first.shape, bool((first == second).all())
        (torch.Size([5, 4]), False)
    """

    def __init__(
        self,
        network: nn.Module,
        *,
        noise_dim: int = 8,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        out_key: NestedKey = "predicted_next_observation",
        delta_scale: float = 1.0,
    ) -> None:
        noise_dim = check_positive_int("noise_dim", noise_dim)
        super().__init__(
            network,
            observation_key=observation_key,
            action_key=action_key,
            out_key=out_key,
            delta_scale=delta_scale,
        )
        self.noise_dim = noise_dim

    def _network_inputs(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        noise = torch.randn(
            *observation.shape[:-1],
            self.noise_dim,
            dtype=observation.dtype,
            device=observation.device,
        )
        return observation, action, noise
