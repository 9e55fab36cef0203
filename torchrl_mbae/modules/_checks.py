"""Argument checks and spec handling shared by the modules, so that each bad value gets one message."""
from __future__ import annotations

import math

from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}.")


def check_interval(name: str, value: float, low: float, high: float) -> None:
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value}.")


def check_positive_int(name: str, value: int) -> int:
    """Returns ``value`` as an ``int`` (a float such as ``1e5`` from a config is accepted if whole)."""
    if int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive int, got {value}.")
    return int(value)


def check_positive(name: str, value: float) -> None:
    if not value > 0:
        raise ValueError(f"{name} must be > 0, got {value}.")


def check_non_negative_finite(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite float >= 0, got {value}.")


def action_composite(spec: TensorSpec | None, action_key: NestedKey) -> Composite | None:
    """The action spec wrapped in a :class:`~torchrl.data.Composite` under ``action_key`` (as TorchRL's
    exploration modules hold it); a ``Composite`` or ``None`` is returned as it is."""
    if spec is None or isinstance(spec, Composite):
        return spec
    return Composite({action_key: spec}, shape=spec.shape[:-1])
