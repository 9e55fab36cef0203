"""The Membrane robot's firmware as a state machine: what membrane.ino answers and how its setpoints move.

:class:`EmulatedFirmware` is the device half of the emulator
(:class:`~torchrl_mbae_envs.membrane.emulator_device.MembraneEmulator` drives it from a
pseudo-terminal); it holds no clock, no port and no thread, so it runs as fast as it is called.
"""
from __future__ import annotations

import numpy as np

from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.protocol import StatusFlag

__all__ = ["FIRMWARE_CONTROL_PERIOD", "FIRMWARE_RESET_SPEED", "EmulatedFirmware"]

#: membrane.ino's ``RESET_SPEED`` (5000 counts/s), in u/s.
FIRMWARE_RESET_SPEED = 5.0
#: membrane.ino's ``CONTROL_PERIOD_MS``, in s: how often the setpoints advance.
FIRMWARE_CONTROL_PERIOD = 0.01
_SEQUENCE_MODULUS = 2**16
_UPTIME_MODULUS = 2**32


class EmulatedFirmware:
    """What membrane.ino does, without the hardware: the reply to each frame and the setpoints' motion.

    Values are in model units (u, u/s) rather than the firmware's wire counts; :meth:`tick`
    is the firmware's control step (every 10 ms in the emulator, as in the sketch).

    Args:
        setpoints: the pins' setpoints at boot, ``(5,)``.

    Keyword Args:
        reset_speed: pin speed during a RESET move, u/s.
        watchdog_ms: motion stops when no VELOCITY or RESET frame came for longer than this.

    Examples:
        >>> import numpy as np
        >>> from torchrl_mbae_envs.membrane import protocol
        >>> firmware = EmulatedFirmware(np.zeros(5))
        >>> reply = firmware.handle(protocol.VelocityCommand(velocities=[30, 1, 0, 0, -1], sequence=4), now_ms=0)
        >>> reply.ack_sequence, reply.flags  # 30 u/s was clamped to 25
        (4, <StatusFlag.LIMIT: 8>)
        >>> firmware.tick(now_ms=20, dt=0.02).round(3).tolist()  # pin 0 at the 25 u/s clamp
        [0.5, 0.02, 0.0, 0.0, 0.0]
        >>> _ = firmware.tick(now_ms=121, dt=0.02)  # no command for more than 100 ms
        >>> firmware.flags
        <StatusFlag.WATCHDOG: 2>
    """

    def __init__(self, setpoints: np.ndarray, *, reset_speed: float = FIRMWARE_RESET_SPEED,
                 watchdog_ms: int = protocol.WATCHDOG_MS) -> None:
        self.travel = (protocol.PIN_POSITION_MIN / protocol.POSITION_SCALE,
                       protocol.PIN_POSITION_MAX / protocol.POSITION_SCALE)
        self.max_speed = protocol.MAX_PIN_SPEED / protocol.VELOCITY_SCALE
        if not 0 < reset_speed <= self.max_speed:
            raise ValueError(f"reset_speed={reset_speed} must be in (0, {self.max_speed}] u/s")
        if not watchdog_ms > 0:
            raise ValueError(f"watchdog_ms={watchdog_ms} must be positive")
        self.reset_speed = float(reset_speed)
        self.watchdog_ms = watchdog_ms
        self.setpoints = np.clip(np.asarray(setpoints, np.float64), *self.travel)
        self.velocity = np.zeros(protocol.NUM_PINS)
        self.target = self.setpoints.copy()
        self.mode = "hold"
        self.hold_flags = StatusFlag.STOPPED
        self.speed_clamped = False
        self.travel_clamped = False
        self.last_motion_ms = 0
        self.last_ack = 0
        self.tx_sequence = 0
        self.rx_errors = 0

    @property
    def flags(self) -> StatusFlag:
        """The STATUS flags as the firmware would report them now."""
        flags = self.hold_flags if self.mode == "hold" else StatusFlag(0)
        if self.mode == "reset":
            flags |= StatusFlag.RESETTING
        if self.speed_clamped or self.travel_clamped:
            flags |= StatusFlag.LIMIT
        return flags

    def reject(self) -> None:
        """Count a frame that failed to decode (the firmware counts it and does not answer)."""
        self.rx_errors = (self.rx_errors + 1) % _SEQUENCE_MODULUS

    def handle(self, message: protocol.Message, *, now_ms: int) -> protocol.Status | None:
        """Act on one decoded host frame; the STATUS reply, or None for a frame the device never takes."""
        if isinstance(message, protocol.VelocityCommand):
            requested = np.asarray(message.velocities)
            self.velocity = np.clip(requested, -self.max_speed, self.max_speed)
            self.speed_clamped = bool(np.any(self.velocity != requested))
            self.mode, self.last_motion_ms = "velocity", now_ms
        elif isinstance(message, protocol.ResetCommand):
            self.target = np.clip(np.asarray(message.positions), *self.travel)
            self.mode, self.speed_clamped, self.last_motion_ms = "reset", False, now_ms
        elif isinstance(message, protocol.StopCommand):
            self._hold(StatusFlag.STOPPED)
        elif not isinstance(message, protocol.Heartbeat):  # a STATUS frame echoed back
            self.reject()
            return None
        self.last_ack = message.sequence
        return self._status(now_ms)

    def tick(self, *, now_ms: int, dt: float) -> np.ndarray:
        """Advance the setpoints by ``dt`` seconds (after the watchdog check); returns a copy of them."""
        if self.mode != "hold" and now_ms - self.last_motion_ms > self.watchdog_ms:
            self._hold(StatusFlag.WATCHDOG)
        moved = self.setpoints.copy()
        if self.mode == "velocity":
            moved += self.velocity * dt
        elif self.mode == "reset":
            step = self.reset_speed * dt
            remaining = self.target - moved
            # land exactly on the target, which is how arrival is recognised
            moved = np.where(np.abs(remaining) <= step, self.target, moved + np.sign(remaining) * step)
        clamped = np.clip(moved, *self.travel)
        self.travel_clamped = bool(np.any(clamped != moved))
        self.setpoints = clamped
        if self.mode == "reset" and np.array_equal(self.setpoints, self.target):
            self._hold(StatusFlag(0))
        return self.setpoints.copy()

    def _hold(self, reason: StatusFlag) -> None:
        self.mode, self.hold_flags, self.speed_clamped = "hold", reason, False

    def _status(self, now_ms: int) -> protocol.Status:
        status = protocol.Status(
            sequence=self.tx_sequence,
            ack_sequence=self.last_ack,
            flags=self.flags,
            rx_errors=self.rx_errors,
            uptime_ms=now_ms % _UPTIME_MODULUS,
            pin_positions=self.setpoints,
        )
        self.tx_sequence = (self.tx_sequence + 1) % _SEQUENCE_MODULUS
        return status

