/* board.h -- the virtual board: the host build of the firmware (fw_t), the HAL's "hardware" state,
 * one plant per axis and a virtual clock.  The C API below is what sim_device/native.py binds.
 *
 * Clock: an integer count of physics steps.  The physics step h is the largest step <= the requested
 * one that divides the control period exactly (h = 1 / (control_hz * n)), so control ticks fall on
 * step boundaries and time = steps * h never drifts.  At a step boundary the board, in this order,
 * delivers the received bytes that are due, runs the control tick if one is due (current sense updated
 * from the plant first), then advances every plant by h with the H-bridge voltage
 * V = duty / HAL_PWM_MAX * V_supply and delivers each encoder edge the shaft crossed, one
 * single-channel transition at a time, in order.
 *
 * UART: unpaced (default) -- a received byte reaches fw_uart_rx at the current virtual time, when
 * sim_board_rx is called, and the answer is readable at once; paced -- both directions move at the
 * link's baud rate (10 bits per byte, the rate the firmware set with hal_uart_set_baud, 1 Mbit/s at
 * power-on): received bytes are delivered one byte time apart and transmitted bytes become readable
 * when their last bit has left, both at step-boundary resolution; a status packet starts after the
 * Return Delay Time (9, 2 us a unit) of the axis whose ID it carries (the first of the statuses
 * one instruction packet makes).
 *
 * Faults (faults.h; sim_board_add_fault): the wire's loss, bit flips and delay act on the bytes
 * in both directions; the encoders' on the edges delivered; the current sense, the bridges'
 * fault lines and the temperatures at each tick; a stall locks the plant's rotor; the supply
 * sets the bridge voltage and the sensed supply, and below BROWN_OUT_V (6 V: the board's 5 V
 * logic regulator) holds the firmware in reset, which then starts again from power-on with
 * hal_reset_cause() = HAL_RESET_BROWN_OUT.  The winding's temperature follows the thermal model
 * (plant.h, sim_board_set_thermal; none: the ambient, 25 deg C) on the copper loss i^2 R.
 *
 * The realtime serve loop (paced to the wall clock, on a pty and a CAN socket) is serve.h.
 */
#ifndef SIM_BOARD_H
#define SIM_BOARD_H

#include <stdint.h>

#include "arm.h"
#include "faults.h"
#include "plant.h"

typedef struct sim_board sim_board_t;

typedef struct {
    uint32_t n_axes;           /* 1..sim_board_max_axes() */
    double control_hz;         /* firmware control-tick rate */
    double physics_dt_max_s;   /* physics step upper bound (<= 50e-6 recommended) */
    double v_supply_V;         /* H-bridge supply, one per board */
    uint32_t paced_uart;       /* 0: unpaced, 1: paced at the link baud rate (see above) */
    const uint8_t *eeprom;     /* sim_board_eeprom_size() bytes the EEPROM holds at power-on
                                * (a saved image, a compatibility profile's record); NULL: erased */
} sim_board_config_t;

typedef struct {
    double theta_rad;         /* motor shaft */
    double omega_rad_s;
    double current_A;
    double voltage_V;         /* H-bridge output over the last step */
    double tau_load_Nm;       /* at the motor shaft */
    int64_t count;            /* the shaft's encoder position, floor(theta * counts_per_rev / 2 pi) */
    int32_t duty;             /* last PWM the firmware wrote, +-HAL_PWM_MAX */
    int32_t present_position; /* the firmware's Present Position (132), counts */
    uint32_t hardware_error_status; /* the firmware's Hardware Error Status (70) */
    uint64_t edges;           /* encoder transitions the shaft made (all reach the firmware
                                 unless an encoder fault loses them) */
    uint64_t glitches;        /* noise spikes injected (sim_board_inject_encoder_glitch, faults) */
    double winding_C;         /* the thermal model (plant.h): winding and housing, deg C */
    double housing_C;
} sim_axis_state_t;

uint32_t sim_board_max_axes(void);

/* A powered-on board (fw_init done).  axes[k] is axis k's plant.  NULL on a bad configuration, with
 * *err (if err is not NULL) set to a message naming the problem. */
sim_board_t *sim_board_new(const sim_board_config_t *cfg, const plant_params_t *axes,
                           const char **err);
void sim_board_free(sim_board_t *b);

/* Physics step h (s), control period (s) and in steps, and the virtual clock. */
double sim_board_step_s(const sim_board_t *b);
double sim_board_tick_s(const sim_board_t *b);
uint32_t sim_board_steps_per_tick(const sim_board_t *b);
uint64_t sim_board_steps(const sim_board_t *b);
double sim_board_time_s(const sim_board_t *b);

/* Run steps physics steps (the lockstep loop). */
void sim_board_run(sim_board_t *b, uint64_t steps);
/* Run round(seconds / h) physics steps; returns how many ran. */
uint64_t sim_board_step(sim_board_t *b, double seconds);

/* Bytes received on the link at the current virtual time. */
void sim_board_rx(sim_board_t *b, const uint8_t *data, uint32_t len);
/* Move up to cap transmitted (readable) bytes to out; returns how many. */
uint32_t sim_board_tx(sim_board_t *b, uint8_t *out, uint32_t cap);
/* Bytes the firmware sent while the TX queue was full (lost). */
uint32_t sim_board_tx_dropped(const sim_board_t *b);
/* Link rate the firmware configured, bit/s. */
uint32_t sim_board_baud(const sim_board_t *b);

/* The EEPROM: its size (HAL_EEPROM_SIZE), and a copy of up to cap bytes of it; returns how many. */
uint32_t sim_board_eeprom_size(void);
uint32_t sim_board_eeprom(const sim_board_t *b, uint8_t *out, uint32_t cap);

/* CAN (CANopen, node IDs 1..n_axes): a frame received at the current virtual time goes to
 * fw_can_rx at once; frames the firmware sends (hal_can_send) queue on the board until the caller
 * takes them.  Unpaced: a frame takes no bus time.  sim_board_can_rx returns 0, or -1 for a frame
 * the firmware cannot receive (cob_id above 0x7FF, len above 8). */
int sim_board_can_rx(sim_board_t *b, uint32_t cob_id, const uint8_t *data, uint32_t len);
/* Take the oldest frame the firmware sent: its length (0..8; data gets that many bytes), or -1 if
 * none is queued. */
int sim_board_can_tx(sim_board_t *b, uint32_t *cob_id, uint8_t *data);
/* Frames the firmware sent while the CAN TX queue was full (lost). */
uint32_t sim_board_can_tx_dropped(const sim_board_t *b);

/* Axis state; returns 0, or -1 if axis is out of range. */
int sim_board_axis_state(const sim_board_t *b, uint32_t axis, sim_axis_state_t *out);
/* Load torque at axis' motor shaft (N m, opposing positive rotation when positive). */
int sim_board_set_load_torque(sim_board_t *b, uint32_t axis, double tau_Nm);
/* fw_table_read of axis' control table. */
uint32_t sim_board_table_read(const sim_board_t *b, uint32_t axis, uint32_t addr, uint32_t size);

/* Couple the board's axes through an arm (arm.h): axis k drives joint k (arm->n == n_axes), its
 * plant's J being the rotor + gearbox inertia only; the arm starts at rest where the shafts are
 * (q_k = (theta_k - theta_zero_k) / N_k).  M(q) and the bias are evaluated every update_steps
 * physics steps.  0, or -1 if the arm does not fit the board. */
int sim_board_attach_arm(sim_board_t *b, const arm_params_t *arm, const arm_drive_t *drive,
                         uint32_t update_steps);
/* The wrench [F (N); moment (N m)] the environment applies to the end effector, base frame (a hand
 * pushing it).  0, or -1 without an arm. */
int sim_board_set_arm_wrench(sim_board_t *b, const double f_ext[6]);
/* The virtual hand (arm.h: arm_hand_params_t) takes hold of the end effector where it is now and
 * moves it, in step with the plant (also while served in realtime); log: log_cap rows of
 * ARM_HAND_LOG_COLUMNS, owned by the caller until the hand is released or the board freed.  0, or
 * -1 without an arm or for unusable parameters. */
int sim_board_attach_hand(sim_board_t *b, const arm_hand_params_t *p, double *log,
                          uint32_t log_cap);
/* The hand lets go (0), -1 without an arm. */
int sim_board_release_hand(sim_board_t *b);
/* Rows the hand has logged (0 without a hand). */
uint32_t sim_board_hand_log_rows(const sim_board_t *b);
/* Joint positions and rates (rad, rad/s; m, m/s for prismatic) of the arm; -1 without one. */
int sim_board_arm_joints(const sim_board_t *b, double *q, double *qd);
/* Physics steps that took the arm's friction event path (stiction, reversals; arm.h). */
uint64_t sim_board_arm_events(const sim_board_t *b);

/* The faults' generator from seed (before any fault is added: 0, else -1); the default seed is
 * 0. */
int sim_board_set_fault_seed(sim_board_t *b, uint64_t seed);
/* A fault into the schedule: 0; -1 if it is not one (faults.h) or its axis is not the board's;
 * -2 for a stall on an arm board (the arm plant has no locked joint). */
int sim_board_add_fault(sim_board_t *b, const sim_fault_t *f);
/* The oldest fault log entry (faults.h) into *out: 1, or 0 if none; entries lost to a full log. */
int sim_board_fault_event(sim_board_t *b, sim_fault_event_t *out);
uint32_t sim_board_fault_events_lost(const sim_board_t *b);
/* Axis' winding thermal model (plant.h; all zero: none), from its present temperature. 0 or -1. */
int sim_board_set_thermal(sim_board_t *b, uint32_t axis, const plant_thermal_params_t *p);
/* The firmware's restarts since power-on (brown-outs). */
uint32_t sim_board_resets(const sim_board_t *b);
/* When the oldest byte the firmware sent becomes readable, s of board time (INFINITY: none). */
double sim_board_tx_due_s(const sim_board_t *b);
/* When the last byte received and not yet delivered reaches the firmware (paced: its last bit in),
 * s of board time (INFINITY: none queued). */
double sim_board_rx_due_s(const sim_board_t *b);

/* Fault injection: one noise spike on axis' encoder -- both channels flip and flip back, i.e. two
 * double transitions delivered to fw_encoder_edge (each one an encoder error for the decoder). */
int sim_board_inject_encoder_glitch(sim_board_t *b, uint32_t axis);

/* Mean wall time of one fw_control_tick on this board (all axes), ns, over n ticks timed with
 * CLOCK_MONOTONIC.  The ticks run on the board's firmware state (the virtual clock does not advance
 * and the plant is not stepped). */
double sim_board_bench_control_tick_ns(sim_board_t *b, uint32_t n);

#endif
