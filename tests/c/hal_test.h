/* hal_test.h -- a recording HAL for the C unit tests: what the firmware wrote (PWM per axis, UART
 * bytes, CAN frames, EEPROM, baud) is kept here for the tests to inspect, and the sensed inputs (current,
 * voltage) are set by the tests.  hal_test_reset() returns everything to a blank board
 * (erased EEPROM = 0xFF, as on the AVR).
 */
#ifndef HAL_TEST_H
#define HAL_TEST_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"

#define HAL_TEST_MAX_AXES 8
#define HAL_TEST_TX_CAP 4096u
#define HAL_TEST_CAN_CAP 512u

typedef struct {
    uint16_t cob_id;
    uint8_t len;
    uint8_t data[8];
} hal_test_can_frame_t;

extern int16_t hal_test_pwm[HAL_TEST_MAX_AXES];      /* last duty written per axis */
extern uint32_t hal_test_pwm_writes;                 /* hal_pwm_write calls since reset */
extern int16_t hal_test_current_mA[HAL_TEST_MAX_AXES];
extern bool hal_test_current_stale; /* hal_current_rounds stays: no new current sample */
extern uint16_t hal_test_voltage_dV;
extern int16_t hal_test_temperature_C[HAL_TEST_MAX_AXES];
extern uint8_t hal_test_bridge_fault[HAL_TEST_MAX_AXES];
extern uint8_t hal_test_reset_cause;                 /* what hal_reset_cause answers */
extern uint8_t hal_test_restarted;                   /* bit k: hal_axis_restart(k) was called */
extern uint8_t hal_test_tx[HAL_TEST_TX_CAP];         /* UART bytes out since the last tx clear */
extern uint16_t hal_test_tx_len;
extern bool hal_test_tx_overflow;                    /* more than HAL_TEST_TX_CAP bytes queued */
extern hal_test_can_frame_t hal_test_can[HAL_TEST_CAN_CAP]; /* CAN frames sent since the clear */
extern uint16_t hal_test_can_len;
extern bool hal_test_can_overflow;                   /* more than HAL_TEST_CAN_CAP frames sent */
extern uint8_t hal_test_eeprom[HAL_EEPROM_SIZE];
extern uint32_t hal_test_eeprom_writes;              /* hal_eeprom_write calls since reset */
extern bool hal_test_eeprom_out_of_range;            /* an access beyond HAL_EEPROM_SIZE happened */
extern uint32_t hal_test_baud;                       /* last hal_uart_set_baud, 0 = never set */
extern uint32_t hal_test_baud_changes;
extern uint16_t hal_test_baud_tx_len;                /* hal_test_tx_len at the last baud set */
extern uint32_t hal_test_reply_delay_us;             /* the last hal_uart_reply_delay_us */
extern uint16_t hal_test_rx_overruns;                /* what hal_uart_rx_overruns reports */

/* Blank board: no TX, erased EEPROM, zero current, 24.0 V supply, 25 degrees C, no bridge fault,
 * a power-on reset, no baud set. */
void hal_test_reset(void);
/* Forget the UART bytes seen so far (keeps everything else). */
void hal_test_tx_clear(void);
/* Forget the CAN frames seen so far. */
void hal_test_can_clear(void);

#endif
