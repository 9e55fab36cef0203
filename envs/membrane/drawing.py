"""State-drawn pictures of the Membrane robot (OpenCV only; no OpenGL).

Two views of the same planar scene:

- ``"schematic"``: the frame, pins, links, objects and the target on white, to scale.
- ``"camera"``: what the fixed tracking camera of the hardware set-up sees: no target, the ball
  in :data:`BALL_COLOR_BGR`, the pin heads in :data:`PIN_MARKER_COLOR_BGR`, and a mild
  perspective given by :func:`camera_homography`. The hardware tracker finds the ball by
  thresholding :data:`BALL_HSV_LOWER` .. :data:`BALL_HSV_UPPER` on such frames.

Every shape is a polygon in world units mapped through a 3x3 homography, so both views share
one drawing path and circles become the ellipses a camera would see. The dimensions come in a
:class:`MembraneGeometry`, defined here: this module imports nothing from the simulation, which
imports it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

View = Literal["schematic", "camera"]
VIEWS = ("schematic", "camera")


@dataclass(frozen=True)
class MembraneGeometry:
    """The robot's dimensions a picture is drawn from, in model units.

    :class:`~torchrl_mbae_envs.membrane.sim.MembraneSim` reads them from its compiled MJCF model
    (``MembraneSim.geometry``); they are never written down twice.

    Attributes:
        pin_x: the pins' x coordinates, shape ``(5,)``.
        travel: ``(low, high)`` pin travel.
        pin_radius: radius of a pin head.
        link_radius: half-thickness of the membrane links.
        link_length: length of one half of a link pair.
        ball_radius: radius of the ball (``None`` without a ball).
        box_half_size: half the side of a box (``None`` without boxes).
        frame_x: ``(left, right)`` inner faces of the frame's walls.
        frame_y: ``(floor, ceiling)`` inner faces of the frame.
        max_pin_speed: pin speed commanded by a command of 1, in u/s.
    """

    pin_x: np.ndarray
    travel: tuple[float, float]
    pin_radius: float
    link_radius: float
    link_length: float
    ball_radius: float | None
    box_half_size: float | None
    frame_x: tuple[float, float]
    frame_y: tuple[float, float]
    max_pin_speed: float


#: The ball's colour, BGR (orange). Its HSV value in OpenCV's scale is :data:`BALL_COLOR_HSV`.
BALL_COLOR_BGR = (0, 140, 255)
#: ``cv2.cvtColor`` of :data:`BALL_COLOR_BGR` to HSV (H in 0..179).
BALL_COLOR_HSV = (16, 255, 255)
#: An HSV range (``cv2.inRange`` bounds) that selects the ball and nothing else in a drawn frame.
BALL_HSV_LOWER = (8, 150, 150)
BALL_HSV_UPPER = (24, 255, 255)
#: The pin heads' markers, BGR (blue).
PIN_MARKER_COLOR_BGR = (200, 80, 20)
#: Box colours, BGR: box 0 red, box 1 blue-grey.
BOX_COLORS_BGR = ((60, 60, 210), (190, 120, 70))

#: Camera view: the frame's inner rectangle fills this fraction of the image height (or width,
#: whichever binds first), centred ...
CAMERA_FILL = 0.92
#: ... and its ceiling edge is drawn this fraction of its width shorter at each end: a camera
#: slightly below the frame's centre, looking up, sees the far (top) edge a little narrower.
CAMERA_TOP_INSET = 0.04

_MARGIN = 1.0  # world units shown around the frame in the schematic view
_PIN_ROD_RADIUS = 0.25
_SHIFT = 4  # fixed-point bits for sub-pixel polygon vertices
_COLORS = {
    "schematic": {"background": (255, 255, 255), "frame": (70, 65, 60), "rod": (160, 160, 160),
                  "travel": (225, 225, 225), "link": (200, 200, 40), "outline": (30, 30, 30),
                  "target": (40, 40, 220)},
    "camera": {"background": (205, 208, 210), "frame": (45, 45, 45), "rod": (120, 120, 125),
               "travel": None, "link": (90, 95, 60), "outline": None, "target": None},
}


def schematic_homography(geometry: MembraneGeometry, width: int, height: int) -> np.ndarray:
    """Map world ``(x, y, 1)`` to pixels for the schematic view: uniform scale, y up, centred.

    Examples:
        >>> from torchrl_mbae_envs.membrane.sim import MembraneSim
        >>> h = schematic_homography(MembraneSim("target").geometry, 300, 400)
        >>> h.shape
        (3, 3)
    """
    (left, right), (floor, ceiling) = geometry.frame_x, geometry.frame_y
    x0, x1, y0, y1 = left - _MARGIN, right + _MARGIN, floor - _MARGIN, ceiling + _MARGIN
    scale = min(width / (x1 - x0), height / (y1 - y0))
    offset_x = (width - scale * (x1 - x0)) / 2 - scale * x0
    offset_y = (height + scale * (y1 - y0)) / 2 + scale * y0
    return np.array([[scale, 0.0, offset_x], [0.0, -scale, offset_y], [0.0, 0.0, 1.0]])


def camera_homography(geometry: MembraneGeometry, width: int, height: int) -> np.ndarray:
    """Map world ``(x, y, 1)`` to pixels as the fixed tracking camera sees the robot's plane.

    The frame's inner rectangle is scaled uniformly to fill :data:`CAMERA_FILL` of the image,
    centred, and its ceiling edge is shortened by :data:`CAMERA_TOP_INSET` of its width at each
    end. The inverse maps tracked pixels back to world units.

    Examples:
        >>> import numpy as np
        >>> from torchrl_mbae_envs.membrane.sim import MembraneSim
        >>> geometry = MembraneSim("target").geometry
        >>> h = camera_homography(geometry, 640, 480)
        >>> corner = h @ np.array([geometry.frame_x[0], geometry.frame_y[0], 1.0])
        >>> np.round(corner[:2] / corner[2]).tolist()
        [152.0, 461.0]
    """
    (left, right), (floor, ceiling) = geometry.frame_x, geometry.frame_y
    world = np.array([(left, floor), (right, floor), (right, ceiling), (left, ceiling)], np.float32)
    scale = CAMERA_FILL * min(width / (right - left), height / (ceiling - floor))
    half_w, half_h = scale * (right - left) / 2, scale * (ceiling - floor) / 2
    inset = 2 * half_w * CAMERA_TOP_INSET
    cx, cy = width / 2, height / 2
    pixels = np.array([(cx - half_w, cy + half_h), (cx + half_w, cy + half_h),
                       (cx + half_w - inset, cy - half_h), (cx - half_w + inset, cy - half_h)], np.float32)
    return cv2.getPerspectiveTransform(world, pixels).astype(np.float64)


def draw_scene(geometry: MembraneGeometry, *, pin_positions: np.ndarray,
               ball_position: np.ndarray | None = None, box_poses: np.ndarray | None = None,
               target: np.ndarray | None = None, width: int = 480, height: int = 600,
               view: View = "schematic") -> np.ndarray:
    """Draw a Membrane state.

    Args:
        geometry: the model's dimensions (``MembraneSim.geometry``).

    Keyword Args:
        pin_positions: ``(5,)`` pin heights.
        ball_position: ``(2,)`` ball centre, or ``None`` for no ball.
        box_poses: ``(n, 3)`` rows of box ``(x, y, angle)``, or ``None`` for no boxes.
        target: ``(2,)`` target point, drawn in the schematic view only.
        width, height: image size in pixels.
        view: ``"schematic"`` or ``"camera"``.

    Returns:
        A ``(height, width, 3)`` BGR ``uint8`` image.

    Examples:
        >>> import numpy as np
        >>> from torchrl_mbae_envs.membrane.sim import MembraneSim
        >>> sim = MembraneSim("target")
        >>> image = draw_scene(sim.geometry, pin_positions=np.zeros(5), ball_position=np.array([13.35, 2.5]))
        >>> image.shape, image.dtype
        ((600, 480, 3), dtype('uint8'))
    """
    if view not in VIEWS:
        raise ValueError(f"view must be one of {VIEWS}, got {view!r}")
    if width < 16 or height < 16:
        raise ValueError(f"width and height must be at least 16 pixels, got {width}x{height}")
    colors = _COLORS[view]
    homography = (schematic_homography if view == "schematic" else camera_homography)(geometry, width, height)
    image = np.empty((height, width, 3), np.uint8)
    image[:] = colors["frame"]
    (left, right), (floor, ceiling) = geometry.frame_x, geometry.frame_y
    _fill(image, homography, _rectangle(left, floor, right, ceiling), colors["background"])

    pins = np.column_stack([geometry.pin_x, np.asarray(pin_positions, np.float64)])
    if colors["travel"] is not None:
        low, high = geometry.travel
        for x in geometry.pin_x:
            _fill(image, homography, _capsule((x, low), (x, high), geometry.pin_radius), colors["travel"])
    for x, y in pins:
        _fill(image, homography, _capsule((x, floor), (x, y), _PIN_ROD_RADIUS), colors["rod"])
    for head, next_head in zip(pins[:-1], pins[1:]):
        _fill(image, homography, _capsule(head, next_head, geometry.link_radius), colors["link"])
    for head in pins:
        _fill(image, homography, _circle(head, geometry.pin_radius), PIN_MARKER_COLOR_BGR)

    if box_poses is not None:
        for index, (x, y, angle) in enumerate(np.asarray(box_poses, np.float64)):
            square = _rotated_square((x, y), geometry.box_half_size, angle)
            _fill(image, homography, square, BOX_COLORS_BGR[index % len(BOX_COLORS_BGR)], colors["outline"])
    if ball_position is not None:
        _fill(image, homography, _circle(ball_position, geometry.ball_radius), BALL_COLOR_BGR, colors["outline"])
    if target is not None and colors["target"] is not None:
        x, y = target
        arm = 1.2
        for start, end in (((x - arm, y), (x + arm, y)), ((x, y - arm), (x, y + arm))):
            _fill(image, homography, _capsule(start, end, 0.12), colors["target"])
    return image


def _fill(image: np.ndarray, homography: np.ndarray, points: np.ndarray, color: tuple[int, int, int],
          outline: tuple[int, int, int] | None = None) -> None:
    projected = np.hstack([points, np.ones((len(points), 1))]) @ homography.T
    pixels = np.round(projected[:, :2] / projected[:, 2:] * (1 << _SHIFT)).astype(np.int32)
    cv2.fillPoly(image, [pixels], color, lineType=cv2.LINE_AA, shift=_SHIFT)
    if outline is not None:
        cv2.polylines(image, [pixels], True, outline, thickness=1, lineType=cv2.LINE_AA, shift=_SHIFT)


def _circle(center, radius: float, count: int = 48) -> np.ndarray:
    angles = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    return np.asarray(center, np.float64) + radius * np.column_stack([np.cos(angles), np.sin(angles)])


def _capsule(start, end, radius: float, count: int = 12) -> np.ndarray:
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    direction = np.arctan2(*(end - start)[::-1]) if np.any(end != start) else 0.0
    # Two half circles: around `end` facing forward, then around `start` facing back.
    half = np.linspace(-np.pi / 2, np.pi / 2, count)
    front = end + radius * np.column_stack([np.cos(direction + half), np.sin(direction + half)])
    back = start + radius * np.column_stack([np.cos(direction + np.pi + half), np.sin(direction + np.pi + half)])
    return np.vstack([front, back])


def _rectangle(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], np.float64)


def _rotated_square(center, half_size: float, angle: float) -> np.ndarray:
    corners = half_size * np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], np.float64)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return np.asarray(center, np.float64) + corners @ rotation.T
