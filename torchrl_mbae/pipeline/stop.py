"""Stopping a training run on SIGINT or SIGTERM without ever leaving a half-updated state behind."""
from __future__ import annotations

import os
import signal
import sys
from types import FrameType, TracebackType

__all__ = ["StopSignals"]


class StopSignals:
    """A context that turns SIGINT (Ctrl-C) and SIGTERM (``timeout``, SLURM, ``docker stop``) into a stop request.

    The first signal only sets :attr:`signal_name`: the loop finishes what it is doing, writes a
    consistent checkpoint and ends. A second signal means "now": the process exits at once with
    status ``128 + signal`` and one line, writing nothing, so the last checkpoint written stays the
    newest, and a resume from it is the same as a resume after SIGKILL.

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
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None

    @property
    def signal_name(self) -> str | None:
        """The name of the first signal received (``"SIGTERM"``), or ``None``."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
            return
        # an exception here could land inside a half-done update or checkpoint write (and be masked by what
        # catches it): exit, and let the last checkpoint written be the state a resume continues from
        sys.stderr.write(f"second {signal.Signals(signum).name}: exiting now without a new checkpoint; the last "
                         "checkpoint written stays the newest\n")
        sys.stderr.flush()
        os._exit(128 + signum)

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
