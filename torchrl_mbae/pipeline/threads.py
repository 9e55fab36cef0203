"""torch's thread count, kept across TorchRL's calls that change it."""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

__all__ = ["keep_num_threads"]


@contextmanager
def keep_num_threads(num_threads: int | None = None) -> Iterator[int]:
    """Runs the body at ``num_threads`` torch threads (default: the current count) and sets it back after.

    TorchRL raises the process's thread count when it closes a batched env or shuts a collector down (by
    its number of workers), and lowers it when it starts workers. On a small machine, two threads make
    the small ops of these networks several times slower, so every place that lets TorchRL close, step
    or shut down something runs inside this.

    Examples:
        >>> import torch
        >>> with keep_num_threads(1):
        ...     torch.set_num_threads(3)  # what a collector's shutdown does
        >>> torch.get_num_threads()
        1
    """
    threads = torch.get_num_threads() if num_threads is None else num_threads
    torch.set_num_threads(threads)
    try:
        yield threads
    finally:
        torch.set_num_threads(threads)
