"""Calibrate the tracking camera: write the calibration file that :class:`~torchrl_mbae_envs.membrane.tracker.BallTracker` reads.

Three independent parts, each from its own input; a part not given is kept from ``--base``:

- intrinsics and distortion from checkerboard images (``--images``), by ``cv2.calibrateCamera``;
- the homography from undistorted pixels to robot units, from one image of a checkerboard lying
  in the robot's plane (``--plane-image``) whose inner corner (column c, row r), in the order
  ``cv2.findChessboardCorners`` reports them, sits at ``origin + c * col_step + r * row_step``
  in robot units (the command prints the first corner's pixel to check the order against);
- the ball's HSV range from a sample frame and a rectangle inside the ball (``--hsv-sample``,
  ``--hsv-roi``).

Usage::

    python -m torchrl_mbae_envs.membrane.calibrate --output calibration.json --board 9x6 \\
        --images 'calib/*.png' \\
        --plane-image plane.png --plane-origin 2 28 --plane-col-step 2.5 0 --plane-row-step 0 -2.5 \\
        --hsv-sample ball.png --hsv-roi 310 230 12 12

Examples:
    >>> import numpy as np
    >>> frame = np.zeros((20, 20, 3), np.uint8)
    >>> frame[5:15, 5:15] = (0, 140, 255)  # an orange patch, HSV (16, 255, 255)
    >>> hsv_range_from_sample(frame, roi=(6, 6, 8, 8))
    ((10, 195, 195), (22, 255, 255))
"""
from __future__ import annotations

import argparse
import glob
import sys
from typing import Sequence

import cv2
import numpy as np

from torchrl_mbae_envs.membrane.calibration import DEFAULT_HSV_HIGH, DEFAULT_HSV_LOW, TrackerCalibration

__all__ = ["find_board_corners", "calibrate_camera", "board_homography", "hsv_range_from_sample", "main"]

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)


def find_board_corners(image: np.ndarray, *, board_size: tuple[int, int]) -> np.ndarray | None:
    """The ``(columns * rows, 2)`` inner corners of a checkerboard, sub-pixel refined, or None.

    The corners come row by row, in a fixed order on the board itself (OpenCV's own order may
    start at either end): corner (0, 0) is the one whose outer diagonal square is black, and
    the columns, then the rows, turn clockwise in the image. A board facing the camera with
    its black corner square top-left so has corner (0, 0) top-left, columns running right and
    rows down. For this to be unambiguous one of ``columns``, ``rows`` must be odd and the other
    even (as for the usual 9x6).

    Args:
        image: a BGR or grey image.
        board_size: inner corners ``(columns, rows)``.
    """
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    found, corners = cv2.findChessboardCorners(grey, board_size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
    if not found:
        return None
    corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), _SUBPIX_CRITERIA)
    grid = corners.reshape(board_size[1], board_size[0], 2).astype(np.float64)
    along_columns, along_rows = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    if along_columns[0] * along_rows[1] - along_columns[1] * along_rows[0] < 0:
        grid = grid[::-1]  # mirror the rows so that columns turn clockwise into rows
        along_columns, along_rows = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    outer_square = grid[0, 0] - 0.5 * (along_columns + along_rows)
    next_square = grid[0, 0] + 0.5 * (along_columns - along_rows)  # the other colour
    if _grey_at(grey, outer_square) > _grey_at(grey, next_square):
        grid = grid[::-1, ::-1]  # OpenCV started at the far end
    return grid.reshape(-1, 2)


def _grey_at(grey: np.ndarray, point: np.ndarray) -> float:
    u = int(np.clip(round(point[0]), 0, grey.shape[1] - 1))
    v = int(np.clip(round(point[1]), 0, grey.shape[0] - 1))
    return float(grey[v, u])


def calibrate_camera(
    images: Sequence[np.ndarray], *, board_size: tuple[int, int], min_views: int = 3
) -> tuple[np.ndarray, np.ndarray, float]:
    """Fit the camera matrix and distortion ``(k1, k2, p1, p2, k3)`` to checkerboard views.

    Returns ``(camera_matrix, dist_coeffs, rms_reprojection_error_px)``. Views where no board
    is found are skipped; fewer than ``min_views`` found is an error naming them.
    """
    if not images:
        raise ValueError("calibrate_camera needs at least one image")
    sizes = {image.shape[:2] for image in images}
    if len(sizes) != 1:
        raise ValueError(f"all calibration images must have one size, got {sorted(sizes)} (height, width)")
    columns, rows = board_size
    grid = np.zeros((columns * rows, 3), np.float32)
    grid[:, :2] = np.mgrid[0:columns, 0:rows].T.reshape(-1, 2)  # board units: one square
    found = [find_board_corners(image, board_size=board_size) for image in images]
    views = [corners.astype(np.float32) for corners in found if corners is not None]
    if len(views) < min_views:
        missing = [index for index, corners in enumerate(found) if corners is None]
        raise ValueError(
            f"a {columns}x{rows} checkerboard was found in {len(views)} of {len(images)} images, at least"
            f" {min_views} needed; not found in images {missing}"
        )
    height, width = images[0].shape[:2]
    rms, camera_matrix, dist_coeffs, _, _ = cv2.calibrateCamera(
        [grid] * len(views), views, (width, height), None, None
    )
    return camera_matrix, dist_coeffs.ravel(), float(rms)


def board_homography(
    image: np.ndarray,
    *,
    camera_matrix: np.ndarray,
    dist_coeffs: np.ndarray,
    board_size: tuple[int, int],
    origin: Sequence[float],
    col_step: Sequence[float],
    row_step: Sequence[float],
) -> np.ndarray:
    """The homography from undistorted pixels to robot units, from a board lying in the robot's plane.

    Inner corner (column c, row r) is at ``origin + c * col_step + r * row_step`` in robot units.
    """
    corners = find_board_corners(image, board_size=board_size)
    if corners is None:
        raise ValueError(f"no {board_size[0]}x{board_size[1]} checkerboard found in the plane image")
    undistorted = cv2.undistortPoints(corners[:, None], camera_matrix, dist_coeffs, P=camera_matrix).reshape(-1, 2)
    columns, rows = board_size
    c, r = np.meshgrid(np.arange(columns), np.arange(rows))  # row-major, as OpenCV reports corners
    robot = np.asarray(origin, float) + np.outer(c.ravel(), col_step) + np.outer(r.ravel(), row_step)
    homography, _ = cv2.findHomography(undistorted, robot)
    if homography is None:
        raise ValueError("the plane image's corners give no homography (are col_step and row_step parallel?)")
    return homography


def hsv_range_from_sample(
    frame: np.ndarray,
    *,
    roi: tuple[int, int, int, int],
    percentiles: tuple[float, float] = (1.0, 99.0),
    margin: tuple[int, int, int] = (6, 60, 60),
) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """An HSV range for the ball from a BGR frame and a rectangle ``(x, y, width, height)`` inside it.

    The range spans the given percentiles of the rectangle's H, S and V, widened by ``margin``.
    Hue is treated as a circle, so a red ball whose hues straddle 0 gets a wrapping range
    (``low H > high H``).
    """
    x, y, w, h = roi
    frame_h, frame_w = frame.shape[:2]
    if w < 1 or h < 1 or x < 0 or y < 0 or x + w > frame_w or y + h > frame_h:
        raise ValueError(f"roi {roi} must lie inside the {frame_w}x{frame_h} frame")
    hsv = cv2.cvtColor(frame[y : y + h, x : x + w], cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(np.float64)
    angle = hsv[:, 0] * (2 * np.pi / 180)
    mean_hue = np.arctan2(np.sin(angle).mean(), np.cos(angle).mean()) * 180 / (2 * np.pi)
    shift = 90 - mean_hue  # centre the hues at 90 so no percentile straddles the wrap
    hue = (hsv[:, 0] + shift) % 180
    low_p, high_p = percentiles
    hue_low, hue_high = np.percentile(hue, low_p) - margin[0], np.percentile(hue, high_p) + margin[0]
    if hue_high - hue_low >= 179:
        hue_bounds = (0, 179)
    else:
        hue_bounds = (int(np.floor(hue_low - shift)) % 180, int(np.ceil(hue_high - shift)) % 180)
    saturation_value = hsv[:, 1:]
    low = np.maximum(np.percentile(saturation_value, low_p, axis=0).astype(int) - margin[1:], 0)
    high = np.minimum(np.percentile(saturation_value, high_p, axis=0).astype(int) + margin[1:], 255)
    return (hue_bounds[0], int(low[0]), int(low[1])), (hue_bounds[1], int(high[0]), int(high[1]))


def _read_image(path: str) -> np.ndarray:
    image = cv2.imread(path, cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"cannot read image {path!r}")
    return image


def _board_size(text: str) -> tuple[int, int]:
    try:
        columns, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"board must be COLUMNSxROWS of inner corners, e.g. 9x6; got {text!r}")
    return columns, rows


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m torchrl_mbae_envs.membrane.calibrate", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--output", required=True, help="the calibration file to write (JSON)")
    parser.add_argument("--base", help="an existing calibration file; parts not recomputed are kept from it")
    parser.add_argument("--board", type=_board_size, default=(9, 6), help="inner corners COLUMNSxROWS (9x6)")
    parser.add_argument("--images", nargs="+", help="checkerboard images (or glob patterns) for the intrinsics")
    parser.add_argument("--plane-image", help="image of a checkerboard lying in the robot's plane")
    parser.add_argument("--plane-origin", nargs=2, type=float, metavar=("X", "Y"), help="robot xy of corner (0, 0)")
    parser.add_argument("--plane-col-step", nargs=2, type=float, metavar=("DX", "DY"), help="robot xy per column")
    parser.add_argument("--plane-row-step", nargs=2, type=float, metavar=("DX", "DY"), help="robot xy per row")
    parser.add_argument("--hsv-sample", help="a frame showing the ball")
    parser.add_argument(
        "--hsv-roi", nargs=4, type=int, metavar=("X", "Y", "W", "H"), help="a rectangle inside the ball"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the calibration command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    base = TrackerCalibration.load(args.base) if args.base else None
    plane_args = (args.plane_origin, args.plane_col_step, args.plane_row_step)
    if args.plane_image and None in plane_args:
        parser.error("--plane-image needs --plane-origin, --plane-col-step and --plane-row-step")
    if bool(args.hsv_sample) != bool(args.hsv_roi):
        parser.error("--hsv-sample and --hsv-roi go together")
    if base is None and not (args.images and args.plane_image):
        parser.error("without --base, both --images and --plane-image are needed")

    if args.images:
        paths = sorted({path for pattern in args.images for path in (glob.glob(pattern) or [pattern])})
        images = [_read_image(path) for path in paths]
        camera_matrix, dist_coeffs, rms = calibrate_camera(images, board_size=args.board)
        image_size = (images[0].shape[1], images[0].shape[0])
        print(f"intrinsics from {len(paths)} images: RMS reprojection error {rms:.3f} px")
    else:
        camera_matrix, dist_coeffs, rms = base.camera_matrix, base.dist_coeffs, base.reprojection_error_px
        image_size = base.image_size

    if args.plane_image:
        plane = _read_image(args.plane_image)
        if (plane.shape[1], plane.shape[0]) != tuple(image_size):
            raise ValueError(
                f"plane image is {plane.shape[1]}x{plane.shape[0]} pixels, the camera's {image_size[0]}x{image_size[1]}"
            )
        homography = board_homography(
            plane,
            camera_matrix=camera_matrix,
            dist_coeffs=dist_coeffs,
            board_size=args.board,
            origin=args.plane_origin,
            col_step=args.plane_col_step,
            row_step=args.plane_row_step,
        )
    else:
        homography = base.homography

    if args.hsv_sample:
        hsv_low, hsv_high = hsv_range_from_sample(_read_image(args.hsv_sample), roi=tuple(args.hsv_roi))
        print(f"HSV range from {args.hsv_sample}: {hsv_low} .. {hsv_high}")
    elif base is not None:
        hsv_low, hsv_high = base.hsv_low, base.hsv_high
    else:
        hsv_low, hsv_high = DEFAULT_HSV_LOW, DEFAULT_HSV_HIGH

    calibration = TrackerCalibration(
        image_size=image_size,
        camera_matrix=camera_matrix,
        dist_coeffs=dist_coeffs,
        homography=homography,
        hsv_low=hsv_low,
        hsv_high=hsv_high,
        reprojection_error_px=rms,
    )
    if args.plane_image:
        u, v = calibration.robot_to_pixel([args.plane_origin])[0]
        print(f"homography from {args.plane_image}: board corner (0, 0) is at undistorted pixel ({u:.1f}, {v:.1f})")
    calibration.save(args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
