"""Camera frame sources for the hardware env: every camera is an iterator of BGR frames.

The hardware env treats its camera as opaque: it calls ``next()`` on it once per control period
and treats whatever that raises as a camera failure. :func:`open_camera` turns the usual ways
of naming a camera into such an iterator:

- an OpenCV ``VideoCapture``, a device index (``0``) or a string OpenCV opens (``/dev/video0``,
  an ``rtsp://`` or ``http://`` stream, an image sequence such as ``frames/%06d.png``):
  :class:`VideoCaptureFrames`;
- the path of a single ``.bmp``, ``.png``, ``.jpg`` or ``.jpeg`` image that another process
  keeps replacing (the standalone device emulator writes one): :class:`SnapshotFrames`;
- any iterable of frames (a generator, the in-process emulator's camera): used as it is.

Examples:
    >>> import numpy as np
    >>> frames = open_camera(np.zeros((48, 64, 3), np.uint8) for _ in range(2))
    >>> next(frames).shape
    (48, 64, 3)
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Union

import cv2
import numpy as np

__all__ = ["CameraError", "CameraSpec", "SNAPSHOT_SUFFIXES", "SnapshotFrames", "VideoCaptureFrames", "open_camera"]

#: File suffixes that :func:`open_camera` reads as a snapshot that another process keeps replacing.
SNAPSHOT_SUFFIXES = (".bmp", ".png", ".jpg", ".jpeg")

CameraSpec = Union[int, str, Path, "cv2.VideoCapture", Iterable[np.ndarray]]


class CameraError(RuntimeError):
    """The camera gave no frame."""


class VideoCaptureFrames:
    """Frames from an OpenCV ``VideoCapture``, one per ``next()``.

    Args:
        capture: an open ``cv2.VideoCapture``, or what to open one with (a device index, a
            device path, a stream URL, an image-sequence pattern).

    Keyword Args:
        buffer_size: frames the driver may queue; 1 keeps the latency at one frame where the
            backend supports it (V4L2 does). ``None`` leaves the backend's default.

    Raises:
        CameraError: when the source cannot be opened, and from ``next()`` when it gives no frame.

    Examples:
        >>> VideoCaptureFrames("/nonexistent/camera%03d.png")
        Traceback (most recent call last):
        ...
        torchrl_mbae_envs.membrane.camera.CameraError: cannot open camera '/nonexistent/camera%03d.png' with OpenCV
    """

    def __init__(self, capture: int | str | cv2.VideoCapture, *, buffer_size: int | None = 1) -> None:
        self.name = repr(capture) if not isinstance(capture, cv2.VideoCapture) else "VideoCapture"
        self._capture = capture if isinstance(capture, cv2.VideoCapture) else cv2.VideoCapture(capture)
        if not self._capture.isOpened():
            raise CameraError(f"cannot open camera {self.name} with OpenCV")
        if buffer_size is not None:
            self._capture.set(cv2.CAP_PROP_BUFFERSIZE, buffer_size)

    def __iter__(self) -> Iterator[np.ndarray]:
        return self

    def __next__(self) -> np.ndarray:
        ok, frame = self._capture.read()
        if not ok or frame is None:
            raise CameraError(f"camera {self.name} gave no frame")
        return frame

    def close(self) -> None:
        self._capture.release()


class SnapshotFrames:
    """The current contents of an image file that another process keeps replacing.

    The writer must replace the file atomically (write a temporary file, then ``os.replace``),
    as the emulator does, so that a read never sees half an image. A writer that stops leaves
    the same image in place, which the hardware env detects as a frozen camera.

    Args:
        path: the image file.

    Examples:
        >>> import cv2, numpy as np, pathlib, tempfile
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "frame.bmp"
        >>> _ = cv2.imwrite(str(path), np.full((48, 64, 3), 7, np.uint8))
        >>> int(next(SnapshotFrames(path))[0, 0, 0])
        7
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __iter__(self) -> Iterator[np.ndarray]:
        return self

    def __next__(self) -> np.ndarray:
        frame = cv2.imread(str(self.path), cv2.IMREAD_COLOR)
        if frame is None:
            raise CameraError(f"no readable image at {self.path}")
        return frame


def open_camera(camera: CameraSpec) -> Iterator[np.ndarray]:
    """The iterator of frames that ``camera`` names (see the module docstring).

    Raises:
        CameraError: when OpenCV cannot open the source.
        TypeError: for anything that names no camera.

    Examples:
        >>> open_camera(3.5)
        Traceback (most recent call last):
        ...
        TypeError: camera must be a device index, a path or URL, a cv2.VideoCapture or an iterable of frames, got 3.5
    """
    if isinstance(camera, (str, Path)) and Path(camera).suffix.lower() in SNAPSHOT_SUFFIXES and "%" not in str(camera):
        return SnapshotFrames(camera)
    if isinstance(camera, (int, str, Path, cv2.VideoCapture)) and not isinstance(camera, bool):
        return VideoCaptureFrames(str(camera) if isinstance(camera, Path) else camera)
    if isinstance(camera, Iterable):
        return iter(camera)
    raise TypeError(
        "camera must be a device index, a path or URL, a cv2.VideoCapture or an iterable of frames, "
        f"got {camera!r}"
    )
