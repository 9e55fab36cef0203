"""Scaling states and rewards by given bounds, the reference code's ``state_normalization: given``."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey
from torchrl.envs import ObservationNorm, RewardScaling

__all__ = ["bounds_to_loc_scale", "discount_scale", "observation_norm_from_bounds", "reward_scaling_from_bounds"]


def bounds_to_loc_scale(
    low: float | Sequence[float] | torch.Tensor, high: float | Sequence[float] | torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The centre and half-range of ``[low, high]``: ``(x - loc) / scale`` maps ``low`` to -1 and ``high`` to 1.

    This is the reference code's ``norm_state`` / ``norm_action`` / ``norm_reward``. ``low`` and
    ``high`` broadcast against each other (a scalar bound applies to every dimension).

    Args:
        low, high (float, sequence of float or Tensor): the bounds; finite, ``high > low``.

    Returns:
        ``(loc, scale)``, float tensors of the broadcast shape.

    Examples:
        >>> from torchrl_mbae.transforms import bounds_to_loc_scale
        >>> bounds_to_loc_scale([-8.0, 0.0], [8.0, 4.0])
        (tensor([0., 2.]), tensor([8., 2.]))
        >>> bounds_to_loc_scale(1.0, -1.0)
        Traceback (most recent call last):
        ...
        ValueError: bounds low=[1.0] high=[-1.0]: need finite bounds with high > low
    """
    low = torch.as_tensor(low, dtype=torch.get_default_dtype())
    high = torch.as_tensor(high, dtype=torch.get_default_dtype())
    low, high = torch.broadcast_tensors(low, high)
    if not (low.isfinite().all() and high.isfinite().all() and (high > low).all()):
        raise ValueError(
            f"bounds low={low.reshape(-1).tolist()} high={high.reshape(-1).tolist()}: "
            "need finite bounds with high > low"
        )
    return (high + low) / 2, (high - low) / 2


def observation_norm_from_bounds(
    low: float | Sequence[float] | torch.Tensor,
    high: float | Sequence[float] | torch.Tensor,
    *,
    in_keys: Sequence[NestedKey] = ("observation",),
) -> ObservationNorm:
    """An :class:`~torchrl.envs.ObservationNorm` that maps ``[low, high]`` to ``[-1, 1]``.

    The reference code's ``state_normalization: "given"`` with its ``state_bounds``. Values
    outside the bounds are not clipped (they map outside ``[-1, 1]``), as in the reference.

    Args:
        low, high: the state bounds (see :func:`bounds_to_loc_scale`).

    Keyword Args:
        in_keys (sequence of NestedKey): the observation keys. Defaults to ``("observation",)``.

    Examples:
        >>> import torch
        >>> from torchrl_mbae.transforms import observation_norm_from_bounds
        >>> norm = observation_norm_from_bounds(-8.0, 8.0)
        >>> norm._apply_transform(torch.tensor([-8.0, 0.0, 4.0, 16.0]))
        tensor([-1.0000,  0.0000,  0.5000,  2.0000])
    """
    loc, scale = bounds_to_loc_scale(low, high)
    return ObservationNorm(loc=loc, scale=scale, in_keys=list(in_keys), standard_normal=True)


def discount_scale(discount_factor: float | None) -> float:
    """The reference's reward factor ``1 - γ`` (1 without a ``discount_factor``), for a ``γ`` in ``[0, 1)``.

    Examples:
        >>> from torchrl_mbae.transforms import discount_scale
        >>> round(discount_scale(0.8), 6), discount_scale(None)
        (0.2, 1.0)
        >>> discount_scale(1.0)
        Traceback (most recent call last):
        ...
        ValueError: discount_factor=1.0: must be in [0, 1)
    """
    if discount_factor is None:
        return 1.0
    if not 0.0 <= discount_factor < 1.0:
        raise ValueError(f"discount_factor={discount_factor!r}: must be in [0, 1)")
    return 1.0 - discount_factor


def reward_scaling_from_bounds(
    low: float | torch.Tensor,
    high: float | torch.Tensor,
    *,
    discount_factor: float | None = None,
    in_keys: Sequence[NestedKey] = (("next", "reward"),),
) -> RewardScaling:
    """A :class:`~torchrl.envs.RewardScaling` that maps ``[low, high]`` to ``[-1, 1]``, times ``1 - γ``.

    The reference code's ``reward_bounds``: its replay memory returned
    ``(r - centre) / half_range``, and with ``discount_factor`` also multiplied by
    ``1 - discount_factor`` (it always did), so that a value, a discounted sum of rewards,
    stays in ``[-1, 1]``.

    The default key, ``("next", "reward")``, is that of a collected transition: used as a
    replay buffer's ``transform``, it scales the sampled batches the learners see while the
    storage, the logs and the returns keep the environment's reward.

    Args:
        low, high (float or Tensor): the reward bounds (see :func:`bounds_to_loc_scale`).

    Keyword Args:
        discount_factor (float, optional): ``γ`` in ``[0, 1)``; multiply by ``1 - γ`` too.
            Defaults to ``None`` (no such factor).
        in_keys (sequence of NestedKey): the reward keys. Defaults to ``(("next", "reward"),)``.

    Examples:
        >>> import torch
        >>> from torchrl_mbae.transforms import reward_scaling_from_bounds
        >>> scaling = reward_scaling_from_bounds(-5.0, 5.0, discount_factor=0.8)
        >>> scaling._apply_transform(torch.tensor([-5.0, 2.5]))  # r / 5 * (1 - 0.8)
        tensor([-0.2000,  0.1000])
    """
    loc, scale = bounds_to_loc_scale(low, high)
    if loc.numel() != 1:
        raise ValueError(f"reward bounds must be scalars, got low={low!r} high={high!r}")
    factor = discount_scale(discount_factor)
    # RewardScaling computes r * scale + loc
    return RewardScaling(
        loc=(-loc * factor / scale).reshape(()),
        scale=(factor / scale).reshape(()),
        in_keys=list(in_keys),
    )
