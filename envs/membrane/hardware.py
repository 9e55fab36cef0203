"""``MembraneHardware-v0``: the move-to-target task on the physical Membrane robot, or on its emulator.

The env has the spaces of ``MembraneTarget-v0`` (16-D observation, 5-D action in ``[-1, 1]``),
so a policy trained in simulation runs on the robot unchanged. It owns

- a serial link to the microcontroller (:class:`SerialLink`, over pyserial's
  ``serial_for_url``: a device path, a pseudo-terminal or a URL such as ``loop://``), and
- a camera (anything :func:`torchrl_mbae_envs.membrane.camera.open_camera` takes: an OpenCV
  ``VideoCapture`` or a device index, a snapshot file, any iterator of BGR frames), whose frames
  a :class:`~torchrl_mbae_envs.membrane.tracker.BallTracker` turns into the ball's position and velocity.

With ``port="emulator"`` it starts a :class:`~torchrl_mbae_envs.membrane.emulator_device.MembraneEmulator` for a dry
run, uses its camera and calibration, and stops it on :meth:`MembraneHardwareEnv.close`.

Each step sends the action's pin-velocity command, waits for the end of the control period and
observes. The observation is the target, the tracked ball, and the pins: hobby servos report no
position, so the pins are the firmware's setpoints, from the latest STATUS reply moved on by the
acknowledged command to the moment of observation. The safety layer (docs/hardware.md,
section 6): commands pass a :class:`~torchrl_mbae_envs.membrane.safety.CommandLimiter`; a STOP is sent on every
exception, on truncation, on close and at interpreter exit; overruns of the control period are
counted and logged; tracking loss, a frozen camera, a camera or serial failure, missing or late
replies and pauses of the loop truncate the episode with ``info["reason"]`` saying why, instead
of raising; reconnection is bounded and logged, and only a robot that stays unreachable (or
cannot be reset) raises :class:`MembraneDeviceError`, from ``reset``.

Examples:
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import torchrl_mbae_envs
    >>> env = gym.make("MembraneHardware-v0", port="emulator",
    ...                emulator={"seed": 0, "camera_size": (320, 240), "reset_speed": 25.0})
    >>> observation, info = env.reset(seed=0)
    >>> observation.shape, env.observation_space == gym.make("MembraneTarget-v0").observation_space
    ((16,), True)
    >>> observation, reward, terminated, truncated, info = env.step(np.zeros(5, np.float32))
    >>> truncated, info["reason"]
    (False, '')
    >>> env.close()
"""
from __future__ import annotations

import collections
import logging
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.calibration import TrackerCalibration
from torchrl_mbae_envs.membrane.camera import CameraSpec
from torchrl_mbae_envs.membrane.emulator_device import MembraneEmulator
from torchrl_mbae_envs.membrane.robot_registry import EMULATOR, SharedRobot, open_robot, plain_options, release_robot
from torchrl_mbae_envs.membrane.safety import CommandLimiter, SafetyLimits
from torchrl_mbae_envs.membrane.serial_link import MembraneDeviceError, Reply, SerialLink, SerialLinkError
from torchrl_mbae_envs.membrane.sim import NUM_PINS, OBJECT_X_RANGE, TARGET_Y_RANGE, checked_positive
from torchrl_mbae_envs.membrane.target import GOAL_RADIUS, target_reward
from torchrl_mbae_envs.membrane.tracker import BallEstimate, BallTracker

__all__ = ["FRAME_WORKSPACE", "MAX_BALL_SPEED", "MembraneDeviceError", "MembraneHardwareEnv"]

logger = logging.getLogger(__name__)

#: The frame's inner rectangle ``((x_min, y_min), (x_max, y_max))`` in u (docs/membrane.md:
#: 26.7 u wide, floor at -5, ceiling at 30): a tracked ball outside it is implausible.
FRAME_WORKSPACE = ((0.0, -5.0), (26.7, 30.0))
#: The fastest plausible ball, u/s: a full-speed stroke throws it at about 25 u/s, so four
#: times that is a jump of the detection, not a motion of the ball.
MAX_BALL_SPEED = 100.0
_WIRE_TOLERANCE = 1.5 / protocol.POSITION_SCALE  # a reported setpoint equals a target to within this


class _ResetFailed(Exception):
    """One reset attempt failed; the reason is the message."""


# ---------------------------------------------------------------------- the env

class MembraneHardwareEnv(gym.Env):
    """Move the ball to a target point with the physical Membrane robot (or its emulator).

    Observation (16, float64), as ``MembraneTarget-v0``: target xy, ball xy, ball velocity xy
    (from the camera), 5 pin positions and 5 pin velocities (the firmware's setpoints, see the
    module docstring), in u and u/s; no noise is added, the sensors bring their own. Action (5,
    float32): pin-velocity commands in ``[-1, 1]``, 1 meaning 25 u/s up as in simulation, made
    safe by a :class:`~torchrl_mbae_envs.membrane.safety.CommandLimiter`. Reward:
    :func:`~torchrl_mbae_envs.membrane.target.target_reward` of the tracked ball and the command sent. The
    episode never terminates; it is truncated by the time limit, or by a fault with
    ``info["reason"]`` set.

    ``info`` of a step: ``reason`` (``""``, or why the episode was truncated: one or more
    ``"<category>: <what>"``, the categories those of :attr:`truncations`), ``distance`` (u)
    and ``at_goal`` as in simulation, ``command`` (the pin velocities, u/s, after the safety
    layer), ``sent`` (whether the command was written to the port), ``period`` (seconds since
    the previous observation), ``overruns`` (so far), ``ball_lost`` (this frame) and
    ``missed_replies`` (consecutive commands without a reply).

    Reset moves the pins to the bottom, strokes them up at full speed (tossing the ball), moves
    them to a random shape (uniform over the safe travel) and waits until the camera sees the
    ball; the target is drawn as in simulation. ``reset(options=...)`` takes ``pin_positions``,
    ``target_xy`` and ``toss`` (bool) to override these.

    Keyword Args:
        port: the serial port (a device such as ``/dev/serial/by-id/...``, a pseudo-terminal,
            a pyserial URL), or ``"emulator"`` to start the device emulator for a dry run.
        camera: anything :func:`~torchrl_mbae_envs.membrane.camera.open_camera` takes, or ``"emulator"`` (the
            started emulator's camera; only with ``port="emulator"``).
        calibration: the tracker calibration, a :class:`~torchrl_mbae_envs.membrane.calibration.TrackerCalibration`
            or its JSON file; ``None`` takes the emulator's (only with ``port="emulator"``).
        baudrate: the serial line speed.
        control_rate_hz: steps per second (the simulation's is 50).
        safety: a :class:`~torchrl_mbae_envs.membrane.safety.SafetyLimits`, or a mapping of its fields.
        tracker: keyword arguments of :class:`~torchrl_mbae_envs.membrane.tracker.BallTracker` (``dt`` is the
            control period); ``max_speed`` defaults to :data:`MAX_BALL_SPEED` and ``workspace``
            to :data:`FRAME_WORKSPACE`.
        toss: whether reset tosses the ball before shaping the membrane.
        reset_timeout_s: the longest each reset move, and the wait for the ball, may take.
        reset_attempts: resets tried before :meth:`reset` raises :class:`MembraneDeviceError`.
        connect_attempts, retry_delay_s, reply_timeout_s: the reconnection bounds, see
            :class:`SerialLink`.
        emulator: keyword arguments of :class:`~torchrl_mbae_envs.membrane.emulator_device.MembraneEmulator`, used
            only with ``port="emulator"``.
        render_mode: ``None`` or ``"rgb_array"`` (the latest camera frame, RGB).
        distance_weight: the weight of the reward's distance term, as in the simulated task
            (:class:`~torchrl_mbae_envs.membrane.target.MembraneTargetEnv`).

    Envs given the same port share the robot (its link and camera): a pipeline's training and
    evaluation envs, for instance. An env whose episode another one interrupted truncates it.

    Attributes:
        safety: the enforced :class:`~torchrl_mbae_envs.membrane.safety.SafetyLimits`.
        period: the control period, seconds.
        overruns: steps that came after their control period had ended, since construction.
        truncations: truncated episodes by reason category (``"serial"``, ``"tracking"``,
            ``"camera"``, ``"timing"``, ``"shared"``), since construction.
        emulator: the started emulator (``port="emulator"``), else None.

    Examples:
        >>> import numpy as np
        >>> env = MembraneHardwareEnv(port="emulator", toss=False,
        ...                           emulator={"seed": 0, "camera_size": (320, 240), "reset_speed": 25.0})
        >>> _ = env.reset(seed=0, options={"pin_positions": [3.0] * 5})
        >>> *_, truncated, info = env.step(np.array([np.nan, 1e9, -1e9, 0.5, 0.0], np.float32))
        >>> info["command"].tolist(), truncated
        ([0.0, 25.0, -25.0, 12.5, 0.0], False)
        >>> env.close()
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, *, port: str = EMULATOR, camera: CameraSpec = EMULATOR,
                 calibration: str | Path | TrackerCalibration | None = None, baudrate: int = protocol.BAUD_RATE,
                 control_rate_hz: float = 50.0, safety: SafetyLimits | Mapping[str, Any] | None = None,
                 tracker: Mapping[str, Any] | None = None, toss: bool = True, reset_timeout_s: float = 5.0,
                 reset_attempts: int = 3, connect_attempts: int = 3, retry_delay_s: float = 0.5,
                 reply_timeout_s: float = 0.2, emulator: Mapping[str, Any] | None = None,
                 render_mode: str | None = None, distance_weight: float = 1.0) -> None:
        if not 0 < control_rate_hz <= 100:
            raise ValueError(f"control_rate_hz={control_rate_hz} must be in (0, 100]")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if not reset_timeout_s > 0:
            raise ValueError(f"reset_timeout_s={reset_timeout_s} must be positive")
        if not isinstance(reset_attempts, int) or reset_attempts < 1:
            raise ValueError(f"reset_attempts={reset_attempts!r} must be an integer >= 1")
        self.safety = safety if isinstance(safety, SafetyLimits) else SafetyLimits(**plain_options(safety or {}))
        self.period = 1.0 / float(control_rate_hz)
        self.metadata = {**self.metadata, "render_fps": float(control_rate_hz)}
        self.render_mode = render_mode
        self.toss = bool(toss)
        self.distance_weight = checked_positive("distance_weight", distance_weight, what="a positive number")
        self.reset_timeout_s = float(reset_timeout_s)
        self.reset_attempts = reset_attempts
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(NUM_PINS,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(16,), dtype=np.float64)
        self._limiter = CommandLimiter(self.safety)
        self.overruns = 0
        self.truncations: collections.Counter[str] = collections.Counter()
        tracker_options = {"max_speed": MAX_BALL_SPEED, "workspace": FRAME_WORKSPACE, **plain_options(tracker or {})}
        link_options = {"baudrate": baudrate, "connect_attempts": connect_attempts, "retry_delay_s": retry_delay_s,
                        "reply_timeout_s": reply_timeout_s}
        self._robot: SharedRobot | None = open_robot(str(port), camera, calibration, link_options=link_options,
                                  emulator_options=emulator or {})
        try:
            self._tracker = BallTracker(self._robot.calibration, dt=self.period, **tracker_options)
        except BaseException:
            self.close()
            raise
        self._episode_open = False
        self._tracker_estimate: BallEstimate | None = None
        self._observation = np.zeros(16)
        self._target = np.zeros(2)
        self._observed_at = self._deadline = time.monotonic()
        self._last_frame: np.ndarray | None = None
        self._frozen_frames = 0
        self._found_frames = 0
        self._missed_replies = 0
        self._episode_steps = 0

    @property
    def emulator(self) -> MembraneEmulator | None:
        """The emulator this env started (``port="emulator"``), else None."""
        return None if self._robot is None else self._robot.emulator

    @property
    def link(self) -> SerialLink:
        """The serial link to the robot."""
        return self._robot.link

    # ------------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        pins, target, toss = self._reset_plan(dict(options or {}))
        link = self._robot.link
        self._robot.driver = self
        self._episode_open = False
        failures = []
        try:
            for attempt in range(1, self.reset_attempts + 1):
                try:
                    if not link.connected:
                        link.connect()
                    self._reset_robot(pins, toss)
                    break
                except (_ResetFailed, SerialLinkError) as error:
                    failures.append(f"{error}")
                    logger.warning("reset attempt %d of %d failed: %s", attempt, self.reset_attempts, error)
                    link.stop()
            else:
                raise MembraneDeviceError(
                    f"the robot could not be reset in {self.reset_attempts} attempts: " + "; ".join(failures))
        except BaseException:
            link.stop()
            raise
        self._target = target
        self._episode_open = True
        self._episode_steps = 0
        self._missed_replies = 0
        self._observation = self._observe(self._tracker_estimate, self._observed_at)
        self._deadline = self._observed_at + self.period
        return self._observation.copy(), {"reset_attempts": attempt}

    def step(self, action: np.ndarray):
        if not self._episode_open:
            raise RuntimeError("the episode is over (or never started): call reset() before step()")
        try:
            return self._step(action)
        except BaseException:
            self._robot.link.stop()
            self._episode_open = False
            raise

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._last_frame is None:
            return None
        return cv2.cvtColor(self._last_frame, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        """Stop the robot if this env drives it, and release it (the last env on a port stops
        it and closes the link, the camera and the emulator). Idempotent."""
        robot, self._robot = self._robot, None
        self._episode_open = False
        if robot is not None:
            if robot.driver is self:  # another env's running episode is not this one's to stop
                robot.link.stop()
            release_robot(robot)
        super().close()

    # ------------------------------------------------------------------ stepping

    def _step(self, action: np.ndarray):
        link, safety = self._robot.link, self.safety
        called_at = time.monotonic()
        reasons = []
        if self._robot.driver is not self:
            reasons.append("shared: another env drove the robot during this episode")
        gap = called_at - self._observed_at
        if safety.max_step_gap_s is not None and gap > safety.max_step_gap_s:
            reasons.append(f"timing: step came {gap:.3f} s after the last observation "
                           f"(max_step_gap_s={safety.max_step_gap_s}): the transition spans a pause")
        if called_at > self._deadline:
            self.overruns += 1
            logger.warning("control period overrun by %.1f ms (%d overruns so far)",
                           (called_at - self._deadline) * 1e3, self.overruns)
            self._deadline = called_at + self.period
        setpoints, _ = link.predicted_pins(called_at)
        command = self._limiter(action, setpoints=setpoints, dt=self.period)
        sequence = None
        try:
            sequence = link.send_velocity(command)
            reply = link.wait_for_reply(sequence, timeout=max(self._deadline - time.monotonic(), 0.0))
        except SerialLinkError as error:
            reply = None
            reasons.append(f"serial: {error}")
        _sleep_until(self._deadline)
        estimate, camera_reason = self._read_camera()
        observed_at = time.monotonic()
        if camera_reason:
            reasons.append(camera_reason)
        if link.connected:
            reasons.extend(self._check_replies(sequence, reply))
        if estimate is not None and estimate.frames_lost >= safety.max_lost_frames:
            reasons.append(f"tracking: ball lost for {estimate.frames_lost} frames ({estimate.reason})")
        if self._frozen_frames >= safety.max_frozen_frames:
            reasons.append(f"camera: the frame has not changed for {self._frozen_frames} reads (frozen?)")

        period = observed_at - self._observed_at
        self._observation = self._observe(estimate, observed_at)
        self._observed_at = observed_at
        self._deadline += self.period
        self._episode_steps += 1
        ball = self._observation[2:4]
        distance = float(np.linalg.norm(ball - self._target))
        reward = target_reward(ball, self._target, command / self._limiter.action_scale,
                               distance_weight=self.distance_weight)
        truncated = bool(reasons)
        if truncated:
            self._episode_open = False
            link.stop()
            category = reasons[0].split(":", 1)[0]
            self.truncations[category] += 1
            logger.warning("episode truncated after %d steps: %s", self._episode_steps, "; ".join(reasons))
        info = {
            "reason": "; ".join(reasons),
            "distance": distance,
            "at_goal": distance <= GOAL_RADIUS,
            "command": command,
            "sent": sequence is not None,
            "period": np.float64(period),  # a numpy scalar, which TorchRL's default_info_dict_reader takes
            "overruns": self.overruns,
            "ball_lost": bool(estimate is None or estimate.lost),
            "missed_replies": self._missed_replies,
        }
        return self._observation.copy(), reward, False, truncated, info

    def _check_replies(self, sequence: int | None, reply: Reply | None) -> list[str]:
        """Reasons to truncate from this step's replies: missing or late."""
        try:
            late = [r.latency_s for r in self._robot.link.poll()]
        except SerialLinkError as error:
            return [f"serial: {error}"]
        if reply is None and sequence is not None:
            reply = self._robot.link.reply(sequence)
        if reply is not None:
            late.append(reply.latency_s)
        reasons = []
        self._missed_replies = 0 if reply is not None else self._missed_replies + 1
        if self._missed_replies >= self.safety.max_missed_replies:
            reasons.append(f"serial: no STATUS reply to {self._missed_replies} consecutive commands")
        if late and max(late) > self.safety.max_reply_latency_s:
            reasons.append(f"serial: a reply came {max(late) * 1e3:.0f} ms after its command "
                           f"(max_reply_latency_s={self.safety.max_reply_latency_s})")
        return reasons

    def _read_camera(self) -> tuple[BallEstimate | None, str]:
        """The tracker's estimate from the next frame, or None and why there is no frame."""
        try:
            frame = next(self._robot.camera)
        except StopIteration:
            return None, "camera: the frame source ended"
        except Exception as error:  # the camera is opaque: whatever it raises is a camera failure
            return None, f"camera: {type(error).__name__}: {error}"
        frozen = self._last_frame is not None and np.array_equal(frame, self._last_frame)
        self._frozen_frames = self._frozen_frames + 1 if frozen else 0
        self._last_frame = np.array(frame, copy=True)
        estimate = self._tracker.update(frame, dt=max(time.monotonic() - self._observed_at, 1e-3))
        self._found_frames = 0 if estimate.lost else self._found_frames + 1
        self._tracker_estimate = estimate
        return estimate, ""

    def _observe(self, estimate: BallEstimate | None, at: float) -> np.ndarray:
        pins, pin_velocities = self._robot.link.predicted_pins(at)
        if estimate is not None and np.all(np.isfinite(estimate.position)) and np.all(np.isfinite(estimate.velocity)):
            ball, ball_velocity = estimate.position, estimate.velocity
        else:  # no frame this period: the last observation's ball
            ball, ball_velocity = self._observation[2:4], self._observation[4:6]
        return np.concatenate([self._target, ball, ball_velocity, pins, pin_velocities])

    # ------------------------------------------------------------------ resetting

    def _reset_plan(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, bool]:
        unknown = set(options) - {"pin_positions", "target_xy", "toss"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: pin_positions, target_xy, toss")
        low, high = self.safety.travel
        if options.get("pin_positions") is None:
            pins = self.np_random.uniform(low, high, size=NUM_PINS)
        else:
            pins = np.asarray(options["pin_positions"], np.float64)
            if pins.shape != (NUM_PINS,) or not np.all((pins >= low) & (pins <= high)):
                raise ValueError(f"pin_positions must be {NUM_PINS} values within the travel [{low}, {high}], "
                                 f"got {options['pin_positions']!r}")
        if options.get("target_xy") is None:
            target = np.array([self.np_random.uniform(*OBJECT_X_RANGE), self.np_random.uniform(*TARGET_Y_RANGE)])
        else:
            target = np.asarray(options["target_xy"], np.float64)
            if target.shape != (2,) or not np.all(np.isfinite(target)):
                raise ValueError(f"target_xy must be 2 finite values, got {options['target_xy']!r}")
        # the wire carries thousandths of a unit; the arrival check compares what it carried
        pins = np.round(pins * protocol.POSITION_SCALE) / protocol.POSITION_SCALE
        return pins, target, bool(options.get("toss", self.toss))

    def _reset_robot(self, pins: np.ndarray, toss: bool) -> None:
        self._tracker.reset()
        self._limiter.reset()
        self._frozen_frames = self._found_frames = 0
        self._last_frame = None
        self._tracker_estimate = None
        self._deadline = time.monotonic()
        if toss:
            self._move_pins(np.full(NUM_PINS, self.safety.travel[0]))
            self._stroke_up()
        self._move_pins(pins)
        start = time.monotonic()
        while self._found_frames < 2 or self._frozen_frames:
            if time.monotonic() - start > self.reset_timeout_s:
                reason = "" if self._tracker_estimate is None else f" ({self._tracker_estimate.reason})"
                raise _ResetFailed(f"tracking: no moving camera image of the ball within {self.reset_timeout_s} s "
                                   f"of the reset{reason}")
            self._reset_period(self._robot.link.send_heartbeat())

    def _reset_period(self, sequence: int) -> Reply | None:
        """Wait out one control period of a reset after sending frame ``sequence``; its reply."""
        link = self._robot.link
        self._deadline = max(self._deadline + self.period, time.monotonic())
        reply = link.wait_for_reply(sequence, timeout=max(self._deadline - time.monotonic(), 0.0))
        _sleep_until(self._deadline)
        estimate, reason = self._read_camera()
        if reason:
            raise _ResetFailed(reason)
        self._observed_at = time.monotonic()
        self._tracker_estimate = estimate
        return reply or link.reply(sequence)

    def _move_pins(self, targets: np.ndarray) -> None:
        """Send RESET every period until a reply shows the setpoints at ``targets``."""
        start = time.monotonic()
        while True:
            reply = self._reset_period(self._robot.link.send_reset(targets))
            if reply is not None and np.allclose(reply.status.pin_positions, targets, atol=_WIRE_TOLERANCE, rtol=0):
                return
            if time.monotonic() - start > self.reset_timeout_s:
                last = "no reply" if reply is None else f"at {list(reply.status.pin_positions)}"
                raise _ResetFailed(f"the pins did not reach {targets.tolist()} within {self.reset_timeout_s} s ({last})")

    def _stroke_up(self) -> None:
        """All pins up at full speed to the top of the travel, stopping there: the toss."""
        low, high = self.safety.travel
        link = self._robot.link
        periods = math.ceil((high - low) / self.safety.max_pin_speed / self.period) + 3
        for _ in range(periods):
            setpoints, _ = link.predicted_pins(time.monotonic())
            if np.all(setpoints >= high - _WIRE_TOLERANCE):
                break
            command = self._limiter(np.ones(NUM_PINS), setpoints=setpoints, dt=self.period)
            self._reset_period(link.send_velocity(command))
        self._limiter.reset()


def _sleep_until(deadline: float) -> None:
    remaining = deadline - time.monotonic()
    if remaining > 0:
        time.sleep(remaining)
