// CLASP stepper firmware, Arduino Mega 2560: the azimuth and elevation steppers (DM556Y
// drivers, step/dir), their AS5600 encoders behind a TCA9548A multiplexer, the limit switches.
// All logic is in steppers_core (host-tested); this file is the board's wiring around it.
#include <Wire.h>
#include <avr/sleep.h>

#include "steppers_core.h"

const uint8_t STEP_PIN[clasp::AXES] = {22, 24};     // port A: no timer shares these pins
const uint8_t DIR_PIN[clasp::AXES] = {23, 25};
const uint8_t LIMIT_PIN[clasp::AXES] = {18, 19};     // to ground when pressed (pull-ups on)
const uint8_t MUX_ADDRESS = 0x70, ENCODER_ADDRESS = 0x36, ENCODER_RAW_ANGLE = 0x0C;
const uint32_t POLL_MS = 10;
const int16_t ENCODER_AGREE_COUNTS = 8;   // two readings this close agree (the shaft turns < 1 count between them)

clasp::Controller controller;

// Lines are gathered while the motion interrupt is held off, and sent once it runs again.
class BufferedOut : public clasp::Output {
 public:
  char text[192];
  uint8_t n = 0;
  void write(const char* line) override {
    while (*line && n < sizeof text - 1) text[n++] = *line++;
  }
  void flush() {
    text[n] = 0;
    Serial.print(text);
    n = 0;
  }
};
BufferedOut out;

// The pins' port registers and masks, found once: digitalWrite is too slow for the interrupt.
volatile uint8_t* step_port[clasp::AXES];
volatile uint8_t* dir_port[clasp::AXES];
uint8_t step_mask[clasp::AXES], dir_mask[clasp::AXES];

ISR(TIMER1_COMPA_vect) {
  uint8_t bits = controller.tick();
  for (uint8_t a = 0; a < clasp::AXES; ++a) {
    if ((bits >> (2 * a + 1)) & 1) *dir_port[a] |= dir_mask[a];
    else *dir_port[a] &= (uint8_t)~dir_mask[a];
    if ((bits >> (2 * a)) & 1) {
      *step_port[a] |= step_mask[a];
      delayMicroseconds(3);                      // the DM556Y needs a pulse of at least 2.5 us
      *step_port[a] &= (uint8_t)~step_mask[a];
    }
  }
}

static int16_t read_raw_angle() {
  Wire.beginTransmission(ENCODER_ADDRESS);
  Wire.write(ENCODER_RAW_ANGLE);
  if (Wire.endTransmission(false) != 0) return -1;
  if (Wire.requestFrom(ENCODER_ADDRESS, (uint8_t)2) != 2) return -1;
  int16_t high = Wire.read() & 0x0F;
  return (high << 8) | Wire.read();
}

// The AS5600 latches neither byte of RAW ANGLE: read while the shaft turns past a 256-count
// boundary, the high byte comes from one side of it and the low byte from the other, 256
// counts (21 deg) off, which the stall check would take for a stall. Two readings that agree
// are kept; otherwise a third is (a torn reading is rare, two in a row rarer still).
static int16_t read_encoder(uint8_t channel) {
  Wire.beginTransmission(MUX_ADDRESS);
  Wire.write((uint8_t)(1 << channel));
  if (Wire.endTransmission() != 0) return -1;
  int16_t first = read_raw_angle(), second = read_raw_angle();
  if (first < 0 || second < 0) return -1;
  int16_t d = (int16_t)(second - first);
  if (d > clasp::ENCODER_COUNTS / 2) d -= clasp::ENCODER_COUNTS;
  if (d < -clasp::ENCODER_COUNTS / 2) d += clasp::ENCODER_COUNTS;
  return (d <= ENCODER_AGREE_COUNTS && d >= -ENCODER_AGREE_COUNTS) ? second : read_raw_angle();
}

void setup() {
  Serial.begin(115200);
  Wire.begin();
  Wire.setWireTimeout(3000, true);               // a missing encoder must not hang the loop
  for (uint8_t a = 0; a < clasp::AXES; ++a) {
    pinMode(STEP_PIN[a], OUTPUT);
    pinMode(DIR_PIN[a], OUTPUT);
    pinMode(LIMIT_PIN[a], INPUT_PULLUP);
    digitalWrite(STEP_PIN[a], LOW);              // also takes the pins off their PWM timers
    digitalWrite(DIR_PIN[a], LOW);
    step_port[a] = portOutputRegister(digitalPinToPort(STEP_PIN[a]));
    dir_port[a] = portOutputRegister(digitalPinToPort(DIR_PIN[a]));
    step_mask[a] = digitalPinToBitMask(STEP_PIN[a]);
    dir_mask[a] = digitalPinToBitMask(DIR_PIN[a]);
  }
  noInterrupts();
  TCCR1A = 0;
  TCCR1B = _BV(WGM12) | _BV(CS11);               // CTC, clock / 8
  OCR1A = F_CPU / 8 / clasp::TICK_HZ - 1;
  TIMSK1 = _BV(OCIE1A);
  interrupts();
  set_sleep_mode(SLEEP_MODE_IDLE);
  char ready[24];
  clasp::format_line(ready, sizeof ready, "EVT READY 0");
  Serial.print(ready);
}

void loop() {
  static uint32_t last_poll = 0;
  while (Serial.available()) {
    char c = (char)Serial.read();
    noInterrupts();                              // a line's effect on the axes is one step for the tick
    controller.feed(c, millis(), out);
    interrupts();
    if (c == '\n') out.flush();
  }
  uint32_t now = millis();
  if (now - last_poll >= POLL_MS) {
    last_poll = now;
    int16_t enc[clasp::AXES];
    bool limit[clasp::AXES];
    for (uint8_t a = 0; a < clasp::AXES; ++a) {
      int16_t e = read_encoder(a);
      enc[a] = e < 0 ? controller.axis[a].enc : e;
      limit[a] = digitalRead(LIMIT_PIN[a]) == LOW;
    }
    noInterrupts();
    controller.poll(now, enc, limit, out);
    interrupts();
    out.flush();
  }
  // Idle until the next interrupt (the motion tick at TICK_HZ, millis, a received byte):
  // nothing in the loop has work before one. Less heat on the board; in simavr, with
  // clasp_sim skipping simavr's per-idle usleep, the emulated board idles at 20% of a core.
  sleep_mode();
}
