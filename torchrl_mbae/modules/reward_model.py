"""The reward model R(s, a)."""
from __future__ import annotations

from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

__all__ = ["RewardModel"]


class RewardModel(TensorDictModule):
    """Predicts the reward of taking action ``a`` in state ``s``.

    :class:`~torchrl_mbae.modules.MBAEExploration` mixes its action gradient
    with the value gradient, and :class:`~torchrl_mbae.objectives.RewardModelLoss`
    trains it against ``("next", "reward")``.

    Args:
        network (nn.Module): maps ``(observation, action)`` to a reward of width 1;
            it must concatenate its inputs, like
            :class:`~torchrl_mbae.modules.DenseNetMLP` does.

    Keyword Args:
        observation_key (NestedKey): Defaults to ``"observation"``.
        action_key (NestedKey): Defaults to ``"action"``.
        out_key (NestedKey): where the predicted reward is written. Defaults to
            ``"predicted_reward"`` (not ``("next", "reward")``, which holds the
            real reward of a transition).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import DenseNetMLP, RewardModel
        >>> reward_model = RewardModel(DenseNetMLP(4 + 2, 1))
        >>> td = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2)}, [8])
        >>> reward_model(td)["predicted_reward"].shape
        torch.Size([8, 1])
    """

    def __init__(
        self,
        network: nn.Module,
        *,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        out_key: NestedKey = "predicted_reward",
    ) -> None:
        super().__init__(
            network, in_keys=[observation_key, action_key], out_keys=[out_key]
        )
