"""A module (or parameters) that another module uses without owning it."""
from __future__ import annotations

from typing import Generic, TypeVar

__all__ = ["Held"]

T = TypeVar("T")


class Held(Generic[T]):
    """Holds ``value`` for a module that uses it without registering it as a submodule.

    ``nn.Module`` registers every module (and ``TensorDictParams``) assigned to it, which puts their
    parameters into the holder's ``parameters()`` and ``state_dict()`` and lets ``.to()`` and ``.train()``
    reach them. A loss that only reads another loss's target parameters, or a step that calls a loss
    module checkpointed under its own name, must not: it holds them in a ``Held``, and its owner trains,
    moves and saves them.

    Examples:
        >>> import torch
        >>> class UsesLinear(torch.nn.Module):
        ...     def __init__(self, linear):
        ...         super().__init__()
        ...         self._linear = Held(linear)
        >>> list(UsesLinear(torch.nn.Linear(2, 2)).parameters())
        []
    """

    __slots__ = ("value",)

    def __init__(self, value: T) -> None:
        self.value = value
