"""The state-value network V(s)."""
from __future__ import annotations

from collections.abc import Sequence

from tensordict.utils import NestedKey
from torch import nn
from torchrl.modules import MLP, ValueOperator

__all__ = ["make_value_network"]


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
