/* harness.c -- the avr tier's board: simavr + the native tier's plant; see harness.h. */
#define _GNU_SOURCE /* ppoll */
#include "harness.h"

#include "faults.h"
#include "pty_io.h"

#include <errno.h>
#include <fcntl.h>
#include <gelf.h>
#include <libelf.h>
#include <math.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_adc.h>
#include <simavr/avr_extint.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/avr_eeprom.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>

/* Data-space addresses the two chips share (iom2560.h, iom328p.h) */
#define R_SPL 0x5Du
#define R_SPH 0x5Eu
#define R_UCSR0A 0xC0u
#define R_UCSR0B 0xC1u
#define R_UCSR0C 0xC2u
#define R_UBRR0L 0xC4u
#define R_UDR0 0xC6u
#define U2X0_BIT 0x02u
#define UCSZ02_BIT 0x04u /* UCSR0B */
#define UPM01_BIT 0x20u  /* UCSR0C: parity on */
#define USBS0_BIT 0x08u  /* UCSR0C: 2 stop bits */
#define STACK_PAINT 0xA5u

/* A board's wiring as firmware/arduino/hal_avr.h makes it, and what its chip needs here. */
typedef struct {
    const char *mcu;
    uint32_t axes;
    uint8_t r_tccra, r_icrl;          /* the PWM timer: control register A, TOP (ICRn) */
    uint8_t r_ocrl[HB_AVR_MAX_AXES];  /* axis k's compare register ... */
    uint8_t com_bit[HB_AVR_MAX_AXES]; /* ... and its compare-output bit in TCCRnA */
    uint8_t r_dir_port[HB_AVR_MAX_AXES], dir_bit[HB_AVR_MAX_AXES];
    uint16_t r_pwm_ddr;               /* the PWM pins' direction register: an input is low */
    uint8_t pwm_ddr_bit[HB_AVR_MAX_AXES];
    char enc_port[HB_AVR_MAX_AXES];
    uint8_t enc_a_pin[HB_AVR_MAX_AXES], enc_b_pin[HB_AVR_MAX_AXES];
    uint32_t cs_axes; /* axes with a current-sense input (ADC channel = axis) */
    uint32_t vin_adc; /* the supply divider's ADC channel */
    uint32_t temp_adc0, temp_axes; /* the temperature senses' first ADC channel, how many */
    char diag_port;   /* the bridges' EN/DIAG lines (low = fault) */
    uint8_t diag_pin[HB_AVR_MAX_AXES];
    uint32_t vectors_end; /* vectors x 4 bytes: a PC below this is an interrupt entry */
} board_map_t;

static const board_map_t mega_map = {
    .mcu = "atmega2560", .axes = 3,
    .r_tccra = 0xA0u, .r_icrl = 0xA6u,                     /* TCCR4A, ICR4 */
    .r_ocrl = {0xA8u, 0xAAu, 0xACu},                       /* OCR4A/B/C: pins 6, 7, 8 */
    .com_bit = {0x80u, 0x20u, 0x08u},                      /* COM4A1/B1/C1 */
    .r_dir_port = {0x22u, 0x22u, 0x22u}, .dir_bit = {0x01u, 0x02u, 0x04u}, /* PA0..PA2 */
    .r_pwm_ddr = 0x101u, .pwm_ddr_bit = {0x08u, 0x10u, 0x20u},              /* DDRH: PH3..PH5 */
    .enc_port = {'D', 'D', 'E'},
    .enc_a_pin = {1, 3, 5}, /* PD1 (20), PD3 (18), PE5 (3) */
    .enc_b_pin = {0, 2, 4}, /* PD0 (21), PD2 (19), PE4 (2) */
    .cs_axes = 3, .vin_adc = 3, /* A0..A2, A3 */
    .temp_adc0 = 4, .temp_axes = 3, /* A4..A6 */
    .diag_port = 'C', .diag_pin = {0, 1, 2}, /* PC0..PC2 (37, 36, 35) */
    .vectors_end = 57u * 4u,
};

static const board_map_t uno_map = {
    .mcu = "atmega328p", .axes = 2,
    .r_tccra = 0x80u, .r_icrl = 0x86u,                     /* TCCR1A, ICR1 */
    .r_ocrl = {0x88u, 0x8Au},                              /* OCR1A/B: pins 9, 10 */
    .com_bit = {0x80u, 0x20u},                             /* COM1A1/B1 */
    .r_dir_port = {0x2Bu, 0x25u}, .dir_bit = {0x80u, 0x01u}, /* PD7 (7), PB0 (8) */
    .r_pwm_ddr = 0x24u, .pwm_ddr_bit = {0x02u, 0x04u},                   /* DDRB: PB1, PB2 */
    .enc_port = {'C', 'C'},
    .enc_a_pin = {1, 3}, /* PC1 (A1), PC3 (A3) */
    .enc_b_pin = {0, 2}, /* PC0 (A0), PC2 (A2) */
    .cs_axes = 0, .vin_adc = 4, /* no current sense; A4 */
    .temp_adc0 = 0, .temp_axes = 0, /* no temperature sense */
    .diag_port = 'D', .diag_pin = {4, 5}, /* PD4, PD5 */
    .vectors_end = 26u * 4u,
};

#define CS_MV_PER_A 140.0  /* hal_avr.h HB_CS_MV_PER_A */
#define VIN_DIVIDER 11.0   /* hal_avr.h HB_VIN_DIVIDER */
#define TEMP_MV_PER_C 10.0 /* hal_avr.h HB_TEMP_MV_PER_C */
#define AMBIENT_C 25.0
/* the board's logic regulator: below this the MCU is held in reset (as board.c) */
#define BROWN_OUT_V 6.0
#define BROWN_OUT_HYSTERESIS_V 0.5
#define R_MCUSR 0x54u      /* the reset flags (both chips) */
#define MCUSR_BORF 0x04u
#define NOISE_PULSE_CYCLES 16u /* a noise spike: both channels flipped for 1 us */

/* An analog pin at v_mV as simavr takes it. simavr converts floor(mV * 1023 / Vref); the chip's
 * datasheet conversion is floor(Vin * 1024 / Vref), which the firmware's scaling assumes (at
 * 48 V the difference is a tenth of a volt): the pin is raised at 1024/1023 of its voltage, in
 * whole mV (+-0.5 mV). */
static void raise_analog_mV(avr_irq_t *pin, double v_mV)
{
    avr_raise_irq(pin, (uint32_t)lround(v_mV * 1024.0 / 1023.0));
}
#define BOOT_S 0.05        /* run from reset before the board counts as powered on */

#define EDGE_CAP 8192u
#define RX_CAP 8192u
#define TX_CAP 65536u

typedef struct {
    avr_cycle_count_t cycle;
    int64_t count; /* the encoder position from this cycle on */
} edge_t;

typedef struct {
    int64_t pin_count;   /* position whose A/B levels are on the pins (after scheduled edges) */
    uint8_t pin_ab;      /* levels on the pins now */
    edge_t edge[EDGE_CAP];
    uint32_t edge_head, edge_len;
    uint64_t edges;
    double voltage_V;
    int32_t duty;
    int driven;          /* encoder_drive: pins follow drive_pos instead of the plant */
    double drive_pos, drive_rate;
    avr_irq_t *pin_a, *pin_b;
    uint8_t dead_mask, dead_ab; /* a dead channel (faults.h) and the level it is stuck at */
    avr_cycle_count_t pulse_at; /* a noise pulse's flip (then its end), 0: none */
    int pulse_on;
    plant_thermal_t thermal;
    double i2_sum;       /* of the steps since the thermal model's last step */
    double current_A;    /* the reading the current sense gives (held by a stuck fault) */
    avr_irq_t *diag;
} axis_t;

typedef struct {
    uint32_t addr;
    hb_avr_probe_stats_t st;
} probe_t;

struct hb_avr {
    avr_t *avr;
    const board_map_t *map;
    elf_firmware_t fw;
    /* the ELF as it was when loaded: symbols come from the image the CPU runs, even if a build
     * replaces the file meanwhile */
    char *elf_image;
    size_t elf_size;
    uint32_t n_axes;
    double v_supply_V;
    uint32_t cycles_per_step;
    uint64_t steps;
    axis_t ax[HB_AVR_MAX_AXES];
    plant_t plant[HB_AVR_MAX_AXES]; /* one array: the arm plant steps them together */
    arm_plant_t *arm;               /* the axes coupled through an arm, or NULL */
    avr_uart_t *uart;
    avr_io_read_t udr_read;        /* simavr's own read of UDR0, and its parameter */
    void *udr_read_param;
    avr_irq_t *adc[HB_AVR_MAX_AXES + 1];
    uint8_t rx[RX_CAP];
    uint32_t rx_head, rx_len;
    uint64_t rx_overruns;          /* bytes the USART lost: both of UDR0's FIFO places unread */
    uint32_t stack_bottom;         /* _end: the stack may grow down to here */
    uint8_t tx[TX_CAP];
    uint32_t tx_head, tx_len, tx_lost;
    /* cycle probes */
    probe_t probe[HB_AVR_MAX_PROBES];
    uint32_t n_probes;
    int active;                    /* probe slot being measured, -1 none */
    avr_cycle_count_t p_start, p_nested, p_nest_start;
    uint16_t p_sp, p_nest_sp, p_sp_low;
    int p_in_nested;
    int dead;
    uint64_t cycle0;     /* the cycle at which boot ended: board time 0 */
    void (*cpu_run)(avr_t *avr); /* simavr's run callback (the watchdog swaps it to reset) */
    uint32_t resets;     /* the CPU's own resets (its watchdog) since power-on */
    sim_faults_t faults;
    double rx_ready[RX_CAP]; /* when each queued byte may start on the wire, s */
    double rx_last_ready;
    double tx_ready[TX_CAP]; /* when each sent byte is readable, s (a delay fault) */
    double v_nominal_V;
    int in_reset;        /* browned out: the CPU held in reset */
    uint32_t brownouts;
    uint32_t steps_per_ms, step_in_ms;
    avr_irq_t *temp[HB_AVR_MAX_AXES];
};

/* Board time, s: since the end of boot (as hb_avr_time_s at a step boundary), to the cycle. */
static double board_s(const hb_avr_t *b)
{
    return (double)(b->avr->cycle - b->cycle0) / HB_AVR_F_CPU;
}

static avr_cycle_count_t cycle_at(const hb_avr_t *b, double t_s)
{
    double c = t_s * HB_AVR_F_CPU + (double)b->cycle0;
    return c <= (double)b->avr->cycle ? b->avr->cycle : (avr_cycle_count_t)ceil(c);
}

/* ---- UART ----------------------------------------------------------------------------------- */

DEFINE_FIFO(uint16_t, uart_fifo); /* the accessors of simavr's receive FIFO (avr_uart.h) */

/* Clocks of one bit as the firmware programmed USART0: 8 (U2X) or 16 times UBRR0 + 1. */
static uint32_t bit_cycles(const hb_avr_t *b)
{
    const uint8_t *d = b->avr->data;
    uint32_t ubrr = d[R_UBRR0L] | ((uint32_t)(d[R_UBRR0L + 1] & 0x0Fu) << 8);
    return ((d[R_UCSR0A] & U2X0_BIT) ? 8u : 16u) * (ubrr + 1u);
}

/* Clocks of one frame: start bit, 5..9 data bits, the parity bit if on, 1 or 2 stop bits.  (simavr
 * counts a parity bit always: 11 bits for 8N1, 10 % slower than the wire in both directions.) */
static uint32_t frame_cycles(const hb_avr_t *b)
{
    static const uint8_t data_bits[8] = {5, 6, 7, 8, 8, 8, 8, 9};
    const uint8_t *d = b->avr->data;
    uint32_t ucsz = ((d[R_UCSR0C] >> 1) & 3u) | ((d[R_UCSR0B] & UCSZ02_BIT) ? 4u : 0u);
    uint32_t bits = 1u + data_bits[ucsz] + ((d[R_UCSR0C] & UPM01_BIT) ? 1u : 0u) +
                    ((d[R_UCSR0C] & USBS0_BIT) ? 2u : 1u);
    return bits * bit_cycles(b);
}

/* The receiver, as the wire delivers: a queued byte completes every frame, back to back, whether
 * or not the firmware keeps up.  UDR0 is a FIFO of two; a byte completing while both places are
 * unread is lost and DOR0 set, as on the chip (datasheet 22.7.4 / 19.7.4).  simavr's own receive
 * path is not used: it paces bytes by the firmware's reads of UDR0 and holds 64. */
static avr_cycle_count_t rx_frame_end(avr_t *avr, avr_cycle_count_t when, void *param)
{
    hb_avr_t *b = param;
    avr_uart_t *u = b->uart;
    if (b->rx_len == 0)
        return 0;
    uint8_t byte = b->rx[b->rx_head];
    b->rx_head = (b->rx_head + 1) % RX_CAP;
    b->rx_len--;
    if (!avr_regbit_get(avr, u->rxen)) {
        /* receiver off: nothing is received */
    } else if (uart_fifo_get_read_size(&u->input) >= 2u) {
        avr_regbit_setto(avr, u->dor, 1);
        b->rx_overruns++;
    } else {
        if (!avr_regbit_get(avr, u->rxc.raised)) { /* simavr's read-pace check starts here */
            u->rxc_raise_time = when;
            u->rx_cnt = 0;
        }
        uart_fifo_write(&u->input, byte);
        avr_raise_interrupt(avr, &u->rxc);
    }
    if (b->rx_len == 0)
        return 0;
    avr_cycle_count_t start = cycle_at(b, b->rx_ready[b->rx_head]);
    return (start > when ? start : when) + frame_cycles(b);
}

/* Reading UDR0 with the second byte of its FIFO unread leaves RXC0 set and the interrupt due again,
 * as on the chip; simavr only clears the pending state (its own pacing timer, unused here, would
 * raise it again later), which would strand the last byte of a burst. */
static uint8_t on_udr_read(avr_t *avr, avr_io_addr_t addr, void *param)
{
    hb_avr_t *b = param;
    uint8_t v = b->udr_read(avr, addr, b->udr_read_param);
    if (!uart_fifo_isempty(&b->uart->input))
        avr_raise_interrupt(avr, &b->uart->rxc);
    return v;
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    hb_avr_t *b = param;
    if (b->tx_len == TX_CAP) {
        b->tx_lost++;
        return;
    }
    uint32_t at = (b->tx_head + b->tx_len) % TX_CAP;
    b->tx[at] = (uint8_t)value;
    double ready = board_s(b); /* (simavr reports a byte when the firmware writes UDR0) */
    if (b->faults.kinds)
        ready += sim_faults_wire_delay_s(&b->faults);
    uint32_t last = (b->tx_head + b->tx_len + TX_CAP - 1u) % TX_CAP;
    b->tx_ready[at] = b->tx_len && b->tx_ready[last] > ready ? b->tx_ready[last] : ready;
    b->tx_len++;
}

void hb_avr_rx(hb_avr_t *b, const uint8_t *data, uint32_t len)
{
    int idle = b->rx_len == 0;
    double t = board_s(b);
    sim_faults_t *fs = &b->faults;
    for (uint32_t k = 0; k < len && b->rx_len < RX_CAP; k++) {
        int byte = fs->kinds ? sim_faults_wire_byte(fs, t, 0, data[k]) : data[k];
        if (byte < 0)
            continue;
        double delay = fs->kinds ? sim_faults_wire_delay_s(fs) : 0.0;
        double ready = b->rx_len == 0 || delay > 0.0 ? t + delay : 0.0;
        ready = ready > b->rx_last_ready ? ready : b->rx_last_ready;
        b->rx_last_ready = ready;
        uint32_t at = (b->rx_head + b->rx_len) % RX_CAP;
        b->rx[at] = (uint8_t)byte;
        b->rx_ready[at] = ready;
        b->rx_len++;
    }
    if (idle && b->rx_len > 0) { /* the first byte's stop bit is one frame after it starts */
        avr_cycle_count_t start = cycle_at(b, b->rx_ready[b->rx_head]);
        avr_cycle_timer_register(b->avr, start - b->avr->cycle + frame_cycles(b), rx_frame_end,
                                 b);
    }
}

uint64_t hb_avr_rx_overruns(const hb_avr_t *b)
{
    return b->rx_overruns;
}

uint32_t hb_avr_tx(hb_avr_t *b, uint8_t *out, uint32_t cap)
{
    double t = board_s(b);
    uint32_t n = 0, kept = 0;
    while (n < b->tx_len && n < cap && b->tx_ready[(b->tx_head + n) % TX_CAP] <= t) {
        uint8_t byte = b->tx[(b->tx_head + n) % TX_CAP];
        int got = b->faults.kinds ? sim_faults_wire_byte(&b->faults, t, 1, byte) : byte;
        if (got >= 0)
            out[kept++] = (uint8_t)got;
        n++;
    }
    b->tx_head = (b->tx_head + n) % TX_CAP;
    b->tx_len -= n;
    return kept;
}

uint32_t hb_avr_baud(const hb_avr_t *b)
{
    return HB_AVR_F_CPU / bit_cycles(b);
}

/* ---- encoder pins ---------------------------------------------------------------------------- */

/* simavr re-drives every input pin whose PORT bit is 1 (the pull-up) high on each write to PORTx,
 * over whatever drives it from outside, unless the pin is declared externally driven: so the
 * encoder pins are declared external, with the levels the encoder puts on them. */
static void declare_external(hb_avr_t *b, char port)
{
    const board_map_t *m = b->map;
    uint8_t mask = 0, value = 0;
    for (uint32_t k = 0; k < m->axes; k++) {
        if (m->enc_port[k] != port)
            continue;
        uint8_t a_bit = (uint8_t)(1u << m->enc_a_pin[k]), b_bit = (uint8_t)(1u << m->enc_b_pin[k]);
        mask |= a_bit | b_bit;
        value |= (b->ax[k].pin_ab & 2u) ? a_bit : 0u;
        value |= (b->ax[k].pin_ab & 1u) ? b_bit : 0u;
    }
    if (m->diag_port == port) { /* the bridges' fault lines: high (pulled up) but in a fault */
        for (uint32_t k = 0; k < m->axes; k++) {
            uint8_t bit = (uint8_t)(1u << m->diag_pin[k]);
            mask |= bit;
            value |= b->faults.bridge[k] ? 0u : bit;
        }
    }
    avr_ioport_external_t ext = {.name = (unsigned long)port, .mask = mask, .value = value};
    avr_ioctl(b->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
}

static void set_pins(hb_avr_t *b, axis_t *a, int64_t count)
{
    /* a dead channel keeps its level (faults.h) */
    uint8_t ab = (uint8_t)((plant_ab_of_count(count) & ~a->dead_mask) | (a->dead_ab & a->dead_mask));
    uint8_t changed = ab ^ a->pin_ab;
    if (changed == 0)
        return;
    a->pin_ab = ab;
    declare_external(b, b->map->enc_port[a - b->ax]);
    if (changed & 2u)
        avr_raise_irq(a->pin_a, (ab >> 1) & 1u);
    if (changed & 1u)
        avr_raise_irq(a->pin_b, ab & 1u);
}

/* One cycle timer for all axes: raise what is due, come back at the next edge. */
static avr_cycle_count_t edge_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    hb_avr_t *b = param;
    avr_cycle_count_t next = 0;
    for (uint32_t k = 0; k < b->n_axes; k++) {
        axis_t *a = &b->ax[k];
        while (a->edge_len > 0 && a->edge[a->edge_head].cycle <= when) {
            set_pins(b, a, a->edge[a->edge_head].count);
            a->edge_head = (a->edge_head + 1) % EDGE_CAP;
            a->edge_len--;
        }
        if (a->pulse_at && a->pulse_at <= when) { /* a noise pulse: both channels, and back */
            uint8_t ab = a->pulse_on ? a->pin_ab : (uint8_t)(a->pin_ab ^ 3u);
            avr_raise_irq(a->pin_a, (ab >> 1) & 1u);
            avr_raise_irq(a->pin_b, ab & 1u);
            a->pulse_on = !a->pulse_on;
            a->pulse_at = a->pulse_on ? when + NOISE_PULSE_CYCLES : 0;
        }
        if (a->edge_len > 0 && (next == 0 || a->edge[a->edge_head].cycle < next))
            next = a->edge[a->edge_head].cycle;
        if (a->pulse_at && (next == 0 || a->pulse_at < next))
            next = a->pulse_at;
    }
    return next;
}

static void push_edge(hb_avr_t *b, axis_t *a, avr_cycle_count_t cycle, int64_t count)
{
    if (a->edge_len == EDGE_CAP) { /* more than EDGE_CAP edges in one step: deliver at once */
        set_pins(b, a, a->edge[(a->edge_head + a->edge_len - 1) % EDGE_CAP].count);
        a->edge_len = 0;
    }
    a->edge[(a->edge_head + a->edge_len) % EDGE_CAP] = (edge_t){cycle, count};
    a->edge_len++;
    a->edges++;
}

/* Edges from pin_count to target over the step starting at c0: boundary x (in counts) is crossed
 * at the fraction (x - x0) / (x1 - x0) of the step. */
static void schedule_edges(hb_avr_t *b, axis_t *a, double x0, double x1, int64_t target,
                           avr_cycle_count_t c0)
{
    int64_t c = a->pin_count;
    double span = x1 - x0;
    /* the encoder missing edges above a rate (faults.h): each lost with the probability that
     * leaves that rate; the pins then jump to the next edge's levels */
    sim_faults_t *fs = &b->faults;
    uint32_t k = (uint32_t)(a - b->ax);
    double above = fs->missed_above[k], p_miss = 0.0;
    if (above > 0.0) {
        double rate = fabs((double)(target - c)) / hb_avr_step_s(b);
        p_miss = rate > above ? 1.0 - above / rate : 0.0;
    }
    uint32_t missed = 0;
    while (c != target) {
        int64_t next = c < target ? c + 1 : c - 1;
        double boundary = (double)(c < target ? next : c);
        double f = span != 0.0 ? (boundary - x0) / span : 1.0;
        f = f < 0.0 ? 0.0 : (f > 1.0 ? 1.0 : f);
        c = next;
        if (p_miss > 0.0 && next != target && sim_faults_chance(fs, p_miss)) {
            missed++;
            a->edges++;
            continue;
        }
        push_edge(b, a, c0 + 1u + (avr_cycle_count_t)(f * (double)(b->cycles_per_step - 1u)), next);
    }
    a->pin_count = c;
    if (missed)
        sim_faults_log(fs, board_s(b), SIM_FAULT_ENCODER_MISSED, k, SIM_FAULT_EVENT, missed);
}

/* ---- plant step ------------------------------------------------------------------------------ */

static double bridge_voltage(hb_avr_t *b, uint32_t k, int32_t *duty)
{
    if (b->faults.bridge[k]) { /* outputs off: the winding open, at the back-EMF (board.c) */
        *duty = 0;
        return b->plant[k].p.Ke_V_s_per_rad * b->plant[k].omega_rad_s;
    }
    const board_map_t *m = b->map;
    const uint8_t *d = b->avr->data;
    uint32_t top = d[m->r_icrl] | ((uint32_t)d[m->r_icrl + 1] << 8);
    uint32_t ocr = d[m->r_ocrl[k]] | ((uint32_t)d[m->r_ocrl[k] + 1] << 8);
    double frac = 0.0;
    /* the compare output drives the pin only as an output: an input is pulled low at the
     * bridge's PWM input (the board's guards, a reset), which then brakes */
    if ((d[m->r_tccra] & m->com_bit[k]) && (d[m->r_pwm_ddr] & m->pwm_ddr_bit[k]) && top > 0)
        frac = ocr >= top ? 1.0 : (double)(ocr + 1u) / (double)(top + 1u);
    if (d[m->r_dir_port[k]] & m->dir_bit[k])
        frac = -frac;
    *duty = (int32_t)lround(frac * 885.0);
    return frac * b->v_supply_V;
}

static void plant_steps_begin(hb_avr_t *b)
{
    avr_t *avr = b->avr;
    avr_cycle_count_t c0 = avr->cycle;
    double V[HB_AVR_MAX_AXES], x0_of[HB_AVR_MAX_AXES];
    for (uint32_t k = 0; k < b->n_axes; k++) {
        axis_t *a = &b->ax[k];
        const plant_t *pl = &b->plant[k];
        V[k] = a->voltage_V = bridge_voltage(b, k, &a->duty);
        /* the sense outputs at the start of the step (the ADC samples within it); a stuck sense
         * holds its reading, a noisy one adds to it (faults.h) */
        if (k < b->map->cs_axes) {
            if (!b->faults.current_stuck[k]) {
                a->current_A = pl->i_A;
                if (b->faults.current_noise_A[k] > 0.0)
                    a->current_A += b->faults.current_noise_A[k] * sim_faults_normal(&b->faults);
            }
            raise_analog_mV(b->adc[k], fabs(a->current_A) * CS_MV_PER_A);
        }
        x0_of[k] = pl->theta_rad * pl->counts_per_rad;
        if (sim_faults_chance(&b->faults, b->faults.noise_hz[k] * hb_avr_step_s(b)) &&
            !a->pulse_at) {
            a->pulse_at = c0 + 1u + (avr_cycle_count_t)(sim_faults_uniform(&b->faults) *
                                                         (double)(b->cycles_per_step - 1u));
            a->pulse_on = 0;
            sim_faults_log(&b->faults, board_s(b), SIM_FAULT_ENCODER_NOISE, k, SIM_FAULT_EVENT, 1);
        }
    }
    if (b->arm)
        arm_plant_step(b->arm, b->plant, V);
    else
        for (uint32_t k = 0; k < b->n_axes; k++)
            plant_step(&b->plant[k], V[k]);
    for (uint32_t k = 0; k < b->n_axes; k++) {
        axis_t *a = &b->ax[k];
        a->i2_sum += b->plant[k].i_A * b->plant[k].i_A;
        double x0 = x0_of[k], x1 = b->plant[k].theta_rad * b->plant[k].counts_per_rad;
        if (a->driven) {
            x0 = a->drive_pos;
            a->drive_pos += a->drive_rate * (double)b->cycles_per_step / HB_AVR_F_CPU;
            x1 = a->drive_pos;
            schedule_edges(b, a, x0, x1, (int64_t)floor(x1), c0);
        } else {
            schedule_edges(b, a, x0, x1, b->plant[k].count, c0);
        }
    }
    avr_cycle_timer_cancel(avr, edge_timer, b);
    avr_cycle_count_t first = edge_timer(avr, c0, b);
    if (first)
        avr_cycle_timer_register(avr, first - c0, edge_timer, b);
}

/* ---- CPU loop and probes --------------------------------------------------------------------- */

static uint16_t sp_of(const avr_t *avr)
{
    return (uint16_t)(avr->data[R_SPL] | (avr->data[R_SPH] << 8));
}

/* SP is half written while the next instruction is an OUT to SPL, SPH or SREG (I/O 0x3D..0x3F;
 * avr-gcc moves SP by OUT SPH, OUT SREG, OUT SPL): a value not to be taken as a depth. */
static int sp_settled(const avr_t *avr)
{
    uint16_t op = (uint16_t)(avr->flash[avr->pc] | (avr->flash[avr->pc + 1] << 8));
    return (op & 0xFE0Cu) != 0xBE0Cu; /* OUT A, Rr = 1011 1AAr rrrr AAAA; A = 0x3C..0x3F */
}

static void probe_instruction(hb_avr_t *b)
{
    avr_t *avr = b->avr;
    uint32_t pc = avr->pc;
    if (b->active < 0) {
        for (uint32_t s = 0; s < HB_AVR_MAX_PROBES; s++) {
            if (b->probe[s].addr != 0 && b->probe[s].addr == pc) {
                b->active = (int)s;
                b->p_start = avr->cycle;
                b->p_sp = sp_of(avr);
                b->p_sp_low = b->p_sp;
                b->p_nested = 0;
                b->p_in_nested = 0;
                return;
            }
        }
        return;
    }
    uint16_t sp = sp_of(avr);
    if (sp < b->p_sp_low && sp_settled(avr))
        b->p_sp_low = sp;
    if (b->p_in_nested) {
        if (sp > b->p_nest_sp) {
            b->p_nested += avr->cycle - b->p_nest_start;
            b->p_in_nested = 0;
        }
    } else if (pc < b->map->vectors_end) {
        b->p_in_nested = 1;
        b->p_nest_start = avr->cycle;
        b->p_nest_sp = sp;
        return;
    }
    if (!b->p_in_nested && sp > b->p_sp) {
        hb_avr_probe_stats_t *st = &b->probe[b->active].st;
        uint64_t d = avr->cycle - b->p_start - b->p_nested;
        st->last = d;
        st->total += d;
        st->min = st->count == 0 || d < st->min ? d : st->min;
        st->max = d > st->max ? d : st->max;
        uint32_t stack = avr->ramend - b->p_sp_low;
        st->stack_max = stack > st->stack_max ? stack : st->stack_max;
        st->count++;
        b->active = -1;
    }
}

/* The CPU was reset (its watchdog, a brown-out): simavr 1.6 keeps its cycle count but cancels
 * every cycle timer and clears the I/O registers, the PIN registers among them, so the harness
 * puts back what it keeps going across a reset: the encoder's levels (toggled, since simavr
 * passes on only a change; the encoder interrupts are off after a reset), its edge and receive
 * timers, the external pins. */
static void cpu_reset_seen(hb_avr_t *b)
{
    avr_t *avr = b->avr;
    b->active = -1; /* a probe under way measured the program before the reset */
    for (uint8_t k = 0; k < EXTINT_COUNT; k++) /* (hb_avr_new's: a reset may restore it) */
        avr_extint_set_strict_lvl_trig(avr, k, 0);
    for (uint32_t k = 0; k < b->map->axes; k++) {
        axis_t *a = &b->ax[k];
        uint32_t lv_a = (a->pin_ab >> 1) & 1u, lv_b = a->pin_ab & 1u;
        avr_raise_irq(a->pin_a, lv_a ^ 1u);
        avr_raise_irq(a->pin_a, lv_a);
        avr_raise_irq(a->pin_b, lv_b ^ 1u);
        avr_raise_irq(a->pin_b, lv_b);
        if (a->diag) { /* the bridge's fault line too (high: no fault) */
            uint32_t ok = !b->faults.bridge[k];
            avr_raise_irq(a->diag, ok ^ 1u);
            avr_raise_irq(a->diag, ok);
        }
    }
    avr_cycle_count_t first = edge_timer(avr, avr->cycle, b);
    if (first)
        avr_cycle_timer_register(avr, first - avr->cycle, edge_timer, b);
    if (b->rx_len > 0)
        avr_cycle_timer_register(avr, frame_cycles(b), rx_frame_end, b);
    for (uint32_t k = 0; k < b->map->axes; k++)
        declare_external(b, b->map->enc_port[k]);
    declare_external(b, b->map->diag_port);
}

/* The supply brown-out (faults.h): below BROWN_OUT_V the MCU is held in reset (its pins inputs:
 * the bridges' PWM inputs low, braked), and runs from reset again when the supply is back above
 * it plus the hysteresis, with MCUSR's BORF set as the chip's brown-out detector sets it. */
static void brown_out(hb_avr_t *b, double v)
{
    avr_t *avr = b->avr;
    if (!b->in_reset && v < BROWN_OUT_V) {
        avr_reset(avr);
        cpu_reset_seen(b);
        b->in_reset = 1;
        sim_faults_log(&b->faults, board_s(b), SIM_FAULT_SUPPLY, 0, SIM_FAULT_EVENT, v);
    } else if (b->in_reset && v >= BROWN_OUT_V + BROWN_OUT_HYSTERESIS_V) {
        avr_reset(avr);
        cpu_reset_seen(b);
        avr->data[R_MCUSR] |= MCUSR_BORF;
        b->in_reset = 0;
        b->brownouts++;
        sim_faults_log(&b->faults, board_s(b), SIM_FAULT_SUPPLY, 0, SIM_FAULT_EVENT, v);
    }
}

/* Every ms of board time: the faults' active set, what it does to the supply, the bridges' fault
 * lines, the rotors and the encoders' dead channels; the thermal model and the temperature
 * senses (an LM35 on each motor, 10 mV per deg C). */
static void every_ms(hb_avr_t *b)
{
    sim_faults_t *fs = &b->faults;
    sim_faults_update(fs, board_s(b));
    double v = isnan(fs->supply_V) ? b->v_nominal_V : fs->supply_V;
    if (v != b->v_supply_V) {
        b->v_supply_V = v;
        raise_analog_mV(b->adc[HB_AVR_MAX_AXES], v * 1000.0 / VIN_DIVIDER);
    }
    brown_out(b, v);
    double ambient = isnan(fs->ambient_C) ? AMBIENT_C : fs->ambient_C;
    int diag_changed = 0;
    for (uint32_t k = 0; k < b->n_axes; k++) {
        axis_t *a = &b->ax[k];
        b->plant[k].locked = fs->stall[k];
        if (fs->dead[k] != a->dead_mask) {
            a->dead_mask = fs->dead[k];
            a->dead_ab = a->pin_ab;
        }
        if (a->diag && a->diag->value != (uint32_t)!fs->bridge[k]) /* the line: low = fault */
            diag_changed = 1;
        double P_W = a->i2_sum / b->steps_per_ms * b->plant[k].p.R_ohm;
        a->i2_sum = 0.0;
        plant_thermal_step(&a->thermal, P_W, ambient, 1e-3);
        if (k < b->map->temp_axes)
            raise_analog_mV(b->temp[k], a->thermal.T_w_C * TEMP_MV_PER_C);
    }
    if (diag_changed) {
        declare_external(b, b->map->diag_port);
        for (uint32_t k = 0; k < b->n_axes; k++) {
            axis_t *a = &b->ax[k];
            if (a->diag && a->diag->value != (uint32_t)!b->faults.bridge[k])
                avr_raise_irq(a->diag, (uint32_t)!b->faults.bridge[k]);
        }
    }
}

/* Run the CPU until its cycle count reaches end (of the count before any reset in the way). */
static int run_cpu_until(hb_avr_t *b, avr_cycle_count_t end)
{
    avr_t *avr = b->avr;
    if (b->in_reset) { /* held in reset: no instruction runs, the pins still change */
        avr->cycle = end;
        avr_cycle_timer_process(avr);
        return 0;
    }
    while (avr->cycle < end) {
        if (b->n_probes)
            probe_instruction(b);
        /* simavr's watchdog resets the CPU by swapping its run callback for one that does
         * (avr_watchdog.c): this call is the reset, not an instruction */
        int resetting = avr->run != b->cpu_run;
        avr->run(avr);
        if (avr->state == cpu_Done || avr->state == cpu_Crashed) {
            b->dead = 1;
            return -1;
        }
        if (resetting) {
            cpu_reset_seen(b);
            b->resets++;
        }
    }
    return 0;
}

int hb_avr_run(hb_avr_t *b, uint64_t steps)
{
    if (b->dead)
        return -1;
    for (uint64_t k = 0; k < steps; k++) {
        /* simavr's transmitter paces bytes by this; see frame_cycles */
        b->uart->cycles_per_byte = frame_cycles(b);
        if (b->step_in_ms == 0)
            every_ms(b);
        b->step_in_ms = b->step_in_ms + 1u == b->steps_per_ms ? 0u : b->step_in_ms + 1u;
        avr_cycle_count_t end = b->avr->cycle + b->cycles_per_step;
        plant_steps_begin(b);
        if (run_cpu_until(b, end) != 0)
            return -1;
        b->steps++;
    }
    return 0;
}

/* The CPU never sleeps in this firmware; if it did, simavr's default would usleep() to keep the
 * wall-clock pace, and this board keeps its own pace. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

/* simavr's messages: errors to stderr, its notes (firmware loaded, UART configured) nowhere -- the
 * emulator's stdout is a protocol ("serial: <path>" first). */
static void logger(avr_t *avr, const int level, const char *format, va_list ap)
{
    (void)avr;
    if (level <= LOG_ERROR)
        vfprintf(stderr, format, ap);
}

/* ---- lifetime -------------------------------------------------------------------------------- */

/* The board the ELF was built for, by its AVR architecture (ELF e_flags): avr6 is the
 * ATmega2560's, avr5 the ATmega328P's (hal_avr.h builds for no other chip). */
static const board_map_t *board_of_elf(const char *path)
{
    const board_map_t *m = NULL;
    if (elf_version(EV_CURRENT) == EV_NONE)
        return NULL;
    int fd = open(path, O_RDONLY);
    if (fd < 0)
        return NULL;
    Elf *e = elf_begin(fd, ELF_C_READ, NULL);
    GElf_Ehdr eh;
    if (e && gelf_getehdr(e, &eh) != NULL && eh.e_machine == EM_AVR) {
        unsigned mach = eh.e_flags & 0x7Fu; /* EF_AVR_MACH */
        m = mach == 6u ? &mega_map : mach == 5u ? &uno_map : NULL;
    }
    if (e)
        elf_end(e);
    close(fd);
    return m;
}

/* Fill the RAM the stack may use with STACK_PAINT before the firmware runs (the C runtime sets up
 * .data and .bss only): hb_avr_stack_unused finds how deep it went. */
static void paint_stack(hb_avr_t *b)
{
    int64_t end = hb_avr_symbol(b, "_end");
    b->stack_bottom = end >= 0 ? (uint32_t)(end & 0xFFFF) : b->avr->ramend + 1u;
    for (uint32_t a = b->stack_bottom; a <= b->avr->ramend; a++)
        b->avr->data[a] = STACK_PAINT;
}

uint32_t hb_avr_stack_unused(const hb_avr_t *b)
{
    uint32_t a = b->stack_bottom;
    while (a <= b->avr->ramend && b->avr->data[a] == STACK_PAINT)
        a++;
    return a - b->stack_bottom;
}

/* The whole file in a malloc'd buffer (NULL if it cannot be read). */
static char *read_file(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    long n = -1;
    if (f && fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) > 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (buf = malloc((size_t)n)) != NULL && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (f)
        fclose(f);
    *size = buf ? (size_t)n : 0;
    return buf;
}

hb_avr_t *hb_avr_new(const char *elf_path, const hb_avr_config_t *cfg, const plant_params_t *axes,
                     const char **err)
{
    const char *msg = NULL;
    hb_avr_t *b = NULL;
    const board_map_t *map = NULL;
    if (access(elf_path, R_OK) != 0)
        msg = "cannot read the firmware ELF (make firmware-avr)";
    else if ((map = board_of_elf(elf_path)) == NULL)
        msg = "not an ATmega2560 or ATmega328P ELF";
    else if (cfg->n_axes < 1 || cfg->n_axes > map->axes)
        msg = map->axes == 3 ? "n_axes must be 1..3 (ATmega2560)" : "n_axes must be 1..2 (ATmega328P)";
    else if (!(cfg->physics_dt_max_s >= 1.0 / HB_AVR_F_CPU && cfg->physics_dt_max_s <= 1e-3))
        msg = "physics_dt must be in [1/16 MHz, 1 ms]";
    else if (!(cfg->v_supply_V > 0.0))
        msg = "the supply voltage must be > 0";
    if (msg == NULL) {
        b = calloc(1, sizeof *b);
        msg = b ? NULL : "out of memory";
    }
    if (msg == NULL) {
        b->map = map;
        b->n_axes = cfg->n_axes;
        b->v_nominal_V = b->v_supply_V = cfg->v_supply_V;
        sim_faults_init(&b->faults, 0);
        b->cycles_per_step = (uint32_t)floor(cfg->physics_dt_max_s * HB_AVR_F_CPU + 1e-9);
        b->active = -1;
        for (uint32_t k = 0; k < b->n_axes && msg == NULL; k++) {
            if (plant_init(&b->plant[k], &axes[k], hb_avr_step_s(b)) != 0)
                msg = "a motor parameter is not physical (R, L, Kt, Ke, J > 0; b, tau_c >= 0)";
        }
    }
    avr_global_logger_set(logger);
    if (msg == NULL && elf_read_firmware(elf_path, &b->fw) != 0)
        msg = "not an AVR ELF firmware";
    if (msg == NULL) {
        b->avr = avr_make_mcu_by_name(map->mcu);
        if (b->avr == NULL || avr_init(b->avr) != 0)
            msg = "simavr lacks the ELF's chip";
    }
    if (msg != NULL) {
        free(b);
        if (err)
            *err = msg;
        return NULL;
    }
    b->elf_image = read_file(elf_path, &b->elf_size);
    avr_t *avr = b->avr;
    b->fw.frequency = HB_AVR_F_CPU;
    avr->log = LOG_ERROR; /* simavr's notes on stdout would mix with the emulator's own output */
    avr_load_firmware(avr, &b->fw);
    if (cfg->eeprom != NULL) {
        avr_eeprom_desc_t ee = {.ee = (uint8_t *)cfg->eeprom, .offset = 0,
                                .size = HB_AVR_EEPROM_SIZE};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &ee);
    }
    paint_stack(b);
    avr->frequency = HB_AVR_F_CPU;
    avr->vcc = avr->avcc = avr->aref = 5000; /* mV */
    avr->sleep = no_sleep;
    b->cpu_run = avr->run;
    uint32_t flags = 0; /* no stdio echo, no usleep while the firmware polls the status register */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    for (avr_io_t *io = avr->io_port; io != NULL; io = io->next) {
        if (strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == '0')
            b->uart = (avr_uart_t *)io;
    }
    if (b->uart == NULL) {
        hb_avr_free(b);
        if (err)
            *err = "simavr's chip has no USART0";
        return NULL;
    }
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, b);
    b->udr_read = avr->io[AVR_DATA_TO_IO(R_UDR0)].r.c;
    b->udr_read_param = avr->io[AVR_DATA_TO_IO(R_UDR0)].r.param;
    avr->io[AVR_DATA_TO_IO(R_UDR0)].r.c = on_udr_read;
    avr->io[AVR_DATA_TO_IO(R_UDR0)].r.param = b;
    for (uint32_t k = 0; k < map->cs_axes; k++)
        b->adc[k] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + k);
    for (uint32_t k = 0; k < map->temp_axes; k++) {
        b->temp[k] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + map->temp_adc0 + k);
        raise_analog_mV(b->temp[k], AMBIENT_C * TEMP_MV_PER_C);
    }
    for (uint32_t k = 0; k < b->n_axes; k++)
        plant_thermal_init(&b->ax[k].thermal, &(plant_thermal_params_t){0}, AMBIENT_C);
    for (uint32_t k = 0; k < map->axes; k++) {
        b->ax[k].diag = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(map->diag_port),
                                      map->diag_pin[k]);
        avr_raise_irq(b->ax[k].diag, 1); /* no fault */
    }
    declare_external(b, map->diag_port);
    b->steps_per_ms = (uint32_t)lround(1e-3 / hb_avr_step_s(b));
    if (b->steps_per_ms == 0)
        b->steps_per_ms = 1;
    b->adc[HB_AVR_MAX_AXES] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + map->vin_adc);
    raise_analog_mV(b->adc[HB_AVR_MAX_AXES], b->v_supply_V * 1000.0 / VIN_DIVIDER);
    /* simavr polls a pin that falls while its INTn is in low-level mode (ISC = 00, the reset
     * value) every cycle for as long as it stays low, whether the interrupt is enabled or not and
     * even after the firmware has chosen any-edge mode: an encoder at rest on a low level would
     * cost a callback per cycle (the idle board ran at 0.2x real time). The firmware never uses
     * level mode. */
    for (uint8_t k = 0; k < EXTINT_COUNT; k++)
        avr_extint_set_strict_lvl_trig(avr, k, 0);
    for (uint32_t k = 0; k < map->axes; k++) {
        axis_t *a = &b->ax[k];
        a->pin_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(map->enc_port[k]), map->enc_a_pin[k]);
        a->pin_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(map->enc_port[k]), map->enc_b_pin[k]);
        avr_raise_irq(a->pin_a, 0); /* count 0: A = B = 0 */
        avr_raise_irq(a->pin_b, 0);
    }
    for (uint32_t k = 0; k < map->axes; k++)
        declare_external(b, map->enc_port[k]);
    hb_avr_run(b, (uint64_t)ceil(BOOT_S / hb_avr_step_s(b)));
    b->steps = 0;
    b->step_in_ms = 0;
    b->cycle0 = b->avr->cycle;
    for (uint32_t k = 0; k < b->n_axes; k++)
        b->ax[k].edges = 0;
    if (b->dead) {
        hb_avr_free(b);
        if (err)
            *err = "the firmware crashed while booting";
        return NULL;
    }
    return b;
}

uint32_t hb_avr_eeprom(hb_avr_t *b, uint8_t *out, uint32_t cap)
{
    uint32_t n = cap < HB_AVR_EEPROM_SIZE ? cap : HB_AVR_EEPROM_SIZE;
    if (n == 0u)
        return 0u;
    /* simavr copies into ee and answers -1 all the same (its GET case leaves the result unset):
     * the arguments are valid, so the copy is made */
    avr_eeprom_desc_t ee = {.ee = out, .offset = 0, .size = n};
    avr_ioctl(b->avr, AVR_IOCTL_EEPROM_GET, &ee);
    return n;
}

double hb_avr_bench_bare_s(const char *elf_path, uint64_t cycles)
{
    const board_map_t *map = board_of_elf(elf_path);
    elf_firmware_t fw = {0};
    avr_global_logger_set(logger);
    if (map == NULL || elf_read_firmware(elf_path, &fw) != 0)
        return -1.0;
    avr_t *avr = avr_make_mcu_by_name(map->mcu);
    if (avr == NULL || avr_init(avr) != 0) {
        free(avr);
        free(fw.flash);
        free(fw.eeprom);
        return -1.0;
    }
    fw.frequency = HB_AVR_F_CPU;
    avr->log = LOG_ERROR;
    avr_load_firmware(avr, &fw);
    avr->frequency = HB_AVR_F_CPU;
    avr->sleep = no_sleep;
    struct timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    int ok = 1;
    while (ok && avr->cycle < cycles) {
        avr->run(avr);
        ok = avr->state != cpu_Done && avr->state != cpu_Crashed;
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    avr_terminate(avr);
    free(avr);
    free(fw.flash);
    free(fw.eeprom);
    return ok ? (double)(t1.tv_sec - t0.tv_sec) + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-9 : -1.0;
}

void hb_avr_free(hb_avr_t *b)
{
    if (b == NULL)
        return;
    if (b->avr) {
        avr_terminate(b->avr);
        free(b->avr);
    }
    free(b->elf_image);
    free(b->arm);
    free(b);
}

int hb_avr_attach_arm(hb_avr_t *b, const arm_params_t *arm, const arm_drive_t *drive,
                      uint32_t update_steps)
{
    arm_plant_t *ap = arm_plant_new(arm, drive, b->plant, b->n_axes, update_steps);
    if (ap == NULL)
        return -1;
    free(b->arm);
    b->arm = ap;
    return 0;
}

int hb_avr_set_arm_wrench(hb_avr_t *b, const double f_ext[6])
{
    if (b->arm == NULL)
        return -1;
    arm_plant_set_wrench(b->arm, b->plant, f_ext);
    return 0;
}

int hb_avr_arm_joints(const hb_avr_t *b, double *q, double *qd)
{
    if (b->arm == NULL)
        return -1;
    arm_plant_joints(b->arm, b->plant, q, qd);
    return 0;
}

uint64_t hb_avr_arm_events(const hb_avr_t *b)
{
    return b->arm ? b->arm->events : 0;
}

double hb_avr_step_s(const hb_avr_t *b)
{
    return (double)b->cycles_per_step / HB_AVR_F_CPU;
}

uint64_t hb_avr_cycles(const hb_avr_t *b)
{
    return b->avr->cycle;
}

uint32_t hb_avr_resets(const hb_avr_t *b)
{
    return b->resets;
}

uint64_t hb_avr_steps(const hb_avr_t *b)
{
    return b->steps;
}

double hb_avr_time_s(const hb_avr_t *b)
{
    return (double)b->steps * hb_avr_step_s(b);
}

int hb_avr_axis_state(const hb_avr_t *b, uint32_t axis, hb_avr_axis_state_t *out)
{
    if (axis >= b->n_axes)
        return -1;
    const axis_t *a = &b->ax[axis];
    const plant_t *pl = &b->plant[axis];
    memset(out, 0, sizeof *out);
    out->theta_rad = pl->theta_rad;
    out->omega_rad_s = pl->omega_rad_s;
    out->current_A = pl->i_A;
    out->voltage_V = a->voltage_V;
    out->tau_load_Nm = pl->tau_load_Nm;
    out->count = pl->count;
    out->duty = a->duty;
    out->edges = a->edges;
    out->winding_C = a->thermal.T_w_C;
    out->housing_C = a->thermal.T_h_C;
    return 0;
}

int hb_avr_set_fault_seed(hb_avr_t *b, uint64_t seed)
{
    if (b->faults.n != 0)
        return -1;
    sim_faults_init(&b->faults, seed);
    return 0;
}

int hb_avr_add_fault(hb_avr_t *b, const sim_fault_t *f)
{
    if (f->axis >= b->n_axes && f->kind >= SIM_FAULT_ENCODER_NOISE && f->kind <= SIM_FAULT_BRIDGE)
        return -1;
    if (b->arm && f->kind == SIM_FAULT_STALL)
        return -2;
    int err = sim_faults_add(&b->faults, f);
    if (err == 0) /* (as board.c) */
        sim_faults_update(&b->faults, board_s(b));
    return err;
}

int hb_avr_fault_event(hb_avr_t *b, sim_fault_event_t *out)
{
    return sim_faults_log_take(&b->faults, out);
}

int hb_avr_set_thermal(hb_avr_t *b, uint32_t axis, const plant_thermal_params_t *p)
{
    if (axis >= b->n_axes)
        return -1;
    return plant_thermal_init(&b->ax[axis].thermal, p, b->ax[axis].thermal.T_w_C);
}

uint32_t hb_avr_brownouts(const hb_avr_t *b)
{
    return b->brownouts;
}

int hb_avr_set_load_torque(hb_avr_t *b, uint32_t axis, double tau_Nm)
{
    if (axis >= b->n_axes)
        return -1;
    b->plant[axis].tau_load_Nm = tau_Nm;
    return 0;
}

int hb_avr_encoder_drive(hb_avr_t *b, uint32_t axis, double edges_per_s)
{
    if (axis >= b->n_axes)
        return -1;
    axis_t *a = &b->ax[axis];
    if (isnan(edges_per_s)) {
        a->driven = 0;
        return 0;
    }
    if (!a->driven)
        a->drive_pos = (double)a->pin_count + 0.5;
    a->driven = 1;
    a->drive_rate = edges_per_s;
    return 0;
}

/* ---- symbols, memory, probes ----------------------------------------------------------------- */

int64_t hb_avr_symbol(const hb_avr_t *b, const char *name)
{
    int64_t found = -1;
    if (b->elf_image == NULL || elf_version(EV_CURRENT) == EV_NONE)
        return -1;
    Elf *e = elf_memory(b->elf_image, b->elf_size);
    Elf_Scn *scn = NULL;
    while (e && found < 0 && (scn = elf_nextscn(e, scn)) != NULL) {
        GElf_Shdr sh;
        if (gelf_getshdr(scn, &sh) == NULL || sh.sh_type != SHT_SYMTAB)
            continue;
        Elf_Data *data = elf_getdata(scn, NULL);
        size_t n = sh.sh_entsize ? sh.sh_size / sh.sh_entsize : 0;
        for (size_t i = 0; data && i < n; i++) {
            GElf_Sym sym;
            if (gelf_getsym(data, (int)i, &sym) == NULL)
                continue;
            const char *s = elf_strptr(e, sh.sh_link, sym.st_name);
            if (s && strcmp(s, name) == 0) {
                found = (int64_t)sym.st_value;
                break;
            }
        }
    }
    if (e)
        elf_end(e);
    return found;
}

int hb_avr_peek(const hb_avr_t *b, uint32_t addr, uint8_t *out, uint32_t size)
{
    if ((uint64_t)addr + size > (uint64_t)b->avr->ramend + 1u)
        return -1;
    memcpy(out, b->avr->data + addr, size);
    return 0;
}

int hb_avr_probe(hb_avr_t *b, uint32_t slot, uint32_t addr)
{
    if (slot >= HB_AVR_MAX_PROBES)
        return -1;
    b->probe[slot].addr = addr;
    memset(&b->probe[slot].st, 0, sizeof b->probe[slot].st);
    if (b->active == (int)slot)
        b->active = -1;
    b->n_probes = 0;
    for (uint32_t s = 0; s < HB_AVR_MAX_PROBES; s++)
        b->n_probes += b->probe[s].addr != 0;
    return 0;
}

int hb_avr_probe_stats(const hb_avr_t *b, uint32_t slot, hb_avr_probe_stats_t *out)
{
    if (slot >= HB_AVR_MAX_PROBES)
        return -1;
    *out = b->probe[slot].st;
    return 0;
}

/* ---- realtime -------------------------------------------------------------------------------- */

#define SERVE_MAX_LAG_S 0.1
#define SERVE_CHUNK_S 0.001 /* at most this much virtual time between looks at the fd */

static void uart_in(void *b, const uint8_t *data, uint32_t len)
{
    hb_avr_rx(b, data, len);
}

static uint32_t uart_out(void *b, uint8_t *out, uint32_t cap)
{
    return hb_avr_tx(b, out, cap);
}

int hb_avr_serve(hb_avr_t *b, int fd, const volatile int32_t *stop)
{
    int err = fd >= 0 ? pty_set_nonblock(fd) : 0;
    if (err != 0)
        return err;
    static __thread pty_out_t out; /* 8 KB: kept off the stack of the serving thread */
    out.off = out.len = 0;
    double h = hb_avr_step_s(b);
    uint64_t chunk = (uint64_t)ceil(SERVE_CHUNK_S / h);
    pty_pace_t pace;
    pty_pace_start(&pace, b->steps);
    while (!*stop && err == 0) {
        uint64_t target = pty_pace_target(&pace, b->steps, h, SERVE_MAX_LAG_S);
        if (target > b->steps) {
            uint64_t n = target - b->steps;
            if (hb_avr_run(b, n < chunk ? n : chunk) != 0)
                return -EFAULT; /* the CPU crashed */
        }
        if (fd < 0) { /* no pty (unplugged): the board runs on, paced */
            if (b->steps >= target) {
                double wait = pty_pace_wait_s(&pace, b->steps + 1u, h, SERVE_CHUNK_S);
                struct timespec ts = {0, (long)(wait * 1e9)};
                nanosleep(&ts, NULL);
            }
            continue;
        }
        pty_drain(fd, pty_rx_at(fd, hb_avr_baud(b), uart_in), b, &err);
        if (err == 0)
            err = pty_flush(fd, &out, uart_out, b);
        if (err == 0 && b->steps >= target) {
            double wait = pty_pace_wait_s(&pace, b->steps + 1u, h, SERVE_CHUNK_S);
            struct timespec ts = {0, (long)(wait * 1e9)};
            struct pollfd pfd = {fd, POLLIN, 0};
            if (out.off != out.len)
                pfd.events |= POLLOUT;
            if (ppoll(&pfd, 1, &ts, NULL) < 0 && errno != EINTR)
                err = -errno;
            else if (pfd.revents & (POLLHUP | POLLERR))
                nanosleep(&ts, NULL);
        }
    }
    return err;
}
