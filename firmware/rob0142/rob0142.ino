// DFRobot ROB0142 robot hand: serial servo controller for shared-control.
//
// Five servos (thumb, index, middle, ring, little), one per finger, driven from an Arduino Uno or
// Nano.  The host (shared_control.hardware.Rob0142) sends checksummed text lines at 115200 baud,
// each with a sequence number that the reply echoes (protocol 2);
// this sketch clamps every finger to its safe range, limits the slew to what the servos can do
// (about 0.1 s per 60 degrees) and relaxes the hand when no valid command has arrived for 500 ms.
// The protocol is specified in docs/hardware.md and implemented in protocol.h, which the host
// tests also compile and run.
//
// Angles on the wire are degrees of flexion: 0 = finger straight (open), 180 = fully curled.
// Servos mounted the other way round are flagged in REVERSED below, so the wire meaning never
// changes with the mechanics.

#include <Servo.h>

#include "protocol.h"

#if defined(__AVR__)
#include <avr/wdt.h>
#define USE_HW_WATCHDOG 1  // reset the MCU if loop() ever hangs for 1 s; set 0 to disable
#else
#define USE_HW_WATCHDOG 0
#endif

// ---- configuration: edit to match your wiring and calibration ---------------------------------

static const uint32_t BAUD = 115200;
static const uint8_t SERVO_PIN[rob::N_FINGERS] = {3, 5, 6, 9, 10};
static const bool REVERSED[rob::N_FINGERS] = {false, false, false, false, false};

// Servo pulse range: 1.0 ms = 0 degrees, 2.0 ms = 180 degrees.
static const int PULSE_MIN_US = 1000;
static const int PULSE_MAX_US = 2000;

// Safe flexion limits per finger (degrees), relax posture, slew and watchdog.  Keep the limits
// a few degrees inside the mechanical end stops: a metal servo stalled against a stop draws its
// stall current continuously and heats up.  The host-side emulator uses the same defaults
// (shared_control.hardware.DEFAULT_LIMITS / RELAX_ANGLES).
static const rob::Config CONFIG = {
    {5, 5, 5, 5, 5},            // min_deg: thumb, index, middle, ring, little
    {150, 170, 170, 170, 170},  // max_deg
    {15, 20, 20, 20, 20},       // relax_deg
    6,                          // step_deg per 10 ms tick = 600 deg/s = 60 deg per 0.1 s
    500,                        // watchdog_ms
};

// ---- state ------------------------------------------------------------------------------------

static Servo servos[rob::N_FINGERS];
static rob::Core core;
static int16_t written[rob::N_FINGERS];  // last angle sent to each servo, to skip repeats
static char reply[rob::MAX_REPLY];

// Pulse width for a flexion angle.  writeMicroseconds() is used instead of write() because
// write() before attach() would map angles with the library's default 544-2400 us range.
static int pulse_us(uint8_t finger, int16_t flexion) {
  int32_t angle = REVERSED[finger] ? (rob::ANGLE_MAX - flexion) : flexion;
  return (int)(PULSE_MIN_US + (angle * (PULSE_MAX_US - PULSE_MIN_US)) / rob::ANGLE_MAX);
}

static void write_servos(bool force) {
  for (uint8_t i = 0; i < rob::N_FINGERS; ++i) {
    int16_t p = core.position(i);
    if (force || p != written[i]) {
      servos[i].writeMicroseconds(pulse_us(i, p));
      written[i] = p;
    }
  }
}

void setup() {
#if USE_HW_WATCHDOG
  wdt_disable();  // a watchdog reset leaves it enabled; do not let it fire during setup
#endif
  core.begin(CONFIG, millis());
  // Write the relax posture before attach() so the first pulses already ask for it instead of
  // the library's default 90 degrees.
  write_servos(true);
  for (uint8_t i = 0; i < rob::N_FINGERS; ++i) {
    servos[i].attach(SERVO_PIN[i], PULSE_MIN_US, PULSE_MAX_US);
  }
  write_servos(true);
  Serial.begin(BAUD);
#if USE_HW_WATCHDOG
  wdt_enable(WDTO_1S);
#endif
}

void loop() {
#if USE_HW_WATCHDOG
  wdt_reset();
#endif
  uint32_t now = millis();
  core.update(now);
  // Bounded so that a flood of bytes cannot starve the slew and watchdog updates.
  for (uint8_t budget = 0; budget < 64 && Serial.available() > 0; ++budget) {
    int c = Serial.read();
    if (c < 0) break;
    uint8_t n = core.feed((uint8_t)c, now, reply);
    if (n > 0) Serial.write((const uint8_t*)reply, n);
  }
  write_servos(false);
}
