/* The stepper firmware in the loop: runs the real ELF built for the Mega 2560 in simavr, with
 * its UART 0 on a pseudo-terminal (uart_pty; the host driver opens the path printed on stdout),
 * a TCA9548A multiplexer (0x70) and two AS5600 encoders (0x36) on its I2C bus, the DM556Y
 * step/dir pins driving a plant that turns the encoders, and the limit switches.
 *
 * Usage: clasp_sim FIRMWARE.elf STEPS_PER_REV_0 STEPS_PER_REV_1 LIMIT_STEPS_0 LIMIT_STEPS_1
 * (an axis's switch closes at or below LIMIT_STEPS). Commands on stdin, one per line:
 *   jam A      the encoder of axis A stops turning (a stalled motor)
 *   slip A N   the encoder of axis A reads N steps off from then on (a coupling that slipped)
 *   press A    the limit switch of axis A closes at the axis's next step towards it, and opens
 *              again once the axis steps away (a switch struck early: misadjusted, or debris)
 *   where      prints "AT STEPS_0 STEPS_1", the plant's shaft positions
 *   tear A     the next reading of axis A's angle is torn: its high byte from before a 256-count
 *              boundary, its low byte from after (the AS5600 latches neither, so a turning
 *              shaft gives such readings now and then)
 *   quit
 * simavr alone runs as fast as it can; this host holds it to wall time (it sleeps whenever the
 * firmware's clock gets ahead, and drops a lag it could not keep up with), so that the
 * firmware's watchdog and the host's 50 Hz agree.
 */
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_twi.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "uart_pty.h"

#define AXES 2
#define MAX_LAG_S 0.02
#define MUX_ADDR 0x70
#define ENC_ADDR 0x36

/* Arduino Mega pins: step 22 (PA0), 24 (PA2); dir 23 (PA1), 25 (PA3); limit 18 (PD3), 19 (PD2). */
static const char STEP_PORT[AXES] = {'A', 'A'};
static const int STEP_BIT[AXES] = {0, 2};
static const char DIR_PORT[AXES] = {'A', 'A'};
static const int DIR_BIT[AXES] = {1, 3};
static const int LIMIT_BIT[AXES] = {3, 2}; /* port D */

typedef struct {
  long steps;            /* the plant: shaft position in steps */
  int dir;
  long steps_per_rev;
  long limit_steps;
  int jammed;
  long jam_at;
  int tear;              /* the next high byte is read one byte boundary behind */
  long slip;             /* steps the encoder reads off the shaft */
  int press;             /* armed: the switch closes at the next step towards it */
  int pressed;           /* held closed until the axis steps away */
  int switch_closed;
} axis_t;

static axis_t axis[AXES];
static avr_t *avr;
static avr_irq_t *twi_irq;
static uint8_t mux_channels, selected, reg_pointer, write_index;

static uint16_t encoder_counts(int a) {
  long s = (axis[a].jammed ? axis[a].jam_at : axis[a].steps) + axis[a].slip;
  long c = (s * 4096L / axis[a].steps_per_rev) % 4096L;
  return (uint16_t)(c < 0 ? c + 4096 : c);
}

static void set_switch(int a, int closed) {
  if (closed == axis[a].switch_closed) return;
  axis[a].switch_closed = closed;
  /* pressed pulls the pin to ground; released, the pull-up holds it high */
  avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), LIMIT_BIT[a]), closed ? 0 : 1);
}

static void step_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
  axis_t *x = (axis_t *)param;
  if (value && !irq->value) { /* rising edge */
    x->steps += x->dir ? 1 : -1;
    if (x->dir) x->pressed = 0;
    else if (x->press) x->pressed = 1, x->press = 0;
    set_switch((int)(x - axis), x->steps <= x->limit_steps || x->pressed);
  }
}

static void dir_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  ((axis_t *)param)->dir = value ? 1 : 0;
}

/* The I2C slaves: the multiplexer, and behind it the encoder of the one channel selected. */
static void twi_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  avr_twi_msg_irq_t v;
  v.u.v = value;
  if (v.u.twi.msg & TWI_COND_STOP) selected = 0;
  if (v.u.twi.msg & TWI_COND_START) {
    uint8_t a7 = v.u.twi.addr >> 1;
    selected = 0;
    write_index = 0;
    int channel_ok = mux_channels == 1 || mux_channels == 2;
    if (a7 == MUX_ADDR || (a7 == ENC_ADDR && channel_ok)) {
      selected = v.u.twi.addr;
      avr_raise_irq(twi_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, selected, 1));
    }
  }
  if (!selected) return;
  uint8_t a7 = selected >> 1;
  if (v.u.twi.msg & TWI_COND_WRITE) {
    avr_raise_irq(twi_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, selected, 1));
    if (a7 == MUX_ADDR) mux_channels = v.u.twi.data;
    else if (write_index++ == 0) reg_pointer = v.u.twi.data;
  }
  if (v.u.twi.msg & TWI_COND_READ) {
    uint8_t data = 0;
    if (a7 == MUX_ADDR) data = mux_channels;
    else {
      int a = mux_channels == 1 ? 0 : 1;
      uint16_t c = encoder_counts(a);
      if (reg_pointer == 0x0C && axis[a].tear) {
        c = (uint16_t)((c + 4096 - 256) % 4096);
        axis[a].tear = 0;
      }
      data = reg_pointer == 0x0C ? (uint8_t)(c >> 8) : reg_pointer == 0x0D ? (uint8_t)(c & 0xFF) : 0;
      reg_pointer++;
    }
    avr_raise_irq(twi_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, selected, data));
  }
}

/* simavr's own sleep callback usleeps for every idle stretch of the AVR (thousands a second,
 * each a context switch); the pacing loop in main already holds the firmware to wall time. */
static void idle(avr_t* avr, avr_cycle_count_t how_long) {
  (void)avr;
  (void)how_long;
}

static void commands(void) {
  fd_set fds;
  struct timeval tv = {0, 0};
  FD_ZERO(&fds);
  FD_SET(0, &fds);
  if (select(1, &fds, NULL, NULL, &tv) <= 0) return;
  char line[64];
  if (!fgets(line, sizeof line, stdin)) exit(0);
  int a;
  long n;
  if (sscanf(line, "jam %d", &a) == 1 && a >= 0 && a < AXES) {
    axis[a].jammed = 1;
    axis[a].jam_at = axis[a].steps;
  } else if (sscanf(line, "tear %d", &a) == 1 && a >= 0 && a < AXES) {
    axis[a].tear = 1;
  } else if (sscanf(line, "slip %d %ld", &a, &n) == 2 && a >= 0 && a < AXES) {
    axis[a].slip += n;
  } else if (sscanf(line, "press %d", &a) == 1 && a >= 0 && a < AXES) {
    axis[a].press = 1;
  } else if (!strncmp(line, "where", 5)) {
    printf("AT %ld %ld\n", axis[0].steps, axis[1].steps);
    fflush(stdout);
  } else if (!strncmp(line, "quit", 4)) {
    exit(0);
  }
}

int main(int argc, char **argv) {
  if (argc != 6) {
    fprintf(stderr, "usage: %s FIRMWARE.elf STEPS_PER_REV_0 STEPS_PER_REV_1 LIMIT_STEPS_0 LIMIT_STEPS_1\n", argv[0]);
    return 2;
  }
  elf_firmware_t f;
  memset(&f, 0, sizeof f);
  if (elf_read_firmware(argv[1], &f) != 0) {
    fprintf(stderr, "cannot read %s\n", argv[1]);
    return 2;
  }
  avr = avr_make_mcu_by_name("atmega2560");
  if (!avr) return 2;
  avr_init(avr);
  avr_load_firmware(avr, &f);
  avr->frequency = 16000000;      /* after loading: the ELF carries no clock of its own */
  avr->sleep = idle;
  avr->log = 0;
  for (int a = 0; a < AXES; ++a) {
    axis[a].steps_per_rev = atol(argv[2 + a]);
    axis[a].limit_steps = atol(argv[4 + a]);
    axis[a].switch_closed = -1;
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(STEP_PORT[a]), STEP_BIT[a]), step_hook, &axis[a]);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(DIR_PORT[a]), DIR_BIT[a]), dir_hook, &axis[a]);
    set_switch(a, axis[a].steps <= axis[a].limit_steps);
  }
  static const char *names[] = {"twi.in", "twi.out", "twi.status"};
  twi_irq = avr_alloc_irq(&avr->irq_pool, 0, TWI_IRQ_COUNT, names);
  avr_irq_register_notify(twi_irq + TWI_IRQ_OUTPUT, twi_hook, NULL);
  avr_connect_irq(twi_irq + TWI_IRQ_INPUT, avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
  avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT), twi_irq + TWI_IRQ_OUTPUT);

  static uart_pty_t pty;
  uart_pty_init(avr, &pty);
  uart_pty_connect(&pty, '0');
  printf("PTY %s\n", pty.port[0].slavename);
  fflush(stdout);

  /* Paced by firmware time, not by instructions: an idle (sleeping) AVR covers a lot of time
   * in few steps of avr_run. */
  const avr_cycle_count_t pace_cycles = avr->frequency / 1000;
  avr_cycle_count_t next_pace = 0;
  double behind = 0;   /* wall time the firmware was not given (the machine was busy), seconds */
  struct timespec start, now;
  clock_gettime(CLOCK_MONOTONIC, &start);
  for (;;) {
    int state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "firmware stopped (%d)\n", state);
      return 1;
    }
    if (avr->cycle >= next_pace) {
      next_pace = avr->cycle + pace_cycles;
      commands();
      clock_gettime(CLOCK_MONOTONIC, &now);
      double wall = (now.tv_sec - start.tv_sec) + 1e-9 * (now.tv_nsec - start.tv_nsec) - behind;
      double firmware = (double)avr->cycle / avr->frequency;
      if (firmware > wall + 0.001) usleep((useconds_t)((firmware - wall) * 1e6));
      /* A real board never falls behind. Racing through a lag would squeeze it into an
       * instant in which the host cannot speak, and past WATCHDOG_MS the firmware would see a
       * silent host; a lag beyond MAX_LAG_S is dropped instead. */
      if (wall - firmware > MAX_LAG_S) behind += wall - firmware - MAX_LAG_S;
    }
  }
}
