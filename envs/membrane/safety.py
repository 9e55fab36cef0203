"""The hardware env's safety limits and the filter that turns policy actions into safe pin commands.

:class:`SafetyLimits` holds every limit the hardware env enforces: the travel and speed of the
pins, how fast a command may change, and the thresholds at which tracking loss, a frozen camera,
a silent or slow serial link, or a pause of the control loop end an episode.
:class:`CommandLimiter` applies the command limits to each action before it is sent.

The firmware clamps the travel and the speed too (docs/hardware.md, section 1.8); those clamps
are the last line of defence, these are the first.

Examples:
    >>> import numpy as np
    >>> limiter = CommandLimiter(SafetyLimits())
    >>> limiter(np.array([np.nan, np.inf, -1e9, 0.5, 1.0]), setpoints=np.full(5, 3.0), dt=0.02).tolist()
    [0.0, 25.0, -25.0, 12.5, 25.0]
    >>> CommandLimiter(SafetyLimits())(np.ones(5), setpoints=np.full(5, 6.4), dt=0.02).round(6).tolist()
    [5.0, 5.0, 5.0, 5.0, 5.0]

    The last one is 0.1 u below the top of the travel: 5 u/s reach it in 20 ms.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from torchrl_mbae_envs.membrane import protocol

__all__ = ["FIRMWARE_TRAVEL", "FIRMWARE_MAX_PIN_SPEED", "SafetyLimits", "CommandLimiter", "stoppable_speed"]

#: The firmware's travel clamp, in model units (0 to 6.5 u, the simulated travel).
FIRMWARE_TRAVEL = (
    protocol.PIN_POSITION_MIN / protocol.POSITION_SCALE,
    protocol.PIN_POSITION_MAX / protocol.POSITION_SCALE,
)
#: The firmware's speed clamp, u/s (the simulated actuator's 25 u/s).
FIRMWARE_MAX_PIN_SPEED = protocol.MAX_PIN_SPEED / protocol.VELOCITY_SCALE


@dataclass(frozen=True, kw_only=True)
class SafetyLimits:
    """What the hardware env enforces. Lengths in model units (u), times in seconds.

    Keyword Args:
        travel: ``(low, high)`` pin positions the commands keep within; inside the firmware's
            :data:`FIRMWARE_TRAVEL`.
        max_pin_speed: the largest commanded pin speed, u/s; at most :data:`FIRMWARE_MAX_PIN_SPEED`.
        max_pin_acceleration: the largest change of a pin's commanded velocity per second, u/s².
            The default, 1250, lets a command go from rest to full speed in one 50 Hz period.
        max_lost_frames: consecutive camera frames without a plausible ball that end the episode.
        max_frozen_frames: consecutive byte-identical camera frames that end the episode (a
            real sensor is never noise-free, so identical frames mean a stale or frozen source).
        max_missed_replies: consecutive commands without a STATUS reply within their control
            period that end the episode.
        max_reply_latency_s: a STATUS reply later than this after its command ends the episode.
        max_step_gap_s: a ``step`` that comes more than this long after the previous observation
            ends the episode, because the robot stood still meanwhile (the firmware's watchdog
            stops it after 0.1 s) and the transition would span the pause. ``None`` disables it.

    Examples:
        >>> SafetyLimits(travel=(0.5, 6.0)).travel
        (0.5, 6.0)
        >>> SafetyLimits(max_pin_speed=40.0)
        Traceback (most recent call last):
        ...
        ValueError: max_pin_speed=40.0 must be in (0, 25.0] u/s (the firmware's clamp)
    """

    travel: tuple[float, float] = field(default=FIRMWARE_TRAVEL)
    max_pin_speed: float = FIRMWARE_MAX_PIN_SPEED
    max_pin_acceleration: float = 1250.0
    max_lost_frames: int = 3
    max_frozen_frames: int = 5
    max_missed_replies: int = 3
    max_reply_latency_s: float = 0.04
    max_step_gap_s: float | None = 0.1

    def __post_init__(self) -> None:
        travel = tuple(float(v) for v in self.travel)
        low, high = FIRMWARE_TRAVEL
        if len(travel) != 2 or not low <= travel[0] < travel[1] <= high:
            raise ValueError(f"travel={self.travel} must be (low, high) with {low} <= low < high <= {high} u")
        object.__setattr__(self, "travel", travel)
        if not 0 < self.max_pin_speed <= FIRMWARE_MAX_PIN_SPEED:
            raise ValueError(
                f"max_pin_speed={self.max_pin_speed} must be in (0, {FIRMWARE_MAX_PIN_SPEED}] u/s (the firmware's clamp)"
            )
        _require(self.max_pin_acceleration > 0, f"max_pin_acceleration={self.max_pin_acceleration} must be positive")
        for name in ("max_lost_frames", "max_frozen_frames", "max_missed_replies"):
            value = getattr(self, name)
            _require(isinstance(value, int) and value >= 1, f"{name}={value!r} must be an integer >= 1")
        _require(self.max_reply_latency_s > 0, f"max_reply_latency_s={self.max_reply_latency_s} must be positive")
        _require(
            self.max_step_gap_s is None or self.max_step_gap_s > 0,
            f"max_step_gap_s={self.max_step_gap_s} must be positive or None",
        )


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


class CommandLimiter:
    """Turn policy actions into pin-velocity commands (u/s) that respect :class:`SafetyLimits`.

    In order:

    1. non-finite entries are replaced: NaN by 0 (hold that pin), ±inf by ±1;
    2. the action is clipped to ``[-1, 1]`` and scaled by ``action_scale`` (the simulation's
       25 u/s per unit, so that a policy trained in simulation means the same speeds), then
       clipped to ``±max_pin_speed``;
    3. the velocity is bounded so that the pin, starting from ``setpoints`` and held at this
       command for ``dt``, can still stop inside ``travel`` while slowing at the rate limit
       (:func:`stoppable_speed`): approaching an end of the travel, the command slows down in
       time. A pin outside the travel may only move back in;
    4. the change from the previous command is limited to ``max_pin_acceleration * dt``.

    The speed and rate limits hold exactly. The travel holds as well as ``setpoints`` are
    known: the host estimates them from the device's last report, and where the estimate is
    off, the rate limit wins and the firmware's travel clamp is the last line of defence.

    Args:
        limits: the limits to enforce.

    Keyword Args:
        action_scale: pin speed (u/s) that an action of 1 asks for. Defaults to the firmware's
            (and the simulation's) maximum, 25 u/s.

    Attributes:
        nonfinite: actions that had a NaN or an infinite entry, since construction.
        limited: commands that differ from the scaled, clipped action because of the rate or
            travel limits, since construction.

    Examples:
        >>> import numpy as np
        >>> limiter = CommandLimiter(SafetyLimits(max_pin_acceleration=250.0))
        >>> limiter(-np.ones(5), setpoints=np.full(5, 3.0), dt=0.02).tolist()  # 5 u/s per 20 ms
        [-5.0, -5.0, -5.0, -5.0, -5.0]
        >>> limiter(np.ones(5), setpoints=np.full(5, 3.0), dt=0.02).tolist()
        [0.0, 0.0, 0.0, 0.0, 0.0]
    """

    def __init__(self, limits: SafetyLimits, *, action_scale: float = FIRMWARE_MAX_PIN_SPEED) -> None:
        if not action_scale > 0:
            raise ValueError(f"action_scale={action_scale} must be positive")
        self.limits = limits
        self.action_scale = float(action_scale)
        self.nonfinite = 0
        self.limited = 0
        self._previous = np.zeros(protocol.NUM_PINS)

    @property
    def previous(self) -> np.ndarray:
        """The last command returned (u/s); the rate limit's reference."""
        return self._previous.copy()

    def reset(self, previous: np.ndarray | None = None) -> None:
        """Set the rate limit's reference: ``previous`` (u/s), or rest."""
        self._previous = np.zeros(protocol.NUM_PINS) if previous is None else _pins(previous, "previous").copy()

    def __call__(self, action: np.ndarray, *, setpoints: np.ndarray, dt: float) -> np.ndarray:
        """The safe command (u/s, ``(5,)``) for ``action``, with the pins at ``setpoints`` (u) and
        the command held for ``dt`` seconds."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt={dt} must be a positive number of seconds")
        action = _pins(action, "action")
        setpoints = _pins(setpoints, "setpoints")
        if not np.all(np.isfinite(setpoints)):
            raise ValueError(f"setpoints must be finite, got {setpoints}")
        if not np.all(np.isfinite(action)):
            self.nonfinite += 1
            action = np.nan_to_num(action, nan=0.0, posinf=1.0, neginf=-1.0)
        limits = self.limits
        requested = np.clip(np.clip(action, -1.0, 1.0) * self.action_scale, -limits.max_pin_speed, limits.max_pin_speed)
        step = limits.max_pin_acceleration * dt
        low, high = limits.travel
        command = np.clip(requested, -stoppable_speed(setpoints - low, dt=dt, step=step),
                          stoppable_speed(high - setpoints, dt=dt, step=step))
        command = np.clip(command, self._previous - step, self._previous + step)
        if not np.array_equal(command, requested):
            self.limited += 1
        self._previous = command
        return command.copy()


def stoppable_speed(distance: np.ndarray, *, dt: float, step: float) -> np.ndarray:
    """The fastest command that can still stop within ``distance`` (u) of travel.

    The pin holds the command for ``dt`` seconds, then slows by ``step`` (u/s) per period of
    ``dt`` until it stops. A command ``v = m step + r`` (``0 <= r < step``) covers
    ``dt ((m + 1) r + step m (m + 1) / 2)``, so the answer is ``S / (m + 1) + step m / 2`` with
    ``S = distance / dt`` and ``m`` the largest integer for which ``step m (m + 1) / 2 <= S``.
    Moving at that speed, the pin is again at the fastest speed it can stop from, one step
    slower, a period later: the bound never asks for more than the rate limit allows.
    No travel left (``distance <= 0``) gives 0.

    Examples:
        >>> stoppable_speed(np.array([0.0, 0.01, 0.08, 0.2, 1.0]), dt=0.02, step=4.0).tolist()
        [0.0, 0.5, 4.0, 7.0, 18.0]
    """
    per_period = np.maximum(distance, 0.0) / dt
    steps = np.floor((np.sqrt(1.0 + 8.0 * per_period / step) - 1.0) / 2.0)
    return per_period / (steps + 1.0) + step * steps / 2.0


def _pins(value: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (protocol.NUM_PINS,):
        raise ValueError(f"{name} must have shape ({protocol.NUM_PINS},), got shape {array.shape}")
    return array
