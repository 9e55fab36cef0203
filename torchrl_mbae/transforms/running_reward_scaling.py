"""Reward bounds that follow the rewards stored: the reference code's ``keep_running_mean_std_for_scaling``."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs.transforms import Transform

from torchrl_mbae.transforms.bounds import bounds_to_loc_scale, discount_scale

__all__ = ["RunningRewardScaling"]


class RunningRewardScaling(Transform):
    """A replay buffer transform that maps rewards from running bounds, mean ± ``num_std`` std, to ``[-1, 1]``.

    The reference code's replay memory with ``keep_running_mean_std_for_scaling``: every stored reward
    updates a running mean and sample variance (over every reward ever stored, not only the rows still
    held), the reward bounds become ``mean ± 2 std``, and each sampled batch is read through the bounds of
    the moment, ``(r - mean) / (2 std)``, times ``1 - γ`` with ``discount_factor``. (The reference's second
    insert sets a variance that is not the two rewards' one, whose weight decays as 1/n; this keeps the exact
    statistics.) Used as a
    :class:`~torchrl.data.ReplayBuffer`'s ``transform``, the statistics update on ``extend`` (the inverse
    pass) and the scaling applies on ``sample``; the storage, the logs and the returns keep the env's reward.

    With ``num_seeds = S > 1`` the buffer holds a seed batch: extended rows are ``[N, S]`` (a row holds the S
    seeds' transitions of one env step) and sampled batches ``[S, B]``. Each seed then keeps statistics of its
    own column, so no seed's rewards move another's bounds. The statistics are buffers: they travel in
    ``state_dict()``, and so in the replay buffer's checkpoint.

    Until a seed has two stored rewards that differ, its bounds are ``initial_bounds`` (the reference's
    ``reward_bounds`` were its starting value), or the raw reward when there are none.

    Keyword Args:
        num_seeds (int): the seed batch's size S. Defaults to 1.
        initial_bounds (sequence of two floats, optional): the bounds before the statistics exist.
            Defaults to ``None`` (the raw reward).
        num_std (float): the bounds' half-width in standard deviations. Defaults to 2.0, the reference's.
        discount_factor (float, optional): ``γ`` in ``[0, 1)``; multiply by ``1 - γ`` too. Defaults to ``None``.
        in_keys (sequence of one NestedKey): the reward key. Defaults to ``(("next", "reward"),)``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl_mbae.transforms import RunningRewardScaling
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10), transform=RunningRewardScaling())
        >>> rewards = torch.tensor([[1.0], [3.0], [5.0]])  # mean 3, sample std 2: bounds [-1, 7]
        >>> _ = buffer.extend(TensorDict({("next", "reward"): rewards}, batch_size=[3]))
        >>> buffer[:]["next", "reward"].reshape(-1).tolist()  # read through the bounds
        [-0.5, 0.0, 0.5]
        >>> buffer._storage[:]["next", "reward"].reshape(-1).tolist()  # stored as collected
        [1.0, 3.0, 5.0]
    """

    def __init__(
        self,
        *,
        num_seeds: int = 1,
        initial_bounds: Sequence[float] | None = None,
        num_std: float = 2.0,
        discount_factor: float | None = None,
        in_keys: Sequence[NestedKey] = (("next", "reward"),),
    ) -> None:
        if not isinstance(num_seeds, int) or num_seeds < 1:
            raise ValueError(f"num_seeds={num_seeds!r} is invalid: a positive integer")
        if not num_std > 0:
            raise ValueError(f"num_std={num_std!r} is invalid: a positive number")
        if len(in_keys) != 1:
            raise ValueError(f"in_keys={list(in_keys)!r} is invalid: one reward key, whose statistics these are")
        factor = discount_scale(discount_factor)
        super().__init__(in_keys=list(in_keys), out_keys=list(in_keys))
        self.num_seeds = num_seeds
        self.num_std = float(num_std)
        self.factor = factor
        loc, scale = (0.0, 1.0) if initial_bounds is None else bounds_to_loc_scale(*initial_bounds)
        self.register_buffer("initial_loc", torch.as_tensor(loc, dtype=torch.float64).reshape(()))
        self.register_buffer("initial_scale", torch.as_tensor(scale, dtype=torch.float64).reshape(()))
        # float64, so that a million updates of a running mean do not drift
        self.register_buffer("count", torch.zeros(num_seeds, dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(num_seeds, dtype=torch.float64))
        self.register_buffer("sum_squares", torch.zeros(num_seeds, dtype=torch.float64))

    def bounds(self) -> torch.Tensor:
        """Each seed's reward bounds now, ``[S, 2]`` (low, high)."""
        loc, scale = self._loc_scale()
        return torch.stack([loc - scale, loc + scale], dim=-1)

    def _loc_scale(self) -> tuple[torch.Tensor, torch.Tensor]:
        variance = self.sum_squares / (self.count - 1).clamp_min(1)
        scale = self.num_std * variance.sqrt()
        known = (self.count >= 2) & (scale > 0)
        return (torch.where(known, self.mean, self.initial_loc), torch.where(known, scale, self.initial_scale))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # rows are [N] (one seed) or [N, S]: a reshape to [-1, S] puts each seed's rewards in its own column
        rewards = tensordict.get(self.in_keys[0]).detach().to(torch.float64).reshape(-1, self.num_seeds)
        count = rewards.shape[0]
        mean = rewards.mean(0)
        sum_squares = (rewards - mean).pow(2).sum(0)
        # Chan et al.'s merge of two sets' mean and sum of squared deviations: the same as one insert at a time
        total = self.count + count
        delta = mean - self.mean
        self.mean.add_(delta * count / total)
        self.sum_squares.add_(sum_squares + delta.pow(2) * self.count * count / total)
        self.count.copy_(total)
        return tensordict

    def _apply_transform(self, reward: torch.Tensor) -> torch.Tensor:
        loc, scale = self._loc_scale()
        # sampled batches are [B] (one seed) or [S, B]: each seed's rows read through its own bounds
        shape = (self.num_seeds, *[1] * (reward.ndim - 1)) if self.num_seeds > 1 else ()
        scaled = (reward.to(torch.float64) - loc.reshape(shape)) / scale.reshape(shape) * self.factor
        return scaled.to(reward.dtype)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(num_seeds={self.num_seeds}, num_std={self.num_std}, factor={self.factor})"
