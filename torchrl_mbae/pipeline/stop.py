"""Stopping a training run on SIGINT or SIGTERM without ever leaving a half-updated state behind."""
from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator
from types import FrameType, TracebackType

__all__ = ["StopSignals"]


class StopSignals:
    """A context that turns SIGINT (Ctrl-C) and SIGTERM (``timeout``, SLURM, ``docker stop``) into a stop request.

    The first signal only sets :attr:`signal_name`: the loop finishes what it is doing, writes a
    consistent checkpoint and ends. A second signal means "now". Inside a :meth:`critical`
    section (where the state is half-updated, for example between two loss steps of one update)
    the process exits at once with status ``128 + signal``, writing nothing, so the last
    consistent checkpoint stays the newest; elsewhere it raises ``KeyboardInterrupt``, which the
    loop may answer with a checkpoint of the consistent state it holds.

    Keyword Args:
        signals (tuple of signal.Signals): the signals handled. Defaults to SIGINT and SIGTERM.

    Examples:
        >>> import os, signal
        >>> with StopSignals() as stop:
        ...     os.kill(os.getpid(), signal.SIGTERM)
        ...     stop.signal_name
        'SIGTERM'
        >>> signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        True
    """

    def __init__(self, *, signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.signals = signals
        self.signum: int | None = None
        self._critical = 0
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None

    @property
    def signal_name(self) -> str | None:
        """The name of the first signal received (``"SIGTERM"``), or ``None``."""
        return None if self.signum is None else signal.Signals(self.signum).name

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        """A section that a second signal never interrupts half-way: it exits the process instead."""
        self._critical += 1
        try:
            yield
        finally:
            self._critical -= 1

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
            return
        name = signal.Signals(signum).name
        if self._critical:
            # an exception here could land inside a half-done update (and be masked by what catches it)
            sys.stderr.write(
                f"second {name} during an update: exiting now without a checkpoint; "
                "the last checkpoint written stays the newest\n"
            )
            sys.stderr.flush()
            os._exit(128 + signum)
        raise KeyboardInterrupt(f"second {name}")

    def __enter__(self) -> StopSignals:
        self.signum = None
        for signum in self.signals:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()
