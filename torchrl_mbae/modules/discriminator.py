"""The conditional-GAN discriminator D(s, a, s')."""
from __future__ import annotations

from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

__all__ = ["ConditionalGANDiscriminator"]


class ConditionalGANDiscriminator(TensorDictModule):
    """Scores a transition ``(s, a, s')``: high for real next states, low for generated ones.

    It is the least-squares GAN critic of
    :class:`~torchrl_mbae.objectives.ConditionalGANLoss` (targets 1 for real and 0
    for generated), so ``network`` should end in a linear layer with one output
    and no squashing.

    Args:
        network (nn.Module): maps ``(observation, action, next_observation)`` to a
            score of width 1; it must concatenate its inputs, like
            :class:`~torchrl_mbae.modules.DenseNetMLP` does.

    Keyword Args:
        observation_key (NestedKey): Defaults to ``"observation"``.
        action_key (NestedKey): Defaults to ``"action"``.
        next_observation_key (NestedKey): where the next observation (real, or a
            generated one put there by the loss) is read. Defaults to
            ``("next", "observation")``.
        out_key (NestedKey): where the score is written. Defaults to
            ``"discriminator_score"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import ConditionalGANDiscriminator, DenseNetMLP
        >>> discriminator = ConditionalGANDiscriminator(DenseNetMLP(4 + 2 + 4, 1))
        >>> td = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2),
        ...                  ("next", "observation"): torch.randn(8, 4)}, [8])
        >>> discriminator(td)["discriminator_score"].shape
        torch.Size([8, 1])
    """

    def __init__(
        self,
        network: nn.Module,
        *,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        next_observation_key: NestedKey = ("next", "observation"),
        out_key: NestedKey = "discriminator_score",
    ) -> None:
        super().__init__(
            network,
            in_keys=[observation_key, action_key, next_observation_key],
            out_keys=[out_key],
        )
