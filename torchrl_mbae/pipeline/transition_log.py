"""An append-only log of collected transitions, one file per collected batch."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import torch
from tensordict import TensorDictBase

from torchrl_mbae.pipeline.checkpoint import CheckpointError, load_plain_file, tensordict_from_state, tensordict_state

__all__ = ["TransitionLog"]


class TransitionLog:
    """Writes every collected batch to its own file, so a session that dies keeps what it collected.

    A replay buffer lives in memory and reaches disk only with a checkpoint; on a robot, where each
    transition costs wall-clock time and wear, the log makes every batch durable as soon as it is
    collected. Files are written through a temporary name, so a crash never leaves a torn one. They
    hold plain tensors only and load with ``weights_only=True``, so a planted file cannot run code.

    Args:
        directory (str or Path): where the batch files go (created if missing).

    Examples:
        >>> import tempfile, torch
        >>> from tensordict import TensorDict
        >>> log = TransitionLog(tempfile.mkdtemp())
        >>> for i in range(3):
        ...     _ = log.append(TensorDict(x=torch.full((4,), float(i)), batch_size=[4]))
        >>> log.load(max_frames=6)["x"].tolist()
        [1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0]
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._next_index = len(self.files())

    @classmethod
    def existing(cls, directory: str | Path, *, batches: int | None = None) -> TransitionLog:
        """The log in ``directory``, which must exist and hold at least ``batches`` batches (one line if not)."""
        directory = Path(directory)
        found = len(sorted(directory.glob("batch_*.pt"))) if directory.is_dir() else 0
        if not directory.is_dir() or (batches is not None and found < batches):
            needed = "" if batches is None else f"; the checkpoint needs its first {batches} batches"
            raise CheckpointError(f"transition log {directory} holds {found} batches{needed}: was the run directory "
                                  "copied without its transitions/ folder?")
        return cls(directory)

    def __len__(self) -> int:
        return self._next_index

    def files(self) -> list[Path]:
        """The batch files, oldest first."""
        return sorted(self.directory.glob("batch_*.pt"))

    def truncate(self, batches: int) -> None:
        """Drops the batches past the first ``batches``, newest first, so that a crash midway leaves a log
        that is still the first batches of the run (a resume truncates again)."""
        for path in reversed(self.files()[batches:]):
            path.unlink()
        self._next_index = min(self._next_index, batches)

    def copy_from(self, other: TransitionLog, batches: int | None = None) -> None:
        """Copies the first ``batches`` batches of ``other`` (all of them: ``None``) into this empty log."""
        if len(self):
            raise CheckpointError(f"transition log {self.directory} already holds {len(self)} batches: a resumed run "
                                  f"would add {other.directory}'s to them; resume into another run directory")
        for path in other.files()[:batches]:
            shutil.copyfile(path, self.directory / path.name)
        self._next_index = len(self.files())

    def append(self, batch: TensorDictBase) -> Path:
        """Writes ``batch`` (flat, on the CPU) as the next file."""
        path = self.directory / f"batch_{self._next_index:08d}.pt"
        tmp = path.with_name(path.name + ".tmp")
        torch.save(tensordict_state(batch), tmp)
        os.replace(tmp, path)
        self._next_index += 1
        return path

    def load(self, *, max_frames: int, batches: int | None = None) -> TensorDictBase | None:
        """The newest whole batches holding at least ``max_frames`` frames, concatenated (``None`` if empty),
        among the first ``batches`` (all: ``None``)."""
        loaded: list[TensorDictBase] = []
        frames = 0
        for path in reversed(self.files()[:batches]):
            if frames >= max_frames:
                break
            stored = load_plain_file(path, what="transition-log file")
            if not isinstance(stored, dict) or set(stored) != {"batch_size", "data"}:
                raise CheckpointError(f"transition-log file {path} is not a batch written by TransitionLog")
            batch = tensordict_from_state(stored)
            loaded.append(batch)
            frames += batch.numel()
        if not loaded:
            return None
        return torch.cat(loaded[::-1])
