"""Camera ball tracker for the Membrane robot: where the ball is, how fast it moves, and when
the tracking is lost.

Per frame, :class:`BallTracker`:

1. undistorts the frame with the calibration's camera matrix and distortion (a precomputed
   remap, skipped for a distortion-free camera);
2. thresholds it in HSV to the ball's colour range and removes specks with a 3x3 opening;
3. takes the largest contour and its ``cv2.minEnclosingCircle``;
4. maps the circle's centre to robot units through the calibration's homography;
5. rejects implausible detections (radius out of bounds, outside the workspace, a jump
   faster than ``max_speed`` since the last accepted one) as *lost*;
6. filters the accepted positions with an :class:`AlphaBetaFilter` to estimate the velocity.

Examples:
    >>> import cv2, numpy as np
    >>> from torchrl_mbae_envs.membrane.calibration import BALL_COLOR_BGR, TrackerCalibration
    >>> homography = np.array([[0.05, 0, 0], [0, -0.05, 24], [0, 0, 1]])  # 20 px per unit, y up
    >>> tracker = BallTracker(TrackerCalibration.for_ideal_camera(image_size=(640, 480), homography=homography))
    >>> frame = np.full((480, 640, 3), 200, np.uint8)
    >>> estimate = tracker.update(cv2.circle(frame.copy(), (300, 200), 20, BALL_COLOR_BGR, -1))
    >>> estimate.lost, estimate.measurement.round(1).tolist()
    (False, [15.0, 14.0])
    >>> estimate = tracker.update(frame)
    >>> estimate.lost, estimate.reason
    (True, 'no pixel in the HSV range')
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from torchrl_mbae_envs.membrane.calibration import TrackerCalibration

__all__ = ["AlphaBetaFilter", "BallEstimate", "BallTracker"]


class AlphaBetaFilter:
    """Alpha-beta filter: the steady-state Kalman filter of a constant-velocity model.

    Each update predicts ``x + v dt``, then corrects the position by ``alpha`` and the velocity
    by ``beta / dt`` times the residual. The default ``beta = alpha**2 / (2 - alpha)`` is the
    Benedict-Bordner choice, which damps the velocity well for a given ``alpha``. A constant
    velocity is tracked without bias; an acceleration ``a`` (gravity in flight) leaves a velocity
    lag of about ``a * dt * (1 - alpha) / beta``, so raise ``alpha`` for a livelier estimate at
    the cost of more noise. The first measurement sets the position (velocity 0), the second
    the velocity by a plain difference; filtering starts with the third.

    Args:
        alpha: position gain, in ``(0, 1]``.
        beta: velocity gain, in ``(0, 4 - 2 alpha)`` for stability; ``None`` for Benedict-Bordner.

    Examples:
        >>> import numpy as np
        >>> filter_ = AlphaBetaFilter(alpha=0.5)
        >>> for step in range(40):
        ...     position, velocity = filter_.update(np.array([2.0 * step * 0.02, 1.0]), dt=0.02)
        >>> velocity.round(3).tolist()
        [2.0, 0.0]
    """

    def __init__(self, *, alpha: float = 0.5, beta: float | None = None):
        if not 0 < alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        beta = alpha**2 / (2 - alpha) if beta is None else beta
        if not 0 < beta < 4 - 2 * alpha:
            raise ValueError(f"beta must be in (0, 4 - 2 alpha) = (0, {4 - 2 * alpha}) for stability, got {beta}")
        self.alpha, self.beta = float(alpha), float(beta)
        self.reset()

    def reset(self, position: np.ndarray | None = None) -> None:
        """Forget the state. With ``position``, start from it as if it were the first measurement."""
        self.position: np.ndarray | None = None
        self.velocity: np.ndarray | None = None
        self._updates = 0
        if position is not None:
            self.position = np.array(position, dtype=np.float64)
            self.velocity = np.zeros_like(self.position)
            self._updates = 1

    @property
    def initialized(self) -> bool:
        return self.position is not None

    def predict(self, dt: float) -> np.ndarray:
        """Where the constant-velocity model puts the position ``dt`` seconds on (no update)."""
        if self.position is None:
            raise RuntimeError("predict() before the first update()")
        return self.position + self.velocity * dt

    def update(self, measurement: np.ndarray, *, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Fold in a measured position taken ``dt`` seconds after the previous one."""
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        measurement = np.asarray(measurement, dtype=np.float64)
        if self.position is None:
            self.position, self.velocity = measurement.copy(), np.zeros_like(measurement)
        elif self._updates == 1:
            self.velocity = (measurement - self.position) / dt
            self.position = measurement.copy()
        else:
            predicted = self.predict(dt)
            residual = measurement - predicted
            self.position = predicted + self.alpha * residual
            self.velocity = self.velocity + (self.beta / dt) * residual
        self._updates += 1
        return self.position.copy(), self.velocity.copy()


@dataclass(frozen=True)
class BallEstimate:
    """One frame's tracking result.

    Attributes:
        lost: True when no plausible ball was found in this frame.
        reason: why it is lost (``""`` when it is not).
        position: filtered position in robot units, ``(2,)``. While lost: the last estimate
            moved on at the last velocity (NaN before the first detection).
        velocity: filtered velocity in robot units per second, ``(2,)``. While lost: the last
            estimate (NaN before the first detection).
        measurement: this frame's unfiltered position in robot units, or None if nothing was detected.
        pixel: the detected centre in undistorted pixels, or None.
        radius_px: the detected radius in pixels, NaN if nothing was detected.
        frames_lost: consecutive lost frames up to and including this one.
    """

    lost: bool
    reason: str
    position: np.ndarray
    velocity: np.ndarray
    measurement: np.ndarray | None
    pixel: np.ndarray | None
    radius_px: float
    frames_lost: int


class BallTracker:
    """Find the ball in camera frames and estimate its position and velocity in robot units.

    Args:
        calibration: camera matrix, distortion, homography and HSV range.

    Keyword Args:
        dt: seconds between frames (the control period, 50 Hz by default); ``update`` can
            override it per frame.
        min_radius_px, max_radius_px: plausible radii of the ball's enclosing circle.
        max_speed: the fastest plausible ball, robot units per second: a detection farther
            from the last accepted one than this speed allows is lost. ``None`` disables it.
        workspace: ``((x_min, y_min), (x_max, y_max))`` in robot units; a detection outside is
            lost. ``None`` disables it.
        velocity_filter: the filter for position and velocity; a fresh
            :class:`AlphaBetaFilter` by default.

    A lost frame resets the filter: the next accepted detection starts it again from that
    detection and the last accepted one, so a stale velocity never carries over a gap.

    Examples:
        >>> import numpy as np
        >>> from torchrl_mbae_envs.membrane.calibration import TrackerCalibration
        >>> calibration = TrackerCalibration.for_ideal_camera(image_size=(64, 48), homography=np.eye(3))
        >>> BallTracker(calibration, workspace=((0, 0), (64, 48))).update(np.zeros((48, 64, 3), np.uint8)).frames_lost
        1
    """

    def __init__(
        self,
        calibration: TrackerCalibration,
        *,
        dt: float = 0.02,
        min_radius_px: float = 3.0,
        max_radius_px: float = 100.0,
        max_speed: float | None = None,
        workspace: tuple[tuple[float, float], tuple[float, float]] | None = None,
        velocity_filter: AlphaBetaFilter | None = None,
    ):
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        if not 0 <= min_radius_px < max_radius_px:
            raise ValueError(f"need 0 <= min_radius_px < max_radius_px, got {min_radius_px} and {max_radius_px}")
        if max_speed is not None and max_speed <= 0:
            raise ValueError(f"max_speed must be positive or None, got {max_speed}")
        if workspace is not None:
            workspace = np.asarray(workspace, dtype=np.float64)
            if workspace.shape != (2, 2) or np.any(workspace[0] >= workspace[1]):
                raise ValueError(f"workspace must be ((x_min, y_min), (x_max, y_max)), got {workspace.tolist()}")
        self.calibration = calibration
        self.dt = float(dt)
        self.min_radius_px, self.max_radius_px = float(min_radius_px), float(max_radius_px)
        self.max_speed = max_speed
        self.workspace = workspace
        self.velocity_filter = AlphaBetaFilter() if velocity_filter is None else velocity_filter
        self._undistort_maps = None
        if calibration.has_distortion:
            self._undistort_maps = cv2.initUndistortRectifyMap(
                calibration.camera_matrix,
                calibration.dist_coeffs,
                None,
                calibration.camera_matrix,
                calibration.image_size,
                cv2.CV_16SC2,
            )
        self._kernel = np.ones((3, 3), np.uint8)
        self.reset()

    def reset(self) -> None:
        """Forget the ball (call at an episode start)."""
        self.velocity_filter.reset()
        self._time = 0.0
        self._last_accepted: tuple[float, np.ndarray] | None = None  # (time, measurement)
        self._frames_lost = 0

    def undistort(self, frame: np.ndarray) -> np.ndarray:
        """The frame as an ideal pinhole camera with the same camera matrix would see it."""
        if self._undistort_maps is None:
            return frame
        return cv2.remap(frame, *self._undistort_maps, cv2.INTER_LINEAR)

    def ball_mask(self, frame: np.ndarray) -> np.ndarray:
        """The ``uint8`` mask (255 = ball colour) of an undistorted BGR frame."""
        hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
        low, high = self.calibration.hsv_low, self.calibration.hsv_high
        if low[0] <= high[0]:
            mask = cv2.inRange(hsv, low, high)
        else:  # the hue range wraps through 0
            mask = cv2.inRange(hsv, low, (179, *high[1:])) | cv2.inRange(hsv, (0, *low[1:]), high)
        return cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._kernel)

    def detect(self, frame: np.ndarray) -> tuple[np.ndarray, float] | None:
        """The enclosing circle ``(centre (2,), radius)`` of the largest ball-coloured blob of an
        undistorted frame, in pixels, or None."""
        contours, _ = cv2.findContours(self.ball_mask(frame), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        (u, v), radius = cv2.minEnclosingCircle(max(contours, key=cv2.contourArea))
        return np.array([u, v]), float(radius)

    def update(self, frame: np.ndarray, *, dt: float | None = None) -> BallEstimate:
        """Track the ball in the next BGR frame, taken ``dt`` (default ``self.dt``) seconds after the last."""
        dt = self.dt if dt is None else float(dt)
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        width, height = self.calibration.image_size
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.shape != (height, width, 3):
            got = (frame.shape, frame.dtype) if isinstance(frame, np.ndarray) else type(frame).__name__
            raise ValueError(f"frame must be a ({height}, {width}, 3) uint8 BGR image, got {got}")
        self._time += dt
        detection = self.detect(self.undistort(frame))
        if detection is None:
            return self._lost("no pixel in the HSV range", None, None, float("nan"))
        pixel, radius = detection
        measurement = self.calibration.pixel_to_robot(pixel[None])[0]
        reason = self._implausible(measurement, radius)
        if reason:
            return self._lost(reason, measurement, pixel, radius)
        if self._frames_lost and self._last_accepted is not None:
            # Restart from the last accepted detection so the velocity spans the gap.
            last_time, last_measurement = self._last_accepted
            self.velocity_filter.reset(last_measurement)
            position, velocity = self.velocity_filter.update(measurement, dt=self._time - last_time)
        else:
            position, velocity = self.velocity_filter.update(measurement, dt=dt)
        self._last_accepted = (self._time, measurement)
        self._frames_lost = 0
        return BallEstimate(
            lost=False,
            reason="",
            position=position,
            velocity=velocity,
            measurement=measurement,
            pixel=pixel,
            radius_px=radius,
            frames_lost=0,
        )

    def _implausible(self, measurement: np.ndarray, radius: float) -> str:
        if radius < self.min_radius_px:
            return f"radius {radius:.1f} px is below min_radius_px={self.min_radius_px}"
        if radius > self.max_radius_px:
            return f"radius {radius:.1f} px is above max_radius_px={self.max_radius_px}"
        if self.workspace is not None and (
            np.any(measurement < self.workspace[0]) or np.any(measurement > self.workspace[1])
        ):
            return f"position {measurement.round(3).tolist()} is outside the workspace {self.workspace.tolist()}"
        if self.max_speed is not None and self._last_accepted is not None:
            last_time, last_measurement = self._last_accepted
            elapsed = self._time - last_time
            speed = float(np.linalg.norm(measurement - last_measurement)) / elapsed
            if speed > self.max_speed:
                return f"jump at {speed:.1f} units/s over {elapsed:.3f} s exceeds max_speed={self.max_speed}"
        return ""

    def _lost(
        self, reason: str, measurement: np.ndarray | None, pixel: np.ndarray | None, radius: float
    ) -> BallEstimate:
        self._frames_lost += 1
        position = velocity = np.full(2, np.nan)
        if self.velocity_filter.initialized and self._last_accepted is not None:
            position = self.velocity_filter.predict(self._time - self._last_accepted[0])
            velocity = self.velocity_filter.velocity.copy()
        return BallEstimate(
            lost=True,
            reason=reason,
            position=position,
            velocity=velocity,
            measurement=measurement,
            pixel=pixel,
            radius_px=radius,
            frames_lost=self._frames_lost,
        )
