/* axis_avr_layout.h -- byte offsets of the axis_t fields that axis_tick_avr.S reads and writes, on
 * the AVR (avr-gcc: 2-byte enums, no padding), and those of its parts that the other assembly
 * reaches (pid_mul_avr.h, pid_step_avr.h, profile_avr.S): one table.  avr_asm_checks.c checks
 * every one against offsetof() at compile time, so a change of axis.h, pid.h or profile.h that
 * moves one fails the AVR build until this follows. */
#ifndef AXIS_AVR_LAYOUT_H
#define AXIS_AVR_LAYOUT_H

#include "board_config.h" /* PID_DT_SLOTS: the Uno keeps one slot (the parts after vel move) */
#ifndef PID_DT_SLOTS
#define PID_DT_SLOTS 2 /* pid.h's default */
#endif

/* axis_t, from its start (all < 64: reached from the axis pointer in one instruction) */
#define AX_QDEC_COUNT 0
#define AX_QDEC_ERROR 7
#define AX_PRESENT_POSITION 8
#define AX_PRESENT_PWM 12
#define AX_HW_ERROR 14
#define AX_TORQUE_ON 15
#define AX_FAST 16
#define AX_MODE 17
#define AX_PID_ORIGIN 19
#define AX_OVERLOAD_US 23
#define AX_DT_S 27
#define AX_DT_US 31
#define AX_STALL_W_Q18 35
#define AX_PWM_LIMIT 39
#define AX_SHUTDOWN_MASK 41
/* the parts, and the fields in each, from the part's start */
#ifdef FW_NO_CURRENT_SENSE
#define AX_VEL 86
#else
#define AX_VEL 100 /* axis_config_t holds the current loop's settings too */
#endif
#define VEL_COUNT_REF 0
#define VEL_R_Q16 4
#define VEL_W_Q18 8
#define VEL_SLOT0_DT 20
#define VEL_SLOT0_C 24 /* pid_coef_t[3]: k1*dt, k2*dt^2, 1/(1024*dt) */
#define AX_PROFILE (AX_VEL + 20 + PID_DT_SLOTS * 13) /* + sizeof(vel_est_t) */
#define AX_POS_PID (AX_PROFILE + 114) /* + sizeof(profile_t) */
/* pid_coef_t */
#define PID_COEF_M 0
#define PID_COEF_S 2
#define PID_COEF_SIZE 3
/* pid_ctrl_t (pid_step_avr.h) */
#define P_OUT_MIN 16
#define P_OUT_MAX 20
#define P_I_MIN 24
#define P_I_MAX 28
#define P_INTEG 32
#define P_DERIV 36
#define P_PREV_MEAS 40
#define P_PREV_ERR 44
#define P_HAS_PREV 48
#define P_OUT 49
#define P_C_KP 53
#define P_SLOT0_DT 56 /* pid_dt_cache_t slot 0: the period, then its coefficients c[3]: */
#define P_SLOT0_C 60
#define C_POLE 0 /* pid_coef_t c[3]: a, Kd/(Tf + dt), Ki*dt */
#define C_DG 3
#define C_IG 6
/* profile_t (profile_avr.S, axis_tick_avr.S) */
#define PR_POS_COUNTS 0
#define PR_POS_FRAC 4
#define PR_VEL_Q8 8
#define PR_DONE 12
#define PR_PHASE 13
#define PR_RUN 30
#define PR_INC_DT_US 34
#define PR_DX 38 /* profile_q32_t: counts, then frac (PR_Q32_FRAC) */
#define PR_DDX 46
#define PR_DV_Q8 54
#define PR_Q32_FRAC 4
/* sizeof(axis_t): the two PIDs (pid_ctrl_t) and the velocity ramp, stopped and the goals after;
 * then, with a current sense, the current loop (pid_ctrl_t, pid_coef_t, two int16_t, two
 * bools) */
#ifdef FW_NO_CURRENT_SENSE
#define AX_CURRENT_SIZE 0
#else
#define AX_CURRENT_SIZE (56 + PID_DT_SLOTS * 13 + 3 + 2 + 2 + 1 + 1)
#endif
/* last, the dead-channel check's state (two uint16_t, three bytes) */
#define AX_DEAD_CHANNEL_SIZE (2 + 2 + 1 + 1 + 1)
#define AX_SIZE (AX_POS_PID + 2 * (56 + PID_DT_SLOTS * 13) + 19 + AX_CURRENT_SIZE + \
                 AX_DEAD_CHANNEL_SIZE)

#endif
