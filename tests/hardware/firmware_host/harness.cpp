// Runs the real rob0142.ino on a PC.  stdin holds one record per line:
//   <ms> <hex bytes>   set millis() to <ms>, deliver the bytes to Serial, run loop()
//   <ms>               set millis() to <ms> and run loop() (time passes, nothing received)
//   ?                  print "SERVO <pin>:<us> ..." for every attached servo
// argv[1] is the millis() value at setup().  Everything the sketch writes to Serial goes to
// stdout unchanged, so a test can compare it byte for byte with the Python emulator.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "Arduino.h"
#include "Servo.h"

void setup();
void loop();

int host_servo_us[HOST_MAX_SERVOS];
int host_servo_pin[HOST_MAX_SERVOS] = {-1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1};
int host_servo_count = 0;

static uint32_t g_millis = 0;
static unsigned char g_rx[4096];
static size_t g_rx_len = 0;
static size_t g_rx_pos = 0;

uint32_t millis() { return g_millis; }

HardwareSerial Serial;
void HardwareSerial::begin(unsigned long baud) { (void)baud; }
int HardwareSerial::available() { return (int)(g_rx_len - g_rx_pos); }
int HardwareSerial::read() { return g_rx_pos < g_rx_len ? g_rx[g_rx_pos++] : -1; }
size_t HardwareSerial::write(const uint8_t* data, size_t n) { return fwrite(data, 1, n, stdout); }
size_t HardwareSerial::write(uint8_t byte) { return fwrite(&byte, 1, 1, stdout); }

static int hex_nibble(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

int main(int argc, char** argv) {
  g_millis = argc > 1 ? (uint32_t)strtoul(argv[1], NULL, 10) : 0;
  setup();
  static char line[10000];
  while (fgets(line, sizeof(line), stdin) != NULL) {
    if (line[0] == '?') {
      printf("SERVO");
      for (int i = 0; i < host_servo_count; ++i) printf(" %d:%d", host_servo_pin[i], host_servo_us[i]);
      printf("\n");
      continue;
    }
    char* rest = NULL;
    g_millis = (uint32_t)strtoul(line, &rest, 10);
    g_rx_len = 0;
    g_rx_pos = 0;
    while (*rest == ' ') ++rest;
    for (; hex_nibble(rest[0]) >= 0 && hex_nibble(rest[1]) >= 0; rest += 2) {
      if (g_rx_len < sizeof(g_rx)) g_rx[g_rx_len++] = (unsigned char)(hex_nibble(rest[0]) * 16 + hex_nibble(rest[1]));
    }
    do {
      loop();
    } while (g_rx_pos < g_rx_len);
  }
  fflush(stdout);
  return 0;
}
