/* hal_avr.c -- hal.h on the ATmega2560 / ATmega328P; pins and timers in hal_avr.h.
 *
 * Where this uses registers directly instead of the Arduino API, and why:
 *   - encoder ISRs read PINx: digitalRead() walks two flash tables (~50 cycles) per channel, and an
 *     edge must be taken before the next one (~80 cycles budget per edge);
 *   - the PWM timer runs at 20 kHz (TOP = ICR) with its compare outputs switched per axis, which
 *     analogWrite() (8-bit, 490/980 Hz) cannot do;
 *   - the UART keeps the link's bytes in rings served by RXC/UDRE interrupts, with U2X for exact
 *     1 Mbit/s (HardwareSerial is not linked: it would own the same vectors);
 *   - the ADC converts every sense channel once a control period by its interrupt, late in the
 *     period (analogRead() blocks ~110 us a channel).
 */
#include "hal_avr.h"

#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <stddef.h>
#include <util/atomic.h>

fw_t hb_fw;

/* ---- board map ------------------------------------------------------------------------------ */

#if defined(__AVR_ATmega2560__)
#define PWM_TOP_REG ICR4
#define PWM_TCCRA TCCR4A
#define BOARD_AXES 3
/* X(axis, PWM compare register, its output enable bit, DIR port, DIR bit) for each axis */
#define BOARD_AXIS_PINS(X)                                                                         \
    X(0, OCR4A, COM4A1, PORTA, PA0) X(1, OCR4B, COM4B1, PORTA, PA1) X(2, OCR4C, COM4C1, PORTA, PA2)
#define CS_CHANNELS 3u   /* A0..A2: current sense of axes 1..3 */
#define CS_DIR_PORT PORTA /* the DIR pins of those axes, all on one port */
#define VIN_CHANNEL 3u   /* A3 */
#define UART_RX_VECT USART0_RX_vect
#define UART_UDRE_VECT USART0_UDRE_vect
#define TEMP_CHANNEL0 4u /* A4..A6: the temperature sense of axes 1..3 */
#define TEMP_CHANNELS 3u
/* the bridges' EN/DIAG lines, PC0..PC2 (pins 37, 36, 35; low = fault) */
#define DIAG_PIN PINC
#define DIAG_PORT PORTC
#define DIAG_DDR DDRC
#define DIAG_BIT0 0u
/* the PWM pins' direction bits (PH3..PH5: OC4A..C): the encoder guard makes them inputs */
#define PWM_DDR DDRH
#define PWM_DDR_BITS(K) _BV(PH3 + (K))
/* 256 received bytes: 2.6 ms of back-to-back bytes at 1 Mbit/s, longer than the loop is busy
 * with one packet or tick, so a burst of packets waits here instead of being lost */
#define RX_RING 256u
#define TX_RING 128u
#else /* ATmega328P */
#define PWM_TOP_REG ICR1
#define PWM_TCCRA TCCR1A
#define BOARD_AXES 2
#define BOARD_AXIS_PINS(X) X(0, OCR1A, COM1A1, PORTD, PD7) X(1, OCR1B, COM1B1, PORTB, PB0)
#define CS_CHANNELS 0u   /* no current sense wired: Present Current reads 0 */
#define VIN_CHANNEL 4u   /* A4 */
#define TEMP_CHANNEL0 0u
#define TEMP_CHANNELS 0u /* no temperature sense wired: Present Temperature reads 0 */
/* the bridges' EN/DIAG lines, PD4 and PD5 (pins 4, 5; low = fault) */
#define DIAG_PIN PIND
#define DIAG_PORT PORTD
#define DIAG_DDR DDRD
#define DIAG_BIT0 4u
#define PWM_DDR DDRB
#define PWM_DDR_BITS(K) _BV(PB1 + (K)) /* OC1A, OC1B */
#define UART_RX_VECT USART_RX_vect
#define UART_UDRE_VECT USART_UDRE_vect
/* 1.28 ms at 1 Mbit/s: the longest packet the Uno takes (128 bytes, board_config.h) while a tick
 * runs, or four 2-axis SYNC_WRITEs behind the one executing */
#define RX_RING 128u
#define TX_RING 16u /* a status packet waits for room in loop context (hal_uart_write) */
#endif

/* Fast PWM with TOP = 799: 16 MHz / 800 = 20 kHz.  The pin is high for OCR + 1 of 800 timer clocks,
 * so duty d (of HAL_PWM_MAX) needs OCR + 1 = round(d * 800 / 885) = (d * 926 + 512) >> 10. */
#define PWM_TOP 799u
#define PWM_SCALE_Q10 926u

/* ---- encoders: the ISR does only the edge ---------------------------------------------------- */

/* A is the higher pin bit of each pair, so (PINx >> shift) & 3 is the decoder's ab directly.
 *
 * The encoder ISRs are qdec_edge() (quadrature.h) written out in assembly, on the same table
 * (qdec_table) and state byte (qdec_t.idx).  The compiler's version saves every register it
 * touches and adds all 4 count bytes: 125 cycles per edge on the Mega, a quarter of the CPU at
 * 20,000 edges/s on each of three axes; 164 (vector to RETI) on the Uno, whose one pin-change ISR
 * runs twice back to back when both axes edge close together -- longer than the 320 cycles of the
 * two frames UDR0 holds at 1 Mbit/s, so a received byte was lost (DOR0).  By hand:
 *   - three working registers and SREG, saved in the general purpose I/O registers GPIOR0..2
 *     (1 cycle each way instead of 2 for push/pop; nothing else uses them, and the encoder ISRs
 *     never nest) and one push;
 *   - the table is aligned to its 32 bytes, so its address is the state byte | ab, no carry;
 *   - the count's upper bytes are touched only when the lower one carries (1 edge in 256).
 * One decoder step (HB_QDEC_STEP) between one save and one restore: the Mega has a vector per
 * axis, the Uno one vector for both axes and the step twice. */
#define HB_QDEC_GPIOR_OPERANDS                                                                     \
    [g0] "I"(_SFR_IO_ADDR(GPIOR0)), [g1] "I"(_SFR_IO_ADDR(GPIOR1)), [g2] "I"(_SFR_IO_ADDR(GPIOR2))

/* Saves r24, SREG, r30 and r31: the registers HB_QDEC_STEP uses. */
#define HB_QDEC_SAVE()                                                                             \
    __asm__ __volatile__("out %[g0], r24\n\t"                                                      \
                         "in r24, __SREG__\n\t"                                                    \
                         "out %[g1], r24\n\t"                                                      \
                         "out %[g2], r30\n\t"                                                      \
                         "push r31\n\t" ::HB_QDEC_GPIOR_OPERANDS)

/* Restores what HB_QDEC_SAVE saved and returns -- into the UART receive ISR when a byte waits
 * (RXC0): its vector ranks below the encoders', and with three axes moving the encoder ISRs left
 * it so few gaps that the USART's two-byte FIFO overran (6 % of a 1 kHz poll's packets lost at
 * 40 000 edges/s an axis, all of them at 60 000: docs/faults.md).  Interrupts are still off, so
 * the jump is the receive interrupt taken at once; its RETI returns to the interrupted code.
 * 4 cycles an edge when no byte waits. */
#define HB_QDEC_POP_REGS                                                                           \
    "pop r31\n\t"                                                                                  \
    "in r30, %[g2]\n\t"                                                                            \
    "in r24, %[g1]\n\t"                                                                            \
    "out __SREG__, r24\n\t"                                                                        \
    "in r24, %[g0]\n\t"
#define HB_STR_(X) #X
#define HB_STR(X) HB_STR_(X)
#define HB_QDEC_RESTORE_RETI()                                                                     \
    __asm__ __volatile__("lds r24, %[ucsra]\n\t"                                                   \
                         "sbrc r24, %[rxc]\n\t"                                                    \
                         "rjmp 1f\n\t" HB_QDEC_POP_REGS                                            \
                         "reti\n"                                                                  \
                         "1:\n\t" HB_QDEC_POP_REGS                                                 \
                         "%~jmp " HB_STR(UART_RX_VECT) "\n\t" ::HB_QDEC_GPIOR_OPERANDS,            \
                         [ucsra] "i"(_SFR_MEM_ADDR(UCSR0A)), [rxc] "I"(RXC0))

/* The encoder guard.  The INTn vectors outrank the control timer's, so edges faster than the ISRs
 * take them (a bare seed 004 motor at 24 V makes ~270 000 edges/s; one axis is taken without a
 * loss up to ~140 000, three moving together up to ~60 000 each, 35 000 while the host polls at 1
 * kHz: docs/faults.md) leave the control tick no cycle at all: it never runs, the PWM holds, and
 * as the decoder then misses edges its count may even run backwards -- a runaway.  The edges it
 * cannot take show as double changes, so the error path (cold: no cycle on a decoded edge) counts
 * them in hb_edge_burst, which the tick timer's ISR clears every period; HB_EDGE_BURST of them
 * within one period (or while that ISR is starved) and the ISR cuts the board off itself: the PWM
 * pins become inputs (the bridges' PWM inputs pulled low: braked), the encoder interrupts are
 * masked (the CPU is free again), and hb_guard_tripped tells the loop, which stops every axis
 * (ENCODER | CONTROL_LOST, hilbridge.ino).  hal_axis_restart (REBOOT) gives an axis its pins back. */
#define HB_EDGE_BURST AXIS_ENCODER_BURST
volatile uint8_t hb_edge_burst;
volatile uint8_t hb_guard_tripped;
#if defined(__AVR_ATmega2560__)
#define ENC_MASK_REG EIMSK
#define ENC_MASK_KEEP 0u /* every INTn off */
#else
#define ENC_MASK_REG PCICR
#define ENC_MASK_KEEP (0xFF & ~_BV(PCIE1))
#endif
#define PWM_DDR_ALL (PWM_DDR_BITS(0) | PWM_DDR_BITS(1) | (BOARD_AXES > 2 ? PWM_DDR_BITS(2) : 0))
/* the compare-output bits of every axis' PWM in PWM_TCCRA: one set, that bridge is driven */
#define PWM_COM_BIT(K, OCR, COM, PORT, BIT) _BV(COM) |
#define PWM_COM_ALL (BOARD_AXIS_PINS(PWM_COM_BIT) 0u)

#ifndef HB_EDGE_GUARD_OFF
#define HB_EDGE_GUARD_ASM                                                                          \
    "lds r24, %[burst]\n\t"                                                                        \
    "inc r24\n\t"                                                                                  \
    "sts %[burst], r24\n\t"                                                                        \
    "cpi r24, %[nburst]\n\t"                                                                       \
    "brlo 1f\n\t" /* the guard trips: PWM pins to inputs, encoder interrupts off, loop told */    \
    "lds r24, %[pwm_ddr]\n\t"                                                                      \
    "andi r24, %[pwm_keep]\n\t"                                                                    \
    "sts %[pwm_ddr], r24\n\t"                                                                      \
    "lds r24, %[enc_mask]\n\t"                                                                     \
    "andi r24, %[enc_keep]\n\t"                                                                    \
    "sts %[enc_mask], r24\n\t"                                                                     \
    "lds r24, %[tripped]\n\t"                                                                      \
    "ori r24, %[trip_enc]\n\t"                                                                     \
    "sts %[tripped], r24\n"
#else
/* a build without the guard (tests/test_avr_safety.py: the watchdog as the only line) */
#define HB_EDGE_GUARD_ASM
#endif

/* The error path of HB_QDEC_STEP, out of line (the step's branches reach no further, and it is
 * cold): the decoder at Z gets its error flag and error_count + 1 (saturating at 65535), and the
 * guard counts the transition and trips at HB_EDGE_BURST.  r24 and SREG only, which the ISR
 * saved (and Z, which it saved too). */
__attribute__((naked, used, noinline)) void hb_edge_error(void)
{
    __asm__ __volatile__(
        "ldi r24, 1\n\t"
        "std Z + %[err], r24\n\t"
        "ldd r24, Z + %[ec]\n\t"
        "cpi r24, 0xFF\n\t"
        "brne 2f\n\t"
        "ldd r24, Z + %[ec] + 1\n\t"
        "cpi r24, 0xFF\n\t"
        "breq 3f\n\t" /* 65535: saturated */
        "inc r24\n\t"
        "std Z + %[ec] + 1, r24\n\t"
        "ldi r24, 0xFF\n"
        "2:\n\t"
        "inc r24\n\t"
        "std Z + %[ec], r24\n"
        "3:\n\t" HB_EDGE_GUARD_ASM
        "1:\n\t"
        "ret\n\t" ::[err] "I"(offsetof(qdec_t, error)),
        [ec] "I"(offsetof(qdec_t, error_count)), [burst] "i"(&hb_edge_burst),
        [nburst] "M"(HB_EDGE_BURST), [tripped] "i"(&hb_guard_tripped), [trip_enc] "M"(HB_TRIP_ENCODER),
        [pwm_ddr] "i"(_SFR_MEM_ADDR(PWM_DDR)), [pwm_keep] "M"(0xFF & ~PWM_DDR_ALL),
        [enc_mask] "i"(_SFR_MEM_ADDR(ENC_MASK_REG)), [enc_keep] "M"(ENC_MASK_KEEP));
}

/* qdec_edge(&Q, (PIN >> shift) & 3), SHIFT the instructions that shift r24.  The state byte is
 * stored before the step is looked at: the decoder resynchronises on the new levels whatever the
 * step (quadrature.h).  A double change sets the error flag and counts in error_count
 * (saturating), never in the count; the unsynced rows map it to a step of 0; and it counts
 * towards the encoder guard's burst (above). */
#define HB_QDEC_STEP(PIN, SHIFT, Q)                                                                \
    __asm__ __volatile__(                                                                          \
        "in r24, %[pin]\n\t" SHIFT                                                                 \
        "andi r24, 3\n\t"                                                                          \
        "lds r30, %[idx]\n\t"                                                                      \
        "or r30, r24\n\t"                                                                          \
        "subi r30, lo8(-(%[tab]))\n\t"                                                             \
        "ldi r31, hi8(%[tab])\n\t"                                                                 \
        "lsl r24\n\t"                                                                              \
        "lsl r24\n\t"                                                                              \
        "sts %[idx], r24\n\t"                                                                      \
        "ld r24, Z\n\t"                                                                            \
        "cpi r24, 1\n\t"                                                                           \
        "breq 1f\n\t"    /* +1 */                                                                  \
        "brcs 9f\n\t"    /* 0 */                                                                   \
        "cpi r24, %[bad]\n\t"                                                                      \
        "breq 5f\n\t"                                                                              \
        /* -1: a byte that was 0 borrows from the next */                                          \
        "lds r24, %[c]\n\t"                                                                        \
        "subi r24, 1\n\t"                                                                          \
        "sts %[c], r24\n\t"                                                                        \
        "brcc 9f\n\t"                                                                              \
        "lds r24, %[c]+1\n\t"                                                                      \
        "subi r24, 1\n\t"                                                                          \
        "sts %[c]+1, r24\n\t"                                                                      \
        "brcc 9f\n\t"                                                                              \
        "lds r24, %[c]+2\n\t"                                                                      \
        "subi r24, 1\n\t"                                                                          \
        "sts %[c]+2, r24\n\t"                                                                      \
        "brcc 9f\n\t"                                                                              \
        "lds r24, %[c]+3\n\t"                                                                      \
        "subi r24, 1\n\t"                                                                          \
        "sts %[c]+3, r24\n\t"                                                                      \
        "rjmp 9f\n"                                                                                \
        /* +1: a byte that wraps to 0 carries into the next */                                     \
        "1:\n\t"                                                                                   \
        "lds r24, %[c]\n\t"                                                                        \
        "inc r24\n\t"                                                                              \
        "sts %[c], r24\n\t"                                                                        \
        "brne 9f\n\t"                                                                              \
        "lds r24, %[c]+1\n\t"                                                                      \
        "inc r24\n\t"                                                                              \
        "sts %[c]+1, r24\n\t"                                                                      \
        "brne 9f\n\t"                                                                              \
        "lds r24, %[c]+2\n\t"                                                                      \
        "inc r24\n\t"                                                                              \
        "sts %[c]+2, r24\n\t"                                                                      \
        "brne 9f\n\t"                                                                              \
        "lds r24, %[c]+3\n\t"                                                                      \
        "inc r24\n\t"                                                                              \
        "sts %[c]+3, r24\n\t"                                                                      \
        "rjmp 9f\n"                                                                                \
        /* undecodable: hb_edge_error (Z: the decoder) */                                          \
        "5:\n\t"                                                                                   \
        "ldi r30, lo8(%[q])\n\t"                                                                   \
        "ldi r31, hi8(%[q])\n\t"                                                                   \
        "%~call hb_edge_error\n"                                                                   \
        "9:\n\t" ::[pin] "I"(_SFR_IO_ADDR(PIN)),                                                   \
        [idx] "i"(&(Q).idx), [tab] "i"(qdec_table), [c] "i"(&(Q).count),    \
        [q] "i"(&(Q)), [bad] "M"(QDEC_BAD))

#if defined(__AVR_ATmega2560__)
#define HB_QDEC_ISR(VECT, PIN, SHIFT, Q)                                                           \
    ISR(VECT, ISR_NAKED)                                                                           \
    {                                                                                              \
        HB_QDEC_SAVE();                                                                            \
        HB_QDEC_STEP(PIN, SHIFT, Q);                                                               \
        HB_QDEC_RESTORE_RETI();                                                                    \
    }

HB_QDEC_ISR(INT0_vect, PIND, "", hb_fw.axis[0].qdec)
ISR(INT1_vect, ISR_ALIASOF(INT0_vect));
HB_QDEC_ISR(INT2_vect, PIND, "lsr r24\n\tlsr r24\n\t", hb_fw.axis[1].qdec)
ISR(INT3_vect, ISR_ALIASOF(INT2_vect));
HB_QDEC_ISR(INT4_vect, PINE, "swap r24\n\t", hb_fw.axis[2].qdec)
ISR(INT5_vect, ISR_ALIASOF(INT4_vect));
#else
/* One pin-change vector for both axes: the axis whose levels did not change decodes a zero step.
 * Each step reads PINC itself (1 cycle, where keeping one read would cost a register's save): the
 * hardware cleared PCIF1 on entry, so a change after either read sets it again and is decoded on
 * the next run. */
ISR(PCINT1_vect, ISR_NAKED)
{
    HB_QDEC_SAVE();
    HB_QDEC_STEP(PINC, "", hb_fw.axis[0].qdec);
    HB_QDEC_STEP(PINC, "lsr r24\n\tlsr r24\n\t", hb_fw.axis[1].qdec);
    HB_QDEC_RESTORE_RETI();
}
#endif

/* ---- control tick ---------------------------------------------------------------------------- */

static volatile uint8_t tick_pending;
uint16_t hb_ticks_late; /* tick periods run late (the loop overran 1 ms): hb_control_tick */

#if defined(__AVR_ATmega2560__)
ISR(TIMER5_COMPA_vect)
#else
ISR(TIMER2_COMPA_vect)
#endif
{
    uint8_t n = tick_pending;
    if (n != 0xFFu)
        tick_pending = ++n;
    hb_edge_burst = 0; /* the encoder guard's window: one period */
    /* The late guard: the loop has not run a tick for HB_LATE_PERIODS periods and a bridge is
     * driven -- whatever holds the loop (a flood on the link, interrupts, a hang), the PWM it
     * wrote last is not held longer: the PWM pins become inputs (braked) and the loop, when it
     * runs again, stops every axis (CONTROL_LOST).  The encoders keep counting. */
    if (n > HB_LATE_PERIODS && (PWM_TCCRA & PWM_COM_ALL) != 0u) {
        PWM_DDR &= (uint8_t)~PWM_DDR_ALL;
        hb_guard_tripped |= HB_TRIP_LATE;
    }
}

bool hal_avr_tick_due(void)
{
    return tick_pending != 0u;
}

uint8_t hal_avr_ticks_take(void)
{
    cli();
    uint8_t n = tick_pending;
    tick_pending = 0;
    sei();
    if (n > 1u)
        hb_ticks_late += (uint16_t)(n - 1u);
    return n;
}

/* ---- UART: the Dynamixel link ---------------------------------------------------------------- */

static volatile uint8_t rx_buf[RX_RING], tx_buf[TX_RING];
/* free-running, mod 65536; 16 bits, so the loop reads rx_head and writes rx_tail atomically */
static volatile uint16_t rx_head, rx_tail;
static volatile uint8_t tx_head, tx_tail; /* free-running, mod 256 */
static bool tx_used;  /* a byte was sent since the last baud change: TXC is meaningful */
/* a status waits for its Return Delay Time (the timer's compare C lets it go: Mega only) */
static volatile bool tx_held;
/* Received bytes lost: the ring was full (the loop did not drain it in time), or the USART lost
 * one (DOR0: this interrupt came after two more bytes).  The packet they belonged to fails its
 * CRC and is dropped whole; the slave resynchronises on the next header (dxl_slave.h). */
uint16_t hb_rx_overruns;

ISR(UART_RX_VECT)
{
    bool usart_lost = (UCSR0A & _BV(DOR0)) != 0; /* valid until UDR0 is read */
    uint8_t b = UDR0;
    if (usart_lost)
        hb_rx_overruns++;
    if ((uint16_t)(rx_head - rx_tail) == RX_RING) {
        hb_rx_overruns++;
        return;
    }
    rx_buf[rx_head % RX_RING] = b;
    rx_head++;
}

ISR(UART_UDRE_VECT)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail % TX_RING];
    tx_tail++;
    UCSR0A = (uint8_t)((UCSR0A & _BV(U2X0)) | _BV(TXC0)); /* TXC: set again when this byte is out */
}

int16_t hal_avr_rx_take(void)
{
    int16_t b = -1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (rx_tail != rx_head) {
            b = rx_buf[rx_tail % RX_RING];
            rx_tail++;
        }
    }
    return b;
}

uint16_t hal_uart_rx_overruns(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        n = hb_rx_overruns;
    }
    return n;
}

void hal_uart_write(const uint8_t *data, uint16_t len)
{
    for (uint16_t k = 0; k < len; k++) {
        uint8_t tail = tx_tail;
        while ((uint8_t)(tx_head - tx_tail) == TX_RING) {
            /* the ring drains by interrupt; a long status packet waits here (loop context), the
             * watchdog fed while bytes go out (a byte is 1 ms at 9600 bit/s), not if they stop */
            if (tx_tail != tail) {
                tail = tx_tail;
                wdt_reset();
            }
        }
        tx_buf[tx_head % TX_RING] = data[k];
        tx_head++;
        if (!tx_held)
            UCSR0B |= _BV(UDRIE0);
    }
    if (len)
        tx_used = true;
}

/* Return Delay Time (hal.h): the reply is held until Timer5 (1 kHz, 4 us a count, TOP 249) has
 * counted us / 4 further, when compare C lets it go; at most 508 us, within one period.  Only
 * the first status of a burst waits (the ring is not empty for the others), and none while an
 * earlier reply is still going out.  The Uno (Timer2 has no third compare) answers at once. */
void hal_uart_reply_delay_us(uint32_t us)
{
#if defined(__AVR_ATmega2560__)
    uint8_t counts = (uint8_t)(us > 996u ? 249u : us / 4u);
    if (counts == 0u || tx_head != tx_tail)
        return;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        uint16_t at = TCNT5 + counts;
        OCR5C = at > 249u ? at - 250u : at;
        TIFR5 = _BV(OCF5C);
        TIMSK5 |= _BV(OCIE5C);
        tx_held = true;
    }
#else
    (void)us;
#endif
}

#if defined(__AVR_ATmega2560__)
ISR(TIMER5_COMPC_vect)
{
    TIMSK5 &= (uint8_t)~_BV(OCIE5C);
    tx_held = false;
    if (tx_head != tx_tail)
        UCSR0B |= _BV(UDRIE0);
}
#endif

void hal_uart_set_baud(uint32_t baud)
{
    if (baud == 0)
        return;
    /* the status packet of the Baud Rate write goes out at the old rate first */
    uint8_t tail = tx_tail;
    while (tx_tail != tx_head || (tx_used && !(UCSR0A & _BV(TXC0)))) {
        if (tx_tail != tail) { /* (as hal_uart_write) */
            tail = tx_tail;
            wdt_reset();
        }
    }
    /* U2X: bit time = 8 (UBRR + 1) clocks; 1 and 2 Mbit/s are exact at 16 MHz, 57600 is -0.8 %.
     * Rates above 2 Mbit/s are beyond this UART: they run at 2 Mbit/s. */
    uint32_t ubrr = (F_CPU / 4u / baud + 1u) / 2u;
    UBRR0 = (uint16_t)(ubrr > 0u ? ubrr - 1u : 0u);
    UCSR0A = _BV(U2X0) | _BV(TXC0);
    tx_used = false;
}

/* ---- PWM + direction to the H-bridge --------------------------------------------------------- */

/* A case per axis with its registers as constants, not tables of their addresses: SBI/CBI on the
 * DIR port and STS to OCR and TCCRA, where loading each pointer from RAM and storing through it
 * cost ~30 cycles more per call (once per axis per tick). */
void hal_pwm_write(uint8_t axis, int16_t duty)
{
    bool reverse = duty < 0;
    /* negated unsigned: -32768 is a magnitude too (full duty), not an overflow */
    uint16_t mag = reverse ? (uint16_t)(0u - (uint16_t)duty) : (uint16_t)duty;
    if (mag > HAL_PWM_MAX)
        mag = HAL_PWM_MAX;
    /* OCR + 1 = (mag * 926 + 512) >> 10 = mag - ((mag * 49 + 255) >> 9) (926 = 1024 - 2 * 49;
     * checked for every mag in 1..885): 16-bit arithmetic, ~80 cycles less than in 32 bits */
    uint16_t ocr = (uint16_t)(mag - ((mag * ((1024u - PWM_SCALE_Q10) / 2u) + 255u) >> 9) - 1u);
    switch (axis) {
#define PWM_AXIS(K, OCR, COM, PORT, BIT)                                                           \
    case K:                                                                                        \
        if (K >= HB_AXES)                                                                          \
            break;                                                                                 \
        if (reverse)                                                                               \
            PORT |= _BV(BIT);                                                                      \
        else                                                                                       \
            PORT &= (uint8_t)~_BV(BIT);                                                            \
        if (mag == 0) {                                                                            \
            /* output off: fast PWM would still give a 1-clock pulse per period at OCR = 0 */      \
            PWM_TCCRA &= (uint8_t)~_BV(COM);                                                       \
        } else {                                                                                   \
            OCR = ocr;                                                                             \
            PWM_TCCRA |= _BV(COM);                                                                 \
        }                                                                                          \
        break;
        BOARD_AXIS_PINS(PWM_AXIS)
#undef PWM_AXIS
    }
}

/* ---- current and supply sense: every channel once a control period -------------------------- */

/* A round of conversions late in every period, started by the control timer's compare B: the
 * supply, then the current sense of each axis (ADC channel = axis), each result taken and the
 * next conversion started by the ADC's interrupt.  At 250 kHz (16 MHz / 64) a conversion takes
 * 13 ADC clocks, 52 us, and samples 1.5 clocks (6 us) after its start: with the round starting
 * at SENSE_START_COUNT (786 us into the period) the currents are sampled at 844, 896 and 948 us
 * and the round ends at 994 us, before the next tick reads them.  So the current loop measures
 * the current the last tick's PWM (written 200..700 us into the period, by the modes and axes
 * ticked) has settled to, late in the period as the native board samples its plant at the tick;
 * the round robin of one conversion per tick it replaces gave each current once every 4 ms.
 * 250 kHz is above the datasheet's 200 kHz for the full 10 bits (accuracy drops by about half an
 * LSB there); 125 kHz would need 416 us for the round, more than a 3-axis Current-based
 * Position tick leaves after its PWM write. */
#define ADC_PRESCALER (_BV(ADPS2) | _BV(ADPS1)) /* 16 MHz / 64 = 250 kHz */
/* the timer counts 4 us (250 kHz) from 0 at the tick to 249: 196 = 786 us */
#define SENSE_START_COUNT 196u
#define SENSE_STEPS (1u + CS_CHANNELS) /* the supply, then the currents */

/* the last conversion of each step of the round (0..1023): [0] the supply, [1 + k] axis k's
 * current; scaled when read (hal_current_read_mA, ...), the ISR only stores them */
static volatile uint16_t sense_adc[SENSE_STEPS];
#if CS_CHANNELS > 0
#define CS_DIR_BIT(K, OCR, COM, PORT, BIT) _BV(BIT),
static const uint8_t cs_dir_bit[BOARD_AXES] = {BOARD_AXIS_PINS(CS_DIR_BIT)};
#undef CS_DIR_BIT
#endif
/* the step of the round under way; the rounds completed (hal_current_rounds) */
static volatile uint8_t adc_step, sense_rounds;
#if TEMP_CHANNELS > 0
/* After the currents (so they are sampled when they were), one temperature sense a round, the
 * axes in turn: each read every 3 ms, the conversion ending 46 us into the next period (the
 * temperature of a winding moves in seconds). */
static volatile uint16_t temp_adc[TEMP_CHANNELS];
static uint8_t temp_axis;
#endif

static void adc_start(uint8_t channel)
{
    ADMUX = (uint8_t)(_BV(REFS0) | channel); /* AVcc (5 V) reference */
    ADCSRA |= _BV(ADSC);
}

#if defined(__AVR_ATmega2560__)
ISR(TIMER5_COMPB_vect)
#else
ISR(TIMER2_COMPB_vect)
#endif
{
    adc_step = 0;
    adc_start(VIN_CHANNEL);
}

ISR(ADC_vect)
{
    uint8_t k = adc_step;
    uint16_t v = ADC; /* 0..1023 = 0..5 V */
    adc_step = (uint8_t)(k + 1u);
    if (k < SENSE_STEPS) {
        sense_adc[k] = v;
        if (k + 1u < SENSE_STEPS) {
            adc_start(k); /* axis k's current */
            return;
        }
        sense_rounds++;
#if TEMP_CHANNELS > 0
        adc_start((uint8_t)(TEMP_CHANNEL0 + temp_axis));
#endif
        return;
    }
#if TEMP_CHANNELS > 0
    temp_adc[temp_axis] = v;
    temp_axis = (uint8_t)(temp_axis + 1u == TEMP_CHANNELS ? 0u : temp_axis + 1u);
#endif
}

uint8_t hal_current_rounds(void)
{
    return sense_rounds; /* (one byte: read whole) */
}

/* What a conversion stands for, to the nearest unit. The ADC truncates (adc counts an input in
 * [adc, adc + 1) steps), so the middle of its step: round((adc + 1/2) * k / 1024), where floor
 * would read half a step and half a unit low (24.0 V read 23.9); a 0 stays 0 (no current is no
 * current). With k64 = 64 k that is adc * (k64 >> 16) + the upper half of adc * (k64 & 0xFFFF) +
 * k64 / 2 + 2^15: a 16 x 16 multiply and no shifts of a 32-bit sum, mod 65536 as the 16-bit
 * results take it (checked against the exact expression for every adc, every k below 200 000
 * and k up to 2^23 in steps of 97) */
static uint16_t adc_scale_q10(uint16_t adc, uint32_t k)
{
    if (adc == 0)
        return 0;
    uint32_t k64 = k << 6;
    uint32_t low = (uint32_t)adc * (uint16_t)k64 + (k64 >> 1) + 0x8000u;
    return (uint16_t)((uint16_t)(adc * (uint16_t)(k64 >> 16)) + (uint16_t)(low >> 16));
}

/* A conversion the ISR stores, read whole (two bytes: the ISR may come between them). */
static uint16_t adc_take(volatile uint16_t *v)
{
    uint16_t x;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        x = *v;
    }
    return x;
}

int16_t hal_current_read_mA(uint8_t axis)
{
#if CS_CHANNELS > 0
    if (axis >= HB_AXES)
        return 0;
    /* mA = (adc + 1/2) * 5000 mV / 1024 / (mV per A) * 1000, at most 32.767 A (a floating
     * input near 5 V must not read as a negative current) */
    uint16_t abs_mA = adc_scale_q10(adc_take(&sense_adc[1u + axis]), 5000000ul / HB_CS_MV_PER_A);
    int16_t mA = abs_mA > INT16_MAX ? INT16_MAX : (int16_t)abs_mA;
    /* the sense output gives |I|; the bridge's direction gives the sign: IN of the one port, not
     * a pointer from a table */
    return (CS_DIR_PORT & cs_dir_bit[axis]) ? (int16_t)-mA : mA;
#else
    (void)axis;
    return 0; /* no current sense wired */
#endif
}

uint16_t hal_input_voltage_read_dV(void)
{
    /* dV = (adc + 1/2) * 5000 mV / 1024 * divider / 100 */
    return adc_scale_q10(adc_take(&sense_adc[0]), 50u * HB_VIN_DIVIDER);
}

int16_t hal_temperature_read_C(uint8_t axis)
{
#if TEMP_CHANNELS > 0
    if (axis >= TEMP_CHANNELS)
        return 0;
    /* degrees C = mV / HB_TEMP_MV_PER_C = (adc + 1/2) * 5000 / 1024 / 10 */
    return (int16_t)adc_scale_q10(adc_take(&temp_adc[axis]), 5000u / HB_TEMP_MV_PER_C);
#else
    (void)axis;
    return 0; /* no temperature sense wired */
#endif
}

/* ---- the bridges' fault lines ---------------------------------------------------------------- */

uint8_t hal_bridge_fault(uint8_t axis)
{
    if (axis >= HB_AXES)
        return 0;
    return (DIAG_PIN & _BV(DIAG_BIT0 + axis)) ? 0u : 1u; /* open drain, pulled up: low = fault */
}

/* The firmware's EEPROM layout (hal.h, fw.c) within the part's EEPROM: 4 KB on the Mega, 1 KB on
 * the Uno (E2END: its last address). */
typedef char hb_eeprom_fits_the_part[HAL_EEPROM_SIZE <= E2END + 1ul ? 1 : -1];

/* ---- EEPROM ----------------------------------------------------------------------------------
 * A byte takes 3.4 ms to program (datasheet 8.4), and eeprom_update_byte waits for the one before:
 * a slot save (69 bytes, control_table.h) held the loop, and so the control tick, for up to a
 * quarter of a second.  On the Mega the EEPROM is mirrored in RAM instead (ee_image: what it
 * reads once every queued write is programmed): reads come from the mirror, a write changes the
 * mirror and queues the address of each byte it changed (once: a queued address takes the newest
 * value when its turn comes), and the EEPROM-ready interrupt programs them one per programming
 * time.  So a save of unchanged bytes queues nothing (a FACTORY_RESET repeated, a slot saved
 * again), a read never waits, and interrupts are off only for a count's or a bit's update, never
 * long enough to cost a received byte.  A burst of more changed bytes than the queue holds waits
 * in the loop for room (three blank slots fit).  The Uno (2 KB of RAM, no room for a mirror, and
 * its flash full) writes in place, as eeprom_update_byte does. */
#if defined(__AVR_ATmega2560__)
#define EE_QUEUE 240u /* every axis' slot (3 x 69 bytes), the next write's bytes beside */
static uint8_t ee_image[HAL_EEPROM_SIZE];
static uint8_t ee_pending[HAL_EEPROM_SIZE / 8u]; /* bit a: address a is queued */
static uint16_t ee_addr[EE_QUEUE];               /* a ring from ee_head */
/* the ISR takes from ee_head, the loop appends at ee_tail (its own) */
static volatile uint8_t ee_head, ee_len;
static uint8_t ee_tail;

static uint8_t ee_wrap(uint8_t i)
{
    return (uint8_t)(i + 1u == EE_QUEUE ? 0u : i + 1u); /* (no division: ~200 cycles on AVR) */
}

/* Program the next queued address whose cell differs from the mirror; with none left, stop the
 * ready interrupt (it fires for as long as the EEPROM is idle).  Called with the ready interrupt
 * off (from the loop when the queue was idle, or from the ready ISR), so only one caller is ever
 * in here, with interrupts on; the loop's append, the queue's other writer, cannot run meanwhile. */
static void ee_next(void)
{
    while (ee_len != 0u) {
        uint16_t a = ee_addr[ee_head];
        ee_head = ee_wrap(ee_head);
        ee_len--;
        ee_pending[a >> 3] &= (uint8_t)~(1u << (a & 7u));
        uint8_t d = ee_image[a];
        EEAR = a;
        EECR |= _BV(EERE);
        if (EEDR != d) {
            EEDR = d;
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
            {
                EECR |= _BV(EEMPE); /* then EEPE within 4 cycles */
                EECR |= _BV(EEPE);
            }
            EECR |= _BV(EERIE);
            return;
        }
    }
    EECR &= (uint8_t)~_BV(EERIE);
}

/* The ready interrupt is off while the ISR scans, so it cannot nest, and the UART's receive ISR
 * nests instead of waiting (the USART holds two bytes: 20 us at 1 Mbit/s). */
ISR(EE_READY_vect)
{
    EECR &= (uint8_t)~_BV(EERIE);
    sei();
    ee_next();
}

/* The mirror from the cells, at power-up (before anything is queued: ~1 ms). */
static void ee_load(void)
{
    for (uint16_t a = 0; a < HAL_EEPROM_SIZE; a++)
        ee_image[a] = eeprom_read_byte((const uint8_t *)a);
}

void hal_eeprom_read(uint16_t addr, uint8_t *data, uint16_t len)
{
    for (uint16_t k = 0; k < len; k++) {
        uint32_t a = (uint32_t)addr + k;
        data[k] = a < HAL_EEPROM_SIZE ? ee_image[a] : 0xFFu;
    }
}

void hal_eeprom_write(uint16_t addr, const uint8_t *data, uint16_t len)
{
    for (uint16_t k = 0; k < len; k++) {
        uint32_t a = (uint32_t)addr + k;
        if (a >= HAL_EEPROM_SIZE || ee_image[a] == data[k])
            continue;
        uint8_t bit = (uint8_t)(1u << (a & 7u));
        bool queued, idle = false;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
        {
            ee_image[a] = data[k]; /* the ISR programs what the mirror holds when a's turn comes */
            queued = (ee_pending[a >> 3] & bit) != 0u;
        }
        if (queued)
            continue;
        while (ee_len == EE_QUEUE) {
            wdt_reset(); /* the queue drains one byte per 3.4 ms programming time */
        }
        ee_addr[ee_tail] = (uint16_t)a; /* beyond ee_len: the ISR does not look here yet */
        ee_tail = ee_wrap(ee_tail);
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
        {
            ee_pending[a >> 3] |= bit;
            ee_len++;
            idle = (EECR & _BV(EERIE)) == 0u;
        }
        if (idle)
            ee_next(); /* nothing being programmed: start it here (simavr raises the ready
                        * interrupt only when a write completes, not while the EEPROM idles) */
    }
}

#else /* ATmega328P */

void hal_eeprom_read(uint16_t addr, uint8_t *data, uint16_t len)
{
    for (uint16_t k = 0; k < len; k++) {
        uint32_t a = (uint32_t)addr + k;
        data[k] = a < HAL_EEPROM_SIZE ? eeprom_read_byte((const uint8_t *)(uint16_t)a) : 0xFFu;
    }
}

void hal_eeprom_write(uint16_t addr, const uint8_t *data, uint16_t len)
{
    for (uint16_t k = 0; k < len; k++) {
        uint32_t a = (uint32_t)addr + k;
        if (a < HAL_EEPROM_SIZE) {
            wdt_reset(); /* each changed byte holds the loop 3.4 ms */
            eeprom_update_byte((uint8_t *)(uint16_t)a, data[k]);
        }
    }
}
#endif

/* ---- set-up ---------------------------------------------------------------------------------- */

void hal_avr_init(void)
{
    /* H-bridge: DIR low, compare outputs off (pins low) until the first non-zero duty */
#define DIR_LOW(K, OCR, COM, PORT, BIT)                                                            \
    if (K < HB_AXES)                                                                               \
        PORT &= (uint8_t)~_BV(BIT);
    BOARD_AXIS_PINS(DIR_LOW)
#undef DIR_LOW
#if defined(__AVR_ATmega2560__)
    DDRA |= _BV(PA0) | _BV(PA1) | _BV(PA2);
    PORTH &= (uint8_t)~(_BV(PH3) | _BV(PH4) | _BV(PH5));
    DDRH |= _BV(PH3) | _BV(PH4) | _BV(PH5);
    TCCR4A = _BV(WGM41);                           /* mode 14: fast PWM, TOP = ICR4 */
    TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS40);  /* no prescaler */
    /* encoder inputs with pull-ups (open-collector encoders) */
    DDRD &= (uint8_t)~0x0Fu;
    PORTD |= 0x0Fu;
    DDRE &= (uint8_t)~(_BV(PE4) | _BV(PE5));
    PORTE |= _BV(PE4) | _BV(PE5);
#else
    DDRD |= _BV(PD7);
    DDRB |= _BV(PB0);
    PORTB &= (uint8_t)~(_BV(PB1) | _BV(PB2));
    DDRB |= _BV(PB1) | _BV(PB2);
    TCCR1A = _BV(WGM11);
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS10);
    DDRC &= (uint8_t)~0x0Fu;
    PORTC |= 0x0Fu;
#endif
    PWM_TOP_REG = PWM_TOP;
    /* the bridges' fault lines: inputs with pull-ups (open drain on the bridge) */
    for (uint8_t k = 0; k < HB_AXES; k++) {
        DIAG_DDR &= (uint8_t)~_BV(DIAG_BIT0 + k);
        DIAG_PORT |= (uint8_t)_BV(DIAG_BIT0 + k);
    }
    /* UART 8N1, receive interrupt; the rate is set by fw_init through hal_uart_set_baud */
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    /* ADC at 250 kHz, its interrupt taking each conversion of a round (the sense section) */
    ADCSRA = _BV(ADEN) | _BV(ADIE) | ADC_PRESCALER;
    adc_step = 0; /* a first round at once: the supply's reading for fw_init */
    adc_start(VIN_CHANNEL);
#if defined(__AVR_ATmega2560__)
    ee_load();
#endif
}

/* ---- the watchdog, the reset cause, an axis back in service -------------------------------- */

/* MCUSR as the last reset left it, taken before anything runs (avr-libc's recipe, .init3: the
 * watchdog stays on after its reset, at 16 ms, and would reset the board again during start-up);
 * .noinit: the C runtime clears .bss after .init3. */
static uint8_t hb_mcusr __attribute__((section(".noinit")));
void hb_reset_flags(void) __attribute__((naked, used, section(".init3")));
void hb_reset_flags(void)
{
    hb_mcusr = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

uint8_t hal_reset_cause(void)
{
    if (hb_mcusr & _BV(WDRF))
        return HAL_RESET_WATCHDOG;
    if ((hb_mcusr & _BV(BORF)) && !(hb_mcusr & _BV(PORF)))
        return HAL_RESET_BROWN_OUT;
    return HAL_RESET_POWER_ON;
}

static bool hb_started; /* hal_avr_start ran: the encoder interrupts are configured */

void hal_axis_restart(uint8_t axis)
{
    if (!hb_started || axis >= HB_AXES)
        return; /* (power-up: hal_avr_start arms every axis) */
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
#if defined(__AVR_ATmega2560__)
        uint8_t ints = (uint8_t)(3u << (2u * axis)); /* INT2k (B), INT2k+1 (A) */
        EIFR = ints;
        EIMSK |= ints;
#else
        PCIFR = _BV(PCIF1); /* one vector for both axes */
        PCICR |= _BV(PCIE1);
#endif
        PWM_DDR |= PWM_DDR_BITS(axis);
    }
}

void hal_avr_start(void)
{
#if defined(__AVR_ATmega2560__)
    EICRA = _BV(ISC30) | _BV(ISC20) | _BV(ISC10) | _BV(ISC00); /* any edge */
    EICRB = _BV(ISC50) | _BV(ISC40);
    EIFR = 0x3Fu;
    EIMSK = 0x3Fu;
    TCCR5A = 0;
    TCCR5B = _BV(WGM52) | _BV(CS51) | _BV(CS50); /* CTC, 16 MHz / 64 = 250 kHz */
    OCR5A = 249u;                                 /* 250 counts: 1 kHz */
    OCR5B = SENSE_START_COUNT;                    /* the sense round, late in the period */
    TIMSK5 = _BV(OCIE5A) | _BV(OCIE5B);
#else
    PCIFR = _BV(PCIF1);
    PCMSK1 = 0x0Fu;
    PCICR |= _BV(PCIE1);
    TCCR2A = _BV(WGM21);  /* CTC */
    TCCR2B = _BV(CS22);   /* 16 MHz / 64 = 250 kHz */
    OCR2A = 249u;
    OCR2B = SENSE_START_COUNT;
    TIMSK2 = _BV(OCIE2A) | _BV(OCIE2B);
#endif
    hb_started = true;
    /* The last line: a tick that stops (hb_control_tick feeds it; the loop's long waits too,
     * while they progress) resets the board within 32 ms; it comes back with torque off and
     * CONTROL_LOST set (fw_init). */
    wdt_enable(WDTO_30MS);
}
