"""The state-value network V(s) and the action-value network Q(s, a)."""
from __future__ import annotations

from collections.abc import Sequence

from tensordict.utils import NestedKey
from torch import nn
from torchrl.modules import MLP, ValueOperator

__all__ = ["make_qvalue_network", "make_value_network"]


def make_value_network(
    observation_dim: int,
    *,
    hidden_sizes: Sequence[int] = (128, 64),
    activation: type[nn.Module] = nn.ReLU,
    in_keys: Sequence[NestedKey] = ("observation",),
    out_key: NestedKey = "state_value",
) -> ValueOperator:
    """Builds an MLP state-value network reading ``in_keys`` and writing ``state_value``.

    Args:
        observation_dim (int): size of the (concatenated) inputs.

    Keyword Args:
        hidden_sizes (sequence of int): hidden layer widths. Defaults to ``(128, 64)``.
        activation (type): activation class. Defaults to ``nn.ReLU``.
        in_keys (sequence of NestedKey): input keys. Defaults to ``("observation",)``.
        out_key (NestedKey): output key. Defaults to ``"state_value"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> value = make_value_network(3, hidden_sizes=(16,))
        >>> value(TensorDict(observation=torch.randn(5, 3), batch_size=[5]))["state_value"].shape
        torch.Size([5, 1])
    """
    network = MLP(
        in_features=observation_dim,
        out_features=1,
        num_cells=list(hidden_sizes),
        activation_class=activation,
    )
    return ValueOperator(network, in_keys=list(in_keys), out_keys=[out_key])


def make_qvalue_network(
    observation_dim: int,
    action_dim: int,
    *,
    hidden_sizes: Sequence[int] = (256, 256),
    activation: type[nn.Module] = nn.ReLU,
    observation_key: NestedKey = "observation",
    action_key: NestedKey = "action",
    out_key: NestedKey = "state_action_value",
) -> ValueOperator:
    """Builds an MLP action-value network ``Q(s, a)`` for TD3 and SAC, writing ``state_action_value``.

    Args:
        observation_dim (int): size of the observation.
        action_dim (int): size of the action.

    Keyword Args:
        hidden_sizes (sequence of int): hidden layer widths. Defaults to ``(256, 256)`` (TorchRL's
            sota TD3 and SAC).
        activation (type): activation class. Defaults to ``nn.ReLU``.
        observation_key, action_key (NestedKey): the inputs, concatenated in this order.
        out_key (NestedKey): output key. Defaults to ``"state_action_value"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> qvalue = make_qvalue_network(3, 2, hidden_sizes=(16,))
        >>> td = TensorDict(observation=torch.randn(5, 3), action=torch.randn(5, 2), batch_size=[5])
        >>> qvalue(td)["state_action_value"].shape
        torch.Size([5, 1])
    """
    network = MLP(
        in_features=observation_dim + action_dim,
        out_features=1,
        num_cells=list(hidden_sizes),
        activation_class=activation,
    )
    return ValueOperator(network, in_keys=[observation_key, action_key], out_keys=[out_key])
