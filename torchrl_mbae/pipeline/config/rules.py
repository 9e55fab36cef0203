"""The rules a config value obeys: a range, a set of choices, a list of sizes, bounds; and :func:`key`, a schema field.

Each rule is a callable: ``rule(value)`` is ``None`` where the value is allowed, or what is allowed, in
the form a config error puts after ``key=value is invalid:``.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import MISSING, ListConfig

__all__ = [
    "Rule", "Range", "OneOf", "Sizes", "Bounds", "key", "POSITIVE_INT", "NON_NEGATIVE_INT", "POSITIVE", "NON_NEGATIVE",
    "UNIT",
]

# a constraint on one config value: ``rule(value)`` is ``None``, or says what is allowed
Rule = Callable[[Any], Optional[str]]


@dataclass(frozen=True)
class Range:
    """A finite number (or, with ``integer``, an integer) between ``low`` and ``high``.

    Examples:
        >>> Range(0, 1)(1.5), Range(0, 1)(0.5), Range(0, open_low=True)(float("inf"))
        ('must be a finite number in [0, 1]', None, 'must be a finite positive number')
        >>> Range(1, integer=True)(0)
        'must be a positive integer'
    """

    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    integer: bool = False

    def __call__(self, value: Any) -> str | None:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        ok = ok and (self.low is None or value > self.low or (value == self.low and not self.open_low))
        ok = ok and (self.high is None or value < self.high or (value == self.high and not self.open_high))
        return None if ok else f"must be {self.describe()}"

    def describe(self) -> str:
        if self.integer and self.high is None and self.low in (0, 1):
            return "a positive integer" if self.low == 1 else "a non-negative integer"
        if self.high is None and self.low == 0:
            return "a finite positive number" if self.open_low else "a finite non-negative number"
        kind = "an integer" if self.integer else "a finite number"
        if self.high is None:
            return f"{kind} {'>' if self.open_low else '>='} {self.low}"
        left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
        return f"{kind} in {left}{self.low}, {self.high}{right}"


@dataclass(frozen=True)
class OneOf:
    """One of the ``choices``, which come from the component that takes the value."""

    choices: tuple[str, ...]

    def __call__(self, value: Any) -> str | None:
        return None if value in self.choices else f"must be one of {', '.join(self.choices)}"


@dataclass(frozen=True)
class Sizes:
    """A non-empty list of positive integers: an MLP's hidden sizes."""

    def __call__(self, value: Any) -> str | None:
        ok = isinstance(value, (list, tuple, ListConfig)) and len(value) > 0
        ok = ok and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)
        return None if ok else "must be a non-empty list of positive integers"


@dataclass(frozen=True)
class Bounds:
    """A ``[low, high]`` pair of finite numbers with ``low < high``.

    Examples:
        >>> Bounds()([-8, 8]), Bounds()([1.0, -1.0])
        (None, 'must be [low, high] with finite low < high')
    """

    def __call__(self, value: Any) -> str | None:
        ok = isinstance(value, (list, tuple, ListConfig)) and len(value) == 2
        ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
        return None if ok and value[0] < value[1] else "must be [low, high] with finite low < high"


POSITIVE_INT = Range(1, integer=True)
NON_NEGATIVE_INT = Range(0, integer=True)
POSITIVE = Range(0, open_low=True)
NON_NEGATIVE = Range(0)
UNIT = Range(0, 1)


def key(default: Any = MISSING, rule: Rule | None = None, *, optional: bool = False) -> Any:
    """A schema field: its default (a list is copied per instance) and the rule its value obeys.

    Without a default (``MISSING``) a config group must set it. With ``optional``, ``None`` is allowed
    besides what the rule allows.
    """
    metadata = {"rule": rule, "optional": optional}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=metadata)
    return field(default=default, metadata=metadata)
