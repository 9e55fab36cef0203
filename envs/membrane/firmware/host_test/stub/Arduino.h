// Host stand-in for the few Arduino APIs membrane.ino uses: a clock the test advances and a
// serial port backed by two byte queues. Only for host_test.cpp; never on the board.
#ifndef MEMBRANE_HOST_ARDUINO_H
#define MEMBRANE_HOST_ARDUINO_H

#include <stddef.h>
#include <stdint.h>

#include <deque>
#include <vector>

static uint32_t host_now_ms = 0;

static inline uint32_t millis() { return host_now_ms; }

class HostSerial {
 public:
  void begin(unsigned long baud) { baud_rate = baud; }
  int available() { return (int)input.size(); }
  int read() {
    if (input.empty()) return -1;
    uint8_t byte = input.front();
    input.pop_front();
    return byte;
  }
  size_t write(const uint8_t *data, size_t length) {
    output.insert(output.end(), data, data + length);
    return length;
  }

  unsigned long baud_rate = 0;
  std::deque<uint8_t> input;
  std::vector<uint8_t> output;
};

static HostSerial Serial;

#endif  // MEMBRANE_HOST_ARDUINO_H
