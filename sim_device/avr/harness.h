/* harness.h -- the avr tier: the Arduino Mega 2560 build of the firmware (the ELF a user flashes;
 * or the Uno's, 2 axes: the chip is the ELF's), executed instruction by instruction in simavr, with the native tier's plant (sim_device/csrc/plant.h)
 * attached to its pins and its USART0 bytes in and out.  Built as a shared library
 * (build/avr/libhbavr.so, `make avr-sim`) and bound by sim_device/avr/board.py.
 *
 * Clock: the CPU's cycle counter (16 MHz).  The plant advances in steps of h = cycles_per_step / 16 MHz
 * (the largest whole number of cycles <= the requested step).  At the start of a step the harness
 * reads the H-bridge outputs the firmware set (Timer4 compare register, TOP and compare-output bits
 * of axis k's PWM pin, the DIR pin), holds V = +-V_supply * (OCR + 1) / (TOP + 1) over the step (0 with
 * the compare output off), advances the plant over the step, and schedules every encoder transition
 * the shaft makes in the step at the cycle where linear interpolation of the shaft angle crosses the
 * count boundary; each transition is one channel's pin changing (INTn, any edge).  Then the CPU runs
 * to the end of the step.  The edges are raised on the pins whether or not the firmware keeps up: an
 * interrupt not yet served when its pin changes again is lost, as on hardware.
 * Current sense (A0..A2) and supply (A3) are given to the ADC in mV at each step, with the HAL's
 * default wiring (hal_avr.h: 140 mV/A, 11:1 divider).
 *
 * UART: bytes written (hb_avr_rx) arrive on USART0 back to back at the rate and frame the firmware
 * programmed (8N1: 10 bit times a byte), however fast or slow the firmware reads them; one that
 * completes while both places of UDR0's FIFO are unread is lost (DOR0), as on the chip.  Bytes the
 * firmware sends are readable when it wrote UDR0, and leave one frame apart.
 * RAM from the end of .bss up is painted before reset, so the stack's deepest point can be read.
 */
#ifndef HB_AVR_HARNESS_H
#define HB_AVR_HARNESS_H

#include <stdint.h>

#include "arm.h"
#include "faults.h"
#include "plant.h"

#define HB_AVR_MAX_AXES 3u
#define HB_AVR_MAX_PROBES 8u
#define HB_AVR_F_CPU 16000000u

typedef struct hb_avr hb_avr_t;

typedef struct {
    uint32_t n_axes;          /* axes with a plant attached, 1..3 (Uno ELF: 1..2) */
    double physics_dt_max_s;  /* plant step upper bound */
    double v_supply_V;
    const uint8_t *eeprom;    /* HB_AVR_EEPROM_SIZE bytes the EEPROM holds at power-on; NULL:
                               * the ELF's .eeprom section, else erased */
} hb_avr_config_t;

/* The firmware's EEPROM (hal.h HAL_EEPROM_SIZE; the chip has more, which it leaves erased). */
#define HB_AVR_EEPROM_SIZE 1024u

typedef struct {
    double theta_rad;
    double omega_rad_s;
    double current_A;
    double voltage_V;          /* H-bridge output over the last step */
    double tau_load_Nm;
    int64_t count;             /* the shaft's encoder position */
    int32_t duty;              /* the bridge's output as a duty in hal.h units, +-885 */
    uint64_t edges;            /* transitions the shaft made (raised on the encoder pins unless
                                  an encoder fault lost them) */
    double winding_C;          /* the thermal model (plant.h), deg C */
    double housing_C;
} hb_avr_axis_state_t;

/* Cycles of one probed routine: from the instruction at its address to the return (SP back above
 * its entry value), not counting interrupts nested in it (from their vector to their RETI); and
 * the stack its deepest call needed: bytes from the top of RAM down to the lowest SP seen inside
 * it, interrupts nested there included. */
typedef struct {
    uint64_t count;
    uint64_t total;
    uint64_t min, max, last;
    uint32_t stack_max;
} hb_avr_probe_stats_t;

/* A powered-on board running elf_path from reset.  NULL on error, with *err set. */
hb_avr_t *hb_avr_new(const char *elf_path, const hb_avr_config_t *cfg, const plant_params_t *axes,
                     const char **err);
void hb_avr_free(hb_avr_t *b);
/* A copy of up to cap bytes of the EEPROM (at most HB_AVR_EEPROM_SIZE); returns how many. */
uint32_t hb_avr_eeprom(hb_avr_t *b, uint8_t *out, uint32_t cap);

/* Couple the axes through an arm (sim_device/csrc/arm.h, as the native board's
 * sim_board_attach_arm): axes' plants were made with the drives' rotor + gearbox inertia.
 * 0, or -1 if the arm does not fit. */
int hb_avr_attach_arm(hb_avr_t *b, const arm_params_t *arm, const arm_drive_t *drive,
                      uint32_t update_steps);
/* The end-effector wrench from now on; the joints from the motor shafts; the friction event
 * steps.  -1 (0 events) without an arm. */
int hb_avr_set_arm_wrench(hb_avr_t *b, const double f_ext[6]);
int hb_avr_arm_joints(const hb_avr_t *b, double *q, double *qd);
uint64_t hb_avr_arm_events(const hb_avr_t *b);

double hb_avr_step_s(const hb_avr_t *b);
uint64_t hb_avr_cycles(const hb_avr_t *b);
/* Resets the CPU did by itself since power-on (its watchdog; simavr, avr_watchdog.c): the board
 * runs on from reset, the plant and the wire keep their time. */
uint32_t hb_avr_resets(const hb_avr_t *b);
uint64_t hb_avr_steps(const hb_avr_t *b);
double hb_avr_time_s(const hb_avr_t *b);

/* Run steps plant steps; 0, or -1 if the CPU crashed or stopped (then it stays stopped). */
int hb_avr_run(hb_avr_t *b, uint64_t steps);

void hb_avr_rx(hb_avr_t *b, const uint8_t *data, uint32_t len);
uint32_t hb_avr_tx(hb_avr_t *b, uint8_t *out, uint32_t cap);
/* The USART0 rate the firmware programmed, bit/s (U2X and UBRR0). */
uint32_t hb_avr_baud(const hb_avr_t *b);
/* Received bytes USART0 lost since power-on because the firmware left both UDR0 places unread. */
uint64_t hb_avr_rx_overruns(const hb_avr_t *b);
/* Bytes above the end of .bss the stack has never reached since reset (its headroom so far). */
uint32_t hb_avr_stack_unused(const hb_avr_t *b);

int hb_avr_axis_state(const hb_avr_t *b, uint32_t axis, hb_avr_axis_state_t *out);
int hb_avr_set_load_torque(hb_avr_t *b, uint32_t axis, double tau_Nm);
/* Drive axis' encoder pins at a constant edge rate (edges/s, signed) instead of the plant, from
 * now on; NaN gives the pins back to the plant (from the count reached). */
int hb_avr_encoder_drive(hb_avr_t *b, uint32_t axis, double edges_per_s);

/* Faults (sim_device/csrc/faults.h), as the native board's (board.h): the seed (before the first
 * fault), a fault into the schedule (0; -1 not a fault or not this board's axis; -2 a stall on an
 * arm), the log.  The wire's act on USART0's bytes, the encoders' on the pins, the current sense
 * on its ADC pins, a bridge fault opens the winding and pulls its EN/DIAG line low, the supply
 * drives the bridges and the supply divider's pin and, below 6 V, holds the CPU in reset (then
 * it runs from reset with BORF set).  The winding temperatures follow the thermal model on the
 * copper loss and reach the Mega's temperature senses (A4..A6, 10 mV per deg C). */
int hb_avr_set_fault_seed(hb_avr_t *b, uint64_t seed);
int hb_avr_add_fault(hb_avr_t *b, const sim_fault_t *f);
int hb_avr_fault_event(hb_avr_t *b, sim_fault_event_t *out);
int hb_avr_set_thermal(hb_avr_t *b, uint32_t axis, const plant_thermal_params_t *p);
/* Brown-outs the CPU went through (held in reset, then run from reset). */
uint32_t hb_avr_brownouts(const hb_avr_t *b);

/* The byte address of an ELF symbol (functions: flash, data: 0x800000 + RAM), or -1. */
int64_t hb_avr_symbol(const hb_avr_t *b, const char *name);
/* Read size bytes of the CPU's data space at addr (RAM and I/O). */
int hb_avr_peek(const hb_avr_t *b, uint32_t addr, uint8_t *out, uint32_t size);
/* Probe slot at a flash byte address (0 switches the slot off); stats are reset. */
int hb_avr_probe(hb_avr_t *b, uint32_t slot, uint32_t addr);
int hb_avr_probe_stats(const hb_avr_t *b, uint32_t slot, hb_avr_probe_stats_t *out);

/* The bench's baseline (benchmarks/bench_avr.py): simavr alone running elf_path from reset on its
 * chip for `cycles` cycles -- nothing attached (no plant, no pins driven, no UART, no probes), the
 * instruction loop of hb_avr_run alone.  Returns the thread CPU time the run took, s (the load and
 * reset not included), or -1 if the ELF cannot be run or the CPU stopped. */
double hb_avr_bench_bare_s(const char *elf_path, uint64_t cycles);

/* Serve on fd (a pty master) paced to CLOCK_MONOTONIC until *stop; 0 or -errno (see csrc/serve.h's
 * sim_board_serve: the same contract).  Behind the wall clock by more than 0.1 s, time slips. */
int hb_avr_serve(hb_avr_t *b, int fd, const volatile int32_t *stop);

#endif
