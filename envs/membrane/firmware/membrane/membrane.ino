// Membrane robot firmware: five hobby servos driven by velocity commands over the serial link.
//
// The protocol (membrane_protocol.h, mirroring envs/membrane/protocol.py) is specified in
// docs/hardware.md. Behaviour:
// - every valid host frame is answered with a STATUS frame that acknowledges its sequence number;
// - VELOCITY integrates each pin's setpoint at the commanded speed (clamped to MP_MAX_PIN_SPEED)
//   within the travel [MP_PIN_POSITION_MIN, MP_PIN_POSITION_MAX];
// - RESET moves every pin to its target at RESET_SPEED, then holds;
// - STOP holds every pin at once; HEARTBEAT only asks for a status reply;
// - watchdog: motion stops when no VELOCITY or RESET frame arrived within MP_WATCHDOG_MS, and on
//   AVR boards a hardware watchdog reboots the board if the loop itself hangs.
// Hobby servos report no position: the positions in a STATUS frame are the setpoints.
#include <Servo.h>
#if defined(ARDUINO_ARCH_AVR)
#include <avr/wdt.h>
#endif

#include "membrane_protocol.h"

// ---- Robot configuration: edit for your build ----
static const uint8_t SERVO_PINS[MP_NUM_PINS] = {3, 5, 6, 9, 10};
// Servo pulse widths at MP_PIN_POSITION_MIN and at MP_PIN_POSITION_MAX; swap them to reverse a servo.
static const int32_t SERVO_US_AT_MIN[MP_NUM_PINS] = {1000, 1000, 1000, 1000, 1000};
static const int32_t SERVO_US_AT_MAX[MP_NUM_PINS] = {2000, 2000, 2000, 2000, 2000};
static const int16_t HOME_POSITION = MP_PIN_POSITION_MIN;  // setpoint at boot, wire counts
static const int32_t RESET_SPEED = 5000;                   // wire counts per second during a RESET move
static const uint32_t CONTROL_PERIOD_MS = 10;

enum Mode { MODE_HOLD, MODE_VELOCITY, MODE_RESET };

// Setpoints are kept in micro-units (wire counts * 1000) so that integrating a slow velocity
// over a 10 ms period does not round to zero.
static const int32_t MICRO_PER_COUNT = 1000;

static Servo servos[MP_NUM_PINS];
static int32_t setpoint_micro[MP_NUM_PINS];
static int16_t velocity[MP_NUM_PINS];  // wire counts per second
static int16_t target[MP_NUM_PINS];    // wire counts
static Mode mode = MODE_HOLD;
static uint8_t hold_flags = MP_FLAG_STOPPED;  // why the pins hold, reported while in MODE_HOLD
static bool speed_clamped = false;
static bool travel_clamped = false;
static uint32_t last_motion_ms = 0;
static uint32_t last_control_ms = 0;
static uint16_t last_ack = 0;
static uint16_t tx_sequence = 0;
static uint16_t rx_errors = 0;
static MpFrameDecoder decoder;

static int16_t clamp16(int32_t value, int32_t low, int32_t high) {
  return (int16_t)(value < low ? low : (value > high ? high : value));
}

static void write_servo(uint8_t pin) {
  int32_t span = (int32_t)MP_PIN_POSITION_MAX - MP_PIN_POSITION_MIN;
  int32_t counts = setpoint_micro[pin] / MICRO_PER_COUNT - MP_PIN_POSITION_MIN;
  int32_t us = SERVO_US_AT_MIN[pin] + (SERVO_US_AT_MAX[pin] - SERVO_US_AT_MIN[pin]) * counts / span;
  servos[pin].writeMicroseconds((int)us);
}

static void hold(uint8_t reason) {
  mode = MODE_HOLD;
  hold_flags = reason;
  speed_clamped = false;
}

static void send_status() {
  MpStatus status;
  status.ack_sequence = last_ack;
  status.flags = (mode == MODE_HOLD ? hold_flags : 0) | (mode == MODE_RESET ? MP_FLAG_RESETTING : 0) |
                 ((speed_clamped || travel_clamped) ? MP_FLAG_LIMIT : 0);
  status.rx_errors = rx_errors;
  status.uptime_ms = millis();
  for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) {
    status.pin_positions[pin] = (int16_t)(setpoint_micro[pin] / MICRO_PER_COUNT);
  }
  uint8_t frame[MP_MAX_FRAME_SIZE];
  size_t length = mp_encode_status(&status, tx_sequence++, frame);
  Serial.write(frame, length);
}

static void handle_packet(const MpPacket &packet) {
  int16_t pins[MP_NUM_PINS];
  switch (packet.type) {
    case MP_TYPE_VELOCITY:
      mp_unpack_pins(packet.payload, pins);
      speed_clamped = false;
      for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) {
        velocity[pin] = clamp16(pins[pin], -MP_MAX_PIN_SPEED, MP_MAX_PIN_SPEED);
        speed_clamped = speed_clamped || velocity[pin] != pins[pin];
      }
      mode = MODE_VELOCITY;
      last_motion_ms = millis();
      break;
    case MP_TYPE_RESET:
      mp_unpack_pins(packet.payload, pins);
      for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) {
        target[pin] = clamp16(pins[pin], MP_PIN_POSITION_MIN, MP_PIN_POSITION_MAX);
      }
      mode = MODE_RESET;
      speed_clamped = false;
      last_motion_ms = millis();
      break;
    case MP_TYPE_STOP:
      hold(MP_FLAG_STOPPED);
      break;
    case MP_TYPE_HEARTBEAT:
      break;
    default:  // a valid frame the device never takes (a STATUS echoed back)
      ++rx_errors;
      return;
  }
  last_ack = packet.sequence;
  send_status();
}

static void control_step(uint32_t dt_ms) {
  const int32_t low = (int32_t)MP_PIN_POSITION_MIN * MICRO_PER_COUNT;
  const int32_t high = (int32_t)MP_PIN_POSITION_MAX * MICRO_PER_COUNT;
  bool arrived = true;
  travel_clamped = false;
  for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) {
    int32_t next = setpoint_micro[pin];
    if (mode == MODE_VELOCITY) {
      next += (int32_t)velocity[pin] * (int32_t)dt_ms;  // counts/s * ms = micro-units
    } else if (mode == MODE_RESET) {
      int32_t error = (int32_t)target[pin] * MICRO_PER_COUNT - next;
      int32_t step = RESET_SPEED * (int32_t)dt_ms;
      next += error > step ? step : (error < -step ? -step : error);
      arrived = arrived && (error >= -step && error <= step);
    }
    if (next < low || next > high) {
      next = next < low ? low : high;
      travel_clamped = true;
    }
    setpoint_micro[pin] = next;
    write_servo(pin);
  }
  if (mode == MODE_RESET && arrived) hold(0);
}

void setup() {
  Serial.begin(MP_BAUD_RATE);
  for (uint8_t pin = 0; pin < MP_NUM_PINS; ++pin) {
    setpoint_micro[pin] = (int32_t)HOME_POSITION * MICRO_PER_COUNT;
    velocity[pin] = 0;
    target[pin] = HOME_POSITION;
    servos[pin].attach(SERVO_PINS[pin]);
    write_servo(pin);
  }
  last_control_ms = millis();
#if defined(ARDUINO_ARCH_AVR)
  wdt_enable(WDTO_250MS);
#endif
}

void loop() {
  while (Serial.available() > 0) {
    MpPacket packet;
    MpResult result = decoder.feed((uint8_t)Serial.read(), &packet);
    if (result == MP_OK) {
      handle_packet(packet);
    } else if (result != MP_PENDING) {
      ++rx_errors;
    }
  }
  uint32_t now = millis();
  if (mode != MODE_HOLD && now - last_motion_ms > MP_WATCHDOG_MS) hold(MP_FLAG_WATCHDOG);
  if (now - last_control_ms >= CONTROL_PERIOD_MS) {
    control_step(now - last_control_ms);
    last_control_ms = now;
  }
#if defined(ARDUINO_ARCH_AVR)
  wdt_reset();
#endif
}
