"""The camera calibration the ball tracker reads: intrinsics, distortion, the image-to-robot
homography and the ball's HSV range, stored as one JSON file.

File format (``"format": "membrane-tracker-calibration"``, ``"version": 1``)::

    {
      "format": "membrane-tracker-calibration",
      "version": 1,
      "image_size": [640, 480],                    # width, height in pixels
      "camera_matrix": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
      "dist_coeffs": [k1, k2, p1, p2, k3],         # OpenCV's order; 4, 5, 8, 12 or 14 values
      "homography": [[...], [...], [...]],         # undistorted pixel (u, v, 1) -> robot (x, y, 1)
      "hsv_low": [8, 150, 150],                    # cv2.inRange bounds, H in 0..179;
      "hsv_high": [24, 255, 255],                  # hsv_low H > hsv_high H wraps through red
      "reprojection_error_px": 0.12                # RMS of the intrinsic fit, or null
    }

``python -m torchrl_mbae_envs.membrane.calibrate`` writes it (see :mod:`torchrl_mbae_envs.membrane.calibrate`).

Examples:
    >>> import numpy as np
    >>> homography = np.array([[0.05, 0, -16], [0, -0.05, 24], [0, 0, 1]])  # 20 px per unit, y up
    >>> calibration = TrackerCalibration.for_ideal_camera(image_size=(640, 480), homography=homography)
    >>> calibration.pixel_to_robot([[320, 240], [340, 220]]).round(6).tolist()
    [[0.0, 12.0], [1.0, 13.0]]
    >>> calibration.robot_to_pixel([[1.0, 13.0]]).round(6).tolist()
    [[340.0, 220.0]]
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

# the ball's colour and its HSV range are defined once, with the drawing the emulator's camera shows
from torchrl_mbae_envs.membrane.drawing import BALL_COLOR_BGR
from torchrl_mbae_envs.membrane.drawing import BALL_HSV_LOWER as DEFAULT_HSV_LOW
from torchrl_mbae_envs.membrane.drawing import BALL_HSV_UPPER as DEFAULT_HSV_HIGH

__all__ = ["BALL_COLOR_BGR", "DEFAULT_HSV_LOW", "DEFAULT_HSV_HIGH", "TrackerCalibration"]

_FORMAT = "membrane-tracker-calibration"
_VERSION = 1
_DIST_COEFF_COUNTS = (4, 5, 8, 12, 14)
_HSV_MAX = (179, 255, 255)


def _matrix(value: Any, name: str) -> np.ndarray:
    matrix = np.asarray(value, dtype=np.float64)
    if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise ValueError(f"{name} must be a finite 3x3 matrix, got {np.asarray(value).tolist()}")
    return matrix


def _hsv(value: Sequence[int], name: str) -> tuple[int, int, int]:
    hsv = tuple(int(v) for v in value)
    if len(hsv) != 3 or not all(0 <= v <= high for v, high in zip(hsv, _HSV_MAX)):
        raise ValueError(f"{name} must be (H, S, V) with H in 0..179 and S, V in 0..255, got {tuple(value)}")
    return hsv


@dataclass(frozen=True, eq=False, kw_only=True)
class TrackerCalibration:
    """A camera calibration for :class:`~torchrl_mbae_envs.membrane.tracker.BallTracker`.

    Args:
        image_size: ``(width, height)`` of the frames, in pixels.
        camera_matrix: the 3x3 intrinsic matrix.
        dist_coeffs: OpenCV distortion coefficients ``(k1, k2, p1, p2[, k3, ...])``.
        homography: 3x3, maps *undistorted* pixel coordinates to robot units on the robot's plane.
        hsv_low, hsv_high: the ball's HSV range; ``hsv_low[0] > hsv_high[0]`` wraps the hue
            through 0 (for a red ball).
        reprojection_error_px: RMS reprojection error of the intrinsic fit, if known.

    Examples:
        >>> import numpy as np
        >>> calibration = TrackerCalibration(image_size=(640, 480), camera_matrix=np.eye(3),
        ...                                  dist_coeffs=np.zeros(5), homography=np.eye(3))
        >>> calibration.has_distortion
        False
    """

    image_size: tuple[int, int]
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    homography: np.ndarray
    hsv_low: tuple[int, int, int] = field(default=DEFAULT_HSV_LOW)
    hsv_high: tuple[int, int, int] = field(default=DEFAULT_HSV_HIGH)
    reprojection_error_px: float | None = None

    def __post_init__(self) -> None:
        size = tuple(int(v) for v in self.image_size)
        if len(size) != 2 or min(size) < 1:
            raise ValueError(f"image_size must be (width, height) in pixels, got {self.image_size}")
        dist = np.asarray(self.dist_coeffs, dtype=np.float64).ravel()
        if dist.size not in _DIST_COEFF_COUNTS or not np.isfinite(dist).all():
            raise ValueError(f"dist_coeffs must be {_DIST_COEFF_COUNTS} finite values, got {dist.tolist()}")
        homography = _matrix(self.homography, "homography")
        if abs(np.linalg.det(homography)) < 1e-12:
            raise ValueError(f"homography is singular: {homography.tolist()}")
        low, high = _hsv(self.hsv_low, "hsv_low"), _hsv(self.hsv_high, "hsv_high")
        if low[1] > high[1] or low[2] > high[2]:
            raise ValueError(f"hsv_low {low} must not exceed hsv_high {high} in S and V")
        for name, value in (
            ("image_size", size),
            ("camera_matrix", _matrix(self.camera_matrix, "camera_matrix")),
            ("dist_coeffs", dist),
            ("homography", homography),
            ("hsv_low", low),
            ("hsv_high", high),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def for_ideal_camera(
        cls,
        *,
        image_size: tuple[int, int],
        homography: np.ndarray,
        hsv_low: Sequence[int] = DEFAULT_HSV_LOW,
        hsv_high: Sequence[int] = DEFAULT_HSV_HIGH,
    ) -> TrackerCalibration:
        """A distortion-free camera (a synthetic one, such as the emulator's): only the homography matters.

        Examples:
            >>> import numpy as np
            >>> TrackerCalibration.for_ideal_camera(image_size=(64, 48), homography=np.eye(3)).camera_matrix[0].tolist()
            [64.0, 0.0, 32.0]
        """
        width, height = image_size
        focal = float(max(width, height))
        camera_matrix = np.array([[focal, 0, width / 2], [0, focal, height / 2], [0, 0, 1]])
        return cls(
            image_size=image_size,
            camera_matrix=camera_matrix,
            dist_coeffs=np.zeros(5),
            homography=homography,
            hsv_low=hsv_low,
            hsv_high=hsv_high,
        )

    @property
    def has_distortion(self) -> bool:
        """Whether undistorting changes the image at all."""
        return bool(np.any(self.dist_coeffs))

    def pixel_to_robot(self, pixels: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Map ``(n, 2)`` undistorted pixel coordinates to ``(n, 2)`` robot coordinates."""
        return _apply_homography(self.homography, pixels)

    def robot_to_pixel(self, points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Map ``(n, 2)`` robot coordinates to ``(n, 2)`` undistorted pixel coordinates."""
        return _apply_homography(np.linalg.inv(self.homography), points)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready contents of a calibration file."""
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "image_size": list(self.image_size),
            "camera_matrix": self.camera_matrix.tolist(),
            "dist_coeffs": self.dist_coeffs.tolist(),
            "homography": self.homography.tolist(),
            "hsv_low": list(self.hsv_low),
            "hsv_high": list(self.hsv_high),
            "reprojection_error_px": self.reprojection_error_px,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "calibration") -> TrackerCalibration:
        """Build from the contents of a calibration file; ``source`` names it in errors."""
        if data.get("format") != _FORMAT or data.get("version") != _VERSION:
            raise ValueError(
                f"{source}: expected format {_FORMAT!r} version {_VERSION}, got"
                f" {data.get('format')!r} version {data.get('version')!r}"
            )
        required = ("image_size", "camera_matrix", "dist_coeffs", "homography", "hsv_low", "hsv_high")
        missing = [key for key in required if key not in data]
        if missing:
            raise ValueError(f"{source}: missing keys {missing}")
        return cls(reprojection_error_px=data.get("reprojection_error_px"), **{key: data[key] for key in required})

    def save(self, path: str | Path) -> None:
        """Write the calibration file.

        Examples:
            >>> import numpy as np, tempfile, pathlib
            >>> calibration = TrackerCalibration.for_ideal_camera(image_size=(64, 48), homography=np.eye(3))
            >>> path = pathlib.Path(tempfile.mkdtemp()) / "calibration.json"
            >>> calibration.save(path)
            >>> TrackerCalibration.load(path).image_size
            (64, 48)
        """
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> TrackerCalibration:
        """Read a calibration file written by :meth:`save`."""
        return cls.from_dict(json.loads(Path(path).read_text()), source=str(path))


def _apply_homography(homography: np.ndarray, points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {points.shape}")
    mapped = np.column_stack([points, np.ones(len(points))]) @ homography.T
    return mapped[:, :2] / mapped[:, 2:]
