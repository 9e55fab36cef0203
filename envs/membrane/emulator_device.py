"""The Membrane robot's device emulator: its microcontroller on a pseudo-terminal, its camera, and faults.

:class:`MembraneEmulator` stands in for the robot. A thread

- opens a pseudo-terminal and speaks the serial protocol of :mod:`torchrl_mbae_envs.membrane.protocol` on it,
  behaving as the firmware does (:class:`EmulatedFirmware`: STATUS replies, velocity and reset
  motion, the travel and speed clamps, STOP, the watchdog);
- steps the same :class:`~torchrl_mbae_envs.membrane.sim.MembraneSim` as ``MembraneTarget-v0`` in real time,
  one 1/50 s period at a time, driving its pins with the firmware's setpoints (which advance
  every 10 ms, as on the microcontroller), so observations mean the same as in simulation;
- serves camera frames drawn from the simulation's state with OpenCV (the camera view of
  :mod:`torchrl_mbae_envs.membrane.drawing`, plus a little sensor noise), in-process as the iterator
  :attr:`MembraneEmulator.camera` and, with ``write_frames=True``, as an image file that it
  replaces every tick (for a host in another process; see :class:`~torchrl_mbae_envs.membrane.camera.SnapshotFrames`);
- injects faults on request (:meth:`MembraneEmulator.inject`): dropped bytes, corrupted frames,
  a disconnect, a frozen camera, a lost ball, added latency.

The serial port is a symbolic link to the pseudo-terminal (:attr:`MembraneEmulator.port`), which
a disconnect removes and the reconnection points at a new pseudo-terminal, as udev's
``/dev/serial/by-id/`` links do for a USB device that comes back.

The firmware's logic is :class:`~torchrl_mbae_envs.membrane.emulated_firmware.EmulatedFirmware`; the
command ``python -m torchrl_mbae_envs.membrane.emulator`` (:mod:`torchrl_mbae_envs.membrane.emulator`) runs
this emulator standalone, for a host in another process.

Examples:
    >>> import serial
    >>> from torchrl_mbae_envs.membrane import protocol
    >>> with MembraneEmulator(seed=0, camera_size=(320, 240)) as emulator:
    ...     port = serial.serial_for_url(emulator.port, protocol.BAUD_RATE, timeout=1.0)
    ...     _ = port.write(protocol.encode_heartbeat(sequence=7))
    ...     reply = protocol.FrameDecoder().feed(port.read(29))
    ...     frame = next(emulator.camera)
    ...     port.close()
    >>> reply[0].ack_sequence, frame.shape
    (7, (240, 320, 3))
"""
from __future__ import annotations

import atexit
import collections
import logging
import os
import select
import shutil
import tempfile
import threading
import time
import tty
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.calibration import TrackerCalibration
from torchrl_mbae_envs.membrane.drawing import camera_homography, draw_scene
from torchrl_mbae_envs.membrane.emulated_firmware import FIRMWARE_CONTROL_PERIOD, FIRMWARE_RESET_SPEED, EmulatedFirmware
from torchrl_mbae_envs.membrane.protocol import StatusFlag
from torchrl_mbae_envs.membrane.sim import MembraneSim

__all__ = ["FAULTS", "EmulatorState", "MembraneEmulator"]

logger = logging.getLogger(__name__)

#: The faults :meth:`MembraneEmulator.inject` knows.
FAULTS = ("drop_bytes", "corrupt_frames", "disconnect", "frozen_camera", "lost_ball", "latency")
#: Ticks the emulator catches up on after a stall before it lets simulated time fall behind.
_MAX_CATCH_UP_TICKS = 5
#: Distinct sensor-noise patterns, cycled so that two consecutive frames never share one.
_NOISE_PATTERNS = 8
#: Messages the emulator remembers having received (a quarter of an hour of one command per 50 Hz period).
_RECEIVED_LOG_SIZE = 50_000

_RUNNING: weakref.WeakSet[MembraneEmulator] = weakref.WeakSet()


@atexit.register
def _stop_at_exit() -> None:
    # a process that forgets stop() still removes its pseudo-terminals and temporary files
    for emulator in list(_RUNNING):
        emulator.stop()


@dataclass(frozen=True)
class EmulatorState:
    """A snapshot of the emulated robot, for tests and tools (the host sees none of it directly).

    Attributes:
        uptime_ms: the device clock.
        steps: simulation periods run since start.
        pin_positions, pin_velocities: the simulated pins, ``(5,)`` each.
        setpoints: the firmware's setpoints, ``(5,)``.
        ball_position, ball_velocity: the simulated ball, ``(2,)`` each.
        flags: the STATUS flags the device would report now.
        connected: whether the pseudo-terminal is up (False during a disconnect fault).

    Examples:
        >>> MembraneEmulator(seed=0, camera_size=(64, 48)).state().connected  # not started
        False
    """

    uptime_ms: int
    steps: int
    pin_positions: np.ndarray
    pin_velocities: np.ndarray
    setpoints: np.ndarray
    ball_position: np.ndarray
    ball_velocity: np.ndarray
    flags: StatusFlag
    connected: bool


class _EmulatorCamera:
    """The emulator's camera as an endless iterator of BGR frames drawn from the current state."""

    def __init__(self, emulator: MembraneEmulator) -> None:
        self._emulator = emulator

    def __iter__(self) -> Iterator[np.ndarray]:
        return self

    def __next__(self) -> np.ndarray:
        return self._emulator._camera_frame()


class MembraneEmulator:
    """The Membrane robot's microcontroller and camera, emulated on a pseudo-terminal over MembraneSim.

    Keyword Args:
        seed: seeds the simulation's first state, the sensor noise and the faults' randomness.
        camera_size: ``(width, height)`` of the camera frames. The tracker's default radius
            bounds suit 640x480, where the ball is about 27 px in radius.
        camera_noise: sensor noise, the largest grey level added to a pixel (0 for none; then a
            still scene gives identical frames, which the hardware env reads as a frozen camera).
        reset_speed: pin speed of a RESET move, u/s (the firmware's is 5).
        watchdog_ms: the firmware's watchdog period.
        directory: where the port link (``tty``), the frame file and other files go; a new
            temporary directory, removed by :meth:`stop`, when ``None``.
        write_frames: also write every tick's camera frame to :attr:`frames_path` (a BMP,
            replaced atomically), for a host in another process.
        substeps: physics steps per simulation period.

    Attributes:
        port: the serial port to open, a link to the current pseudo-terminal.
        camera: the camera, an endless iterator of ``(height, width, 3)`` BGR frames.
        calibration: the camera's :class:`~torchrl_mbae_envs.membrane.calibration.TrackerCalibration`
            (an ideal camera whose homography maps pixels to model units).
        frames_path: the frame file (written only with ``write_frames``).
        injected: how many faults of each kind were injected.
        late_ticks: firmware control steps (10 ms) that ran more than a step behind the wall clock.
        skipped_ticks: control steps skipped after a stall of more than 5 of them (simulated
            time then falls behind the wall clock).

    Examples:
        >>> emulator = MembraneEmulator(seed=0, camera_size=(320, 240)).start()
        >>> emulator.inject("lost_ball", duration_s=1.0)
        >>> frame = next(emulator.camera)  # drawn without the ball
        >>> emulator.stop()
        >>> dict(emulator.injected)
        {'lost_ball': 1}
    """

    def __init__(self, *, seed: int | None = None, camera_size: tuple[int, int] = (640, 480), camera_noise: int = 3,
                 reset_speed: float = FIRMWARE_RESET_SPEED, watchdog_ms: int = protocol.WATCHDOG_MS,
                 directory: str | Path | None = None, write_frames: bool = False, substeps: int = 10) -> None:
        width, height = (int(v) for v in camera_size)
        if width < 16 or height < 16:
            raise ValueError(f"camera_size must be at least 16x16 pixels, got {tuple(camera_size)}")
        if not 0 <= camera_noise <= 64:
            raise ValueError(f"camera_noise={camera_noise} must be a grey level in [0, 64]")
        self._sim = MembraneSim("target", substeps=substeps, seed=seed)
        self._firmware = EmulatedFirmware(self._sim.pin_positions, reset_speed=reset_speed, watchdog_ms=watchdog_ms)
        self._rng = np.random.default_rng(seed)
        self._owns_directory = directory is None
        self.directory = Path(tempfile.mkdtemp(prefix="membrane-emulator-") if directory is None else directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.port = str(self.directory / "tty")
        self.frames_path = self.directory / "frame.bmp"
        self._write_frames = bool(write_frames)
        self.camera_size = (width, height)
        pixel_to_world = np.linalg.inv(camera_homography(self._sim.geometry, width, height))
        self.calibration = TrackerCalibration.for_ideal_camera(
            image_size=self.camera_size, homography=pixel_to_world / pixel_to_world[2, 2]
        )
        self.camera: Iterator[np.ndarray] = _EmulatorCamera(self)
        self._noise = [self._rng.integers(0, camera_noise + 1, size=(height, width, 3), dtype=np.uint8)
                       for _ in range(_NOISE_PATTERNS if camera_noise else 0)]
        self._noise_index = 0
        self._frozen_frame: np.ndarray | None = None

        self._lock = threading.Lock()
        self._stop_event = threading.Event()
        self._thread: threading.Thread | None = None
        self._faults: dict[str, tuple[float, float, float]] = {}  # name -> (until, probability, latency_s)
        self.injected: collections.Counter[str] = collections.Counter()
        self.late_ticks = 0
        self.skipped_ticks = 0
        self._ticks = 0
        self._steps = 0
        self._ticks_per_step = round(self._sim.control_dt / FIRMWARE_CONTROL_PERIOD)
        self._stepped_setpoints = self._firmware.setpoints.copy()
        self._start_time = time.monotonic()
        self._master: int | None = None
        self._slave: int | None = None
        self._decoder = protocol.FrameDecoder()
        self._wire_decoder = protocol.FrameDecoder()
        self._received: collections.deque[tuple[float, protocol.Message]] = collections.deque(maxlen=_RECEIVED_LOG_SIZE)
        self._delayed: collections.deque[tuple[float, bytes]] = collections.deque()
        self._state = self._snapshot()

    # ------------------------------------------------------------------ life cycle

    def start(self) -> MembraneEmulator:
        """Open the pseudo-terminal and start the device thread; returns ``self``."""
        if self._thread is not None:
            raise RuntimeError("the emulator is already started")
        self._start_time = time.monotonic()
        self._open_terminal()
        self._thread = threading.Thread(target=self._run, name="membrane-emulator", daemon=True)
        self._thread.start()
        _RUNNING.add(self)
        return self

    def stop(self) -> None:
        """Stop the device thread, close the pseudo-terminal and remove the files it made. Idempotent."""
        self._stop_event.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        self._close_terminal()
        _RUNNING.discard(self)
        if self._owns_directory:
            shutil.rmtree(self.directory, ignore_errors=True)

    def __enter__(self) -> MembraneEmulator:
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.stop()

    # ------------------------------------------------------------------ faults and inspection

    def inject(self, fault: str, *, duration_s: float, probability: float = 1.0, latency_s: float = 0.06) -> None:
        """Start a fault now, for ``duration_s`` seconds.

        Args:
            fault: one of :data:`FAULTS`:

                - ``"drop_bytes"``: each byte, in either direction, is lost with ``probability``;
                - ``"corrupt_frames"``: each chunk of bytes, in either direction, has one bit
                  flipped with ``probability``;
                - ``"disconnect"``: the pseudo-terminal closes and the port link disappears;
                  afterwards a new pseudo-terminal appears behind the same link;
                - ``"frozen_camera"``: the camera repeats the frame it gave when the fault began;
                - ``"lost_ball"``: the camera frames show no ball;
                - ``"latency"``: received bytes wait ``latency_s`` before the device reads them,
                  so commands act, and replies come, that much later.

        Keyword Args:
            duration_s: how long the fault lasts.
            probability: per byte or chunk, for ``drop_bytes`` and ``corrupt_frames``.
            latency_s: the added delay, for ``latency``.
        """
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; the faults are {', '.join(FAULTS)}")
        if not duration_s > 0:
            raise ValueError(f"duration_s={duration_s} must be positive")
        if not 0 <= probability <= 1:
            raise ValueError(f"probability={probability} must be in [0, 1]")
        if not latency_s >= 0:
            raise ValueError(f"latency_s={latency_s} must be non-negative")
        with self._lock:
            self._faults[fault] = (time.monotonic() + duration_s, float(probability), float(latency_s))
            self.injected[fault] += 1
        logger.info("emulator: injected %s for %.3f s", fault, duration_s)

    def clear_faults(self) -> None:
        """End every active fault now."""
        with self._lock:
            self._faults.clear()

    def active_faults(self) -> list[str]:
        """The faults active now."""
        with self._lock:
            now = time.monotonic()
            return [name for name, (until, _, _) in self._faults.items() if until > now]

    def received_messages(self) -> list[tuple[float, protocol.Message]]:
        """``(time.monotonic(), message)`` for every valid frame the host wrote, as it was on the
        wire: decoded before any injected fault touched it."""
        with self._lock:
            return list(self._received)

    def state(self) -> EmulatorState:
        """The robot's state after the last tick."""
        with self._lock:
            return self._state

    # ------------------------------------------------------------------ the device thread

    def _run(self) -> None:
        period = FIRMWARE_CONTROL_PERIOD
        next_tick = time.monotonic()
        while not self._stop_event.is_set():
            self._update_connection()
            now = time.monotonic()
            wake = min(next_tick, self._delayed[0][0]) if self._delayed else next_tick
            if self._master is None:
                self._stop_event.wait(max(wake - now, 0.0))
            else:
                readable, _, _ = select.select([self._master], [], [], max(wake - now, 0.0))
                if readable:
                    self._receive()
            self._process_due_input()
            now = time.monotonic()
            behind = int((now - next_tick) / period)
            if behind > _MAX_CATCH_UP_TICKS:
                # a stalled thread: catch up a few ticks, and let simulated time fall behind
                self.skipped_ticks += behind - _MAX_CATCH_UP_TICKS
                next_tick += (behind - _MAX_CATCH_UP_TICKS) * period
            while now >= next_tick:
                if now - next_tick > period:
                    self.late_ticks += 1
                self._tick(period)
                next_tick += period
        # what the host wrote last (a STOP on close, typically) still counts
        while self._master is not None and select.select([self._master], [], [], 0.0)[0]:
            if not self._receive():
                break

    def _uptime_ms(self) -> int:
        return int((time.monotonic() - self._start_time) * 1000)

    def _fault(self, name: str) -> tuple[float, float] | None:
        """``(probability, latency_s)`` of an active fault, or None; forgets expired ones."""
        with self._lock:
            entry = self._faults.get(name)
            if entry is None:
                return None
            if entry[0] <= time.monotonic():
                del self._faults[name]
                return None
            return entry[1], entry[2]

    def _update_connection(self) -> None:
        disconnected = self._fault("disconnect") is not None
        if disconnected and self._master is not None:
            logger.info("emulator: disconnecting %s", self.port)
            self._close_terminal()
        elif not disconnected and self._master is None:
            self._open_terminal()
            logger.info("emulator: reconnected %s", self.port)
        else:
            return
        state = self._snapshot()
        with self._lock:
            self._state = state

    def _open_terminal(self) -> None:
        master, slave = os.openpty()
        # raw mode: no echo, no line editing, no newline translation (every byte value is data)
        tty.setraw(slave)
        os.set_blocking(master, False)
        link = self.directory / f".tty-{os.getpid()}-{id(self)}"
        link.unlink(missing_ok=True)
        link.symlink_to(os.ttyname(slave))
        os.replace(link, self.port)
        # a fresh link starts a fresh byte stream
        self._decoder, self._wire_decoder = protocol.FrameDecoder(), protocol.FrameDecoder()
        self._delayed.clear()
        self._master, self._slave = master, slave

    def _close_terminal(self) -> None:
        if self._master is None:
            return
        Path(self.port).unlink(missing_ok=True)
        for fd in (self._master, self._slave):
            os.close(fd)
        self._master = self._slave = None

    def _receive(self) -> bool:
        """Read and handle what the host wrote; whether there was anything."""
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, OSError):
            return False
        now = time.monotonic()
        messages = self._wire_decoder.feed(data)
        with self._lock:
            self._received.extend((now, message) for message in messages)
        data = self._faulty(data)
        latency = self._fault("latency")
        if latency is not None or self._delayed:
            # bytes keep their order behind ones still waiting
            due = max(now + (latency[1] if latency else 0.0), self._delayed[-1][0] if self._delayed else now)
            self._delayed.append((due, data))
        else:
            self._process_input(data)
        return bool(data)

    def _process_due_input(self) -> None:
        now = time.monotonic()
        while self._delayed and self._delayed[0][0] <= now:
            self._process_input(self._delayed.popleft()[1])

    def _process_input(self, data: bytes) -> None:
        errors = sum(self._decoder.error_counts.values())
        messages = self._decoder.feed(data)
        for _ in range(sum(self._decoder.error_counts.values()) - errors):
            self._firmware.reject()
        for message in messages:
            reply = self._firmware.handle(message, now_ms=self._uptime_ms())
            if reply is not None:
                self._send(protocol.encode(reply))

    def _send(self, frame: bytes) -> None:
        data = self._faulty(frame)
        if self._master is None or not data:
            return
        try:
            os.write(self._master, data)
        except OSError:  # nobody reads the other end and its buffer is full: the bytes are lost
            pass

    def _faulty(self, data: bytes) -> bytes:
        """``data`` after the active link faults."""
        drop = self._fault("drop_bytes")
        if drop is not None and data:
            data = bytes(np.frombuffer(data, np.uint8)[self._rng.random(len(data)) >= drop[0]])
        corrupt = self._fault("corrupt_frames")
        if corrupt is not None and data and self._rng.random() < corrupt[0]:
            corrupted = bytearray(data)
            corrupted[self._rng.integers(len(data))] ^= 1 << int(self._rng.integers(8))
            data = bytes(corrupted)
        return data

    def _tick(self, period: float) -> None:
        """One firmware control step; every other one, a simulation period."""
        setpoints = self._firmware.tick(now_ms=self._uptime_ms(), dt=period)
        self._ticks += 1
        stepped = self._ticks % self._ticks_per_step == 0
        if stepped:
            # the sim's servos integrate their command into a setpoint clamped to the same
            # travel, so this command takes them to the firmware's setpoints over the period
            sim = self._sim
            sim.step((setpoints - self._stepped_setpoints) / sim.control_dt / sim.max_pin_speed)
            self._stepped_setpoints = setpoints
            self._steps += 1
        state = self._snapshot()
        with self._lock:
            self._state = state
        if stepped and self._write_frames:
            self._write_frame(self._camera_frame())

    def _snapshot(self) -> EmulatorState:
        sim, firmware = self._sim, self._firmware
        return EmulatorState(
            uptime_ms=self._uptime_ms(),
            steps=self._steps,
            pin_positions=sim.pin_positions,
            pin_velocities=sim.pin_velocities,
            setpoints=firmware.setpoints.copy(),
            ball_position=sim.ball_position,
            ball_velocity=sim.ball_velocity,
            flags=firmware.flags,
            connected=self._master is not None,
        )

    # ------------------------------------------------------------------ the camera

    def _camera_frame(self) -> np.ndarray:
        state = self.state()
        ball = self._fault("lost_ball") is None
        if self._fault("frozen_camera") is None:
            with self._lock:
                self._frozen_frame = None
            return self._draw(state, ball=ball)
        with self._lock:
            frozen = self._frozen_frame
        if frozen is None:
            frozen = self._draw(state, ball=ball)
            with self._lock:
                # another thread may have frozen a frame meanwhile; the first one stays
                self._frozen_frame = frozen if self._frozen_frame is None else self._frozen_frame
                frozen = self._frozen_frame
        return frozen.copy()

    def _draw(self, state: EmulatorState, *, ball: bool) -> np.ndarray:
        width, height = self.camera_size
        frame = draw_scene(self._sim.geometry, pin_positions=state.pin_positions,
                           ball_position=state.ball_position if ball else None,
                           width=width, height=height, view="camera")
        if not self._noise:
            return frame
        with self._lock:
            noise = self._noise[self._noise_index]
            self._noise_index = (self._noise_index + 1) % len(self._noise)
        return cv2.add(frame, noise)

    def _write_frame(self, frame: np.ndarray) -> None:
        ok, encoded = cv2.imencode(".bmp", frame)
        if not ok:
            raise RuntimeError("OpenCV could not encode a camera frame as BMP")
        partial = self.frames_path.with_name(self.frames_path.name + ".tmp")
        partial.write_bytes(encoded.tobytes())
        os.replace(partial, self.frames_path)
