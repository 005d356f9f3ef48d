// Host tests of the firmware's portable core (g++ -I../clasp_steppers ...).
#include <stdio.h>
#include <string.h>
#include <string>
#include <vector>

#include "steppers_core.h"

using namespace clasp;

static int passed = 0, failed = 0;
#define CHECK(cond)                                                   \
  do {                                                                \
    if (cond) ++passed;                                               \
    else { ++failed; printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond); } \
  } while (0)

struct Capture : Output {
  std::vector<std::string> lines;
  void write(const char* text) override { lines.push_back(text); }
  std::string last() const { return lines.empty() ? "" : lines.back(); }
};

static std::string framed(const char* body) {
  char buf[128];
  format_line(buf, sizeof buf, body);
  std::string s(buf);
  s.pop_back();  // the newline
  return s;
}

static void run(Controller& c, int ticks, Capture& out, uint32_t& now_ms, bool follow_encoder = true) {
  for (int k = 0; k < ticks; ++k) {
    c.tick();
    if (k % 20 == 0) {
      now_ms += 10;
      int16_t enc[AXES];
      bool lim[AXES] = {false, false};
      for (uint8_t a = 0; a < AXES; ++a) {
        const Axis& x = c.axis[a];
        long counts = x.steps_per_rev ? ((long long)x.pos * ENCODER_COUNTS / (long)x.steps_per_rev) % ENCODER_COUNTS : 0;
        if (counts < 0) counts += ENCODER_COUNTS;
        enc[a] = follow_encoder ? (int16_t)counts : x.enc;
      }
      c.poll(now_ms, enc, lim, out);
    }
  }
}

int main() {
  Capture out;
  uint32_t now = 0;
  {  // framing: checksum, malformed lines answered with an error and never acted on
    Controller c;
    c.line(framed("1 CFG 0 8000 1000 4000 -5000 5000").c_str(), now, out);
    CHECK(out.last() == framed("1 OK") + "\n");
    c.line("2 MOV 0 100*00", now, out);
    CHECK(out.last().find("ERR CHECKSUM") != std::string::npos && c.axis[0].target == 0);
    c.line("3 MOV 0 100", now, out);
    CHECK(out.last().find("ERR FORMAT") != std::string::npos);
    c.line(framed("4 MOV 0 1x0").c_str(), now, out);
    CHECK(out.last().find("4 ERR ARGS") != std::string::npos && c.axis[0].target == 0);
    c.line(framed("5 JMP 0").c_str(), now, out);
    CHECK(out.last().find("5 ERR COMMAND") != std::string::npos);
    c.line(framed("6 MOV 0 9000").c_str(), now, out);   // beyond the soft limit
    CHECK(out.last().find("6 ERR LIMIT") != std::string::npos && c.axis[0].target == 0);
    c.line(framed("7 MOV 1 10").c_str(), now, out);     // axis 1 not configured
    CHECK(out.last().find("7 ERR NOCONFIG") != std::string::npos);
    std::string garbage(200, 'x');
    c.line(garbage.c_str(), now, out);
    CHECK(out.last().find("ERR") != std::string::npos);
  }
  {  // a trapezoidal move reaches its target exactly, within the speed and acceleration limits
    Controller c;
    c.line(framed("1 CFG 0 8000 1000 4000 -5000 5000").c_str(), now, out);
    c.line(framed("2 MOV 0 1500").c_str(), now, out);
    long vpeak = 0, vprev = 0; double apeak = 0;
    for (int k = 0; k < 2 * TICK_HZ; ++k) {
      c.tick();
      long v = c.axis[0].v;
      if (v > vpeak) vpeak = v;
      double a = (double)(v - vprev) * TICK_HZ;
      if (a > apeak) apeak = a;
      vprev = v;
      if (k % 20 == 0) c.line(framed("9 STA").c_str(), now += 10, out);   // the host keeps talking
    }
    CHECK(c.axis[0].pos == 1500 && !c.moving(0));
    CHECK(vpeak <= 1000 && vpeak > 900);
    CHECK(apeak <= 4000.5 + TICK_HZ);   // one step of rounding
  }
  {  // the watchdog stops both axes when the host falls silent
    Controller c;
    c.line(framed("1 CFG 0 8000 500 2000 -50000 50000").c_str(), now, out);
    c.line(framed("2 MOV 0 40000").c_str(), now, out);
    size_t before = out.lines.size();
    run(c, TICK_HZ, out, now);                // 1 s of silence
    bool tripped = false;
    for (size_t i = before; i < out.lines.size(); ++i) tripped |= out.lines[i].find("EVT WATCHDOG") == 0;
    CHECK(tripped && c.watchdog_tripped);
    run(c, TICK_HZ, out, now);
    CHECK(!c.moving(0) && c.axis[0].pos < 40000);
  }
  {  // emergency stop: immediate, latched until reset
    Controller c;
    c.line(framed("1 CFG 0 8000 1000 4000 -5000 5000").c_str(), now, out);
    c.line(framed("2 MOV 0 3000").c_str(), now, out);
    run(c, 400, out, now);
    c.line(framed("3 EST").c_str(), now, out);
    int32_t at = c.axis[0].pos;
    run(c, 100, out, now);
    CHECK(c.axis[0].pos == at && c.axis[0].v == 0);
    c.line(framed("4 MOV 0 0").c_str(), now, out);
    CHECK(out.last().find("4 ERR ESTOP") != std::string::npos);
    c.line(framed("5 RST").c_str(), now, out);
    c.line(framed("6 MOV 0 0").c_str(), now, out);
    CHECK(out.last().find("6 OK") != std::string::npos);
  }
  {  // stall: the encoder stops agreeing with the steps
    Controller c;
    c.line(framed("1 CFG 0 8000 1000 4000 -5000 5000").c_str(), now, out);
    c.line(framed("2 MOV 0 3000").c_str(), now, out);
    size_t before = out.lines.size();
    for (int k = 0; k < 2000; ++k) {
      c.tick();
      if (k % 20 == 0) {
        int16_t enc[AXES] = {0, 0};              // the shaft does not turn
        bool lim[AXES] = {false, false};
        c.line(framed("9 STA").c_str(), now, out);
        c.poll(now += 10, enc, lim, out);
      }
    }
    bool stall = false;
    for (size_t i = before; i < out.lines.size(); ++i) stall |= out.lines[i].find("EVT STALL 0") == 0;
    CHECK(stall && c.axis[0].stalled && !c.moving(0));
    CHECK(c.axis[0].pos < 3000);
  }
  {  // homing runs towards the switch and zeroes the position at the soft minimum
    Controller c;
    c.line(framed("1 CFG 1 8000 800 4000 -100 5000").c_str(), now, out);
    c.line(framed("2 HOM 1").c_str(), now, out);
    int16_t enc[AXES] = {0, 0};
    bool lim[AXES] = {false, false};
    for (int k = 0; k < 10 * TICK_HZ; ++k) {    // homing runs at a quarter of vmax
      c.tick();
      if (k % 20 == 0) {
        lim[1] = c.axis[1].pos < -1200;          // the switch sits 1200 steps below the start
        long counts = ((long long)c.axis[1].pos * ENCODER_COUNTS / 8000) % ENCODER_COUNTS;
        enc[1] = (int16_t)(counts < 0 ? counts + ENCODER_COUNTS : counts);
        c.line(framed("9 STA").c_str(), now, out);
        c.poll(now += 10, enc, lim, out);
      }
      if (!c.axis[1].homing) break;
    }
    CHECK(!c.axis[1].homing && c.axis[1].pos == -100);
    CHECK(out.last().find("EVT HOMED 1") == 0 || out.lines[out.lines.size() - 2].find("EVT HOMED 1") == 0);
  }
  {  // fuzz: random bytes and truncated or corrupted valid lines never crash and never move an axis
    Controller c;
    c.line(framed("1 CFG 0 8000 1000 4000 -5000 5000").c_str(), now, out);
    c.line(framed("2 CFG 1 8000 1000 4000 -5000 5000").c_str(), now, out);
    unsigned seed = 12345;
    auto rnd = [&seed]() { seed = seed * 1103515245u + 12345u; return (seed >> 16) & 0x7FFF; };
    const char* valid[] = {"3 MOV 0 1200", "4 MOV 1 -800", "5 HOM 1", "6 CFG 0 8000 1000 4000 -5000 5000", "7 EST"};
    bool moved = false;
    for (int k = 0; k < 20000; ++k) {
      std::string line;
      if (k % 2) {                               // random bytes
        int n = rnd() % 120;
        for (int i = 0; i < n; ++i) line += (char)(1 + rnd() % 255);
      } else {                                   // a valid line, truncated or with one byte changed
        line = framed(valid[rnd() % 5]);
        if (rnd() % 2) line = line.substr(0, rnd() % line.size());
        else line[rnd() % line.size()] ^= (char)(1 + rnd() % 127);
      }
      c.line(line.c_str(), now, out);
      for (uint8_t a = 0; a < AXES; ++a) moved |= c.axis[a].target != 0 || c.axis[a].homing || c.estopped;
    }
    CHECK(!moved);
  }
  {  // a line is taken whole or not at all, byte by byte as the UART gives it
    Controller c;
    auto feed = [&](const std::string& bytes) { for (char ch : bytes) c.feed(ch, now, out); };
    feed(framed("1 CFG 0 8000 1000 4000 -5000 5000") + "\n");
    CHECK(out.last().find("1 OK") == 0);
    // 136 bytes whose first 95 are a valid MOV: the sketch used to cut it there and move
    std::string head = framed(("21 MOV 0 500" + std::string(80, ' ')).c_str());
    CHECK(head.size() == 95);
    feed(head + std::string(136 - head.size(), 'x') + "\n");
    CHECK(out.last().find("ERR TOOLONG") != std::string::npos && c.axis[0].target == 0);
    feed(head + "\n");                              // the same 95 bytes alone are a line
    CHECK(out.last().find("21 OK") == 0 && c.axis[0].target == 500);
    feed(framed("22 STP") + std::string(1, '\0') + "garbage\n");   // a NUL inside: not a line
    CHECK(out.last().find("ERR FORMAT") != std::string::npos && c.axis[0].target == 500);
    feed(framed("23 MOV 2 100") + "\n");
    CHECK(out.last().find("23 ERR ARGS") == 0);
    feed(framed("24 MOV -1 100") + "\n");
    CHECK(out.last().find("24 ERR ARGS") == 0);
    feed(framed("25 HOM 7") + "\n");
    CHECK(out.last().find("25 ERR ARGS") == 0);
    feed(framed("26 MOV 0 100") + "\n");           // and the next good line is served
    CHECK(out.last().find("26 OK") == 0 && c.axis[0].target == 100);
  }
  {  // CFG refuses what its arithmetic cannot hold; the extremes it accepts stop on the watchdog
    Controller c;
    c.line(framed("1 CFG 0 8000 1000 2147483647 -5000 5000").c_str(), now, out);
    CHECK(out.last().find("1 ERR ARGS") == 0 && !c.axis[0].configured);
    c.line(framed("2 CFG 0 8000 1000 4000 -200000000 5000").c_str(), now, out);
    CHECK(out.last().find("2 ERR ARGS") == 0);
    c.line(framed("3 CFG 0 20000000 1000 4000 -5000 5000").c_str(), now, out);
    CHECK(out.last().find("3 ERR ARGS") == 0);
    // the widest accepted: the fastest speed, the highest acceleration, the longest travel
    c.line(framed("4 CFG 0 8000 2000 1000000 -100000000 100000000").c_str(), now, out);
    CHECK(out.last().find("4 OK") == 0);
    c.line(framed("5 MOV 0 90000000").c_str(), now, out);
    run(c, TICK_HZ / 2, out, now);                 // cruising at full speed, far from the target
    CHECK(c.axis[0].v == 2000);
    run(c, TICK_HZ, out, now);                     // the host falls silent: the watchdog stops it
    int32_t at = c.axis[0].pos;
    run(c, TICK_HZ, out, now);
    CHECK(c.watchdog_tripped && !c.moving(0) && c.axis[0].v == 0 && c.axis[0].pos == at);
  }
  printf("%d passed, %d failed\n", passed, failed);
  return failed ? 1 : 0;
}
