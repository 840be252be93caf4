/* hilbridge.ino -- the hilbridge firmware on an Arduino Mega 2560 (3 axes) or Uno (2 axes):
 * Dynamixel Protocol 2.0 slave on the USB serial port (IDs 1..N), quadrature encoders, PID,
 * PWM + direction to one H-bridge channel per axis.  Pins: hal_avr.h (and the table in docs/avr.md).
 *
 * Build: `make firmware-avr` (avr-gcc and the Arduino AVR core, no IDE needed), or open the folder
 * made by `make arduino-sketch` (this file with the firmware sources next to it) in the Arduino IDE.
 *
 * The loop runs the control tick and the protocol one after the other, never nested, so neither
 * sees the other's state half-updated; only the encoder edges (ISR, decoder state only), the UART
 * bytes (rings) and the tick timer (a counter) are interrupt driven.  Between them the loop takes
 * what the board's guards found (the encoder guard, hal_avr.c) and, every FW_SUPERVISE_MS, the
 * slow checks (supply, temperature, the bridges' fault lines: fw_supervise).  The hardware
 * watchdog resets a board whose tick stops for 32 ms (docs/faults.md).
 */
#include "hal_avr.h"

#include <avr/wdt.h>

/* A loop that overran a period (a long packet) has missed periods - 1 ticks: they run now, back
 * to back, each of one period, so the loops keep the coefficients of their period.  One tick of
 * n periods would make them compute new ones (~10 000 cycles an axis, floats) and so run late
 * again: after a 3-axis SYNC_WRITE that chain lasted ~20 ms, at ~400 Hz.  Beyond HB_CATCH_UP
 * periods (a stall, not a packet) the oldest ones are taken as one longer tick. */
#define HB_CATCH_UP 4u

/* Out of line (the linker would inline both into loop()): one symbol each for a profiler, the
 * debugger and the simavr harness' cycle probes (sim_device/avr).
 *
 * OS_task: the tick does not save the call-saved registers (fw_control_tick, inlined here, uses
 * r2..r17 and Y: 18 pushes and pops, 72 cycles a tick).  That is sound because loop() calls it
 * only through the asm statement below, which tells the compiler that every register but r1 is
 * clobbered, so nothing of loop()'s waits in one across the call.  OS_task, not OS_main:
 * interrupts are on while it moves SP for its frame.  used: the asm is its only reference. */
extern "C" __attribute__((noinline, used, OS_task)) void hb_control_tick(uint8_t periods)
{
    uint8_t n = periods;
    float dt_s = HB_TICK_S;
    /* The watchdog is fed here, by a tick that runs: a loop that spins without one (the tick
     * timer's interrupt starved by the encoders') is a stopped control, and is reset. */
    wdt_reset();
    if (n > HB_CATCH_UP) {
        dt_s = (float)(n - HB_CATCH_UP + 1u) * HB_TICK_S;
        n = HB_CATCH_UP;
    }
    do {
        fw_control_tick(&hb_fw, dt_s);
        dt_s = HB_TICK_S;
    } while (--n);
    /* the slow checks every FW_SUPERVISE_MS (here, not in loop(): loop() keeps no frame, see
     * below) */
    static uint8_t supervise_in = FW_SUPERVISE_MS;
    if (supervise_in <= periods) {
        supervise_in = FW_SUPERVISE_MS;
        fw_supervise(&hb_fw);
    } else {
        supervise_in = (uint8_t)(supervise_in - periods);
    }
}

extern "C" __attribute__((noinline)) void hb_link_rx(uint8_t byte)
{
    fw_uart_rx(&hb_fw, byte);
}

void setup()
{
    hal_avr_init();
    fw_init(&hb_fw, HB_AXES);
    hal_avr_start();
}

/* A guard cut the board off (hal_avr.c): every axis stops, with the cause's bits. */
extern "C" __attribute__((noinline)) void hb_guard_taken(void)
{
    uint8_t cause = hb_guard_tripped;
    hb_guard_tripped = 0;
    uint8_t bits = AXIS_HW_ERR_CONTROL_LOST;
    if (cause & HB_TRIP_ENCODER)
        bits |= AXIS_HW_ERR_ENCODER;
    fw_fault(&hb_fw, (uint8_t)((1u << HB_AXES) - 1u), bits);
}

/* loop() keeps nothing on a frame: the asm call below clobbers Y, avr-gcc's frame pointer (a
 * local kept across it in Y's frame was read back from the tick's stack). */
void loop()
{
    if (hb_guard_tripped)
        hb_guard_taken();
    uint8_t periods = hal_avr_ticks_take();
    if (periods) {
        register uint8_t r24 asm("r24") = periods;
        __asm__ __volatile__("%~call hb_control_tick"
                             : "+r"(r24)
                             :
                             : "r0", "r2", "r3", "r4", "r5", "r6", "r7", "r8", "r9", "r10", "r11",
                               "r12", "r13", "r14", "r15", "r16", "r17", "r18", "r19", "r20", "r21",
                               "r22", "r23", "r25", "r26", "r27", "r28", "r29", "r30", "r31",
                               "memory");
    }
    /* The bytes that arrived meanwhile, each packet executed (and answered) as it completes --
     * until a tick is due: the rest wait in the ring (256 bytes) for the next round.  Draining
     * the ring first let a backlog hold the tick off: a host polling every millisecond while
     * the axes move made the loop a tick late by a packet, the late tick's new coefficients
     * (~80 000 cycles) a backlog longer still, until the ring overflowed and no packet was
     * answered again (issue 13, docs/faults.md). */
    int16_t b;
    while (!hal_avr_tick_due() && (b = hal_avr_rx_take()) >= 0)
        hb_link_rx((uint8_t)b);
}
