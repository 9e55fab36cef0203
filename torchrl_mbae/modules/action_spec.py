"""The action spec of an exploration module, held as TorchRL's exploration modules hold theirs."""
from __future__ import annotations

import torch
from tensordict.utils import NestedKey
from torchrl.data.tensor_specs import Bounded, Composite, TensorSpec

from torchrl_mbae.modules._checks import action_composite

__all__ = ["ActionSpecMixin"]


class ActionSpecMixin:
    """A ``spec`` property, wrapped in a :class:`~torchrl.data.Composite` under ``action_key`` and settable
    after construction (TorchRL's collectors fill in the spec only for their own modules), and the bounds of
    a :class:`~torchrl.data.Bounded` one. A module checks a spec it cannot use in :meth:`_check_action_spec`.

    Examples:
        >>> import torch
        >>> from torchrl.data import Bounded
        >>> from torchrl_mbae.modules import TemperatureGateModule
        >>> gate = TemperatureGateModule(spec=Bounded(-1.0, 1.0, shape=(2,)))
        >>> sorted(gate.spec.keys()), gate._action_bounds(torch.zeros(3, 2))[1].shape
        (['action'], torch.Size([3, 2]))
    """

    action_key: NestedKey

    @property
    def spec(self) -> Composite | None:
        """The action spec, wrapped in a :class:`~torchrl.data.Composite` under ``action_key``."""
        return self._spec

    @spec.setter
    def spec(self, value: TensorSpec | None) -> None:
        value = action_composite(value, self.action_key)
        if value is not None:
            self._check_action_spec(value[self.action_key])
        self._spec = value

    def _check_action_spec(self, action_spec: TensorSpec) -> None:
        """Raises if the module cannot use ``action_spec``; any spec by default."""

    def _action_bounds(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """A Bounded spec's low and high, expanded to ``like``'s shape, dtype and device; ``None`` otherwise."""
        if self._spec is None:
            return None
        action_spec = self._spec[self.action_key]
        if not isinstance(action_spec, Bounded):
            return None
        low = action_spec.space.low.to(device=like.device, dtype=like.dtype)
        high = action_spec.space.high.to(device=like.device, dtype=like.dtype)
        try:
            return low.expand(like.shape), high.expand(like.shape)
        except RuntimeError as error:
            raise ValueError(
                f"The action spec's bounds have shape {tuple(low.shape)}, which does not broadcast to the action's "
                f"shape {tuple(like.shape)}; give the module the unbatched action spec."
            ) from error
