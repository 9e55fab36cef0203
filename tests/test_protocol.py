"""The Membrane robot's serial protocol (envs/membrane/protocol.py) and its firmware side.

The firmware checks compile envs/membrane/firmware/host_test/host_test.cpp with g++: it holds
membrane_protocol.h, for byte-for-byte cross-checks, and membrane.ino itself, run against a
simulated clock, serial port and servos.
"""
from __future__ import annotations

import random
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.protocol import (
    BadCRC,
    BadFraming,
    BadLength,
    BadVersion,
    FrameDecoder,
    Heartbeat,
    MessageType,
    ProtocolError,
    ResetCommand,
    ShortFrame,
    Status,
    StatusFlag,
    StopCommand,
    UnknownType,
    VelocityCommand,
    cobs_decode,
    cobs_encode,
    crc16,
    decode,
    encode,
    encode_heartbeat,
    encode_reset,
    encode_status,
    encode_stop,
    encode_velocity,
    sequence_gap,
)

FIRMWARE = Path(protocol.__file__).parent / "firmware"
HEADER = FIRMWARE / "membrane" / "membrane_protocol.h"


def random_message(rng: random.Random):
    """A message of a random type with random field values on the wire grid."""
    sequence = rng.randrange(2**16)
    pins = [rng.randint(-(2**15), 2**15 - 1) / 1000 for _ in range(5)]
    kind = rng.randrange(5)
    if kind == 0:
        return VelocityCommand(sequence=sequence, velocities=pins)
    if kind == 1:
        return ResetCommand(sequence=sequence, positions=pins)
    if kind == 2:
        return StopCommand(sequence=sequence)
    if kind == 3:
        return Heartbeat(sequence=sequence)
    return Status(
        sequence=sequence,
        ack_sequence=rng.randrange(2**16),
        flags=StatusFlag(rng.randrange(16)),
        rx_errors=rng.randrange(2**16),
        uptime_ms=rng.randrange(2**32),
        pin_positions=pins,
    )


def packet_of(frame: bytes) -> bytes:
    return cobs_decode(frame[1:-1])


def frame_of(packet: bytes) -> bytes:
    return b"\x00" + cobs_encode(packet) + b"\x00"


def with_crc(packet_without_crc: bytes) -> bytes:
    return packet_without_crc + crc16(packet_without_crc).to_bytes(2, "little")


# ---------------------------------------------------------------------------------------------
# Python side


def test_crc16_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1  # the catalogued check value of CRC-16/CCITT-FALSE
    assert crc16(b"") == 0xFFFF


def test_cobs_round_trip_and_no_zero_bytes():
    rng = random.Random(0)
    cases = [b"", b"\x00", b"\x00\x00", bytes(range(1, 255)), bytes(range(1, 256)) * 3]
    cases += [bytes(rng.choice([0, rng.randrange(256)]) for _ in range(rng.randrange(600))) for _ in range(50)]
    for data in cases:
        encoded = cobs_encode(data)
        assert 0 not in encoded
        assert len(encoded) <= len(data) + len(data) // 254 + 1
        assert cobs_decode(encoded) == data


@pytest.mark.parametrize(
    "message",
    [
        VelocityCommand(sequence=0, velocities=[0.0, -1.5, 2.25, 32.767, -32.768]),
        ResetCommand(sequence=65535, positions=[0.0, 1.0, 3.25, 6.5, 0.001]),
        StopCommand(sequence=1),
        Heartbeat(sequence=256),
        Status(
            sequence=9,
            ack_sequence=7,
            flags=StatusFlag.WATCHDOG | StatusFlag.LIMIT,
            rx_errors=3,
            uptime_ms=2**32 - 1,
            pin_positions=[0.0, 1.0, 2.0, 3.0, 6.5],
        ),
    ],
    ids=lambda message: type(message).__name__,
)
def test_round_trip_every_type(message):
    frame = encode(message)
    assert decode(frame) == message
    assert encode(decode(frame)) == frame
    assert frame[0] == 0 and frame[-1] == 0 and 0 not in frame[1:-1]
    assert len(frame) <= protocol.MAX_FRAME_SIZE
    assert FrameDecoder().feed(frame) == [message]


def test_encode_functions_match_messages():
    pins = [0.5, -0.25, 0.0, 1.0, 0.01]
    assert encode_velocity(pins, sequence=3) == encode(VelocityCommand(sequence=3, velocities=pins))
    assert encode_reset(pins, sequence=4) == encode(ResetCommand(sequence=4, positions=pins))
    assert encode_stop(sequence=5) == encode(StopCommand(sequence=5))
    assert encode_heartbeat(sequence=6) == encode(Heartbeat(sequence=6))
    status = Status(sequence=7, ack_sequence=6, flags=StatusFlag.STOPPED, rx_errors=1, uptime_ms=10, pin_positions=pins)
    assert encode_status(
        sequence=7, ack_sequence=6, flags=StatusFlag.STOPPED, rx_errors=1, uptime_ms=10, pin_positions=pins
    ) == encode(status)


def test_values_are_rounded_to_the_wire_resolution():
    assert VelocityCommand(sequence=0, velocities=[0.0004, 0.0006, -0.0016, 1, 2]).velocities == (
        0.0,
        0.001,
        -0.002,
        1.0,
        2.0,
    )


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: VelocityCommand(sequence=0, velocities=[0, 0, 40.0, 0, 0]), r"velocities\[2\]=40.0 units/s is out"),
        (lambda: VelocityCommand(sequence=0, velocities=[0, 0, 0]), "must have 5 values, got 3"),
        (lambda: VelocityCommand(sequence=0, velocities=[0, float("nan"), 0, 0, 0]), r"velocities\[1\]=nan is not"),
        (lambda: ResetCommand(sequence=0, positions=[0, 0, 0, 0, -33]), r"positions\[4\]=-33.0 units is outside"),
        (lambda: StopCommand(sequence=65536), r"sequence must be an int in \[0, 65535\], got 65536"),
        (lambda: Heartbeat(sequence=-1), "got -1"),
        (lambda: Status(sequence=0, uptime_ms=2**32), r"uptime_ms must be an int in \[0, 4294967295\]"),
        (lambda: Status(sequence=0, flags=256), "flags must be an int in"),
    ],
)
def test_bad_values_are_refused_by_name(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_decode_errors_say_what_was_wrong():
    good = packet_of(encode_heartbeat(sequence=1))
    with pytest.raises(BadCRC, match=r"bad CRC: got 0x[0-9a-f]{4}, computed 0x[0-9a-f]{4}"):
        decode(frame_of(good[:-1] + bytes([good[-1] ^ 1])))
    with pytest.raises(ShortFrame, match="short frame: 6 bytes, a packet has at least 7"):
        decode(frame_of(good[:6]))
    with pytest.raises(UnknownType, match="unknown message type 0x55"):
        decode(frame_of(with_crc(bytes([protocol.PROTOCOL_VERSION, 0x55, 1, 0, 0]))))
    with pytest.raises(BadVersion, match="protocol version 2, expected 1"):
        decode(frame_of(with_crc(bytes([2, MessageType.STOP, 1, 0, 0]))))
    with pytest.raises(BadLength, match="declared payload length 3, but 0 payload bytes arrived"):
        decode(frame_of(with_crc(bytes([1, MessageType.STOP, 1, 0, 3]))))
    with pytest.raises(BadLength, match="STOP payload has 1 bytes, expected 0"):
        decode(frame_of(with_crc(bytes([1, MessageType.STOP, 1, 0, 1, 7]))))
    with pytest.raises(BadFraming, match="starts and ends with the 0x00 delimiter"):
        decode(encode_stop(sequence=1)[1:])
    with pytest.raises(BadFraming, match="runs past the end"):
        decode(b"\x00\x09ab\x00")
    assert issubclass(BadCRC, ProtocolError) and issubclass(ProtocolError, ValueError)


def sample_frames() -> list[bytes]:
    rng = random.Random(1)
    frames = [encode(random_message(rng)) for _ in range(30)]
    # payload bytes that are zero, the delimiter, stress the COBS code bytes
    frames.append(encode_velocity([0.0] * 5, sequence=0))
    frames.append(encode_reset([0.01, 2.56, 0.0, 0.255, 0.256], sequence=0x0A00))
    return frames


def test_every_single_bit_corruption_is_rejected():
    frames = sample_frames()
    assert {type(decode(frame)) for frame in frames} == {VelocityCommand, ResetCommand, StopCommand, Heartbeat, Status}
    following = encode_heartbeat(sequence=99)
    for frame in frames:
        for bit in range(8 * len(frame)):
            corrupted = bytearray(frame)
            corrupted[bit // 8] ^= 1 << (bit % 8)
            with pytest.raises(ProtocolError):
                decode(bytes(corrupted))
            # In a stream, the next frame's leading delimiter ends even a frame whose own
            # trailing delimiter was hit; only that next frame comes out.
            decoder = FrameDecoder()
            assert decoder.feed(bytes(corrupted) + following) == [Heartbeat(sequence=99)], f"bit {bit} of {frame.hex()}"
            assert sum(decoder.error_counts.values()) >= 1


def test_stream_recovers_every_frame_from_garbage_in_random_chunks():
    rng = random.Random(2)
    messages, stream = [], bytearray()
    for _ in range(300):
        garbage = bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 3, 17, 60, 200])))
        message = random_message(rng)
        stream += garbage + encode(message)
        messages.append(message)
    stream += bytes(rng.randrange(1, 256) for _ in range(30))  # a partial tail

    decoder, decoded, position = FrameDecoder(), [], 0
    while position < len(stream):
        size = rng.randint(1, 64)
        decoded += decoder.feed(bytes(stream[position : position + size]))
        position += size
    assert decoded == messages
    assert decoder.messages == len(messages)
    assert sum(decoder.error_counts.values()) > 0


def test_stream_drops_an_overlong_piece_and_stays_bounded():
    decoder = FrameDecoder()
    assert decoder.feed(b"\x55" * 10_000) == []
    assert decoder.feed(encode_stop(sequence=2)) == [StopCommand(sequence=2)]
    assert decoder.error_counts == {"BadLength": 1}
    assert "more than 40 bytes between delimiters" in str(decoder.last_error)


def test_a_velocity_the_old_format_sent_as_a_newline_is_now_safe():
    # The reference design sent b"v" + five speed bytes + b"\n"; a speed byte of 0x0A was read
    # as the end of the line and tore the frame apart.
    speed_bytes = [0x0A, 100, 100, 100, 100]
    old_stream = (b"v" + bytes(speed_bytes) + b"\n") * 2
    assert [line for line in old_stream.split(b"\n") if line] != [b"v" + bytes(speed_bytes)] * 2

    # The same speed on our wire: 0.01 units/s is 10 counts, payload bytes 0a 00.
    velocities = [0.01, 0.1, 0.1, 0.1, 0.1]
    frame = encode_velocity(velocities, sequence=10)
    assert b"\x0a" in packet_of(frame)
    decoder = FrameDecoder()
    assert decoder.feed(frame * 2) == [VelocityCommand(sequence=10, velocities=velocities)] * 2

    # Every value of every payload byte, 0x00 and 0x0A included, survives the stream.
    frames, expected = bytearray(), []
    for position in range(10):
        for value in range(256):
            payload = bytearray(10)
            payload[position] = value
            counts = [int.from_bytes(payload[2 * i : 2 * i + 2], "little", signed=True) for i in range(5)]
            message = VelocityCommand(sequence=value, velocities=[count / 1000 for count in counts])
            assert packet_of(encode(message))[5:15] == payload
            frames += encode(message)
            expected.append(message)
    assert FrameDecoder().feed(bytes(frames)) == expected


def test_sequence_gap_counts_dropped_frames():
    assert sequence_gap(3, 4) == 0
    assert sequence_gap(3, 7) == 3
    assert sequence_gap(65535, 0) == 0
    assert sequence_gap(5, 5) == 65535
    with pytest.raises(ValueError, match="got 70000"):
        sequence_gap(70000, 1)


# ---------------------------------------------------------------------------------------------
# Firmware side


def header_constants() -> dict[str, int]:
    """The header's `#define MP_<NAME> <value>` lines, derived ones evaluated."""
    defines = dict(re.findall(r"^#define\s+MP_(\w+)\s+(.+?)\s*$", HEADER.read_text(), flags=re.MULTILINE))
    values: dict[str, int] = {}
    for name, text in defines.items():
        expression = re.sub(r"MP_(\w+)", lambda match: str(values[match.group(1)]), text)
        assert re.fullmatch(r"[0-9a-fA-Fx()+\-* ]+", expression), f"MP_{name} = {text} is not a plain number"
        values[name] = int(eval(expression, {"__builtins__": {}}))  # digits and + - * only
    return values


def python_value(name: str) -> int:
    for prefix, lookup in (
        ("TYPE_", lambda rest: MessageType[rest]),
        ("FLAG_", lambda rest: StatusFlag[rest]),
        ("PAYLOAD_SIZE_", lambda rest: protocol.PAYLOAD_SIZE[MessageType[rest]]),
    ):
        if name.startswith(prefix):
            return int(lookup(name[len(prefix) :]))
    return getattr(protocol, name)


def test_firmware_constants_match_python():
    constants = header_constants()
    assert len(constants) >= 30
    mismatches = {name: (value, python_value(name)) for name, value in constants.items() if python_value(name) != value}
    assert mismatches == {}
    # Nothing in Python is missing from the header.
    assert {f"TYPE_{t.name}" for t in MessageType} | {f"FLAG_{f.name}" for f in StatusFlag} <= set(constants)
    assert {f"PAYLOAD_SIZE_{t.name}" for t in MessageType} <= set(constants)
    shared = {name for name in protocol.__all__ if name.isupper() and name != "PAYLOAD_SIZE"}
    assert shared <= set(constants)


@pytest.fixture(scope="module")
def host_program(tmp_path_factory) -> Path:
    compiler = shutil.which("g++")
    if compiler is None:
        pytest.skip("g++ is not installed: the firmware's C++ cannot be cross-checked on this machine")
    program = tmp_path_factory.mktemp("firmware") / "host_test"
    subprocess.run(
        [
            compiler,
            "-std=c++11",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-I",
            str(FIRMWARE / "host_test" / "stub"),
            str(FIRMWARE / "host_test" / "host_test.cpp"),
            "-o",
            str(program),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return program


def run_host(program: Path, commands: list[str]) -> list[str]:
    result = subprocess.run(
        [str(program)], input="\n".join(commands) + "\n", capture_output=True, text=True, check=True, timeout=60
    )
    lines = result.stdout.splitlines()
    assert len(lines) == len(commands)
    return lines


def hexed(data: bytes) -> str:
    return data.hex() or "-"


def test_cpp_crc_and_cobs_match_python(host_program):
    rng = random.Random(3)
    cases = [b"123456789", b"", bytes(range(1, 256)) * 2]
    cases += [bytes(rng.choice([0, rng.randrange(256)]) for _ in range(rng.randrange(600))) for _ in range(40)]
    commands = [f"crc {hexed(data)}" for data in cases] + [f"cobs {hexed(data)}" for data in cases]
    commands += [f"uncobs {hexed(cobs_encode(data))}" for data in cases] + ["uncobs 09616200"]
    expected = [f"{crc16(data):04x}" for data in cases] + [hexed(cobs_encode(data)) for data in cases]
    expected += [hexed(data) for data in cases] + ["err:BadFraming"]
    assert run_host(host_program, commands) == expected


def test_cpp_encodes_every_frame_byte_for_byte(host_program):
    rng = random.Random(4)
    messages = [random_message(rng) for _ in range(200)]
    commands = []
    for message in messages:
        payload = packet_of(encode(message))[5:-2]
        commands.append(f"frame {int(message.TYPE)} {message.sequence} {hexed(payload)}")
    statuses = [message for message in messages if isinstance(message, Status)]
    for status in statuses:
        counts = " ".join(str(round(p * 1000)) for p in status.pin_positions)
        commands.append(
            f"status {status.sequence} {status.ack_sequence} {int(status.flags)} {status.rx_errors}"
            f" {status.uptime_ms} {counts}"
        )
    expected = [encode(message).hex() for message in messages] + [encode(status).hex() for status in statuses]
    assert run_host(host_program, commands) == expected


def python_events(stream: bytes) -> str:
    """What FrameDecoder makes of a stream, fed byte by byte, in host_test's notation."""
    decoder, events = FrameDecoder(), []
    for byte in stream:
        errors = sum(decoder.error_counts.values())
        for message in decoder.feed(bytes([byte])):
            payload = packet_of(encode(message))[5:-2]
            events.append(f"ok:{int(message.TYPE)}:{message.sequence}:{hexed(payload)}")
        if sum(decoder.error_counts.values()) > errors:
            events.append(f"err:{type(decoder.last_error).__name__}")
    return " ".join(events) or "-"


def test_cpp_stream_decoder_agrees_with_python_on_garbage_and_corruption(host_program):
    rng = random.Random(5)
    streams = []
    for _ in range(40):
        stream = bytearray()
        for _ in range(rng.randrange(1, 8)):
            frame = bytearray(encode(random_message(rng)))
            action = rng.randrange(5)
            if action == 0:  # a flipped bit
                frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
            elif action == 1:  # a dropped byte
                del frame[rng.randrange(len(frame))]
            elif action == 2:  # garbage before the frame, sometimes longer than any frame
                stream += bytes(rng.randrange(256) for _ in range(rng.choice([2, 9, 45, 120])))
            stream += frame
        streams.append(bytes(stream))
    # Crafted packets, each with a valid CRC, that only the later checks reject.
    for packet in (b"\x02\x03\x01\x00\x00", b"\x01\x55\x01\x00\x00", b"\x01\x03\x01\x00\x02", b"\x01\x01\x01\x00"):
        streams.append(frame_of(with_crc(packet)))
    expected = [python_events(stream) for stream in streams]
    assert run_host(host_program, [f"stream {hexed(stream)}" for stream in streams]) == expected
    assert {"err:BadVersion", "err:UnknownType", "err:BadLength", "err:ShortFrame", "err:BadCRC"} <= set(
        " ".join(expected).split()
    )


class Board:
    """membrane.ino on the host: queue commands, then `run()` them in one process."""

    def __init__(self, program: Path):
        self.program = program
        self.commands = ["boot"]
        self.sequence = 0

    def send(self, frame: bytes) -> None:
        self.commands.append(f"send {frame.hex()}")

    def next_sequence(self) -> int:
        self.sequence += 1
        return self.sequence

    def wait(self, milliseconds: int) -> None:
        self.commands.append(f"run {milliseconds}")

    def exchange(self, frame: bytes) -> int:
        """Send a frame, let the board run 1 ms, and mark where its reply goes."""
        self.send(frame)
        self.wait(1)
        self.commands.append("recv")
        return len(self.commands) - 1

    def poll(self) -> int:
        return self.exchange(encode_heartbeat(sequence=self.next_sequence()))

    def servos(self) -> int:
        self.commands.append("servos")
        return len(self.commands) - 1

    def run(self) -> list[str]:
        return run_host(self.program, self.commands)


def replies(line: str) -> list:
    return [] if line == "-" else FrameDecoder().feed(bytes.fromhex(line))


def test_firmware_drives_answers_and_stops_on_watchdog(host_program):
    board = Board(host_program)
    boot = board.poll()
    command = board.exchange(encode_velocity([1.0, 0.5, 0.0, -1.0, 30.0], sequence=board.next_sequence()))
    board.wait(49)
    moving = board.poll()
    moving_servos = board.servos()
    board.wait(protocol.WATCHDOG_MS + 20)
    tripped = board.poll()
    board.wait(200)
    still = board.poll()
    corrupted = bytearray(encode_velocity([1.0] * 5, sequence=board.next_sequence()))
    corrupted[3] ^= 0x10
    garbage = board.exchange(bytes(corrupted))
    after_garbage = board.poll()
    out = board.run()

    (status,) = replies(out[boot])
    assert status.flags == StatusFlag.STOPPED and status.pin_positions == (0.0,) * 5
    (status,) = replies(out[command])
    assert status.ack_sequence == 2 and status.flags == StatusFlag.LIMIT  # 30 units/s > MAX_PIN_SPEED

    (status,) = replies(out[moving])
    assert status.ack_sequence == 3
    elapsed = 0.05  # s since the command, within one 10 ms control period
    assert status.pin_positions[0] == pytest.approx(1.0 * elapsed, abs=0.011)
    assert status.pin_positions[1] == pytest.approx(0.5 * elapsed, abs=0.006)
    assert status.pin_positions[2] == 0.0
    assert status.pin_positions[3] == 0.0  # clamped at the bottom of the travel
    assert status.pin_positions[4] == pytest.approx(protocol.MAX_PIN_SPEED / 1000 * elapsed, abs=0.21)
    pulses = [int(us) for us in out[moving_servos].split()]
    assert pulses == [1000 + 1000 * round(p * 1000) // 6500 for p in status.pin_positions]

    (status,) = replies(out[tripped])
    assert status.flags == StatusFlag.WATCHDOG
    (later,) = replies(out[still])
    assert later.pin_positions == status.pin_positions and later.uptime_ms > status.uptime_ms

    assert out[garbage] == "-"  # a corrupted frame gets no reply...
    (status,) = replies(out[after_garbage])
    assert status.rx_errors == 1  # ...but is counted
    assert [s.sequence for s in replies(out[boot]) + replies(out[after_garbage])] == [0, 5]


def test_firmware_reset_moves_to_clamped_targets_then_stop_holds(host_program):
    board = Board(host_program)
    targets = [1.0, 2.0, 0.5, 6.5, 9.0]  # 9.0 is past the travel and clamps to 6.5
    first = board.exchange(encode_reset(targets, sequence=board.next_sequence()))
    for _ in range(30):  # resend the (idempotent) reset within the watchdog period
        board.wait(50)
        board.exchange(encode_reset(targets, sequence=board.next_sequence()))
    done = board.poll()
    board.exchange(encode_velocity([-1.0] * 5, sequence=board.next_sequence()))
    board.wait(30)
    stop = board.exchange(encode_stop(sequence=board.next_sequence()))
    board.wait(50)
    held = board.poll()
    out = board.run()

    (status,) = replies(out[first])
    assert status.flags == StatusFlag.RESETTING
    (status,) = replies(out[done])
    assert status.flags == StatusFlag(0)
    assert status.pin_positions == (1.0, 2.0, 0.5, 6.5, 6.5)
    (stopped,) = replies(out[stop])
    (status,) = replies(out[held])
    assert stopped.flags == status.flags == StatusFlag.STOPPED
    assert status.pin_positions == stopped.pin_positions
    assert status.pin_positions[0] == pytest.approx(1.0 - 0.03, abs=0.011)
