"""The process-wide registry of Membrane robots: one link, camera and calibration per serial port.

The training and evaluation envs of one run both open the robot; there is one robot, so
:func:`open_robot` hands envs given the same port the same :class:`SharedRobot`, counts its users,
and :func:`release_robot` closes it (link, camera, emulator) when the last one lets go. With
``port="emulator"`` each call starts its own
:class:`~torchrl_mbae_envs.membrane.emulator_device.MembraneEmulator`.
"""
from __future__ import annotations

import os
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from torchrl_mbae_envs.membrane.calibration import TrackerCalibration
from torchrl_mbae_envs.membrane.camera import CameraSpec, open_camera
from torchrl_mbae_envs.membrane.emulator_device import MembraneEmulator
from torchrl_mbae_envs.membrane.serial_link import SerialLink

__all__ = ["EMULATOR", "SharedRobot", "is_open", "load_calibration", "open_robot", "plain_options", "release_robot"]

#: The ``port`` (and ``camera``) value that starts the device emulator.
EMULATOR = "emulator"


class SharedRobot:
    """What envs on one port share: the link, the camera, the calibration and maybe the emulator.

    The training and evaluation envs of one run both open the robot; there is one robot, so they
    share it, and an env whose episode another env interrupted truncates it.
    """

    def __init__(self, key: str, link: SerialLink, camera: Iterator[np.ndarray], camera_spec: Any,
                 calibration: TrackerCalibration, emulator: MembraneEmulator | None) -> None:
        self.key, self.link, self.camera, self.camera_spec = key, link, camera, camera_spec
        self.calibration, self.emulator = calibration, emulator
        self.users = 0
        self.driver: object | None = None


_ROBOTS: dict[str, SharedRobot] = {}
_ROBOTS_LOCK = threading.Lock()


def _port_key(port: str) -> str:
    return port if "://" in port else os.path.abspath(port)


def is_open(port: str) -> bool:
    """Whether an env of this process holds the robot on ``port`` (a device, a pty, a URL).

    A process that hands the robot to another one (a collector's worker) checks that it let go:
    the port is opened for exclusive use, so the other process could not open it otherwise.
    """
    with _ROBOTS_LOCK:
        return _port_key(str(port)) in _ROBOTS


def load_calibration(calibration: str | Path | TrackerCalibration | None, port: str) -> TrackerCalibration:
    if isinstance(calibration, TrackerCalibration):
        return calibration
    if calibration is None:
        raise ValueError(
            f"calibration is needed with port={port!r}: a tracker calibration file written by "
            "`python -m torchrl_mbae_envs.membrane.calibrate` (only port='emulator' brings its own)"
        )
    return TrackerCalibration.load(calibration)


def open_robot(port: str, camera: CameraSpec, calibration: Any, *, link_options: dict[str, Any],
                emulator_options: Mapping[str, Any]) -> SharedRobot:
    if port == EMULATOR:
        emulator = MembraneEmulator(**plain_options(emulator_options)).start()
        try:
            link = SerialLink(emulator.port, **link_options)
            calibration = emulator.calibration if calibration is None else load_calibration(calibration, port)
            frames = emulator.camera if camera == EMULATOR else open_camera(camera)
        except BaseException:
            emulator.stop()
            raise
        robot = SharedRobot(key=f"{EMULATOR}:{id(emulator)}", link=link, camera=frames, camera_spec=camera,
                       calibration=calibration, emulator=emulator)
    else:
        if camera == EMULATOR:
            raise ValueError(f"camera='emulator' needs port='emulator', got port={port!r}")
        key = _port_key(port)
        with _ROBOTS_LOCK:
            robot = _ROBOTS.get(key)
            if robot is not None:
                same_camera = robot.camera_spec is camera or (
                    isinstance(camera, (str, int, Path)) and robot.camera_spec == camera)
                if not same_camera:
                    raise ValueError(f"port {port!r} is open already with camera {robot.camera_spec!r}; "
                                     f"one robot has one camera, got camera={camera!r}")
                robot.users += 1
                return robot
        link = SerialLink(port, **link_options)
        calibration = load_calibration(calibration, port)
        robot = SharedRobot(key=key, link=link, camera=open_camera(camera), camera_spec=camera, calibration=calibration,
                       emulator=None)
    try:
        robot.link.connect()
    except BaseException:
        _close_robot(robot)
        raise
    robot.users = 1
    with _ROBOTS_LOCK:
        _ROBOTS[robot.key] = robot
    return robot


def release_robot(robot: SharedRobot) -> None:
    with _ROBOTS_LOCK:
        robot.users -= 1
        if robot.users > 0:
            return
        _ROBOTS.pop(robot.key, None)
    _close_robot(robot)


def _close_robot(robot: SharedRobot) -> None:
    robot.link.close()
    close_camera = getattr(robot.camera, "close", None)
    if callable(close_camera):
        close_camera()
    if robot.emulator is not None:
        robot.emulator.stop()


def plain_options(value: Any) -> Any:
    """Mappings and sequences from a Hydra config as plain dicts and tuples."""
    if isinstance(value, Mapping):
        return {str(key): plain_options(item) for key, item in value.items()}
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        return tuple(plain_options(item) for item in value)
    return value
