"""The training run's progress bar."""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from typing import TextIO

from tqdm import tqdm

__all__ = ["TrainingProgress", "frames_to_collect"]


def frames_to_collect(*, frames: int, total_frames: int, frames_per_batch: int) -> int:
    """The frame count a run ends at: TorchRL's collectors deliver whole batches, so the frames still to
    collect round up to a multiple of ``frames_per_batch``.

    Examples:
        >>> frames_to_collect(frames=0, total_frames=4000, frames_per_batch=2048)
        4096
        >>> frames_to_collect(frames=5000, total_frames=4000, frames_per_batch=2048)
        5000
    """
    remaining = max(total_frames - frames, 0)
    return frames + math.ceil(remaining / frames_per_batch) * frames_per_batch


class TrainingProgress:
    """Frames collected out of those the run ends at, the mean return of the last 20 training episodes and
    the last evaluation's return.

    The batch that ends the run counts without a refresh: the final line, written once by :meth:`close`
    after the last evaluation, shows that evaluation (a log file, not a terminal, gets each refresh as a
    line of its own).

    Keyword Args:
        total (int): the frame count the run ends at (:func:`frames_to_collect`).
        initial (int): the frames collected already (a resumed run's).
        enabled (bool): draw the bar. Defaults to ``True``.
        file (text stream, optional): where the bar goes. Defaults to standard error.

    Examples:
        >>> import io, time
        >>> log = io.StringIO()
        >>> progress = TrainingProgress(total=200, initial=0, file=log)
        >>> progress.add_returns([1.0, 3.0])
        >>> progress.advance(100, last_eval=-5.0)
        >>> time.sleep(0.2)  # past tqdm's minimum interval between two refreshes
        >>> progress.advance(100, last_eval=-5.0)
        >>> progress.show(last_eval=-2.0)
        >>> progress.close()
        >>> [line.split("|")[0] for line in log.getvalue().split(chr(13)) if "200/200" in line]
        ['100%']
        >>> log.getvalue().rstrip().endswith("return=2.00, eval=-2.00]")
        True
    """

    def __init__(self, *, total: int, initial: int, enabled: bool = True, file: TextIO | None = None) -> None:
        self.returns: deque[float] = deque(maxlen=20)
        self.bar = tqdm(total=total, initial=initial, unit="frames", disable=not enabled, dynamic_ncols=True, file=file)

    def add_returns(self, returns: Iterable[float]) -> None:
        """Adds the returns of training episodes that just ended."""
        self.returns.extend(returns)

    def advance(self, frames: int, *, last_eval: float | None) -> None:
        """Counts ``frames`` more frames and shows ``last_eval``; refreshes unless the frames end the run."""
        if self.bar.n + frames >= self.bar.total:
            self.bar.n += frames
        else:
            self.bar.update(frames)
        self.show(last_eval=last_eval)

    def show(self, *, last_eval: float | None) -> None:
        """Shows the recent training return and ``last_eval`` from the next refresh on."""
        postfix = {}
        if self.returns:
            postfix["return"] = f"{sum(self.returns) / len(self.returns):.2f}"
        if last_eval is not None:
            postfix["eval"] = f"{last_eval:.2f}"
        self.bar.set_postfix(postfix, refresh=False)

    def close(self) -> None:
        """Writes the final line."""
        self.bar.close()
