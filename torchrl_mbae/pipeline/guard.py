"""The divergence guard: training that goes non-finite stops at once; a collapse is warned about."""
from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn

from torchrl_mbae.pipeline.checkpoint import non_finite_entries

__all__ = ["DivergenceError", "DivergenceGuard"]

_logger = logging.getLogger(__name__)


class DivergenceError(RuntimeError):
    """Training produced a non-finite loss or parameter. The message is one line: what, and at which frame."""


class DivergenceGuard:
    """Checks every loss output, and on a schedule every parameter, for NaN and inf.

    A non-finite value raises :class:`DivergenceError` naming it, the frame and the update. Once
    it is raised the parameters may be poisoned already (the optimiser stepped on the bad loss),
    so the caller keeps its last checkpoint rather than writing a new one.

    A *collapse* is a loss term that stays exactly zero for ``collapse_updates`` updates in a
    row while exploration is on: CACLA's actor loss is 0 when no sample has a positive TD error,
    so a value function that has blown up, or a policy that no longer explores, stops the actor
    from learning without any non-finite value. It gets one logged warning per streak.

    Keyword Args:
        check_parameters_every (int): check every parameter every this many updates (0: never);
            the losses are checked on every update. Defaults to 100.
        collapse_updates (int): the length of an all-zero streak that counts as a collapse
            (0: no collapse warning). Defaults to 500.
        collapse_keys (tuple of str): the loss entries watched for a collapse. Defaults to
            ``("loss_actor",)``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> guard = DivergenceGuard(collapse_updates=2)
        >>> guard.check_losses("cacla", TensorDict(loss_value=torch.tensor(0.5)), frames=100, updates=1)
        >>> guard.check_losses("cacla", TensorDict(loss_value=torch.tensor(float("nan"))), frames=200, updates=2)
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.guard.DivergenceError: cacla/loss_value is nan at frame 200 (update 2)
    """

    def __init__(
        self,
        *,
        check_parameters_every: int = 100,
        collapse_updates: int = 500,
        collapse_keys: tuple[str, ...] = ("loss_actor",),
    ) -> None:
        for name, value in (("check_parameters_every", check_parameters_every), ("collapse_updates", collapse_updates)):
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"{name}={value!r}: must be a non-negative integer")
        self.check_parameters_every = check_parameters_every
        self.collapse_updates = collapse_updates
        self.collapse_keys = tuple(collapse_keys)
        # consecutive all-zero updates, per "<step>/<key>", of each seed
        self._zero_streaks: dict[str, list[int]] = {}

    def check_losses(
        self, name: str, output: TensorDictBase, *, frames: int, updates: int, exploring: bool = True
    ) -> None:
        """Checks one loss step's output: every scalar entry must be finite.

        A seed batch's step gives ``[S]`` outputs, a scalar per seed: a non-finite one stops the whole batch,
        and the message names its seed (``seed_<k>``, the seed's log folder).

        ``exploring`` says whether the collection policy explores (a zero actor loss is only a
        collapse then).
        """
        num_seeds = output.batch_size.numel()
        scalars = {key: value for key, value in output.items()
                   if value.numel() == num_seeds and value.is_floating_point()}
        if not scalars:
            return
        values = torch.stack([value.detach().reshape(-1) for value in scalars.values()])
        # one reduction per update; the per-key walk happens only on the rare bad update
        if not torch.isfinite(values).all():
            key, value = next((k, v) for k, v in scalars.items() if not torch.isfinite(v).all())
            if num_seeds == 1:
                raise DivergenceError(f"{name}/{key} is {value.item()} at frame {frames} (update {updates})")
            seed = int((~torch.isfinite(value.reshape(-1))).nonzero()[0])
            raise DivergenceError(f"seed_{seed}: {name}/{key} is {value.reshape(-1)[seed].item()} at frame {frames} "
                                  f"(update {updates}); the batch of {num_seeds} seeds stops")
        if self.collapse_updates and exploring:
            for key in self.collapse_keys:
                if key in scalars:
                    self._count_zero(f"{name}/{key}", scalars[key], frames=frames)

    def _count_zero(self, name: str, value: torch.Tensor, *, frames: int) -> None:
        values = value.reshape(-1).tolist()
        streaks = [streak + 1 if value == 0 else 0
                   for streak, value in zip(self._zero_streaks.get(name, [0] * len(values)), values)]
        self._zero_streaks[name] = streaks
        for seed, streak in enumerate(streaks):
            if streak == self.collapse_updates:
                _logger.warning(
                    "%s%s has been exactly 0 for %d updates at frame %d while exploring: the policy no longer learns "
                    "(no sample improves on the value estimate); check the learning rates and the value loss",
                    f"seed_{seed}: " if len(streaks) > 1 else "",
                    name,
                    streak,
                    frames,
                )

    def parameters_due(self, updates: int) -> bool:
        """Whether :meth:`check_parameters` is due after ``updates`` updates."""
        return bool(self.check_parameters_every) and updates % self.check_parameters_every == 0

    @staticmethod
    def check_parameters(modules: Mapping[str, nn.Module], *, frames: int, updates: int) -> None:
        """Checks every floating-point parameter and buffer of ``modules``.

        Examples:
            >>> import torch
            >>> net = torch.nn.Linear(2, 1)
            >>> with torch.no_grad():
            ...     _ = net.bias.fill_(float("inf"))
            >>> DivergenceGuard.check_parameters({"value": net}, frames=300, updates=7)
            Traceback (most recent call last):
            ...
            torchrl_mbae.pipeline.guard.DivergenceError: value.bias is non-finite at frame 300 (update 7)
        """
        for module_name, module in modules.items():
            for name, tensor in module.state_dict(keep_vars=True).items():
                if isinstance(tensor, torch.Tensor) and tensor.is_floating_point() and not torch.isfinite(tensor).all():
                    raise DivergenceError(f"{module_name}.{name} is non-finite at frame {frames} (update {updates})")

    @staticmethod
    def check_state(state: Mapping[str, Any], *, frames: int, updates: int) -> None:
        """Checks every float of a checkpoint's state (networks, optimisers, observation statistics, replay
        rows, the envs' carrier) before it is written, so that the last checkpoint stays a good one.

        Examples:
            >>> import torch
            >>> DivergenceGuard.check_state({"obs_stats": (torch.zeros(2), torch.full((2,), float("nan")))},
            ...                             frames=1000, updates=50)
            Traceback (most recent call last):
            ...
            torchrl_mbae.pipeline.guard.DivergenceError: obs_stats.1 is non-finite at frame 1000 (update 50) (1 non-finite tensors: obs_stats.1)
        """
        bad = non_finite_entries(state)
        if bad:
            raise DivergenceError(
                f"{bad[0]} is non-finite at frame {frames} (update {updates}) "
                f"({len(bad)} non-finite tensors: {', '.join(bad[:6])}{', ...' if len(bad) > 6 else ''})"
            )
