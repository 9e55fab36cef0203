"""Wire format of the serial link between the host and the Membrane robot's microcontroller.

Every frame is a *packet* (version, type, sequence number, payload length, payload, CRC-16)
that is COBS-encoded and put between two ``0x00`` delimiters::

    0x00 | COBS(version | type | sequence | length | payload | crc16) | 0x00

COBS removes every zero byte from the packet, so ``0x00`` only ever marks a frame boundary and
every value of every payload byte is safe to send (the reference design framed five raw speed
bytes with a newline, so a speed that encoded to ``0x0A`` broke the frame). A receiver that
joins mid-stream, or sees garbage, resynchronises at the next ``0x00``; the leading delimiter
means garbage before a frame can never merge with it. The CRC, the declared length and the
fixed payload size of each type reject corrupted frames. ``docs/hardware.md`` has the byte
layout; ``firmware/membrane/membrane_protocol.h`` is the device side, and the tests check that
both agree byte for byte.

Pin quantities travel as signed 16-bit integers in thousandths of the simulation's length unit
(positions) or of a unit per second (velocities); the message classes below store values
already rounded to that resolution, so ``decode(encode(message)) == message``.

Examples:
    >>> frame = encode_velocity([0.5, -0.25, 0.0, 1.0, 0.01], sequence=7)
    >>> frame[0], frame[-1], b"\\x00" in frame[1:-1]
    (0, 0, False)
    >>> decode(frame)
    VelocityCommand(sequence=7, velocities=(0.5, -0.25, 0.0, 1.0, 0.01))
    >>> decoder = FrameDecoder()
    >>> decoder.feed(b"garbage" + frame[:5]) + decoder.feed(frame[5:] + encode_stop(sequence=8))
    [VelocityCommand(sequence=7, velocities=(0.5, -0.25, 0.0, 1.0, 0.01)), StopCommand(sequence=8)]
"""
from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import ClassVar, Sequence, Union

__all__ = [
    "BAUD_RATE",
    "PROTOCOL_VERSION",
    "NUM_PINS",
    "FRAME_DELIMITER",
    "HEADER_SIZE",
    "CRC_SIZE",
    "MAX_PAYLOAD",
    "MAX_FRAME_SIZE",
    "MAX_ENCODED_SIZE",
    "CRC16_POLY",
    "CRC16_INIT",
    "VELOCITY_SCALE",
    "POSITION_SCALE",
    "PIN_POSITION_MIN",
    "PIN_POSITION_MAX",
    "MAX_PIN_SPEED",
    "WATCHDOG_MS",
    "MessageType",
    "StatusFlag",
    "PAYLOAD_SIZE",
    "VelocityCommand",
    "ResetCommand",
    "StopCommand",
    "Heartbeat",
    "Status",
    "Message",
    "ProtocolError",
    "ShortFrame",
    "BadCRC",
    "UnknownType",
    "BadVersion",
    "BadLength",
    "BadFraming",
    "crc16",
    "cobs_encode",
    "cobs_decode",
    "encode",
    "encode_velocity",
    "encode_reset",
    "encode_stop",
    "encode_heartbeat",
    "encode_status",
    "decode",
    "decode_packet",
    "FrameDecoder",
    "sequence_gap",
]

# Shared with firmware/membrane/membrane_protocol.h (as MP_<NAME>); tests/test_protocol.py
# compares the two.
BAUD_RATE = 115200
PROTOCOL_VERSION = 1
NUM_PINS = 5
FRAME_DELIMITER = 0x00
HEADER_SIZE = 5  # version, type, sequence (2), payload length
CRC_SIZE = 2
MAX_PAYLOAD = 32
# COBS adds one byte per 254 (a packet is far shorter), plus the two delimiters.
MAX_FRAME_SIZE = HEADER_SIZE + MAX_PAYLOAD + CRC_SIZE + 1 + 2
MAX_ENCODED_SIZE = MAX_FRAME_SIZE - 2  # the bytes between the delimiters
CRC16_POLY = 0x1021  # CRC-16/CCITT-FALSE: no reflection, no final xor
CRC16_INIT = 0xFFFF
VELOCITY_SCALE = 1000  # wire counts per (unit / s)
POSITION_SCALE = 1000  # wire counts per unit
PIN_POSITION_MIN = 0  # travel limits the firmware clamps to, in wire counts
PIN_POSITION_MAX = 6500
MAX_PIN_SPEED = 25000  # the firmware clamps |velocity| to this, in wire counts (the sim's 25 units/s)
WATCHDOG_MS = 100  # motion stops when no VELOCITY or RESET frame came for this long

_INT16_MIN, _INT16_MAX = -(2**15), 2**15 - 1
_SEQUENCE_MODULUS = 2**16
_HEADER = struct.Struct("<BBHB")
_CRC = struct.Struct("<H")
_PINS = struct.Struct(f"<{NUM_PINS}h")
_STATUS_HEAD = struct.Struct("<HBHI")


class MessageType(IntEnum):
    """The type byte. Host-to-device types are below 0x80, device-to-host types above."""

    VELOCITY = 0x01
    RESET = 0x02
    STOP = 0x03
    HEARTBEAT = 0x04
    STATUS = 0x81


class StatusFlag(IntFlag):
    """Bits of a status reply's ``flags`` byte."""

    #: pins hold still after a STOP frame, or since boot
    STOPPED = 0x01
    #: pins hold still because no VELOCITY or RESET frame came within ``WATCHDOG_MS``
    WATCHDOG = 0x02
    #: pins are moving to the targets of a RESET frame
    RESETTING = 0x04
    #: a pin was clamped at a travel limit, or a speed at ``MAX_PIN_SPEED``, in the last cycle
    LIMIT = 0x08


PAYLOAD_SIZE = {
    MessageType.VELOCITY: _PINS.size,
    MessageType.RESET: _PINS.size,
    MessageType.STOP: 0,
    MessageType.HEARTBEAT: 0,
    MessageType.STATUS: _STATUS_HEAD.size + _PINS.size,
}


class ProtocolError(ValueError):
    """A received frame was rejected; the subclass says why."""


class ShortFrame(ProtocolError):
    """Fewer bytes than a header and a CRC."""


class BadCRC(ProtocolError):
    """The CRC-16 does not match the packet's bytes."""


class UnknownType(ProtocolError):
    """The type byte is none of :class:`MessageType`."""


class BadVersion(ProtocolError):
    """The version byte is not :data:`PROTOCOL_VERSION`."""


class BadLength(ProtocolError):
    """The declared payload length disagrees with the bytes received or with the type."""


class BadFraming(ProtocolError):
    """The delimiters or the COBS encoding are broken."""


def _check_sequence(sequence: int) -> None:
    if not isinstance(sequence, int) or not 0 <= sequence < _SEQUENCE_MODULUS:
        raise ValueError(f"sequence must be an int in [0, 65535], got {sequence!r}")


def _quantize_pins(values: Sequence[float], *, name: str, scale: int, unit: str) -> tuple[float, ...]:
    """Round pin values to the wire resolution, refusing what an int16 cannot carry."""
    values = tuple(float(v) for v in values)
    if len(values) != NUM_PINS:
        raise ValueError(f"{name} must have {NUM_PINS} values, got {len(values)}: {values}")
    low, high = _INT16_MIN / scale, _INT16_MAX / scale
    for i, value in enumerate(values):
        if not math.isfinite(value):
            raise ValueError(f"{name}[{i}]={value} is not finite")
        if not _INT16_MIN <= round(value * scale) <= _INT16_MAX:
            raise ValueError(f"{name}[{i}]={value} {unit} is outside the wire range [{low}, {high}]")
    return tuple(round(value * scale) / scale for value in values)


def _pack_pins(values: tuple[float, ...], scale: int) -> bytes:
    return _PINS.pack(*(round(value * scale) for value in values))


def _unpack_pins(payload: bytes, scale: int) -> tuple[float, ...]:
    return tuple(count / scale for count in _PINS.unpack(payload))


class _PinMessage:
    """Shared by the messages that carry one int16 value per pin in their ``_FIELD``."""

    _FIELD: ClassVar[str]
    _SCALE: ClassVar[int]
    _UNIT: ClassVar[str]
    sequence: int

    def __post_init__(self) -> None:
        _check_sequence(self.sequence)
        quantized = _quantize_pins(getattr(self, self._FIELD), name=self._FIELD, scale=self._SCALE, unit=self._UNIT)
        object.__setattr__(self, self._FIELD, quantized)

    def _payload(self) -> bytes:
        return _pack_pins(getattr(self, self._FIELD), self._SCALE)

    @classmethod
    def _from_payload(cls, sequence: int, payload: bytes) -> _PinMessage:
        return cls(sequence=sequence, **{cls._FIELD: _unpack_pins(payload, cls._SCALE)})


@dataclass(frozen=True, kw_only=True)
class VelocityCommand(_PinMessage):
    """Host to device: drive each pin at a velocity (units/s) until the next command.

    Without a new VELOCITY (or RESET) frame within :data:`WATCHDOG_MS` the firmware stops.

    Examples:
        >>> VelocityCommand(velocities=[0.00049, 1, 2, 3, -4], sequence=1).velocities
        (0.0, 1.0, 2.0, 3.0, -4.0)
    """

    TYPE: ClassVar[MessageType] = MessageType.VELOCITY
    _FIELD: ClassVar[str] = "velocities"
    _SCALE: ClassVar[int] = VELOCITY_SCALE
    _UNIT: ClassVar[str] = "units/s"
    sequence: int
    velocities: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class ResetCommand(_PinMessage):
    """Host to device: move each pin to a target position (units) at the firmware's reset speed.

    Resending the same targets keeps the move alive past the watchdog (the command is idempotent).

    Examples:
        >>> ResetCommand(positions=[1, 2, 3, 2, 1], sequence=2).positions
        (1.0, 2.0, 3.0, 2.0, 1.0)
    """

    TYPE: ClassVar[MessageType] = MessageType.RESET
    _FIELD: ClassVar[str] = "positions"
    _SCALE: ClassVar[int] = POSITION_SCALE
    _UNIT: ClassVar[str] = "units"
    sequence: int
    positions: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class _EmptyMessage:
    sequence: int

    def __post_init__(self) -> None:
        _check_sequence(self.sequence)

    def _payload(self) -> bytes:
        return b""

    @classmethod
    def _from_payload(cls, sequence: int, payload: bytes) -> _EmptyMessage:
        return cls(sequence=sequence)


@dataclass(frozen=True, kw_only=True)
class StopCommand(_EmptyMessage):
    """Host to device: every pin holds still now, until the next VELOCITY or RESET frame.

    Examples:
        >>> decode(encode_stop(sequence=3))
        StopCommand(sequence=3)
    """

    TYPE: ClassVar[MessageType] = MessageType.STOP


@dataclass(frozen=True, kw_only=True)
class Heartbeat(_EmptyMessage):
    """Host to device: ask for a status reply. It does not feed the motion watchdog.

    Examples:
        >>> decode(encode_heartbeat(sequence=4))
        Heartbeat(sequence=4)
    """

    TYPE: ClassVar[MessageType] = MessageType.HEARTBEAT


@dataclass(frozen=True, kw_only=True)
class Status:
    """Device to host: the reply to every valid host frame.

    Attributes:
        sequence: the device's own frame counter.
        ack_sequence: the sequence number of the host frame this replies to.
        flags: :class:`StatusFlag` bits.
        rx_errors: frames the device rejected since boot (wraps at 65536).
        uptime_ms: device clock, milliseconds since boot (wraps at 2**32); a drop means a reboot.
        pin_positions: the firmware's position setpoints in units (hobby servos report none;
            the camera measures the real pins).

    Examples:
        >>> status = Status(sequence=9, ack_sequence=7, flags=StatusFlag.RESETTING,
        ...                 pin_positions=[0, 1, 2, 3, 4])
        >>> decode(encode(status)) == status
        True
    """

    TYPE: ClassVar[MessageType] = MessageType.STATUS
    sequence: int
    ack_sequence: int = 0
    flags: StatusFlag = StatusFlag(0)
    rx_errors: int = 0
    uptime_ms: int = 0
    pin_positions: tuple[float, ...] = field(default=(0.0,) * NUM_PINS)

    def __post_init__(self) -> None:
        _check_sequence(self.sequence)
        for name, value, bits in (
            ("ack_sequence", self.ack_sequence, 16),
            ("flags", int(self.flags), 8),
            ("rx_errors", self.rx_errors, 16),
            ("uptime_ms", self.uptime_ms, 32),
        ):
            if not isinstance(value, int) or not 0 <= value < 2**bits:
                raise ValueError(f"{name} must be an int in [0, {2**bits - 1}], got {value!r}")
        object.__setattr__(self, "flags", StatusFlag(self.flags))
        quantized = _quantize_pins(self.pin_positions, name="pin_positions", scale=POSITION_SCALE, unit="units")
        object.__setattr__(self, "pin_positions", quantized)

    def _payload(self) -> bytes:
        head = _STATUS_HEAD.pack(self.ack_sequence, int(self.flags), self.rx_errors, self.uptime_ms)
        return head + _pack_pins(self.pin_positions, POSITION_SCALE)

    @classmethod
    def _from_payload(cls, sequence: int, payload: bytes) -> Status:
        ack_sequence, flags, rx_errors, uptime_ms = _STATUS_HEAD.unpack_from(payload)
        return cls(
            sequence=sequence,
            ack_sequence=ack_sequence,
            flags=StatusFlag(flags),
            rx_errors=rx_errors,
            uptime_ms=uptime_ms,
            pin_positions=_unpack_pins(payload[_STATUS_HEAD.size :], POSITION_SCALE),
        )


Message = Union[VelocityCommand, ResetCommand, StopCommand, Heartbeat, Status]
_MESSAGE_CLASSES = {cls.TYPE: cls for cls in (VelocityCommand, ResetCommand, StopCommand, Heartbeat, Status)}


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC16_POLY) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _make_crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no final xor).

    Examples:
        >>> hex(crc16(b"123456789"))
        '0x29b1'
    """
    crc = CRC16_INIT
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[(crc >> 8) ^ byte]
    return crc


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result has no zero byte and is one byte longer
    per started 254 bytes.

    Examples:
        >>> cobs_encode(b"\\x11\\x00\\x00\\x22").hex(" ")
        '02 11 01 02 22'
    """
    out = bytearray(b"\x00")
    code_index, code = 0, 1
    for byte in data:
        if byte:
            out.append(byte)
            code += 1
        if not byte or code == 0xFF:
            out[code_index] = code
            code_index, code = len(out), 1
            out.append(0)
    out[code_index] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Invert :func:`cobs_encode`; raises :class:`BadFraming` on an invalid encoding.

    Examples:
        >>> cobs_decode(bytes.fromhex("02 11 01 02 22")).hex(" ")
        '11 00 00 22'
    """
    out = bytearray()
    index = 0
    while index < len(data):
        code = data[index]
        end = index + code
        if code == 0:
            raise BadFraming(f"COBS: 0x00 at offset {index} of {len(data)} encoded bytes")
        if end > len(data):
            raise BadFraming(f"COBS: code 0x{code:02x} at offset {index} runs past the end ({len(data)} bytes)")
        block = data[index + 1 : end]
        if 0 in block:
            raise BadFraming(f"COBS: 0x00 at offset {index + 1 + block.index(0)} of {len(data)} encoded bytes")
        out += block
        index = end
        if code != 0xFF and index < len(data):
            out.append(0)
    return bytes(out)


def encode(message: Message) -> bytes:
    """One wire frame, delimiters included, for any message.

    Examples:
        >>> encode(Heartbeat(sequence=1)).hex(" ")
        '00 04 01 04 01 01 03 9c 46 00'
    """
    payload = message._payload()
    packet = _HEADER.pack(PROTOCOL_VERSION, message.TYPE, message.sequence, len(payload)) + payload
    packet += _CRC.pack(crc16(packet))
    return b"\x00" + cobs_encode(packet) + b"\x00"


def encode_velocity(velocities: Sequence[float], *, sequence: int) -> bytes:
    """A VELOCITY frame: 5 pin velocities in units/s.

    Examples:
        >>> len(encode_velocity([0.0] * 5, sequence=0))
        20
    """
    return encode(VelocityCommand(velocities=velocities, sequence=sequence))


def encode_reset(positions: Sequence[float], *, sequence: int) -> bytes:
    """A RESET frame: 5 target pin positions in units.

    Examples:
        >>> decode(encode_reset([1, 2, 3, 4, 5], sequence=1)).positions
        (1.0, 2.0, 3.0, 4.0, 5.0)
    """
    return encode(ResetCommand(positions=positions, sequence=sequence))


def encode_stop(*, sequence: int) -> bytes:
    """A STOP frame.

    Examples:
        >>> len(encode_stop(sequence=0))
        10
    """
    return encode(StopCommand(sequence=sequence))


def encode_heartbeat(*, sequence: int) -> bytes:
    """A HEARTBEAT frame (a status request).

    Examples:
        >>> decode(encode_heartbeat(sequence=65535)).sequence
        65535
    """
    return encode(Heartbeat(sequence=sequence))


def encode_status(
    *,
    sequence: int,
    ack_sequence: int,
    pin_positions: Sequence[float],
    flags: StatusFlag | int = 0,
    rx_errors: int = 0,
    uptime_ms: int = 0,
) -> bytes:
    """A STATUS frame, as the device (or its emulator) sends it.

    Examples:
        >>> status = decode(encode_status(sequence=1, ack_sequence=41, pin_positions=[3.25] * 5))
        >>> status.ack_sequence, status.pin_positions[0]
        (41, 3.25)
    """
    return encode(
        Status(
            sequence=sequence,
            ack_sequence=ack_sequence,
            flags=StatusFlag(flags),
            rx_errors=rx_errors,
            uptime_ms=uptime_ms,
            pin_positions=pin_positions,
        )
    )


def decode_packet(packet: bytes) -> Message:
    """Decode one packet (a frame without delimiters, after COBS decoding).

    The checks run in this order, the firmware's order too: length, CRC, version, type,
    payload length.

    Examples:
        >>> decode_packet(bytes.fromhex("01 04 01 00 00 00 00"))
        Traceback (most recent call last):
        ...
        torchrl_mbae_envs.membrane.protocol.BadCRC: bad CRC: got 0x0000, computed 0x469c
    """
    if len(packet) < HEADER_SIZE + CRC_SIZE:
        raise ShortFrame(
            f"short frame: {len(packet)} bytes, a packet has at least {HEADER_SIZE + CRC_SIZE}"
            f" ({HEADER_SIZE} header + {CRC_SIZE} CRC)"
        )
    (received,) = _CRC.unpack_from(packet, len(packet) - CRC_SIZE)
    computed = crc16(packet[:-CRC_SIZE])
    if received != computed:
        raise BadCRC(f"bad CRC: got 0x{received:04x}, computed 0x{computed:04x}")
    version, type_byte, sequence, length = _HEADER.unpack_from(packet)
    if version != PROTOCOL_VERSION:
        raise BadVersion(f"protocol version {version}, expected {PROTOCOL_VERSION}")
    if type_byte not in _MESSAGE_CLASSES:
        known = ", ".join(f"0x{t:02x} ({t.name})" for t in MessageType)
        raise UnknownType(f"unknown message type 0x{type_byte:02x}; known types: {known}")
    message_type = MessageType(type_byte)
    payload = packet[HEADER_SIZE:-CRC_SIZE]
    if length != len(payload):
        raise BadLength(f"declared payload length {length}, but {len(payload)} payload bytes arrived")
    if length != PAYLOAD_SIZE[message_type]:
        raise BadLength(
            f"{message_type.name} payload has {length} bytes, expected {PAYLOAD_SIZE[message_type]}"
        )
    return _MESSAGE_CLASSES[message_type]._from_payload(sequence, payload)


def decode(frame: bytes) -> Message:
    """Decode exactly one wire frame as :func:`encode` makes it, delimiters included.

    Raises a :class:`ProtocolError` subclass that says what was wrong.

    Examples:
        >>> decode(encode_stop(sequence=5))
        StopCommand(sequence=5)
        >>> decode(b"\\x00\\x03ab\\x00")
        Traceback (most recent call last):
        ...
        torchrl_mbae_envs.membrane.protocol.ShortFrame: short frame: 2 bytes, a packet has at least 7 (5 header + 2 CRC)
    """
    frame = bytes(frame)
    if len(frame) < 2 or frame[0] != FRAME_DELIMITER or frame[-1] != FRAME_DELIMITER:
        raise BadFraming(f"a frame starts and ends with the 0x00 delimiter, got {frame[:4].hex(' ')}...")
    return _decode_piece(frame[1:-1])


_OVERLONG_PIECE = f"more than {MAX_ENCODED_SIZE} bytes between delimiters"


def _decode_piece(piece: bytes) -> Message:
    """Decode the bytes between two delimiters, in the documented order: an overlong piece is
    :class:`BadLength` before any COBS decoding (as on the firmware, whose buffer holds no more)."""
    if len(piece) > MAX_ENCODED_SIZE:
        raise BadLength(_OVERLONG_PIECE)
    return decode_packet(cobs_decode(piece))


class FrameDecoder:
    """Streaming decoder: feed it bytes as they arrive, in any chunk sizes; get whole messages.

    It splits the stream at ``0x00`` and decodes each piece; rejected pieces are counted and
    skipped, so it resynchronises at the next delimiter after garbage or a corrupted frame.
    A piece longer than :data:`MAX_ENCODED_SIZE` (the longest frame less its delimiters) is
    rejected as :class:`BadLength` unread, so the buffer stays bounded, as on the firmware.

    Attributes:
        messages: the number of messages decoded so far.
        error_counts: rejected pieces, by error class name (``"BadCRC"``, ...).
        last_error: the most recent rejection, or ``None``.

    Examples:
        >>> decoder = FrameDecoder()
        >>> frame = encode_heartbeat(sequence=1)
        >>> [decoder.feed(frame[i : i + 1]) for i in range(len(frame))][-1]
        [Heartbeat(sequence=1)]
        >>> decoder.feed(b"\\x00noise\\x00"), dict(decoder.error_counts)
        ([], {'BadFraming': 1})
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._overflowed = False
        self.messages = 0
        self.error_counts: Counter[str] = Counter()
        self.last_error: ProtocolError | None = None

    def feed(self, data: bytes) -> list[Message]:
        """Consume ``data`` and return the messages completed by it, in order."""
        *pieces, rest = (self._buffer + data).split(b"\x00")
        decoded = []
        for piece in pieces:
            if self._overflowed:
                # the piece's start was dropped to bound the buffer: only its length is known
                self._overflowed = False
                self._reject(BadLength(_OVERLONG_PIECE))
            elif piece:  # an empty piece lies between two adjacent delimiters
                try:
                    decoded.append(_decode_piece(piece))
                except ProtocolError as error:
                    self._reject(error)
        if len(rest) > MAX_ENCODED_SIZE:
            self._overflowed, rest = True, b""
        self._buffer = bytearray(rest)
        self.messages += len(decoded)
        return decoded

    def _reject(self, error: ProtocolError) -> None:
        self.error_counts[type(error).__name__] += 1
        self.last_error = error


def sequence_gap(previous: int, current: int) -> int:
    """How many sequence numbers were skipped between two received frames (mod 65536).

    Examples:
        >>> sequence_gap(65534, 1)
        2
        >>> sequence_gap(10, 11)
        0
    """
    _check_sequence(previous)
    _check_sequence(current)
    return (current - previous - 1) % _SEQUENCE_MODULUS
