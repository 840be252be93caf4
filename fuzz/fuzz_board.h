/* fuzz_board.h -- what both firmware harnesses do to the board beside their protocol: encoder
 * edges from the input, and the PWM check after a tick. */
#ifndef FUZZ_BOARD_H
#define FUZZ_BOARD_H

#include "control_table.h"
#include "fuzz_input.h"
#include "fw.h"
#include "hal_test.h"

/* Encoder edges on one axis: a walk of (int8) steps in Gray code, the sign its direction. */
static inline void fuzz_encoder(fw_t *fw, fuzz_input_t *in)
{
    static const uint8_t gray[4] = {0u, 1u, 3u, 2u};
    static uint8_t phase[FW_MAX_AXES];
    uint8_t k = (uint8_t)(fuzz_take(in) % fw->n_axes);
    int8_t steps = (int8_t)fuzz_take(in);
    for (int i = 0; i < (steps < 0 ? -steps : steps); i++) {
        phase[k] = (uint8_t)((phase[k] + (steps < 0 ? 3u : 1u)) & 3u);
        fw_encoder_edge(fw, k, gray[phase[k]]);
    }
}

/* After a tick: |PWM| <= PWM Limit (36) of each axis, and 0 with torque off. */
static inline void fuzz_check_pwm(const fw_t *fw)
{
    for (uint8_t k = 0; k < fw->n_axes; k++) {
        int32_t lim = (int32_t)fw_table_read(fw, k, CT_ADDR_PWM_LIMIT, CT_LEN_PWM_LIMIT);
        int32_t pwm = hal_test_pwm[k];
        FUZZ_CHECK(pwm <= lim && pwm >= -lim, "axis %u: PWM %d beyond the limit %d", k, pwm, lim);
        if (fw_table_read(fw, k, CT_ADDR_TORQUE_ENABLE, 1) == 0)
            FUZZ_CHECK(pwm == 0, "axis %u: PWM %d with torque off", k, pwm);
    }
}

#endif
