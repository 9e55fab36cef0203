// Host stand-in for the Arduino Servo library: remembers the pin and the last pulse width.
#ifndef MEMBRANE_HOST_SERVO_H
#define MEMBRANE_HOST_SERVO_H

class Servo {
 public:
  void attach(int pin) { attached_pin = pin; }
  void writeMicroseconds(int us) { pulse_us = us; }

  int attached_pin = -1;
  int pulse_us = -1;
};

#endif  // MEMBRANE_HOST_SERVO_H
