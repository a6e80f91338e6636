// Minimal host stand-in for the parts of the Arduino core that rob0142.ino uses, so that the
// sketch itself can be compiled with g++ and driven from a test (see harness.cpp).
#ifndef HOST_ARDUINO_H
#define HOST_ARDUINO_H

#include <stddef.h>
#include <stdint.h>

uint32_t millis();

class HardwareSerial {
 public:
  void begin(unsigned long baud);
  int available();
  int read();
  size_t write(const uint8_t* data, size_t n);
  size_t write(uint8_t byte);
};

extern HardwareSerial Serial;

#endif
