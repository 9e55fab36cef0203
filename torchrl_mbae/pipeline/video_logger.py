"""A TorchRL logger that writes each logged video as an MP4 file, with OpenCV."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from torch import Tensor
from torchrl.record.loggers import Logger

__all__ = ["MP4Logger"]


class MP4Logger(Logger):
    """Writes every :meth:`log_video` (a ``[1, T, C, H, W]`` or ``[T, C, H, W]`` uint8 video, as TorchRL's
    :class:`~torchrl.record.VideoRecorder` dumps it) to ``<directory>/<name>.mp4``.

    It logs videos only: TorchRL's video loggers (CSV, TensorBoard) need torchvision or moviepy, which
    this project does not install; OpenCV is there already.

    Args:
        directory (str or Path): where the files go (created).

    Keyword Args:
        fps (int): frames per second of the files. Defaults to 50 (the Membrane robot's control rate).

    Examples:
        >>> import tempfile, torch
        >>> logger = MP4Logger(tempfile.mkdtemp(), fps=10)
        >>> video = torch.zeros(1, 5, 3, 32, 48, dtype=torch.uint8)
        >>> logger.log_video("episode", video)
        >>> [path.name for path in logger.written], logger.written[0].stat().st_size > 0
        (['episode.mp4'], True)
    """

    def __init__(self, directory: str | Path, *, fps: int = 50) -> None:
        self.fps = fps
        self.written: list[Path] = []
        super().__init__(exp_name="video", log_dir=str(directory))

    def _create_experiment(self) -> Path:
        directory = Path(self.log_dir)
        directory.mkdir(parents=True, exist_ok=True)
        return directory

    def log_video(self, name: str, video: Tensor, step: int | None = None, **kwargs: Any) -> None:
        frames = video.squeeze(0) if video.dim() == 5 else video
        if frames.dim() != 4 or frames.shape[1] not in (1, 3):
            raise ValueError(f"video of shape {tuple(video.shape)}: expected [1, T, C, H, W] or [T, C, H, W], C 1 or 3")
        frames = frames.expand(-1, 3, -1, -1).permute(0, 2, 3, 1).contiguous().numpy().astype(np.uint8)
        path = self.experiment / f"{name}.mp4"
        height, width = frames.shape[1:3]
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (width, height))
        if not writer.isOpened():
            raise OSError(f"cannot write {path}: OpenCV has no MP4 encoder here")
        for frame in frames:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()
        self.written.append(path)

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        raise TypeError(f"MP4Logger writes videos only, not the scalar {name!r}")

    def log_hparams(self, cfg: Any) -> None:
        raise TypeError("MP4Logger writes videos only, not hyperparameters")

    def log_histogram(self, name: str, data: Sequence, **kwargs: Any) -> None:
        raise TypeError(f"MP4Logger writes videos only, not the histogram {name!r}")

    def __repr__(self) -> str:
        return f"MP4Logger({str(self.log_dir)!r}, fps={self.fps})"
