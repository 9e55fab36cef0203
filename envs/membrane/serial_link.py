"""The host end of the Membrane robot's serial link: frames, sequence numbers, replies, STOP, reconnection.

:class:`SerialLink` speaks :mod:`torchrl_mbae_envs.membrane.protocol` over anything pyserial's
``serial_for_url`` opens (a device path, a pseudo-terminal, a URL such as ``loop://``), matches
STATUS replies to the commands they acknowledge, predicts the firmware's setpoints between replies,
and sends a STOP to every open link at interpreter exit.
"""
from __future__ import annotations

import atexit
import collections
import functools
import logging
import select
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.protocol import StatusFlag
from torchrl_mbae_envs.membrane.safety import FIRMWARE_TRAVEL
from torchrl_mbae_envs.membrane.sim import NUM_PINS

__all__ = ["MembraneDeviceError", "Reply", "SerialLink", "SerialLinkError"]

logger = logging.getLogger(__name__)

_HOLDING = StatusFlag.STOPPED | StatusFlag.WATCHDOG | StatusFlag.RESETTING
_WATCHDOG_S = protocol.WATCHDOG_MS / 1000
_SEQUENCE_MODULUS = 2**16
_REMEMBERED_FRAMES = 256  # sent frames and replies the link remembers, for matching late replies
# A frame takes 2 ms at 115200 baud, so a write that blocks this long has a port that does not
# drain. pyserial also fails a write that was merely descheduled this long, hence not shorter.
_WRITE_TIMEOUT_S = 0.5


class MembraneDeviceError(RuntimeError):
    """The robot cannot be reached, or cannot be reset, after the bounded retries."""


class SerialLinkError(MembraneDeviceError):
    """The serial port failed (disconnected, unwritable, not open)."""


@dataclass(frozen=True)
class Reply:
    """A STATUS frame the host received.

    Attributes:
        status: the decoded frame.
        latency_s: seconds from sending the acknowledged command to receiving this reply (an
            upper bound when the host was not waiting for it).
        received_at: ``time.monotonic()`` at reception.

    Examples:
        >>> Reply(status=protocol.Status(sequence=0, ack_sequence=3), latency_s=0.004, received_at=0.0).status.ack_sequence
        3
    """

    status: protocol.Status
    latency_s: float
    received_at: float


_OPEN_LINKS: weakref.WeakSet[SerialLink] = weakref.WeakSet()


@atexit.register
def _close_links_at_exit() -> None:
    # a process that ends without closing its env still leaves the robot stopped
    for link in list(_OPEN_LINKS):
        link.close()


class SerialLink:
    """The host end of the serial link: frames, sequence numbers, replies, STOP and bounded reconnection.

    Args:
        port: what pyserial's ``serial_for_url`` opens: a device path, a pseudo-terminal, a URL.

    Keyword Args:
        baudrate: the line speed.
        connect_attempts: tries of :meth:`connect` before it gives up.
        retry_delay_s: the wait after the first failed try; it doubles after each further one.
        reply_timeout_s: how long :meth:`connect` waits for the device's reply.

    Every (re)connection starts with a STOP, so a robot left moving by a lost link stops first.
    The port is opened for exclusive use (where the OS supports locks): one robot has one driver,
    and a link in another process, or a second link in this one, fails to connect. Open links are
    sent a STOP and closed at interpreter exit.

    Examples:
        >>> from torchrl_mbae_envs.membrane.emulator_device import MembraneEmulator
        >>> with MembraneEmulator(seed=0, camera_size=(64, 48)) as emulator:
        ...     link = SerialLink(emulator.port)
        ...     link.connect()
        ...     reply = link.wait_for_reply(link.send_reset([1.0] * 5), timeout=0.5)
        ...     link.close()
        >>> reply.status.flags
        <StatusFlag.RESETTING: 4>
    """

    def __init__(self, port: str, *, baudrate: int = protocol.BAUD_RATE, connect_attempts: int = 3,
                 retry_delay_s: float = 0.5, reply_timeout_s: float = 0.2) -> None:
        if not isinstance(connect_attempts, int) or connect_attempts < 1:
            raise ValueError(f"connect_attempts={connect_attempts!r} must be an integer >= 1")
        if not retry_delay_s >= 0:
            raise ValueError(f"retry_delay_s={retry_delay_s} must be non-negative")
        if not reply_timeout_s > 0:
            raise ValueError(f"reply_timeout_s={reply_timeout_s} must be positive")
        self.port = port
        self.baudrate = int(baudrate)
        self.connect_attempts = connect_attempts
        self.retry_delay_s = float(retry_delay_s)
        self.reply_timeout_s = float(reply_timeout_s)
        #: successful connections, and failed connection attempts, since construction
        self.connections = 0
        self.failed_attempts = 0
        self._serial: serial.SerialBase | None = None
        self._decoder = protocol.FrameDecoder()
        self._sequence = 0
        self._sent: collections.OrderedDict[int, tuple[float, np.ndarray | None]] = collections.OrderedDict()
        self._replies: collections.OrderedDict[int, Reply] = collections.OrderedDict()
        self._status: protocol.Status | None = None
        self._status_time = 0.0
        self._motion = np.zeros(NUM_PINS)  # the velocity the device was last acknowledged to run

    # ------------------------------------------------------------------ connection

    @property
    def connected(self) -> bool:
        """Whether the port is open (it closes itself on a serial failure)."""
        return self._serial is not None

    @property
    def decode_errors(self) -> dict[str, int]:
        """Rejected incoming frames by error name, since construction."""
        return dict(self._decoder.error_counts)

    def connect(self) -> None:
        """Open the port, send STOP and wait for its reply; retry with a doubling delay.

        Raises:
            MembraneDeviceError: after ``connect_attempts`` failed tries.
        """
        self.close()
        start, reasons = time.monotonic(), []
        for attempt in range(1, self.connect_attempts + 1):
            try:
                # exclusive: a second process (a collector's worker, say) cannot drive the same robot
                self._serial = serial.serial_for_url(self.port, self.baudrate, timeout=0, write_timeout=_WRITE_TIMEOUT_S,
                                                     exclusive=True)
                self._serial.reset_input_buffer()  # replies to a previous session's frames
                self._sent.clear()
                self._replies.clear()
                stop = self._send(protocol.StopCommand, motion=np.zeros(NUM_PINS))
                if self.wait_for_reply(stop, timeout=self.reply_timeout_s) is None:
                    raise SerialLinkError(f"no STATUS reply within {self.reply_timeout_s} s")
            except (serial.SerialException, OSError, SerialLinkError) as error:
                self._close_port()
                self.failed_attempts += 1
                reasons.append(f"{type(error).__name__}: {error}")
                logger.warning("serial link %s: connection attempt %d of %d failed: %s",
                               self.port, attempt, self.connect_attempts, reasons[-1])
                if attempt < self.connect_attempts:
                    time.sleep(self.retry_delay_s * 2 ** (attempt - 1))
                continue
            self.connections += 1
            _OPEN_LINKS.add(self)
            log = logger.warning if attempt > 1 else logger.info
            log("serial link %s: connected on attempt %d of %d", self.port, attempt, self.connect_attempts)
            return
        raise MembraneDeviceError(
            f"cannot reach the robot on {self.port}: {self.connect_attempts} attempts over "
            f"{time.monotonic() - start:.1f} s failed; the last: {reasons[-1]}"
        )

    def close(self) -> None:
        """Send STOP (best effort) and close the port. Idempotent."""
        self.stop()
        self._close_port()

    def _close_port(self) -> None:
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                pass
            self._serial = None
        _OPEN_LINKS.discard(self)

    # ------------------------------------------------------------------ sending

    def send_velocity(self, velocities: np.ndarray) -> int:
        """Send a VELOCITY frame (u/s); returns its sequence number."""
        velocities = np.asarray(velocities, np.float64)
        return self._send(functools.partial(protocol.VelocityCommand, velocities=velocities), motion=velocities)

    def send_reset(self, positions: np.ndarray) -> int:
        """Send a RESET frame (u); returns its sequence number."""
        # a reset move is not predicted: the pins count as still until its replies show them moved
        return self._send(functools.partial(protocol.ResetCommand, positions=positions), motion=np.zeros(NUM_PINS))

    def send_heartbeat(self) -> int:
        """Send a HEARTBEAT frame (which changes no motion); returns its sequence number."""
        return self._send(protocol.Heartbeat, motion=None)

    def stop(self) -> bool:
        """Send a STOP frame if the port is open; never raises. Whether it was written."""
        if self._serial is None:
            return False
        try:
            self._send(protocol.StopCommand, motion=np.zeros(NUM_PINS))
        except SerialLinkError:
            return False
        return True

    def _send(self, make: Callable[..., protocol.Message], *, motion: np.ndarray | None) -> int:
        """Write ``make(sequence=...)``; ``motion`` is the velocity it sets once acknowledged (None: unchanged)."""
        if self._serial is None:
            raise SerialLinkError(f"the port {self.port} is not open")
        sequence = self._sequence
        frame = protocol.encode(make(sequence=sequence))
        try:
            self._serial.write(frame)
        except (serial.SerialException, OSError) as error:
            self._close_port()
            raise SerialLinkError(f"writing to {self.port} failed: {error}") from error
        self._sequence = (sequence + 1) % _SEQUENCE_MODULUS
        _remember(self._sent, sequence, (time.monotonic(), motion))
        return sequence

    # ------------------------------------------------------------------ receiving

    def poll(self) -> list[Reply]:
        """Read what has arrived; the STATUS replies in it, in order.

        Raises:
            SerialLinkError: the port failed (it is closed then).
        """
        if self._serial is None:
            raise SerialLinkError(f"the port {self.port} is not open")
        try:
            data = self._serial.read(4096)
        except (serial.SerialException, OSError) as error:
            self._close_port()
            raise SerialLinkError(f"reading from {self.port} failed: {error}") from error
        now = time.monotonic()
        replies = []
        for message in self._decoder.feed(data):
            if not isinstance(message, protocol.Status):
                continue  # e.g. our own frames, on loop://
            sent_at, motion = self._sent.pop(message.ack_sequence, (now, None))
            reply = Reply(status=message, latency_s=now - sent_at, received_at=now)
            _remember(self._replies, message.ack_sequence, reply)
            replies.append(reply)
            # the reported setpoints are those of when the device read the command: about half
            # the round trip before now
            self._status, self._status_time = message, now - reply.latency_s / 2
            if motion is not None:
                self._motion = motion
        return replies

    def reply(self, sequence: int) -> Reply | None:
        """The reply received to the frame ``sequence`` (among the last 256), or None."""
        return self._replies.get(sequence)

    def wait_for_reply(self, sequence: int, *, timeout: float) -> Reply | None:
        """Poll until the reply to ``sequence`` arrives, or ``timeout`` seconds pass (then None)."""
        end = time.monotonic() + timeout
        while True:
            self.poll()
            reply = self._replies.get(sequence)
            remaining = end - time.monotonic()
            if reply is not None or remaining <= 0:
                return reply
            self._wait_readable(min(remaining, 0.01))

    def _wait_readable(self, timeout: float) -> None:
        try:
            fd = self._serial.fileno()
        except (AttributeError, OSError, serial.SerialException):
            fd = None  # a URL handler without a file descriptor: poll
        if fd is None:
            time.sleep(min(timeout, 0.001))
        else:
            select.select([fd], [], [], timeout)

    def predicted_pins(self, at: float) -> tuple[np.ndarray, np.ndarray]:
        """The firmware's setpoints and their velocities at time ``at`` (``time.monotonic()``).

        From the latest STATUS, moved on by the velocity the device was acknowledged to run
        (none while it holds or resets, and for at most the watchdog period), within the travel.

        Raises:
            SerialLinkError: before any STATUS arrived.
        """
        status = self._status
        if status is None:
            raise SerialLinkError(f"no STATUS received yet from {self.port}")
        positions = np.asarray(status.pin_positions, np.float64)
        velocity = np.zeros(NUM_PINS) if status.flags & _HOLDING else self._motion.copy()
        elapsed = min(max(at - self._status_time, 0.0), _WATCHDOG_S)
        moved = positions + velocity * elapsed
        predicted = np.clip(moved, *FIRMWARE_TRAVEL)
        velocity[predicted != moved] = 0.0
        return predicted, velocity


def _remember(store: collections.OrderedDict, key: int, value: Any) -> None:
    store[key] = value
    store.move_to_end(key)
    while len(store) > _REMEMBERED_FRAMES:
        store.popitem(last=False)
