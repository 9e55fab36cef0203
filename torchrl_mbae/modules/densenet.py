"""A densely connected MLP, the network the paper uses for its transition models."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from torchrl_mbae.modules._checks import check_positive_int

__all__ = ["DenseNetMLP"]


class DenseNetMLP(nn.Module):
    """A DenseNet-style multi-layer perceptron (Huang et al., 2017).

    Every hidden layer sees the network input concatenated with the outputs of
    all earlier hidden layers, and the output layer sees all of them. Hidden
    layer ``i`` therefore has ``in_features + sum(num_cells[:i])`` inputs and
    the output layer has ``in_features + sum(num_cells)``.

    Dropout is applied to the input and to the output of every hidden layer.
    Since the output layer reads exactly those (already dropped) features, this
    is dropout "on the input, the inner layers and before the output", as in the
    MBAE paper, which found it made the action gradients passed through the
    model less biased. Dropout is only active in train mode.

    Like :class:`torchrl.modules.MLP`, several inputs are concatenated along the
    last dimension, so ``net(observation, action)`` works.

    Args:
        in_features (int): width of the (concatenated) input.
        out_features (int): width of the output.

    Keyword Args:
        num_cells (sequence of int): widths of the hidden layers. Defaults to
            ``(128, 128, 128)``.
        activation_class (type of nn.Module): activation after every hidden
            layer. Defaults to :class:`~torch.nn.ReLU`.
        dropout (float): dropout probability, in ``[0, 1)``. Defaults to ``0.1``.

    Examples:
        >>> import torch
        >>> from torchrl_mbae.modules import DenseNetMLP
        >>> net = DenseNetMLP(5, 3, num_cells=(8, 4))
        >>> [layer.in_features for layer in net.hidden_layers]
        [5, 13]
        >>> net.output_layer.in_features
        17
        >>> net(torch.randn(10, 2), torch.randn(10, 3)).shape
        torch.Size([10, 3])
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        *,
        num_cells: Sequence[int] = (128, 128, 128),
        activation_class: type[nn.Module] = nn.ReLU,
        dropout: float = 0.1,
    ) -> None:
        super().__init__()
        num_cells = tuple(num_cells)
        in_features = check_positive_int("in_features", in_features)
        out_features = check_positive_int("out_features", out_features)
        if any(width < 1 for width in num_cells):
            raise ValueError(f"num_cells must hold positive ints, got {num_cells}.")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}.")
        self.in_features = in_features
        self.out_features = out_features
        self.num_cells = num_cells

        self.dropout = nn.Dropout(dropout)
        self.hidden_layers = nn.ModuleList()
        width = in_features
        for cells in num_cells:
            self.hidden_layers.append(nn.Linear(width, cells))
            width += cells
        self.activation = activation_class()
        self.output_layer = nn.Linear(width, out_features)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        features = [self._dropped(torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0])]
        for layer in self.hidden_layers:
            hidden = self.activation(layer(torch.cat(features, -1)))
            features.append(self._dropped(hidden))
        return self.output_layer(torch.cat(features, -1))

    def _dropped(self, features: torch.Tensor) -> torch.Tensor:
        probability = self.dropout.p
        if (torch.compiler.is_compiling() or torch._C._functorch.is_batchedtensor(features)) and self.training \
                and probability > 0:
            # the same dropout; inductor fuses a mask drawn with rand_like into its kernels, while
            # on a CPU it calls nn.Dropout's bernoulli_ eagerly, one call per layer; and under vmap (a seed
            # batch) rand_like draws each seed's mask at once, where dropout's batching rule costs far more
            keep = torch.rand_like(features) >= probability
            return features * keep / (1.0 - probability)
        return self.dropout(features)
