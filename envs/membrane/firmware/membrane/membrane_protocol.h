// Wire format of the Membrane robot's serial link: the device side of envs/membrane/protocol.py.
//
// A frame is 0x00 | COBS(version | type | sequence | length | payload | crc16) | 0x00, all
// multi-byte fields little-endian; docs/hardware.md has the byte layout. This header is plain
// C++11 with no Arduino dependency, so tests/test_protocol.py can compile it into a host
// program and check it against protocol.py byte for byte, and compares every MP_ constant
// below with protocol.py's constant of the same name.
#ifndef MEMBRANE_PROTOCOL_H
#define MEMBRANE_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define MP_BAUD_RATE 115200
#define MP_PROTOCOL_VERSION 1
#define MP_NUM_PINS 5
#define MP_FRAME_DELIMITER 0x00
#define MP_HEADER_SIZE 5
#define MP_CRC_SIZE 2
#define MP_MAX_PAYLOAD 32
#define MP_MAX_FRAME_SIZE 42
#define MP_CRC16_POLY 0x1021
#define MP_CRC16_INIT 0xFFFF
#define MP_VELOCITY_SCALE 1000
#define MP_POSITION_SCALE 1000
#define MP_PIN_POSITION_MIN 0
#define MP_PIN_POSITION_MAX 6500
#define MP_MAX_PIN_SPEED 25000
#define MP_WATCHDOG_MS 100

#define MP_TYPE_VELOCITY 0x01
#define MP_TYPE_RESET 0x02
#define MP_TYPE_STOP 0x03
#define MP_TYPE_HEARTBEAT 0x04
#define MP_TYPE_STATUS 0x81

#define MP_PAYLOAD_SIZE_VELOCITY 10
#define MP_PAYLOAD_SIZE_RESET 10
#define MP_PAYLOAD_SIZE_STOP 0
#define MP_PAYLOAD_SIZE_HEARTBEAT 0
#define MP_PAYLOAD_SIZE_STATUS 19

#define MP_FLAG_STOPPED 0x01
#define MP_FLAG_WATCHDOG 0x02
#define MP_FLAG_RESETTING 0x04
#define MP_FLAG_LIMIT 0x08

// Bytes between the two delimiters of the longest frame.
#define MP_MAX_ENCODED_SIZE (MP_MAX_FRAME_SIZE - 2)

// Why a frame was rejected; the names match protocol.py's exception classes.
enum MpResult {
  MP_OK = 0,
  MP_PENDING,  // the decoder needs more bytes
  MP_ERR_SHORT_FRAME,
  MP_ERR_BAD_CRC,
  MP_ERR_UNKNOWN_TYPE,
  MP_ERR_BAD_VERSION,
  MP_ERR_BAD_LENGTH,
  MP_ERR_BAD_FRAMING,
};

static inline const char *mp_result_name(MpResult result) {
  switch (result) {
    case MP_OK: return "OK";
    case MP_PENDING: return "Pending";
    case MP_ERR_SHORT_FRAME: return "ShortFrame";
    case MP_ERR_BAD_CRC: return "BadCRC";
    case MP_ERR_UNKNOWN_TYPE: return "UnknownType";
    case MP_ERR_BAD_VERSION: return "BadVersion";
    case MP_ERR_BAD_LENGTH: return "BadLength";
    case MP_ERR_BAD_FRAMING: return "BadFraming";
  }
  return "?";
}

struct MpPacket {
  uint8_t type;
  uint16_t sequence;
  uint8_t length;
  uint8_t payload[MP_MAX_PAYLOAD];
};

struct MpStatus {
  uint16_t ack_sequence;
  uint8_t flags;
  uint16_t rx_errors;
  uint32_t uptime_ms;
  int16_t pin_positions[MP_NUM_PINS];  // wire counts (1/MP_POSITION_SCALE units)
};

static inline void mp_put_u16(uint8_t *out, uint16_t value) {
  out[0] = (uint8_t)(value & 0xFF);
  out[1] = (uint8_t)(value >> 8);
}

static inline void mp_put_u32(uint8_t *out, uint32_t value) {
  mp_put_u16(out, (uint16_t)(value & 0xFFFF));
  mp_put_u16(out + 2, (uint16_t)(value >> 16));
}

static inline uint16_t mp_get_u16(const uint8_t *in) {
  return (uint16_t)(in[0] | ((uint16_t)in[1] << 8));
}

// CRC-16/CCITT-FALSE, bitwise: no 512-byte table in a small MCU's flash.
static inline uint16_t mp_crc16(const uint8_t *data, size_t length) {
  uint16_t crc = MP_CRC16_INIT;
  for (size_t i = 0; i < length; ++i) {
    crc ^= (uint16_t)data[i] << 8;
    for (uint8_t bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ MP_CRC16_POLY) : (uint16_t)(crc << 1);
    }
  }
  return crc;
}

// COBS-encodes `length` bytes into `out` (room for length + length / 254 + 1 bytes); returns
// the encoded length. The output holds no zero byte.
static inline size_t mp_cobs_encode(const uint8_t *in, size_t length, uint8_t *out) {
  size_t code_index = 0;
  size_t out_length = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < length; ++i) {
    if (in[i] != 0) {
      out[out_length++] = in[i];
      ++code;
    }
    if (in[i] == 0 || code == 0xFF) {
      out[code_index] = code;
      code_index = out_length++;
      code = 1;
    }
  }
  out[code_index] = code;
  return out_length;
}

// Inverts mp_cobs_encode; `out` needs room for `length` bytes.
static inline MpResult mp_cobs_decode(const uint8_t *in, size_t length, uint8_t *out, size_t *out_length) {
  size_t index = 0;
  *out_length = 0;
  while (index < length) {
    uint8_t code = in[index];
    if (code == 0 || index + code > length) return MP_ERR_BAD_FRAMING;
    for (size_t i = index + 1; i < index + code; ++i) {
      if (in[i] == 0) return MP_ERR_BAD_FRAMING;
      out[(*out_length)++] = in[i];
    }
    index += code;
    if (code != 0xFF && index < length) out[(*out_length)++] = 0;
  }
  return MP_OK;
}

// The fixed payload size of a message type, or -1 for an unknown type.
static inline int mp_payload_size(uint8_t type) {
  switch (type) {
    case MP_TYPE_VELOCITY: return MP_PAYLOAD_SIZE_VELOCITY;
    case MP_TYPE_RESET: return MP_PAYLOAD_SIZE_RESET;
    case MP_TYPE_STOP: return MP_PAYLOAD_SIZE_STOP;
    case MP_TYPE_HEARTBEAT: return MP_PAYLOAD_SIZE_HEARTBEAT;
    case MP_TYPE_STATUS: return MP_PAYLOAD_SIZE_STATUS;
  }
  return -1;
}

// Checks one COBS-decoded packet in protocol.py's order: length, CRC, version, type, payload length.
static inline MpResult mp_parse_packet(const uint8_t *packet, size_t length, MpPacket *out) {
  if (length < MP_HEADER_SIZE + MP_CRC_SIZE) return MP_ERR_SHORT_FRAME;
  if (mp_get_u16(packet + length - MP_CRC_SIZE) != mp_crc16(packet, length - MP_CRC_SIZE)) return MP_ERR_BAD_CRC;
  if (packet[0] != MP_PROTOCOL_VERSION) return MP_ERR_BAD_VERSION;
  int expected = mp_payload_size(packet[1]);
  if (expected < 0) return MP_ERR_UNKNOWN_TYPE;
  uint8_t declared = packet[4];
  if (declared != length - MP_HEADER_SIZE - MP_CRC_SIZE || declared != expected) return MP_ERR_BAD_LENGTH;
  out->type = packet[1];
  out->sequence = mp_get_u16(packet + 2);
  out->length = declared;
  memcpy(out->payload, packet + MP_HEADER_SIZE, declared);
  return MP_OK;
}

// Writes one wire frame, delimiters included, into `out` (MP_MAX_FRAME_SIZE bytes); returns its
// length, or 0 if the payload is longer than MP_MAX_PAYLOAD.
static inline size_t mp_encode_frame(uint8_t type, uint16_t sequence, const uint8_t *payload, uint8_t length,
                                     uint8_t *out) {
  if (length > MP_MAX_PAYLOAD) return 0;
  uint8_t packet[MP_HEADER_SIZE + MP_MAX_PAYLOAD + MP_CRC_SIZE];
  packet[0] = MP_PROTOCOL_VERSION;
  packet[1] = type;
  mp_put_u16(packet + 2, sequence);
  packet[4] = length;
  if (length > 0) memcpy(packet + MP_HEADER_SIZE, payload, length);
  size_t packet_length = MP_HEADER_SIZE + length;
  mp_put_u16(packet + packet_length, mp_crc16(packet, packet_length));
  packet_length += MP_CRC_SIZE;
  out[0] = MP_FRAME_DELIMITER;
  size_t encoded = mp_cobs_encode(packet, packet_length, out + 1);
  out[encoded + 1] = MP_FRAME_DELIMITER;
  return encoded + 2;
}

static inline size_t mp_encode_status(const MpStatus *status, uint16_t sequence, uint8_t *out) {
  uint8_t payload[MP_PAYLOAD_SIZE_STATUS];
  mp_put_u16(payload, status->ack_sequence);
  payload[2] = status->flags;
  mp_put_u16(payload + 3, status->rx_errors);
  mp_put_u32(payload + 5, status->uptime_ms);
  for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) {
    mp_put_u16(payload + 9 + 2 * pin, (uint16_t)status->pin_positions[pin]);
  }
  return mp_encode_frame(MP_TYPE_STATUS, sequence, payload, MP_PAYLOAD_SIZE_STATUS, out);
}

// The five int16 pin values of a VELOCITY or RESET payload.
static inline void mp_unpack_pins(const uint8_t *payload, int16_t pins[MP_NUM_PINS]) {
  for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) pins[pin] = (int16_t)mp_get_u16(payload + 2 * pin);
}

// Streaming decoder: feed it every received byte. It splits the stream at 0x00, so after
// garbage or a corrupted frame it resynchronises at the next delimiter.
class MpFrameDecoder {
 public:
  MpFrameDecoder() : length_(0), overflowed_(false) {}

  // MP_PENDING until a delimiter ends a non-empty piece; then MP_OK with *out filled, or the
  // reason the piece was rejected. A piece longer than any frame is MP_ERR_BAD_LENGTH.
  MpResult feed(uint8_t byte, MpPacket *out) {
    if (byte != MP_FRAME_DELIMITER) {
      if (length_ < MP_MAX_ENCODED_SIZE) {
        buffer_[length_++] = byte;
      } else {
        overflowed_ = true;
      }
      return MP_PENDING;
    }
    size_t length = length_;
    bool overflowed = overflowed_;
    length_ = 0;
    overflowed_ = false;
    if (overflowed) return MP_ERR_BAD_LENGTH;
    if (length == 0) return MP_PENDING;
    uint8_t packet[MP_MAX_ENCODED_SIZE];
    size_t packet_length = 0;
    MpResult result = mp_cobs_decode(buffer_, length, packet, &packet_length);
    if (result != MP_OK) return result;
    return mp_parse_packet(packet, packet_length, out);
  }

 private:
  uint8_t buffer_[MP_MAX_ENCODED_SIZE];
  size_t length_;
  bool overflowed_;
};

#endif  // MEMBRANE_PROTOCOL_H
