"""Timing helpers shared by the benchmarks."""
from __future__ import annotations

import statistics
import time
from collections.abc import Callable

__all__ = ["best_rate", "median_seconds"]


def best_rate(run: Callable[[], int], *, repeats: int) -> float:
    """Best items per second over ``repeats`` calls of ``run``, which returns how many it did.

    >>> best_rate(lambda: 10, repeats=2) > 0
    True
    """
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        count = run()
        rates.append(count / (time.perf_counter() - start))
    return max(rates)


def median_seconds(call: Callable[[], object], *, repeats: int, number: int) -> float:
    """Median over ``repeats`` runs of the mean time of ``number`` calls, after a warm-up.

    Examples:
        >>> median_seconds(lambda: sum(range(100)), repeats=3, number=10) > 0
        True
    """
    for _ in range(number):
        call()
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            call()
        runs.append((time.perf_counter() - start) / number)
    return statistics.median(runs)
