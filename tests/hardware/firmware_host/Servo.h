// Host stand-in for the Arduino Servo library: records pulse widths instead of driving pins.
#ifndef HOST_SERVO_H
#define HOST_SERVO_H

#include <stdint.h>

static const int HOST_MAX_SERVOS = 12;
extern int host_servo_us[HOST_MAX_SERVOS];    // last pulse width per servo, microseconds
extern int host_servo_pin[HOST_MAX_SERVOS];   // pin given to attach(), -1 when detached
extern int host_servo_count;

class Servo {
 public:
  Servo() : index_(host_servo_count++) {}
  uint8_t attach(int pin, int min_us, int max_us) {
    (void)min_us;
    (void)max_us;
    host_servo_pin[index_] = pin;
    return (uint8_t)index_;
  }
  void writeMicroseconds(int us) { host_servo_us[index_] = us; }
  void write(int angle) { host_servo_us[index_] = 1000 + angle * 1000 / 180; }

 private:
  int index_;
};

#endif
