// Host test program for the firmware: tests/test_protocol.py compiles it with g++ and drives it
// through stdin to check membrane_protocol.h against envs/membrane/protocol.py byte for byte,
// and to run membrane.ino itself against a simulated clock, serial port and servos (stub/).
//
// One command per input line, one output line per command. Byte strings are hex, "-" if empty.
//   crc HEX                      -> CRC-16 as 4 hex digits
//   cobs HEX / uncobs HEX        -> the (de)coded bytes, or err:<ErrorName>
//   frame TYPE SEQ PAYLOAD       -> the wire frame of mp_encode_frame
//   status SEQ ACK FLAGS RXERR UPTIME P0 P1 P2 P3 P4 -> the wire frame of mp_encode_status
//   stream HEX                   -> a fresh MpFrameDecoder's results, space separated:
//                                   ok:TYPE:SEQ:PAYLOAD or err:<ErrorName>
//   boot                         -> runs setup() of membrane.ino (once per process)
//   send HEX                     -> queues bytes on the board's serial input
//   run MS                       -> runs loop() once per simulated millisecond for MS ms
//   recv                         -> what the board wrote to serial since the last recv
//   servos                       -> the five servo pulse widths in microseconds
#include <stdio.h>
#include <stdlib.h>

#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "Arduino.h"
#include "../membrane/membrane.ino"

static std::vector<uint8_t> from_hex(const std::string &text) {
  std::vector<uint8_t> bytes;
  if (text == "-") return bytes;
  for (size_t i = 0; i + 1 < text.size(); i += 2) {
    bytes.push_back((uint8_t)strtoul(text.substr(i, 2).c_str(), NULL, 16));
  }
  return bytes;
}

static std::string to_hex(const uint8_t *data, size_t length) {
  if (length == 0) return "-";
  std::string text;
  char digits[3];
  for (size_t i = 0; i < length; ++i) {
    snprintf(digits, sizeof(digits), "%02x", data[i]);
    text += digits;
  }
  return text;
}

static std::string run_command(const std::string &line) {
  std::istringstream in(line);
  std::string command;
  in >> command;
  std::string hex;
  if (command == "crc") {
    in >> hex;
    std::vector<uint8_t> data = from_hex(hex);
    char digits[5];
    snprintf(digits, sizeof(digits), "%04x", mp_crc16(data.data(), data.size()));
    return digits;
  }
  if (command == "cobs") {
    in >> hex;
    std::vector<uint8_t> data = from_hex(hex);
    std::vector<uint8_t> out(data.size() + data.size() / 254 + 1);
    return to_hex(out.data(), mp_cobs_encode(data.data(), data.size(), out.data()));
  }
  if (command == "uncobs") {
    in >> hex;
    std::vector<uint8_t> data = from_hex(hex);
    std::vector<uint8_t> out(data.size() + 1);
    size_t length = 0;
    MpResult result = mp_cobs_decode(data.data(), data.size(), out.data(), &length);
    return result == MP_OK ? to_hex(out.data(), length) : std::string("err:") + mp_result_name(result);
  }
  if (command == "frame") {
    unsigned type, sequence;
    in >> type >> sequence >> hex;
    std::vector<uint8_t> payload = from_hex(hex);
    uint8_t frame[MP_MAX_FRAME_SIZE];
    size_t length = mp_encode_frame((uint8_t)type, (uint16_t)sequence, payload.data(), (uint8_t)payload.size(), frame);
    return to_hex(frame, length);
  }
  if (command == "status") {
    unsigned sequence, ack, flags, rx_errors;
    unsigned long uptime;
    MpStatus status;
    in >> sequence >> ack >> flags >> rx_errors >> uptime;
    for (int pin = 0; pin < MP_NUM_PINS; ++pin) {
      int position;
      in >> position;
      status.pin_positions[pin] = (int16_t)position;
    }
    status.ack_sequence = (uint16_t)ack;
    status.flags = (uint8_t)flags;
    status.rx_errors = (uint16_t)rx_errors;
    status.uptime_ms = (uint32_t)uptime;
    uint8_t frame[MP_MAX_FRAME_SIZE];
    return to_hex(frame, mp_encode_status(&status, (uint16_t)sequence, frame));
  }
  if (command == "stream") {
    in >> hex;
    std::vector<uint8_t> data = from_hex(hex);
    MpFrameDecoder stream_decoder;
    std::string events;
    for (size_t i = 0; i < data.size(); ++i) {
      MpPacket packet;
      MpResult result = stream_decoder.feed(data[i], &packet);
      if (result == MP_PENDING) continue;
      if (!events.empty()) events += " ";
      if (result == MP_OK) {
        events += "ok:" + std::to_string(packet.type) + ":" + std::to_string(packet.sequence) + ":" +
                  to_hex(packet.payload, packet.length);
      } else {
        events += std::string("err:") + mp_result_name(result);
      }
    }
    return events.empty() ? "-" : events;
  }
  if (command == "boot") {
    setup();
    return "ok";
  }
  if (command == "send") {
    in >> hex;
    std::vector<uint8_t> data = from_hex(hex);
    Serial.input.insert(Serial.input.end(), data.begin(), data.end());
    return "ok";
  }
  if (command == "run") {
    unsigned long duration_ms;
    in >> duration_ms;
    for (unsigned long i = 0; i < duration_ms; ++i) {
      loop();
      ++host_now_ms;
    }
    return "ok";
  }
  if (command == "recv") {
    std::string text = to_hex(Serial.output.data(), Serial.output.size());
    Serial.output.clear();
    return text;
  }
  if (command == "servos") {
    std::string text;
    for (int pin = 0; pin < MP_NUM_PINS; ++pin) text += (pin ? " " : "") + std::to_string(servos[pin].pulse_us);
    return text;
  }
  return "unknown command: " + command;
}

int main() {
  std::string line;
  while (std::getline(std::cin, line)) {
    std::cout << run_command(line) << "\n";
  }
  return 0;
}
