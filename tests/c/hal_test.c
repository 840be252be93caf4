/* hal_test.c -- the recording HAL of the C unit tests (see hal_test.h). */
#include "hal_test.h"

#include <string.h>

int16_t hal_test_pwm[HAL_TEST_MAX_AXES];
uint32_t hal_test_pwm_writes;
int16_t hal_test_current_mA[HAL_TEST_MAX_AXES];
static uint8_t hal_test_current_rounds;
bool hal_test_current_stale;
uint16_t hal_test_voltage_dV;
uint8_t hal_test_tx[HAL_TEST_TX_CAP];
uint16_t hal_test_tx_len;
bool hal_test_tx_overflow;
hal_test_can_frame_t hal_test_can[HAL_TEST_CAN_CAP];
uint16_t hal_test_can_len;
bool hal_test_can_overflow;
uint8_t hal_test_eeprom[HAL_EEPROM_SIZE];
uint32_t hal_test_eeprom_writes;
bool hal_test_eeprom_out_of_range;
uint32_t hal_test_baud;
uint32_t hal_test_baud_changes;
uint16_t hal_test_baud_tx_len;
uint32_t hal_test_reply_delay_us;
uint16_t hal_test_rx_overruns;
int16_t hal_test_temperature_C[HAL_TEST_MAX_AXES];
uint8_t hal_test_bridge_fault[HAL_TEST_MAX_AXES];
uint8_t hal_test_reset_cause;
uint8_t hal_test_restarted;

void hal_test_reset(void)
{
    memset(hal_test_pwm, 0, sizeof hal_test_pwm);
    hal_test_pwm_writes = 0;
    memset(hal_test_current_mA, 0, sizeof hal_test_current_mA);
    hal_test_current_stale = false;
    hal_test_voltage_dV = 240;
    for (int k = 0; k < HAL_TEST_MAX_AXES; k++)
        hal_test_temperature_C[k] = 25;
    memset(hal_test_bridge_fault, 0, sizeof hal_test_bridge_fault);
    hal_test_reset_cause = HAL_RESET_POWER_ON;
    hal_test_restarted = 0;
    hal_test_tx_clear();
    hal_test_can_clear();
    memset(hal_test_eeprom, 0xFF, sizeof hal_test_eeprom);
    hal_test_eeprom_writes = 0;
    hal_test_eeprom_out_of_range = false;
    hal_test_baud = 0;
    hal_test_baud_changes = 0;
    hal_test_baud_tx_len = 0;
    hal_test_reply_delay_us = 0;
    hal_test_rx_overruns = 0;
}

void hal_test_tx_clear(void)
{
    hal_test_tx_len = 0;
    hal_test_tx_overflow = false;
}

void hal_pwm_write(uint8_t axis, int16_t duty)
{
    if (axis < HAL_TEST_MAX_AXES)
        hal_test_pwm[axis] = duty;
    hal_test_pwm_writes++;
}

int16_t hal_current_read_mA(uint8_t axis)
{
    return axis < HAL_TEST_MAX_AXES ? hal_test_current_mA[axis] : 0;
}

uint8_t hal_current_rounds(void)
{
    if (!hal_test_current_stale)
        hal_test_current_rounds++; /* a new sample at every tick unless a test says not */
    return hal_test_current_rounds;
}

uint16_t hal_input_voltage_read_dV(void)
{
    return hal_test_voltage_dV;
}

int16_t hal_temperature_read_C(uint8_t axis)
{
    return axis < HAL_TEST_MAX_AXES ? hal_test_temperature_C[axis] : 0;
}

uint8_t hal_bridge_fault(uint8_t axis)
{
    return axis < HAL_TEST_MAX_AXES ? hal_test_bridge_fault[axis] : 0;
}

uint8_t hal_reset_cause(void)
{
    return hal_test_reset_cause;
}

void hal_axis_restart(uint8_t axis)
{
    if (axis < 8u)
        hal_test_restarted |= (uint8_t)(1u << axis);
}

void hal_uart_write(const uint8_t *data, uint16_t len)
{
    for (uint16_t i = 0; i < len; i++) {
        if (hal_test_tx_len == HAL_TEST_TX_CAP) {
            hal_test_tx_overflow = true;
            return;
        }
        hal_test_tx[hal_test_tx_len++] = data[i];
    }
}

void hal_test_can_clear(void)
{
    hal_test_can_len = 0;
    hal_test_can_overflow = false;
}

void hal_can_send(uint16_t cob_id, const uint8_t *data, uint8_t len)
{
    if (hal_test_can_len == HAL_TEST_CAN_CAP) {
        hal_test_can_overflow = true;
        return;
    }
    hal_test_can_frame_t *f = &hal_test_can[hal_test_can_len++];
    f->cob_id = cob_id;
    f->len = len;
    memset(f->data, 0, sizeof f->data);
    memcpy(f->data, data, len > 8u ? 8u : len);
}

void hal_uart_set_baud(uint32_t baud)
{
    hal_test_baud = baud;
    hal_test_baud_changes++;
    hal_test_baud_tx_len = hal_test_tx_len;
}

uint16_t hal_uart_rx_overruns(void)
{
    return hal_test_rx_overruns;
}

void hal_uart_reply_delay_us(uint32_t us)
{
    hal_test_reply_delay_us = us;
}

static bool eeprom_range_ok(uint16_t addr, uint16_t len)
{
    if ((uint32_t)addr + len > HAL_EEPROM_SIZE) {
        hal_test_eeprom_out_of_range = true;
        return false;
    }
    return true;
}

void hal_eeprom_read(uint16_t addr, uint8_t *data, uint16_t len)
{
    if (eeprom_range_ok(addr, len))
        memcpy(data, hal_test_eeprom + addr, len);
    else
        memset(data, 0xFF, len);
}

void hal_eeprom_write(uint16_t addr, const uint8_t *data, uint16_t len)
{
    if (eeprom_range_ok(addr, len))
        memcpy(hal_test_eeprom + addr, data, len);
    hal_test_eeprom_writes++;
}
