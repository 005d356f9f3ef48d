#include "steppers_core.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

namespace clasp {

uint8_t checksum(const char* text, uint8_t length) {
  uint8_t c = 0;
  for (uint8_t i = 0; i < length; ++i) c ^= (uint8_t)text[i];
  return c;
}

void format_line(char* buffer, uint8_t size, const char* body) {
  uint8_t n = (uint8_t)strlen(body);
  snprintf(buffer, size, "%s*%02X\n", body, checksum(body, n));
}

void Controller::reply(Output& out, uint16_t seq, const char* body) {
  char text[LINE_MAX], line_out[LINE_MAX + 8];
  snprintf(text, sizeof text, "%u %s", seq, body);
  format_line(line_out, sizeof line_out, text);
  out.write(line_out);
}

void Controller::event(Output& out, const char* name, int a) {
  char text[32], line_out[40];
  snprintf(text, sizeof text, "EVT %s %d", name, a);
  format_line(line_out, sizeof line_out, text);
  out.write(line_out);
}

void Controller::stop_all(bool immediate) {
  for (uint8_t a = 0; a < AXES; ++a) {
    Axis& x = axis[a];
    x.homing = false;
    if (immediate || x.amax <= 0) {
      x.v = 0;
      x.frac = 0;
      x.target = x.pos;
    } else {
      // the nearest stop the deceleration allows
      int32_t d = (int32_t)((int64_t)x.v * x.v / (2 * x.amax));
      x.target = x.pos + (x.v > 0 ? d : -d);
    }
  }
}

static bool parse_long(char*& p, long& value) {
  while (*p == ' ') ++p;
  if (!*p) return false;
  char* end;
  value = strtol(p, &end, 10);
  if (end == p || (*end && *end != ' ')) return false;
  p = end;
  return true;
}

void Controller::feed(char c, uint32_t now_ms, Output& out) {
  if (c == '\n') {
    if (rx_too_long) reply(out, 0, "ERR TOOLONG");
    else if (rx_nul) reply(out, 0, "ERR FORMAT");
    else {
      rx[rx_n] = 0;
      line(rx, now_ms, out);
    }
    rx_n = 0;
    rx_too_long = rx_nul = false;
    return;
  }
  if (c == 0) rx_nul = true;
  if (rx_n < LINE_MAX - 1) rx[rx_n++] = c;
  else rx_too_long = true;
}

void Controller::line(const char* text, uint32_t now_ms, Output& out) {
  char buf[LINE_MAX];
  uint8_t n = (uint8_t)strnlen(text, LINE_MAX);
  if (n >= LINE_MAX) { reply(out, 0, "ERR TOOLONG"); return; }
  memcpy(buf, text, n + 1);
  if (n && buf[n - 1] == '\r') buf[--n] = 0;
  char* star = strrchr(buf, '*');
  if (!star || strlen(star) != 3) { reply(out, 0, "ERR FORMAT"); return; }
  for (uint8_t i = 1; i <= 2; ++i) {          // two upper-case hex digits, nothing else
    char h = star[i];
    if (!((h >= '0' && h <= '9') || (h >= 'A' && h <= 'F'))) { reply(out, 0, "ERR FORMAT"); return; }
  }
  long sum = strtol(star + 1, nullptr, 16);
  if (sum != checksum(buf, (uint8_t)(star - buf))) { reply(out, 0, "ERR CHECKSUM"); return; }
  *star = 0;
  char* p = buf;
  long seq;
  if (!parse_long(p, seq) || seq < 0 || seq > 65535) { reply(out, 0, "ERR FORMAT"); return; }
  while (*p == ' ') ++p;
  char cmd[4] = {0};
  for (uint8_t i = 0; i < 3 && p[i] && p[i] != ' '; ++i) cmd[i] = p[i];
  p += strlen(cmd);
  if (*p && *p != ' ') { reply(out, (uint16_t)seq, "ERR COMMAND"); return; }
  last_host_ms = now_ms;   // any well-formed line is a heartbeat
  watchdog_tripped = false;
  long args[6];
  uint8_t count = 0;
  while (count < 6 && parse_long(p, args[count])) ++count;
  while (*p == ' ') ++p;
  if (*p) { reply(out, (uint16_t)seq, "ERR ARGS"); return; }
  bool axis_ok = count >= 1 && args[0] >= 0 && args[0] < AXES;
  bool axis_command = !strcmp(cmd, "CFG") || !strcmp(cmd, "MOV") || !strcmp(cmd, "HOM");
  if (axis_command && count >= 1 && !axis_ok) { reply(out, (uint16_t)seq, "ERR ARGS"); return; }

  if (!strcmp(cmd, "STA") && count == 0) {
    char body[LINE_MAX];
    int k = snprintf(body, sizeof body, "OK %d", estopped ? 1 : 0);
    for (uint8_t a = 0; a < AXES; ++a) {
      const Axis& x = axis[a];
      uint8_t flags = (x.configured ? 1 : 0) | (moving(a) ? 2 : 0) | (x.homing ? 4 : 0) | (x.stalled ? 8 : 0) |
                      (x.limit ? 16 : 0);
      k += snprintf(body + k, sizeof body - k, " %ld %ld %d %u", (long)x.pos, (long)x.v, x.enc, flags);
    }
    reply(out, (uint16_t)seq, body);
  } else if (!strcmp(cmd, "CFG") && count == 6 && axis_ok) {
    Axis& x = axis[args[0]];
    if (args[1] <= 0 || args[1] > CFG_MAX_STEPS_PER_REV || args[2] <= 0 || args[2] > TICK_HZ || args[3] <= 0 ||
        args[3] > CFG_MAX_ACCEL || args[4] > args[5] || args[4] < -CFG_MAX_POSITION || args[5] > CFG_MAX_POSITION) {
      reply(out, (uint16_t)seq, "ERR ARGS");
      return;
    }
    x.steps_per_rev = (uint32_t)args[1];
    x.vmax = args[2];
    x.amax = args[3];
    x.min = args[4];
    x.max = args[5];
    x.configured = true;
    x.enc_offset = x.enc - expected_counts(x) + x.enc_offset;   // the encoder's reading here is this position
    reply(out, (uint16_t)seq, "OK");
  } else if (!strcmp(cmd, "MOV") && count == 2 && axis_ok) {
    Axis& x = axis[args[0]];
    if (estopped) reply(out, (uint16_t)seq, "ERR ESTOP");
    else if (!x.configured) reply(out, (uint16_t)seq, "ERR NOCONFIG");
    else if (x.stalled) reply(out, (uint16_t)seq, "ERR STALLED");
    else if (args[1] < x.min || args[1] > x.max) reply(out, (uint16_t)seq, "ERR LIMIT");
    else {
      x.target = args[1];
      x.homing = false;
      reply(out, (uint16_t)seq, "OK");
    }
  } else if (!strcmp(cmd, "HOM") && count == 1 && axis_ok) {
    Axis& x = axis[args[0]];
    if (estopped) reply(out, (uint16_t)seq, "ERR ESTOP");
    else if (!x.configured) reply(out, (uint16_t)seq, "ERR NOCONFIG");
    else {
      x.homing = true;
      x.target = x.pos - (int32_t)x.steps_per_rev;   // towards the switch; re-armed while homing
      reply(out, (uint16_t)seq, "OK");
    }
  } else if (!strcmp(cmd, "STP") && count == 0) {
    stop_all(false);
    reply(out, (uint16_t)seq, "OK");
  } else if (!strcmp(cmd, "EST") && count == 0) {
    estopped = true;
    stop_all(true);
    reply(out, (uint16_t)seq, "OK");
  } else if (!strcmp(cmd, "RST") && count == 0) {
    estopped = false;
    for (uint8_t a = 0; a < AXES; ++a) axis[a].stalled = false;
    reply(out, (uint16_t)seq, "OK");
  } else {
    reply(out, (uint16_t)seq, "ERR COMMAND");
  }
}

uint8_t Controller::tick() {
  // Integer arithmetic only: this runs in the timer interrupt of an 8-bit MCU without an FPU.
  // Speeds are in steps/s; `frac` counts a step as TICK_HZ units (one tick at 1 step/s).
  uint8_t bits = 0;
  for (uint8_t a = 0; a < AXES; ++a) {
    Axis& x = axis[a];
    if (x.dir) bits |= (uint8_t)(1 << (2 * a + 1));
    if (!x.configured || estopped || (x.pos == x.target && x.v == 0 && !x.homing)) continue;   // idle: cheap
    if (x.homing && x.target - x.pos > -(int32_t)(x.steps_per_rev / 2)) x.target = x.pos - (int32_t)x.steps_per_rev;
    int32_t e = x.target - x.pos;
    int32_t vmax = x.homing ? x.vmax / 4 : x.vmax;
    // the speed change per tick, with the remainder carried so that the acceleration is exact
    x.dv_acc += x.amax;
    int32_t dv = x.dv_acc / TICK_HZ;
    x.dv_acc -= dv * TICK_HZ;
    bool towards = e != 0 && ((e > 0) == (x.v > 0) || x.v == 0);
    int32_t left = e > 0 ? e : -e, speed = x.v > 0 ? x.v : -x.v;
    // Decelerate once the stopping distance v^2 / 2a reaches the distance left (no square root).
    // 64-bit: 2 a d overflows 32 bits for long moves at a high acceleration
    if (towards && (int64_t)speed * speed < (int64_t)2 * x.amax * left) {
      int32_t target_v = e > 0 ? vmax : -vmax;
      if (x.v < target_v) x.v = x.v + dv < target_v ? x.v + dv : target_v;
      else x.v = x.v - dv > target_v ? x.v - dv : target_v;
    } else {
      x.v = x.v > 0 ? (x.v > dv ? x.v - dv : 0) : (-x.v > dv ? x.v + dv : 0);
      if (x.v == 0 && e != 0) x.v = e > 0 ? 1 : -1;   // creep the last steps in
    }
    x.frac += x.v;
    if (x.frac >= (int32_t)TICK_HZ || x.frac <= -(int32_t)TICK_HZ) {
      bool positive = x.frac > 0;
      x.pos += positive ? 1 : -1;
      x.frac += positive ? -(int32_t)TICK_HZ : (int32_t)TICK_HZ;
      x.dir = positive;
      bits = (uint8_t)((bits & ~(1 << (2 * a + 1))) | (1 << (2 * a)) | (positive ? 1 << (2 * a + 1) : 0));
    }
    // Arrived: at the target with a speed one tick sheds, or one shed within a step (v^2 < 2a;
    // at a high acceleration the ticks' quantised speeds overshoot and hunt about the target
    // otherwise, as a watchdog stop at 1e6 steps/s^2 did between 1000 and 1002).
    int32_t speed_now = x.v > 0 ? x.v : -x.v;
    if (x.pos == x.target && (speed_now <= dv + 1 || (int64_t)speed_now * speed_now < (int64_t)2 * x.amax)) {
      x.v = 0;
      x.frac = 0;
    }
  }
  return bits;
}

int16_t Controller::expected_counts(const Axis& x) const {
  if (!x.steps_per_rev) return 0;
  int64_t c = ((int64_t)x.pos * ENCODER_COUNTS) / (int64_t)x.steps_per_rev + x.enc_offset;
  c %= ENCODER_COUNTS;
  if (c < 0) c += ENCODER_COUNTS;
  return (int16_t)c;
}

void Controller::poll(uint32_t now_ms, const int16_t enc[AXES], const bool limit[AXES], Output& out) {
  bool any_moving = false;
  for (uint8_t a = 0; a < AXES; ++a) {
    Axis& x = axis[a];
    x.enc = enc[a];
    bool was = x.limit;
    x.limit = limit[a];
    any_moving |= moving(a);
    if (!x.configured) continue;
    if (x.limit && !was) {
      if (x.homing) {
        x.homing = false;
        x.pos = x.target = x.min;
        x.v = 0;
        x.frac = 0;
        x.enc_offset = x.enc - expected_counts(x) + x.enc_offset;
        event(out, "HOMED", a);
      } else if (x.v < 0) {
        x.v = 0;
        x.frac = 0;
        x.target = x.pos;
        event(out, "LIMIT", a);
      }
    }
    int16_t d = (int16_t)(x.enc - expected_counts(x));
    if (d > ENCODER_COUNTS / 2) d -= ENCODER_COUNTS;
    if (d < -ENCODER_COUNTS / 2) d += ENCODER_COUNTS;
    if (!x.homing && !x.stalled && (d > STALL_COUNTS || d < -STALL_COUNTS)) {
      x.stalled = true;
      stop_all(true);
      event(out, "STALL", a);
    }
  }
  if (any_moving && !watchdog_tripped && now_ms - last_host_ms > WATCHDOG_MS) {
    watchdog_tripped = true;
    stop_all(false);
    event(out, "WATCHDOG", -1);
  }
}

}  // namespace clasp
