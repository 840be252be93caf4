/* hal_sim.c -- hal.h for the virtual board; see hal_sim.h for how a call finds its board. */
#include "hal_sim.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static __thread sim_hal_t *sim_hal_current;

static sim_hal_t *current(const char *fn)
{
    if (sim_hal_current == NULL) {
        fprintf(stderr, "hal_sim: %s called with no virtual board selected on this thread\n", fn);
        abort();
    }
    return sim_hal_current;
}

void sim_hal_init(sim_hal_t *hal)
{
    memset(hal, 0, sizeof *hal);
    memset(hal->eeprom, 0xFF, sizeof hal->eeprom);
    hal->baud = 1000000u;
}

void sim_hal_select(sim_hal_t *hal)
{
    sim_hal_current = hal;
}

uint32_t sim_hal_tx_take(sim_hal_t *hal, uint8_t *out, uint32_t cap)
{
    uint32_t n = hal->tx_len < cap ? hal->tx_len : cap;
    for (uint32_t k = 0; k < n; k++) {
        out[k] = hal->tx[(hal->tx_head + k) % SIM_HAL_TX_CAP];
    }
    hal->tx_head = (hal->tx_head + n) % SIM_HAL_TX_CAP;
    hal->tx_len -= n;
    return n;
}

int sim_hal_can_take(sim_hal_t *hal, sim_can_frame_t *out)
{
    if (hal->can_tx_len == 0) {
        return 0;
    }
    *out = hal->can_tx[hal->can_tx_head];
    hal->can_tx_head = (hal->can_tx_head + 1) % SIM_HAL_CAN_TX_CAP;
    hal->can_tx_len--;
    return 1;
}

void hal_pwm_write(uint8_t axis, int16_t duty)
{
    sim_hal_t *hal = current(__func__);
    if (axis >= SIM_HAL_MAX_AXES) {
        return;
    }
    hal->pwm[axis] = duty > HAL_PWM_MAX ? HAL_PWM_MAX : (duty < -HAL_PWM_MAX ? -HAL_PWM_MAX : duty);
}

int16_t hal_current_read_mA(uint8_t axis)
{
    sim_hal_t *hal = current(__func__);
    return axis < SIM_HAL_MAX_AXES ? hal->current_mA[axis] : 0;
}

uint8_t hal_current_rounds(void)
{
    return current(__func__)->current_rounds;
}

uint16_t hal_input_voltage_read_dV(void)
{
    return current(__func__)->input_voltage_dV;
}

int16_t hal_temperature_read_C(uint8_t axis)
{
    sim_hal_t *hal = current(__func__);
    return axis < SIM_HAL_MAX_AXES ? hal->temperature_C[axis] : 0;
}

uint8_t hal_bridge_fault(uint8_t axis)
{
    sim_hal_t *hal = current(__func__);
    return axis < SIM_HAL_MAX_AXES ? hal->bridge_fault[axis] : 0;
}

uint8_t hal_reset_cause(void)
{
    return current(__func__)->reset_cause;
}

void hal_axis_restart(uint8_t axis)
{
    (void)axis; /* the virtual board's guards are the firmware's own: nothing is cut off */
    (void)current(__func__);
}

void hal_uart_write(const uint8_t *data, uint16_t len)
{
    sim_hal_t *hal = current(__func__);
    for (uint16_t k = 0; k < len; k++) {
        if (hal->tx_len == SIM_HAL_TX_CAP) {
            hal->tx_dropped += (uint32_t)(len - k);
            return;
        }
        hal->tx[(hal->tx_head + hal->tx_len) % SIM_HAL_TX_CAP] = data[k];
        hal->tx_len++;
        hal->tx_written++;
    }
}

uint16_t hal_uart_rx_overruns(void)
{
    return (uint16_t)current(__func__)->rx_overruns;
}

void hal_uart_set_baud(uint32_t baud)
{
    current(__func__)->baud = baud;
}

void hal_uart_reply_delay_us(uint32_t us)
{
    sim_hal_t *hal = current(__func__);
    if (us != 0u && hal->reply_delay_us == 0u) { /* the first of a burst */
        hal->reply_delay_us = us;
        hal->reply_delay_at = hal->tx_written;
    }
}

void hal_can_send(uint16_t cob_id, const uint8_t *data, uint8_t len)
{
    sim_hal_t *hal = current(__func__);
    if (hal->can_tx_len == SIM_HAL_CAN_TX_CAP) {
        hal->can_tx_dropped++; /* a full controller: the frame is lost, the firmware goes on */
        return;
    }
    sim_can_frame_t *f = &hal->can_tx[(hal->can_tx_head + hal->can_tx_len) % SIM_HAL_CAN_TX_CAP];
    f->cob_id = cob_id & 0x7FFu;
    f->len = len > 8 ? 8 : len;
    memcpy(f->data, data, f->len);
    hal->can_tx_len++;
}

void hal_eeprom_read(uint16_t addr, uint8_t *data, uint16_t len)
{
    sim_hal_t *hal = current(__func__);
    for (uint16_t k = 0; k < len; k++) {
        uint32_t a = (uint32_t)addr + k;
        data[k] = a < HAL_EEPROM_SIZE ? hal->eeprom[a] : 0xFFu;
    }
}

void hal_eeprom_write(uint16_t addr, const uint8_t *data, uint16_t len)
{
    sim_hal_t *hal = current(__func__);
    for (uint16_t k = 0; k < len; k++) {
        uint32_t a = (uint32_t)addr + k;
        if (a < HAL_EEPROM_SIZE) {
            hal->eeprom[a] = data[k];
        }
    }
}
