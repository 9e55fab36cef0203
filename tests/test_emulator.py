"""The Membrane device emulator: its firmware logic, the protocol over the pseudo-terminal, the
real-time simulation behind it, its camera, its faults, and the standalone command."""
from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import serial

from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.calibration import TrackerCalibration
from torchrl_mbae_envs.membrane.camera import SnapshotFrames
from torchrl_mbae_envs.membrane.emulated_firmware import FIRMWARE_CONTROL_PERIOD, FIRMWARE_RESET_SPEED, EmulatedFirmware
from torchrl_mbae_envs.membrane.emulator_device import FAULTS, MembraneEmulator
from torchrl_mbae_envs.membrane.protocol import StatusFlag
from torchrl_mbae_envs.membrane.tracker import BallTracker

REPO = Path(__file__).resolve().parents[1]
FIRMWARE = REPO / "envs" / "membrane" / "firmware" / "membrane" / "membrane.ino"
SMALL_CAMERA = (320, 240)


# ---------------------------------------------------------------------- firmware logic, no threads

def test_reset_speed_and_control_period_are_the_firmware_sketch_s():
    sketch = FIRMWARE.read_text()
    assert FIRMWARE_RESET_SPEED == int(re.search(r"RESET_SPEED\s*=\s*(\d+)", sketch).group(1)) / protocol.POSITION_SCALE
    assert FIRMWARE_CONTROL_PERIOD == int(re.search(r"CONTROL_PERIOD_MS\s*=\s*(\d+)", sketch).group(1)) / 1000


def test_firmware_velocity_is_clamped_in_speed_and_travel():
    firmware = EmulatedFirmware(np.full(5, 6.4))
    status = firmware.handle(protocol.VelocityCommand(velocities=[30, 10, -30, 0, 0], sequence=1), now_ms=0)
    assert status.flags == StatusFlag.LIMIT and status.ack_sequence == 1
    setpoints = firmware.tick(now_ms=20, dt=0.02)
    # pin 0 at the 25 u/s clamp but stopped by the top of the travel, pin 2 at -25 u/s
    np.testing.assert_allclose(setpoints, [6.5, 6.5, 5.9, 6.4, 6.4])
    assert firmware.travel_clamped


def test_firmware_reset_moves_at_the_reset_speed_and_then_holds():
    firmware = EmulatedFirmware(np.zeros(5), reset_speed=5.0)
    firmware.handle(protocol.ResetCommand(positions=[1.0, 0.05, 0, 0, 0], sequence=2), now_ms=0)
    assert firmware.flags == StatusFlag.RESETTING
    np.testing.assert_allclose(firmware.tick(now_ms=20, dt=0.02), [0.1, 0.05, 0, 0, 0])
    for step in range(2, 12):
        firmware.handle(protocol.ResetCommand(positions=[1.0, 0.05, 0, 0, 0], sequence=2 + step), now_ms=20 * step)
        setpoints = firmware.tick(now_ms=20 * step, dt=0.02)
    np.testing.assert_array_equal(setpoints, [1.0, 0.05, 0, 0, 0])
    assert firmware.flags == StatusFlag(0) and firmware.mode == "hold"


def test_firmware_stop_and_watchdog_hold_the_pins():
    firmware = EmulatedFirmware(np.full(5, 3.0))
    firmware.handle(protocol.VelocityCommand(velocities=[1] * 5, sequence=0), now_ms=0)
    firmware.handle(protocol.StopCommand(sequence=1), now_ms=10)
    np.testing.assert_array_equal(firmware.tick(now_ms=20, dt=0.02), np.full(5, 3.0))
    assert firmware.flags == StatusFlag.STOPPED
    firmware.handle(protocol.VelocityCommand(velocities=[1] * 5, sequence=2), now_ms=20)
    # a heartbeat does not feed the watchdog
    firmware.handle(protocol.Heartbeat(sequence=3), now_ms=100)
    moving = firmware.tick(now_ms=120, dt=0.02)
    held = firmware.tick(now_ms=121, dt=0.02)
    assert np.all(moving > 3.0) and np.array_equal(held, moving)
    assert firmware.flags == StatusFlag.WATCHDOG


def test_firmware_rejects_a_status_frame_from_the_host():
    firmware = EmulatedFirmware(np.zeros(5))
    assert firmware.handle(protocol.Status(sequence=1), now_ms=0) is None
    assert firmware.rx_errors == 1


def test_bad_options_are_rejected():
    with pytest.raises(ValueError, match="reset_speed=30.0 must be in"):
        EmulatedFirmware(np.zeros(5), reset_speed=30.0)
    emulator = MembraneEmulator(camera_size=SMALL_CAMERA)
    with pytest.raises(ValueError, match="unknown fault 'fire'; the faults are drop_bytes"):
        emulator.inject("fire", duration_s=1.0)
    with pytest.raises(ValueError, match="probability=2 must be in"):
        emulator.inject("drop_bytes", duration_s=1.0, probability=2)
    with pytest.raises(ValueError, match="camera_size must be at least 16x16"):
        MembraneEmulator(camera_size=(8, 8))


# ---------------------------------------------------------------------- over the pseudo-terminal

@pytest.fixture(scope="module")
def emulator():
    with MembraneEmulator(seed=0, camera_size=SMALL_CAMERA, reset_speed=25.0) as running:
        yield running


@pytest.fixture
def port(emulator):
    emulator.clear_faults()
    opened = serial.serial_for_url(emulator.port, protocol.BAUD_RATE, timeout=0)
    yield opened
    opened.write(protocol.encode_stop(sequence=0))
    opened.close()


def reply_to(port, frame: bytes, *, timeout: float = 0.3) -> protocol.Status | None:
    """Write a frame; the STATUS reply that acknowledges it, if one arrives within ``timeout``."""
    sequence = protocol.decode(frame).sequence
    decoder = protocol.FrameDecoder()
    port.write(frame)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for message in decoder.feed(port.read(4096)):
            if isinstance(message, protocol.Status) and message.ack_sequence == sequence:
                return message
        time.sleep(0.002)
    return None


def drive(port, velocities, *, seconds: float, start_sequence: int = 0) -> int:
    """Send VELOCITY frames at 50 Hz for ``seconds``; the next sequence number."""
    sequence = start_sequence
    for _ in range(round(seconds * 50)):
        port.write(protocol.encode_velocity(velocities, sequence=sequence))
        sequence += 1
        time.sleep(0.02)
        port.read(4096)
    return sequence


def test_every_frame_gets_a_status_reply_with_its_sequence(port):
    for frame in (protocol.encode_heartbeat(sequence=40), protocol.encode_stop(sequence=41)):
        assert reply_to(port, frame) is not None


def test_velocity_commands_move_the_simulated_pins(emulator, port):
    reply_to(port, protocol.encode_reset([3.0] * 5, sequence=1))
    time.sleep(0.4)
    start, started = emulator.state(), time.monotonic()
    drive(port, [5.0, 0, 0, 0, -5.0], seconds=0.2, start_sequence=2)
    end, elapsed = emulator.state(), time.monotonic() - started
    # the setpoints advance at 5 u/s from the first command's arrival, in 10 ms steps
    np.testing.assert_allclose((end.setpoints - start.setpoints)[[0, 4]], [5 * elapsed, -5 * elapsed], atol=0.1)
    np.testing.assert_array_equal(end.setpoints[1:4], start.setpoints[1:4])
    # the servos follow, lagging by about two periods at 5 u/s
    assert np.all(np.abs(end.pin_positions - end.setpoints) < np.array([0.3, 0.05, 0.05, 0.05, 0.3]))


def test_the_watchdog_stops_the_pins_when_commands_stop(emulator, port):
    reply_to(port, protocol.encode_reset([1.0] * 5, sequence=1))
    time.sleep(0.4)
    drive(port, [10.0] * 5, seconds=0.1, start_sequence=2)
    assert emulator.state().flags == StatusFlag(0)
    time.sleep(0.25)  # past the 100 ms watchdog, and the servos settle
    held = emulator.state()
    time.sleep(0.1)
    later = emulator.state()
    assert held.flags == StatusFlag.WATCHDOG
    np.testing.assert_array_equal(later.setpoints, held.setpoints)
    # at the commanded 10 u/s the pins would have moved 1 u; the ball's load jostles them a little
    assert np.all(np.abs(later.pin_positions - held.pin_positions) < 0.02)
    assert reply_to(port, protocol.encode_heartbeat(sequence=9)).flags == StatusFlag.WATCHDOG


def test_received_messages_are_what_the_host_wrote(emulator, port):
    before = time.monotonic()
    reply_to(port, protocol.encode_velocity([0.5, -0.25, 0, 1, 0.01], sequence=77))
    received = [message for at, message in emulator.received_messages() if at >= before]
    assert received[-1] == protocol.VelocityCommand(velocities=(0.5, -0.25, 0, 1, 0.01), sequence=77)


def test_the_camera_shows_the_simulated_ball_where_the_tracker_finds_it(emulator):
    tracker = BallTracker(emulator.calibration)
    first, second = next(emulator.camera), next(emulator.camera)
    assert first.shape == (SMALL_CAMERA[1], SMALL_CAMERA[0], 3) and first.dtype == np.uint8
    assert not np.array_equal(first, second)  # sensor noise: a live camera never repeats a frame
    estimate = tracker.update(next(emulator.camera))
    assert not estimate.lost
    np.testing.assert_allclose(estimate.measurement, emulator.state().ball_position, atol=0.3)


def test_the_calibration_maps_pixels_to_model_units(emulator):
    calibration = emulator.calibration
    assert isinstance(calibration, TrackerCalibration) and calibration.image_size == SMALL_CAMERA
    corners = np.array([[0.0, -5.0], [26.7, 30.0], [13.35, 2.5]])
    np.testing.assert_allclose(calibration.pixel_to_robot(calibration.robot_to_pixel(corners)), corners, atol=1e-9)


def test_a_lost_ball_fault_draws_frames_without_the_ball(emulator):
    tracker = BallTracker(emulator.calibration)
    emulator.inject("lost_ball", duration_s=10.0)
    assert tracker.update(next(emulator.camera)).lost
    emulator.clear_faults()
    assert not tracker.update(next(emulator.camera)).lost


def test_a_frozen_camera_repeats_one_frame(emulator):
    emulator.inject("frozen_camera", duration_s=10.0)
    frozen = next(emulator.camera)
    time.sleep(0.05)
    assert np.array_equal(next(emulator.camera), frozen)
    emulator.clear_faults()
    assert not np.array_equal(next(emulator.camera), frozen)


@pytest.mark.parametrize("fault", ["drop_bytes", "corrupt_frames"])
def test_link_faults_lose_the_reply_and_recover(emulator, port, fault):
    errors_before = reply_to(port, protocol.encode_heartbeat(sequence=1)).rx_errors
    emulator.inject(fault, duration_s=10.0)
    assert reply_to(port, protocol.encode_heartbeat(sequence=2), timeout=0.1) is None
    emulator.clear_faults()
    reply = reply_to(port, protocol.encode_heartbeat(sequence=3))
    assert reply is not None
    if fault == "corrupt_frames":  # the device counted the corrupted command
        assert reply.rx_errors > errors_before


def test_latency_delays_the_replies(emulator, port):
    emulator.inject("latency", duration_s=0.5, latency_s=0.15)
    sent = time.monotonic()
    assert reply_to(port, protocol.encode_heartbeat(sequence=5), timeout=0.5) is not None
    assert time.monotonic() - sent >= 0.15


def test_a_disconnect_breaks_the_port_and_a_new_one_appears_behind_the_link(emulator):
    opened = serial.serial_for_url(emulator.port, protocol.BAUD_RATE, timeout=0)
    emulator.inject("disconnect", duration_s=10.0)
    time.sleep(0.1)
    assert not Path(emulator.port).exists()
    with pytest.raises(serial.SerialException):
        opened.write(protocol.encode_heartbeat(sequence=1))
        opened.read(100)
    opened.close()
    emulator.clear_faults()
    for _ in range(100):  # the device thread brings the port back within a tick
        if Path(emulator.port).exists():
            break
        time.sleep(0.01)
    reopened = serial.serial_for_url(emulator.port, protocol.BAUD_RATE, timeout=0)
    reply = reply_to(reopened, protocol.encode_heartbeat(sequence=2))
    reopened.close()
    assert reply is not None and emulator.state().connected
    assert emulator.injected["disconnect"] >= 1


def test_every_fault_name_can_be_injected():
    emulator = MembraneEmulator(camera_size=SMALL_CAMERA)
    for fault in FAULTS:
        emulator.inject(fault, duration_s=10.0)
    assert sorted(emulator.active_faults()) == sorted(FAULTS)
    emulator.clear_faults()
    assert emulator.active_faults() == []


# ---------------------------------------------------------------------- the standalone command

def test_the_command_serves_the_port_the_frames_and_the_calibration(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "torchrl_mbae_envs.membrane.emulator", "--directory", str(tmp_path), "--seed", "1",
         "--camera-size", "320", "240", "--duration", "20"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        printed = dict(process.stdout.readline().strip().split(": ", 1) for _ in range(3))
        assert printed == {"port": str(tmp_path / "tty"), "camera": str(tmp_path / "frame.bmp"),
                           "calibration": str(tmp_path / "calibration.json")}
        opened = serial.serial_for_url(printed["port"], protocol.BAUD_RATE, timeout=0)
        reply = reply_to(opened, protocol.encode_heartbeat(sequence=3), timeout=2.0)
        opened.close()
        assert reply is not None
        calibration = TrackerCalibration.load(printed["calibration"])
        time.sleep(0.1)
        estimate = BallTracker(calibration).update(next(SnapshotFrames(printed["camera"])))
        assert not estimate.lost
    finally:
        process.terminate()
        _, stderr = process.communicate(timeout=10)
    assert process.returncode == 0, stderr
