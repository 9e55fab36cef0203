"""TorchRL's Gaussian distributions with their reparameterised noise drawn in a form vmap can draw per seed.

``torch.distributions.Normal.rsample`` draws its noise in place (``torch.empty(shape).normal_()``), and
:func:`torch.vmap` refuses to draw in place per seed ("Cannot ask for different inplace randomness on an
unbatched tensor"); a seed batch runs its actors under vmap. ``torch.randn(shape)`` draws the same numbers
from the same generator, so a single run's samples do not change.
"""
from __future__ import annotations

import torch
import torch.distributions as D
from torchrl.modules import IndependentNormal, TanhNormal

__all__ = ["VmappableIndependentNormal", "VmappableTanhNormal"]


def _randn_rsample(normal: D.Normal, sample_shape: torch.Size) -> torch.Tensor:
    shape = normal._extended_shape(sample_shape)
    return normal.loc + torch.randn(shape, dtype=normal.loc.dtype, device=normal.loc.device) * normal.scale


class _RandnNormal(D.Normal):
    """``torch.distributions.Normal`` drawing its noise with ``torch.randn``."""

    def rsample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:
        return _randn_rsample(self, sample_shape)


class VmappableIndependentNormal(IndependentNormal):
    """TorchRL's :class:`~torchrl.modules.IndependentNormal`, its noise drawn by ``torch.randn``.

    Examples:
        >>> import torch
        >>> from torchrl.modules import IndependentNormal
        >>> loc, scale = torch.zeros(3, 2), torch.ones(3, 2)
        >>> _ = torch.manual_seed(0); ours = VmappableIndependentNormal(loc, scale).rsample()
        >>> _ = torch.manual_seed(0); torch.equal(ours, IndependentNormal(loc, scale).rsample())
        True
    """

    def rsample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:
        return _randn_rsample(self.base_dist, sample_shape)


class VmappableTanhNormal(TanhNormal):
    """TorchRL's :class:`~torchrl.modules.TanhNormal`, the Normal under its tanh drawing by ``torch.randn``.

    Its ``rsample`` and ``rsample_and_log_prob`` (SAC's) are TanhNormal's, on the same numbers.

    Examples:
        >>> import torch
        >>> from torchrl.modules import TanhNormal
        >>> loc, scale = torch.zeros(3, 2), torch.ones(3, 2)
        >>> _ = torch.manual_seed(0); ours = VmappableTanhNormal(loc, scale).rsample_and_log_prob()
        >>> _ = torch.manual_seed(0); theirs = TanhNormal(loc, scale).rsample_and_log_prob()
        >>> all(torch.equal(a, b) for a, b in zip(ours, theirs))
        True
    """

    def update(self, loc: torch.Tensor, scale: torch.Tensor) -> None:
        super().update(loc, scale)
        normal = self.root_dist
        if not isinstance(normal, _RandnNormal):
            # TanhNormal builds a plain Normal (under an Independent for event dims): the same one, drawing by randn
            holder = self.base_dist if isinstance(self.base_dist, D.Independent) else self
            holder.base_dist = _RandnNormal(normal.loc, normal.scale, validate_args=False)
