"""The camera ball tracker, its calibration file and the calibration command, on synthetic images.

A known synthetic camera (camera matrix and lens distortion below) renders checkerboards and
balls: a scene is drawn as an ideal pinhole image, then warped through the lens distortion.
"""
from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from torchrl_mbae_envs.membrane import calibrate
from torchrl_mbae_envs.membrane.calibrate import board_homography, calibrate_camera, find_board_corners, hsv_range_from_sample
from torchrl_mbae_envs.membrane.calibration import BALL_COLOR_BGR, DEFAULT_HSV_HIGH, DEFAULT_HSV_LOW, TrackerCalibration
from torchrl_mbae_envs.membrane.tracker import AlphaBetaFilter, BallTracker

WIDTH, HEIGHT = 640, 480
CAMERA_MATRIX = np.array([[520.0, 0.0, 330.0], [0.0, 515.0, 235.0], [0.0, 0.0, 1.0]])
DIST_COEFFS = np.array([-0.25, 0.08, 0.001, -0.0015, 0.0])  # clear barrel distortion
BOARD = (9, 6)  # inner corners; corner (c, r) is at board coordinates (c, r), one unit per square
# The plane board lies in the robot's plane: corner (c, r) is at robot (2 + 2.5 c, 28 - 2.5 r).
PLANE_ORIGIN, PLANE_COL_STEP, PLANE_ROW_STEP = (2.0, 28.0), (2.5, 0.0), (0.0, -2.5)
PLANE_POSE = (np.array([0.15, -0.2, 0.05]), np.array([-4.0, -2.5, 16.0]))
# 20 pixels per robot unit, robot y up: the distortion-free camera of most tracker tests.
IDEAL_HOMOGRAPHY = np.array([[0.05, 0.0, 0.0], [0.0, -0.05, 24.0], [0.0, 0.0, 1.0]])
BACKGROUND_BGR = (205, 208, 210)


def ideal_calibration(**kwargs) -> TrackerCalibration:
    return TrackerCalibration.for_ideal_camera(image_size=(WIDTH, HEIGHT), homography=IDEAL_HOMOGRAPHY, **kwargs)


def board_texture(pixels_per_square: int = 48, margin: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A grey checkerboard image, black outer square at corner (0, 0), white border; and the
    3x3 map from its pixel coordinates to board coordinates."""
    columns, rows = BOARD
    width, height = ((columns + 1 + 2 * margin) * pixels_per_square, (rows + 1 + 2 * margin) * pixels_per_square)
    scale, offset = 1 / pixels_per_square, -margin - 1 + 0.5 / pixels_per_square  # pixel centres
    x, y = np.meshgrid(np.arange(width) * scale + offset, np.arange(height) * scale + offset)
    on_board = (x >= -1) & (x < columns) & (y >= -1) & (y < rows)
    black = on_board & ((np.floor(x) + np.floor(y)) % 2 == 0)
    texture = cv2.GaussianBlur(np.where(black, 20, 235).astype(np.uint8), (0, 0), 1.0)  # band-limit before warping
    return texture, np.array([[scale, 0, offset], [0, scale, offset], [0, 0, 1]])


class SyntheticCamera:
    """The known camera: draws ideal pinhole images and distorts them through the lens."""

    def __init__(self):
        u, v = np.meshgrid(np.arange(WIDTH, dtype=np.float64), np.arange(HEIGHT, dtype=np.float64))
        observed = np.stack([u.ravel(), v.ravel()], axis=1)[:, None]
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)
        ideal = cv2.undistortPoints(observed, CAMERA_MATRIX, DIST_COEFFS, P=CAMERA_MATRIX, criteria=criteria)
        ideal = ideal.reshape(HEIGHT, WIDTH, 2).astype(np.float32)
        self._map_x, self._map_y = ideal[..., 0], ideal[..., 1]  # observed pixel -> ideal pixel
        self.texture, self.texture_to_board = board_texture()

    def distort(self, ideal_image: np.ndarray, border=128) -> np.ndarray:
        return cv2.remap(ideal_image, self._map_x, self._map_y, cv2.INTER_LINEAR, borderValue=border)

    @staticmethod
    def board_to_ideal_pixel(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
        rotation, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))
        return CAMERA_MATRIX @ np.column_stack([rotation[:, 0], rotation[:, 1], tvec])

    def board_view(self, rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
        homography = self.board_to_ideal_pixel(rvec, tvec) @ self.texture_to_board
        ideal = cv2.warpPerspective(self.texture, homography, (WIDTH, HEIGHT), flags=cv2.INTER_AREA, borderValue=128)
        return cv2.cvtColor(self.distort(ideal), cv2.COLOR_GRAY2BGR)


@pytest.fixture(scope="module")
def camera() -> SyntheticCamera:
    return SyntheticCamera()


def calibration_poses() -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses that together cover the image, each with the whole board in view."""
    centre = np.array([4.0, 2.5, 0.0])
    outline = np.array([[c, r, 0.0] for r in (-1, 6) for c in (-1, 9)])
    poses = []
    for index, (dx, dy, tilt_x, tilt_y) in enumerate(
        (dx, dy, *tilt) for dx in (-5.0, 0.0, 5.0) for dy in (-3.5, 0.0, 3.5) for tilt in ((0.35, 0.25), (-0.3, 0.3))
    ):
        rotation, _ = cv2.Rodrigues(np.array([tilt_x, tilt_y, 0.15 * (index % 5 - 2)]))
        rvec, tvec = cv2.Rodrigues(rotation)[0].ravel(), -rotation @ centre + np.array([dx, dy, 19.0])
        pixels, _ = cv2.projectPoints(outline, rvec, tvec, CAMERA_MATRIX, DIST_COEFFS)
        if pixels.min() >= 8 and pixels[..., 0].max() < WIDTH - 8 and pixels[..., 1].max() < HEIGHT - 8:
            poses.append((rvec, tvec))
    assert len(poses) >= 12
    return poses


def board_to_robot() -> np.ndarray:
    """Board coordinates -> robot units, for the plane board."""
    return np.vstack([np.column_stack([PLANE_COL_STEP, PLANE_ROW_STEP, PLANE_ORIGIN]), [0.0, 0.0, 1.0]])


def true_plane_homography() -> np.ndarray:
    """Undistorted pixel -> robot units, for the plane board's pose."""
    return board_to_robot() @ np.linalg.inv(SyntheticCamera.board_to_ideal_pixel(*PLANE_POSE))


def draw_ball(image: np.ndarray, center: np.ndarray, radius: float, color=BALL_COLOR_BGR) -> np.ndarray:
    shift = 4  # sub-pixel centre and radius
    scaled = tuple(int(round(v * 2**shift)) for v in center)
    return cv2.circle(image, scaled, int(round(radius * 2**shift)), color, -1, cv2.LINE_AA, shift)


def cluttered_frame(
    rng: np.random.Generator, *, ball: tuple[np.ndarray, float] | None, speck: bool = True, noise: float = 6.0
) -> np.ndarray:
    """A camera-like frame: other-coloured blobs larger than the ball, a smaller speck of the
    ball's own colour (radius 5 px) if ``speck``, the ball (centre, radius) if given, and
    Gaussian noise."""
    frame = np.empty((HEIGHT, WIDTH, 3), np.uint8)
    frame[:] = BACKGROUND_BGR
    cv2.rectangle(frame, (0, 440), (WIDTH, HEIGHT), (45, 45, 45), -1)  # the dark frame
    cv2.circle(frame, (80, 80), 45, (200, 80, 20), -1)  # blue, a pin marker's colour
    cv2.circle(frame, (70, 390), 35, (0, 230, 230), -1)  # yellow
    cv2.circle(frame, (585, 200), 30, (60, 60, 210), -1)  # red, a box's colour
    cv2.rectangle(frame, (520, 330), (620, 420), (40, 180, 40), -1)  # green
    if speck:
        cv2.circle(frame, (600, 40), 5, BALL_COLOR_BGR, -1)
    if ball is not None:
        draw_ball(frame, *ball)
    noisy = frame + noise * rng.standard_normal(frame.shape, dtype=np.float32)
    return np.clip(noisy, 0, 255).astype(np.uint8)


def random_ball(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    return np.array([rng.uniform(170, 480), rng.uniform(140, 340)]), float(rng.uniform(8, 40))


# ---------------------------------------------------------------------------------------------
# Detection and lost reports


def test_finds_a_drawn_ball_within_a_pixel_among_clutter():
    rng = np.random.default_rng(0)
    ball_tracker = BallTracker(ideal_calibration())
    for _ in range(25):
        center, radius = random_ball(rng)
        estimate = ball_tracker.update(cluttered_frame(rng, ball=(center, radius)))
        assert not estimate.lost, estimate.reason
        assert np.linalg.norm(estimate.pixel - center) < 1.0
        assert abs(estimate.radius_px - radius) < 1.5
        expected = ideal_calibration().pixel_to_robot(center[None])[0]
        assert np.linalg.norm(estimate.measurement - expected) < 0.05  # one pixel is 0.05 units
        ball_tracker.reset()


def test_reports_lost_when_the_ball_is_gone_and_finds_it_again():
    rng = np.random.default_rng(1)
    ball_tracker = BallTracker(ideal_calibration())
    center = np.array([300.0, 250.0])
    assert not ball_tracker.update(cluttered_frame(rng, ball=(center, 20), speck=False)).lost
    for frames_lost in (1, 2, 3):
        estimate = ball_tracker.update(cluttered_frame(rng, ball=None, speck=False))
        assert estimate.lost and estimate.frames_lost == frames_lost
        assert estimate.reason == "no pixel in the HSV range" and estimate.measurement is None
    estimate = ball_tracker.update(cluttered_frame(rng, ball=(center, 20), speck=False))
    assert not estimate.lost and estimate.frames_lost == 0 and estimate.reason == ""


def test_a_speck_of_ball_colour_is_not_taken_for_a_missing_ball():
    rng = np.random.default_rng(8)
    ball_tracker = BallTracker(ideal_calibration(), min_radius_px=8.0)
    assert not ball_tracker.update(cluttered_frame(rng, ball=(np.array([300.0, 250.0]), 20))).lost
    estimate = ball_tracker.update(cluttered_frame(rng, ball=None))
    assert estimate.lost and "below min_radius_px=8.0" in estimate.reason
    assert estimate.pixel == pytest.approx([600.0, 40.0], abs=1.0)


def test_reports_lost_for_an_implausible_radius():
    rng = np.random.default_rng(2)
    ball_tracker = BallTracker(ideal_calibration(), min_radius_px=10, max_radius_px=30)
    small = ball_tracker.update(cluttered_frame(rng, ball=(np.array([300.0, 250.0]), 7)))
    assert small.lost and "radius" in small.reason and "below min_radius_px=10" in small.reason
    large = ball_tracker.update(cluttered_frame(rng, ball=(np.array([300.0, 250.0]), 45)))
    assert large.lost and "above max_radius_px=30" in large.reason
    assert large.radius_px == pytest.approx(45, abs=1.5)


def test_reports_lost_outside_the_workspace():
    rng = np.random.default_rng(3)
    ball_tracker = BallTracker(ideal_calibration(), workspace=((0.0, 0.0), (20.0, 20.0)))
    inside = ball_tracker.update(cluttered_frame(rng, ball=(np.array([300.0, 250.0]), 20)))  # robot (15, 11.5)
    outside = ball_tracker.update(cluttered_frame(rng, ball=(np.array([450.0, 250.0]), 20)))  # robot (22.5, 11.5)
    assert not inside.lost
    assert outside.lost and "outside the workspace" in outside.reason and "22.5" in outside.reason


def test_reports_lost_on_an_implausible_jump_until_the_speed_is_plausible():
    rng = np.random.default_rng(4)
    ball_tracker = BallTracker(ideal_calibration(), max_speed=20.0, dt=0.02)
    start, jumped = np.array([200.0, 250.0]), np.array([300.0, 250.0])  # 5 units apart
    assert not ball_tracker.update(cluttered_frame(rng, ball=(start, 20))).lost
    results = [ball_tracker.update(cluttered_frame(rng, ball=(jumped, 20))) for _ in range(15)]
    # 5 units at 20 units/s needs 0.25 s, i.e. 12.5 frames: 12 lost frames, then accepted.
    assert [estimate.lost for estimate in results] == [True] * 12 + [False] * 3
    assert "exceeds max_speed=20.0" in results[0].reason and "250.0 units/s" in results[0].reason
    # The velocity restarts from the last accepted position across the gap, not from stale data.
    assert results[12].velocity == pytest.approx([5.0 / 0.26, 0.0], abs=0.3)


def test_rejects_a_frame_of_the_wrong_shape():
    ball_tracker = BallTracker(ideal_calibration())
    with pytest.raises(ValueError, match=r"frame must be a \(480, 640, 3\) uint8 BGR image, got \(\(240, 320, 3\)"):
        ball_tracker.update(np.zeros((240, 320, 3), np.uint8))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": 0}, "dt must be positive"),
        ({"min_radius_px": 5, "max_radius_px": 5}, "min_radius_px < max_radius_px"),
        ({"max_speed": -1.0}, "max_speed must be positive"),
        ({"workspace": ((0, 5), (10, 1))}, "workspace must be"),
    ],
)
def test_bad_tracker_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BallTracker(ideal_calibration(), **kwargs)


# ---------------------------------------------------------------------------------------------
# Velocity filter


def test_alpha_beta_filter_converges_on_a_constant_velocity():
    velocity = np.array([3.0, -2.0])
    clean = AlphaBetaFilter(alpha=0.5)
    for step in range(80):
        _, estimate = clean.update(np.array([1.0, 2.0]) + velocity * 0.02 * step, dt=0.02)
    assert estimate == pytest.approx(velocity, abs=1e-6)

    rng = np.random.default_rng(5)
    noisy, errors = AlphaBetaFilter(alpha=0.5), []
    for step in range(400):
        measurement = velocity * 0.02 * step + rng.normal(0.0, 0.01, 2)
        _, estimate = noisy.update(measurement, dt=0.02)
        errors.append(np.linalg.norm(estimate - velocity))
    assert np.mean(errors[100:]) < 0.25 * np.mean(errors[:3]) and np.mean(errors[100:]) < 0.5


@pytest.mark.parametrize(
    "kwargs, match",
    [({"alpha": 0.0}, r"alpha must be in \(0, 1\]"), ({"alpha": 0.5, "beta": 3.5}, "beta must be in")],
)
def test_alpha_beta_filter_refuses_unstable_gains(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AlphaBetaFilter(**kwargs)


def test_tracker_velocity_converges_on_a_constant_velocity_ball():
    rng = np.random.default_rng(6)
    ball_tracker = BallTracker(ideal_calibration(), dt=0.02)
    velocity_px = np.array([60.0, -40.0])  # pixels/s; robot units: (3, 2) units/s (y up)
    errors = []
    for step in range(40):
        center = np.array([200.0, 300.0]) + velocity_px * 0.02 * step
        estimate = ball_tracker.update(cluttered_frame(rng, ball=(center, 18)))
        assert not estimate.lost
        errors.append(np.linalg.norm(estimate.velocity - np.array([3.0, 2.0])))
    assert errors[0] == pytest.approx(np.hypot(3.0, 2.0))  # the first frame knows no velocity
    assert np.mean(errors[20:]) < 0.1 and np.max(errors[20:]) < 0.25


# ---------------------------------------------------------------------------------------------
# Calibration: homography, intrinsics, HSV range, the file and the command


def test_homography_maps_known_pixels_to_known_robot_coordinates():
    pixels = np.array([[100.0, 400.0], [540.0, 410.0], [520.0, 60.0], [120.0, 70.0]])
    robot = np.array([[0.0, 0.0], [26.7, 0.0], [26.7, 30.0], [0.0, 30.0]])
    homography = cv2.getPerspectiveTransform(pixels.astype(np.float32), robot.astype(np.float32))
    mapped = TrackerCalibration.for_ideal_camera(image_size=(WIDTH, HEIGHT), homography=homography)
    assert mapped.pixel_to_robot(pixels) == pytest.approx(robot, abs=1e-5)  # float32 in OpenCV
    inner = np.array([[5.0, 5.0], [20.0, 12.5], [13.35, 25.0]])
    assert mapped.pixel_to_robot(mapped.robot_to_pixel(inner)) == pytest.approx(inner, abs=1e-9)


def test_board_corner_order_is_fixed_by_the_board_not_by_opencv(camera):
    rvec, tvec = PLANE_POSE
    corners = np.array([[c, r, 0.0] for r in range(BOARD[1]) for c in range(BOARD[0])])
    expected = cv2.projectPoints(corners, rvec, tvec, CAMERA_MATRIX, DIST_COEFFS)[0].reshape(-1, 2)
    upright = find_board_corners(camera.board_view(rvec, tvec), board_size=BOARD)
    assert upright == pytest.approx(expected, abs=0.3)
    # Turn the board upside down in place: board point (X, Y) goes where (8 - X, 5 - Y) was.
    rotation = cv2.Rodrigues(rvec)[0]
    turned_rvec = cv2.Rodrigues(rotation @ cv2.Rodrigues(np.array([0.0, 0.0, np.pi]))[0])[0].ravel()
    turned_tvec = tvec + rotation @ np.array([BOARD[0] - 1.0, BOARD[1] - 1.0, 0.0])
    turned = find_board_corners(camera.board_view(turned_rvec, turned_tvec), board_size=BOARD)
    # Corner (0, 0) is still the one at the black outer square, now at the far end.
    assert turned == pytest.approx(expected[::-1], abs=0.3)


def test_board_homography_from_a_plane_image(camera):
    image = camera.board_view(*PLANE_POSE)
    homography = board_homography(
        image,
        camera_matrix=CAMERA_MATRIX,
        dist_coeffs=DIST_COEFFS,
        board_size=BOARD,
        origin=PLANE_ORIGIN,
        col_step=PLANE_COL_STEP,
        row_step=PLANE_ROW_STEP,
    )
    known = TrackerCalibration.for_ideal_camera(image_size=(WIDTH, HEIGHT), homography=true_plane_homography())
    fitted = TrackerCalibration.for_ideal_camera(image_size=(WIDTH, HEIGHT), homography=homography)
    robot_points = np.array([[2.0, 28.0], [22.0, 28.0], [22.0, 15.5], [2.0, 15.5], [10.0, 20.0]])
    pixels = known.robot_to_pixel(robot_points)
    assert fitted.pixel_to_robot(pixels) == pytest.approx(robot_points, abs=0.02)


def test_calibrate_camera_recovers_the_synthetic_camera(camera):
    images = [camera.board_view(*pose) for pose in calibration_poses()]
    camera_matrix, dist_coeffs, rms = calibrate_camera(images, board_size=BOARD)
    assert_recovers_camera(camera_matrix, dist_coeffs)
    assert rms < 0.2


def assert_recovers_camera(camera_matrix: np.ndarray, dist_coeffs: np.ndarray) -> None:
    assert camera_matrix[0, 0] == pytest.approx(CAMERA_MATRIX[0, 0], rel=5e-3)
    assert camera_matrix[1, 1] == pytest.approx(CAMERA_MATRIX[1, 1], rel=5e-3)
    assert camera_matrix[:2, 2] == pytest.approx(CAMERA_MATRIX[:2, 2], abs=2.0)
    # Distortion coefficients trade off against each other; what counts is the undistortion
    # itself, over the part of the image the boards covered.
    u, v = np.meshgrid(np.linspace(100, 580, 25), np.linspace(60, 420, 19))
    observed = np.stack([u.ravel(), v.ravel()], axis=1)[:, None]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)
    true = cv2.undistortPoints(observed, CAMERA_MATRIX, DIST_COEFFS, P=CAMERA_MATRIX, criteria=criteria)
    fitted = cv2.undistortPoints(observed, camera_matrix, dist_coeffs, P=CAMERA_MATRIX, criteria=criteria)
    assert np.abs(true - fitted).max() < 1.0


def test_calibrate_camera_names_images_without_a_board(camera):
    blank = np.full((HEIGHT, WIDTH, 3), 128, np.uint8)
    with pytest.raises(ValueError, match=r"found in 1 of 3 images, at least 3 needed; not found in images \[0, 2\]"):
        calibrate_camera([blank, camera.board_view(*PLANE_POSE), blank], board_size=BOARD)


def test_hsv_range_from_a_sample_selects_the_ball_and_wraps_for_red():
    rng = np.random.default_rng(7)
    frame = cluttered_frame(rng, ball=(np.array([300.0, 250.0]), 25))
    low, high = hsv_range_from_sample(frame, roi=(290, 240, 20, 20))
    assert low[0] <= 16 <= high[0] and low[1] <= 255 <= high[1]
    ball_tracker = BallTracker(ideal_calibration(hsv_low=low, hsv_high=high))
    assert ball_tracker.update(frame).pixel == pytest.approx([300.0, 250.0], abs=1.0)

    red_ball = draw_ball(np.full((HEIGHT, WIDTH, 3), 200, np.uint8), np.array([200.0, 200.0]), 20, color=(40, 0, 220))
    red_ball[190:200, 190:200] = (0, 20, 220)  # hue 177 next to hue 3: the range must wrap
    low, high = hsv_range_from_sample(red_ball, roi=(185, 185, 30, 30))
    assert low[0] > high[0]
    ball_tracker = BallTracker(ideal_calibration(hsv_low=low, hsv_high=high))
    assert ball_tracker.update(red_ball).pixel == pytest.approx([200.0, 200.0], abs=1.0)


def test_calibration_file_round_trip_and_errors(tmp_path):
    original = TrackerCalibration(
        image_size=(WIDTH, HEIGHT),
        camera_matrix=CAMERA_MATRIX,
        dist_coeffs=DIST_COEFFS,
        homography=IDEAL_HOMOGRAPHY,
        hsv_low=(170, 100, 90),
        hsv_high=(5, 255, 255),
        reprojection_error_px=0.05,
    )
    path = tmp_path / "calibration.json"
    original.save(path)
    loaded = TrackerCalibration.load(path)
    assert loaded.to_dict() == original.to_dict()
    assert json.loads(path.read_text())["format"] == "membrane-tracker-calibration"

    data = original.to_dict()
    with pytest.raises(ValueError, match="expected format 'membrane-tracker-calibration' version 1, got"):
        TrackerCalibration.from_dict({**data, "version": 2})
    with pytest.raises(ValueError, match=r"missing keys \['homography'\]"):
        TrackerCalibration.from_dict({key: value for key, value in data.items() if key != "homography"})
    with pytest.raises(ValueError, match=r"hsv_low must be \(H, S, V\) with H in 0..179"):
        TrackerCalibration.from_dict({**data, "hsv_low": [180, 0, 0]})
    with pytest.raises(ValueError, match="homography is singular"):
        TrackerCalibration.from_dict({**data, "homography": np.zeros((3, 3)).tolist()})
    with pytest.raises(ValueError, match="dist_coeffs must be"):
        TrackerCalibration.from_dict({**data, "dist_coeffs": [0.1, 0.2]})


def test_calibration_command_recovers_the_camera_and_the_tracker_then_finds_the_ball(camera, tmp_path):
    for index, pose in enumerate(calibration_poses()):
        cv2.imwrite(str(tmp_path / f"board_{index:02d}.png"), camera.board_view(*pose))
    cv2.imwrite(str(tmp_path / "plane.png"), camera.board_view(*PLANE_POSE))
    # A frame of the ball where the plane board was: drawn ideal, seen through the lens.
    ball_robot = np.array([12.0, 20.0])
    ball_ideal_pixel = TrackerCalibration.for_ideal_camera(
        image_size=(WIDTH, HEIGHT), homography=true_plane_homography()
    ).robot_to_pixel(ball_robot[None])[0]
    ideal = draw_ball(np.full((HEIGHT, WIDTH, 3), BACKGROUND_BGR, np.uint8), ball_ideal_pixel, 22)
    ball_frame = camera.distort(ideal, border=BACKGROUND_BGR)
    cv2.imwrite(str(tmp_path / "ball.png"), ball_frame)
    ball_on_board = np.linalg.solve(board_to_robot(), [*ball_robot, 1.0])
    observed, _ = cv2.projectPoints(np.array([[*ball_on_board[:2], 0.0]]), *PLANE_POSE, CAMERA_MATRIX, DIST_COEFFS)
    x, y = (int(v) for v in observed.ravel())

    output = tmp_path / "calibration.json"
    command = [
        sys.executable, "-m", "torchrl_mbae_envs.membrane.calibrate", "--output", str(output), "--board", "9x6",
        "--images", str(tmp_path / "board_*.png"),
        "--plane-image", str(tmp_path / "plane.png"), "--plane-origin", *map(str, PLANE_ORIGIN),
        "--plane-col-step", *map(str, PLANE_COL_STEP), "--plane-row-step", *map(str, PLANE_ROW_STEP),
        "--hsv-sample", str(tmp_path / "ball.png"), "--hsv-roi", str(x - 5), str(y - 5), "10", "10",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout

    fitted = TrackerCalibration.load(output)
    assert fitted.image_size == (WIDTH, HEIGHT)
    assert_recovers_camera(fitted.camera_matrix, fitted.dist_coeffs)
    assert fitted.hsv_low[0] <= 16 <= fitted.hsv_high[0]
    estimate = BallTracker(fitted).update(ball_frame)
    assert not estimate.lost
    assert estimate.measurement == pytest.approx(ball_robot, abs=0.05)

    # --base keeps what is not recomputed.
    updated = tmp_path / "updated.json"
    subprocess.run(
        [sys.executable, "-m", "torchrl_mbae_envs.membrane.calibrate", "--output", str(updated), "--base", str(output)],
        check=True, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert TrackerCalibration.load(updated).to_dict() == fitted.to_dict()


def test_calibration_command_refuses_incomplete_input(tmp_path, capsys):
    with pytest.raises(SystemExit):
        calibrate.main(["--output", str(tmp_path / "c.json"), "--images", "x.png"])
    assert "without --base, both --images and --plane-image are needed" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        calibrate.main(["--output", str(tmp_path / "c.json"), "--plane-image", "p.png", "--images", "x.png"])
    assert "--plane-image needs --plane-origin" in capsys.readouterr().err


def test_default_hsv_range_holds_the_ball_colour():
    hsv = cv2.cvtColor(np.uint8([[BALL_COLOR_BGR]]), cv2.COLOR_BGR2HSV)[0, 0]
    assert all(low <= value <= high for low, value, high in zip(DEFAULT_HSV_LOW, hsv, DEFAULT_HSV_HIGH))
