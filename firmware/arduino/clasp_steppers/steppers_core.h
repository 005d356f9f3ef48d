// The portable core of the stepper firmware: the line protocol, the trapezoidal motion of two
// axes and the safety logic (soft limits, watchdog, emergency stop, stall detection, homing).
// No Arduino header here: the sketch feeds it lines, encoder readings, switch states and time,
// and drives the step/dir pins from tick(); the host tests compile it with the system g++.
#pragma once
#include <stdint.h>

namespace clasp {

const uint8_t AXES = 2;                 // 0 azimuth, 1 elevation
const uint16_t TICK_HZ = 2000;          // motion ticks per second (timer interrupt)
const uint32_t WATCHDOG_MS = 500;       // host silent this long while moving: stop both axes
const int16_t STALL_COUNTS = 48;        // encoder disagreeing with the steps by this much (~4 deg): stall
const int32_t ENCODER_COUNTS = 4096;    // AS5600, 12 bit per turn (signed: int is 16 bit on the AVR)
const uint8_t LINE_MAX = 96;

class Output {
 public:
  virtual void write(const char* text) = 0;   // one whole line, newline included
};

struct Axis {
  bool configured = false;
  bool homing = false;
  bool stalled = false;
  int32_t pos = 0;          // steps, as commanded
  int32_t target = 0;
  int32_t v = 0;            // steps/s, signed
  int32_t frac = 0;         // the step not yet taken, in 1/TICK_HZ of a step
  int32_t dv_acc = 0;       // the acceleration's remainder carried between ticks
  int32_t vmax = 0, amax = 0;   // steps/s, steps/s^2
  int32_t min = 0, max = 0; // soft limits, steps
  uint32_t steps_per_rev = 0;   // of the encoder's shaft
  int32_t enc_offset = 0;   // encoder counts at pos 0
  int16_t enc = 0;          // last encoder reading
  bool limit = false;       // the limit switch (at the min end)
  bool dir = false;         // last direction put out
};

class Controller {
 public:
  Axis axis[AXES];
  bool estopped = false;
  uint32_t last_host_ms = 0;
  bool watchdog_tripped = false;

  // One byte from the host's serial line. At '\n' the line is executed; a line longer than
  // LINE_MAX - 1 bytes is dropped whole (ERR TOOLONG) and one holding a NUL is refused (ERR
  // FORMAT): neither is cut down to something that would parse.
  void feed(char c, uint32_t now_ms, Output& out);
  // A line from the host (without its newline): parse, check, act, reply on `out`.
  void line(const char* text, uint32_t now_ms, Output& out);
  // One motion tick: returns, per axis, bit 2a = step now, bit 2a+1 = direction (1 positive).
  uint8_t tick();
  // The slow loop: encoders, limit switches, watchdog; events go to `out`.
  void poll(uint32_t now_ms, const int16_t enc[AXES], const bool limit[AXES], Output& out);
  bool moving(uint8_t a) const { return axis[a].pos != axis[a].target || axis[a].v != 0; }

 private:
  char rx[LINE_MAX];
  uint8_t rx_n = 0;
  bool rx_too_long = false, rx_nul = false;
  void stop_all(bool immediate);
  void reply(Output& out, uint16_t seq, const char* body);
  void event(Output& out, const char* name, int axis_index);
  int16_t expected_counts(const Axis& a) const;
};

// What CFG accepts: beyond these the motion arithmetic (32-bit on the AVR) could overflow, and
// no stepper of this arm comes near them (1e6 steps/s^2 is 19,000 deg/s^2 at the azimuth).
const int32_t CFG_MAX_ACCEL = 1000000L;          // steps/s^2
const int32_t CFG_MAX_STEPS_PER_REV = 10000000L;
const int32_t CFG_MAX_POSITION = 100000000L;     // |soft limit|, steps

// XOR of the bytes, as two hex digits after '*'.
uint8_t checksum(const char* text, uint8_t length);
void format_line(char* buffer, uint8_t size, const char* body);   // body*XX\n

}  // namespace clasp
