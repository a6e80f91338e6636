// ROB0142 hand: line protocol and motion core, shared by the sketch and the host test harness.
//
// Plain C++11 without the standard library or heap so that it builds with avr-gcc (Arduino Uno /
// Nano) as well as with g++ on a PC.  Everything that touches hardware (Serial, Servo, millis)
// stays in rob0142.ino; this file only turns received bytes and a millisecond clock into replies
// and servo positions.  Protocol version 2: every command carries a sequence number (0-999)
// that its reply echoes, so the host can tell a late reply to an earlier command from the reply
// to its current one.  The protocol is specified in docs/hardware.md; the Python emulator
// (shared_control.hardware) implements the same rules and a pytest test checks that both answer
// every frame of a script identically.

#ifndef ROB0142_PROTOCOL_H
#define ROB0142_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

namespace rob {

static const uint8_t N_FINGERS = 5;      // thumb, index, middle, ring, little
static const uint8_t MAX_LINE = 64;      // characters of one frame, CR and LF excluded
static const uint8_t MAX_REPLY = 80;     // room for the longest reply, "*HH\n" and a NUL
static const int16_t ANGLE_MAX = 180;    // protocol angles are 0..180 degrees of flexion
static const uint16_t TICK_MS = 10;      // slew and watchdog are evaluated every 10 ms

static const char DEVICE_ID[] = "ROB0142";
static const char FIRMWARE_VERSION[] = "2.0";  // major number = protocol version
static const uint16_t NO_SEQ = 0xFFFF;          // "no readable sequence number"

// Reply flag bits of "OK,R,...,flags".
static const uint8_t FLAG_RELAXED = 1;   // holding the relax posture: no S since boot/watchdog
static const uint8_t FLAG_MOVING = 2;    // at least one finger has not reached its target

enum ErrorCode {
  E_NONE = 0,
  E_FRAME,   // no "*HH" trailer, bad hex digits, empty body or a second '*'
  E_CKSUM,   // checksum does not match the body
  E_LONG,    // more than MAX_LINE characters before the newline
  E_CHAR,    // a byte outside printable ASCII (0x20..0x7E) other than CR
  E_CMD,     // unknown command
  E_ARGS,    // no sequence number, wrong number of fields or a field that is not 1-3 digits
  E_RANGE    // an angle above 180
};

inline const char* error_name(uint8_t code) {
  switch (code) {
    case E_FRAME: return "FRAME";
    case E_CKSUM: return "CKSUM";
    case E_LONG: return "LONG";
    case E_CHAR: return "CHAR";
    case E_CMD: return "CMD";
    case E_ARGS: return "ARGS";
    case E_RANGE: return "RANGE";
    default: return "NONE";
  }
}

// XOR of the bytes, as in NMEA 0183.
inline uint8_t checksum(const char* s, uint8_t n) {
  uint8_t c = 0;
  for (uint8_t i = 0; i < n; ++i) c ^= (uint8_t)s[i];
  return c;
}

inline int8_t hex_value(char c) {
  if (c >= '0' && c <= '9') return (int8_t)(c - '0');
  if (c >= 'A' && c <= 'F') return (int8_t)(c - 'A' + 10);
  if (c >= 'a' && c <= 'f') return (int8_t)(c - 'a' + 10);
  return -1;
}

// Signed difference of two millis() readings; correct across the 49-day wrap of uint32_t.
inline int32_t since(uint32_t later, uint32_t earlier) { return (int32_t)(later - earlier); }

struct Config {
  int16_t min_deg[N_FINGERS];     // safe flexion range per finger, degrees
  int16_t max_deg[N_FINGERS];
  int16_t relax_deg[N_FINGERS];   // posture on boot and on watchdog timeout
  int16_t step_deg;               // slew limit: degrees per TICK_MS
  uint16_t watchdog_ms;           // relax when no valid command arrives for this long
};

// Appends text while keeping room for the trailer; used to build replies without printf.
class Writer {
 public:
  Writer(char* buf, uint8_t cap) : buf_(buf), cap_(cap), len_(0) {}
  void put(char c) {
    if (len_ + 1 < cap_) buf_[len_++] = c;
  }
  void put(const char* s) {
    while (*s) put(*s++);
  }
  void put_uint(uint16_t v) {
    char tmp[6];
    uint8_t n = 0;
    do {
      tmp[n++] = (char)('0' + v % 10);
      v = (uint16_t)(v / 10);
    } while (v != 0 && n < sizeof(tmp));
    while (n > 0) put(tmp[--n]);
  }
  // Adds "*HH\n" and a terminating NUL; returns the number of bytes to send.
  uint8_t finish() {
    static const char HEX_DIGITS[] = "0123456789ABCDEF";
    uint8_t c = checksum(buf_, len_);
    put('*');
    put(HEX_DIGITS[c >> 4]);
    put(HEX_DIGITS[c & 0x0F]);
    put('\n');
    buf_[len_] = '\0';
    return len_;
  }

 private:
  char* buf_;
  uint8_t cap_;
  uint8_t len_;
};

class Core {
 public:
  void begin(const Config& cfg, uint32_t now_ms) {
    cfg_ = cfg;
    for (uint8_t i = 0; i < N_FINGERS; ++i) {
      // The servos are sent to the relax posture at power-up; assume they got there.
      pos_[i] = clamp(i, cfg_.relax_deg[i]);
      target_[i] = pos_[i];
    }
    relaxed_ = true;
    last_tick_ms_ = now_ms;
    last_valid_ms_ = now_ms;
    reset_line();
  }

  // Advances slew and watchdog to now_ms; call it every loop().
  void update(uint32_t now_ms) {
    while (since(now_ms, last_tick_ms_) >= (int32_t)TICK_MS) {
      last_tick_ms_ += TICK_MS;
      if (!relaxed_ && since(last_tick_ms_, last_valid_ms_) >= (int32_t)cfg_.watchdog_ms) {
        for (uint8_t i = 0; i < N_FINGERS; ++i) target_[i] = clamp(i, cfg_.relax_deg[i]);
        relaxed_ = true;
      }
      for (uint8_t i = 0; i < N_FINGERS; ++i) {
        int16_t d = (int16_t)(target_[i] - pos_[i]);
        if (d > cfg_.step_deg) d = cfg_.step_deg;
        if (d < -cfg_.step_deg) d = (int16_t)(-cfg_.step_deg);
        pos_[i] = (int16_t)(pos_[i] + d);
      }
    }
  }

  // Feeds one received byte.  When it completes a line that needs an answer, the reply
  // (with "*HH\n") is written to out, which must hold MAX_REPLY bytes, and its length is
  // returned; otherwise 0.
  uint8_t feed(uint8_t byte, uint32_t now_ms, char* out) {
    if (byte == '\r') return 0;  // tolerate CRLF line ends
    if (byte != '\n') {
      if (len_ >= MAX_LINE) {
        overflow_ = true;  // keep discarding until the newline, then answer once
      } else {
        if (byte < 0x20 || byte > 0x7E) bad_char_ = true;
        line_[len_++] = (char)byte;
      }
      return 0;
    }
    uint8_t n = 0;
    if (overflow_) {
      n = error_reply(E_LONG, NO_SEQ, out);
    } else if (bad_char_) {
      n = error_reply(E_CHAR, NO_SEQ, out);
    } else if (len_ > 0) {  // empty lines resynchronise the reader and get no answer
      n = handle_frame(now_ms, out);
    }
    reset_line();
    return n;
  }

  int16_t position(uint8_t i) const { return pos_[i]; }
  int16_t target(uint8_t i) const { return target_[i]; }
  bool relaxed() const { return relaxed_; }

 private:
  int16_t clamp(uint8_t i, int16_t v) const {
    if (v < cfg_.min_deg[i]) return cfg_.min_deg[i];
    if (v > cfg_.max_deg[i]) return cfg_.max_deg[i];
    return v;
  }

  bool moving() const {
    for (uint8_t i = 0; i < N_FINGERS; ++i)
      if (pos_[i] != target_[i]) return true;
    return false;
  }

  void reset_line() {
    len_ = 0;
    overflow_ = false;
    bad_char_ = false;
  }

  // "ERR,<code>" or, when the frame's sequence number could be read, "ERR,<code>,<seq>".
  uint8_t error_reply(uint8_t code, uint16_t seq, char* out) const {
    Writer w(out, MAX_REPLY);
    w.put("ERR,");
    w.put(error_name(code));
    if (seq != NO_SEQ) {
      w.put(',');
      w.put_uint(seq);
    }
    return w.finish();
  }

  uint8_t handle_frame(uint32_t now_ms, char* out) {
    if (len_ < 4 || line_[len_ - 3] != '*') return error_reply(E_FRAME, NO_SEQ, out);
    int8_t hi = hex_value(line_[len_ - 2]);
    int8_t lo = hex_value(line_[len_ - 1]);
    if (hi < 0 || lo < 0) return error_reply(E_FRAME, NO_SEQ, out);
    uint8_t body_len = (uint8_t)(len_ - 3);
    for (uint8_t i = 0; i < body_len; ++i)
      if (line_[i] == '*') return error_reply(E_FRAME, NO_SEQ, out);
    if (checksum(line_, body_len) != (uint8_t)((hi << 4) | lo))
      return error_reply(E_CKSUM, NO_SEQ, out);

    // The frame is intact.  Fields: name "," seq ["," angle ...].
    uint8_t name_len = 0;
    while (name_len < body_len && line_[name_len] != ',') ++name_len;
    // The sequence number is the second field when it is 1-3 decimal digits; it is echoed in
    // every reply to this frame, errors included, so the host can match the reply.
    uint16_t seq = NO_SEQ;
    uint8_t rest = name_len;  // index of the ',' after the sequence field, or body_len
    if (name_len < body_len) {
      uint8_t digits = 0;
      uint16_t value = 0;
      bool ok = true;
      for (rest = (uint8_t)(name_len + 1); rest < body_len && line_[rest] != ','; ++rest) {
        char c = line_[rest];
        if (c < '0' || c > '9') ok = false;
        ++digits;
        if (ok && digits <= 3) value = (uint16_t)(value * 10 + (c - '0'));
      }
      if (ok && digits >= 1 && digits <= 3) seq = value;
    }
    char cmd = line_[0];
    if (name_len != 1 || (cmd != 'P' && cmd != 'R' && cmd != 'L' && cmd != 'S'))
      return error_reply(E_CMD, seq, out);
    if (seq == NO_SEQ) return error_reply(E_ARGS, NO_SEQ, out);

    int16_t angles[N_FINGERS];
    if (cmd == 'S') {
      uint8_t code = parse_angles(rest, body_len, angles);
      if (code != E_NONE) return error_reply(code, seq, out);
    } else if (rest < body_len) {
      return error_reply(E_ARGS, seq, out);
    }

    // A valid command: bring the motion up to date, then feed the watchdog.
    update(now_ms);
    last_valid_ms_ = now_ms;

    Writer w(out, MAX_REPLY);
    w.put("OK,");
    w.put(cmd);
    w.put(',');
    w.put_uint(seq);
    if (cmd == 'P') {
      w.put(',');
      w.put(DEVICE_ID);
      w.put(',');
      w.put(FIRMWARE_VERSION);
    } else if (cmd == 'S') {
      for (uint8_t i = 0; i < N_FINGERS; ++i) target_[i] = clamp(i, angles[i]);
      relaxed_ = false;
      for (uint8_t i = 0; i < N_FINGERS; ++i) {
        w.put(',');
        w.put_uint((uint16_t)target_[i]);
      }
    } else if (cmd == 'R') {
      for (uint8_t i = 0; i < N_FINGERS; ++i) {
        w.put(',');
        w.put_uint((uint16_t)pos_[i]);
      }
      uint8_t flags = (uint8_t)((relaxed_ ? FLAG_RELAXED : 0) | (moving() ? FLAG_MOVING : 0));
      w.put(',');
      w.put_uint(flags);
    } else {  // 'L'
      for (uint8_t i = 0; i < N_FINGERS; ++i) {
        w.put(',');
        w.put_uint((uint16_t)cfg_.min_deg[i]);
        w.put(',');
        w.put_uint((uint16_t)cfg_.max_deg[i]);
      }
    }
    return w.finish();
  }

  // Parses the angles of "S,<seq>,a,b,c,d,e": rest is the index of the ',' after the sequence
  // number (body_len when there is none).  Exactly five fields of 1-3 decimal digits (E_ARGS
  // otherwise), each at most 180 (E_RANGE otherwise).
  uint8_t parse_angles(uint8_t rest, uint8_t body_len, int16_t* angles) const {
    if (rest >= body_len) return E_ARGS;  // "S,<seq>" alone
    uint8_t field = 0;
    uint8_t digits = 0;
    int16_t value = 0;
    bool ok = true;
    bool too_big = false;
    for (uint8_t i = (uint8_t)(rest + 1); i <= body_len; ++i) {
      char c = (i < body_len) ? line_[i] : ',';  // a virtual ',' closes the last field
      if (c == ',') {
        if (digits == 0 || digits > 3) ok = false;
        if (field < N_FINGERS) angles[field] = value;
        if (value > ANGLE_MAX) too_big = true;
        ++field;
        digits = 0;
        value = 0;
      } else if (c >= '0' && c <= '9') {
        ++digits;
        if (digits <= 3) value = (int16_t)(value * 10 + (c - '0'));
      } else {
        ok = false;
      }
    }
    if (!ok || field != N_FINGERS) return E_ARGS;
    if (too_big) return E_RANGE;
    return E_NONE;
  }

  Config cfg_;
  char line_[MAX_LINE];
  uint8_t len_;
  bool overflow_;
  bool bad_char_;
  int16_t pos_[N_FINGERS];
  int16_t target_[N_FINGERS];
  bool relaxed_;
  uint32_t last_tick_ms_;
  uint32_t last_valid_ms_;
};

}  // namespace rob

#endif  // ROB0142_PROTOCOL_H
