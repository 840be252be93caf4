/* control_table.h -- one axis' Dynamixel control table: a byte image at the X-series addresses,
 * generated from control_table.def, with the protocol's write rules and the EEPROM copy.
 *
 * The image is what the wire sees (little endian, unused addresses read 0).  Writes go through
 * ct_write(), which applies the rules of Dynamixel Protocol 2.0 and is all-or-nothing:
 *
 *   condition (first offending item in address order wins)          error
 *   len == 0                                                          CT_ERR_DATA_LENGTH
 *   range beyond the table, or a byte of it at no item's address      CT_ERR_ACCESS
 *   range starts or ends inside an item (part of an item)             CT_ERR_DATA_LENGTH
 *   read-only item                                                    CT_ERR_ACCESS
 *   EEPROM item while Torque Enable = 1                               CT_ERR_ACCESS
 *   value outside the item's MIN..MAX, Operating Mode not 0/1/3/4/5/16 (enums.def;
 *   0 and 5 only with a current sense: axis_mode_available),
 *   Bus Watchdog written as -1 or non-zero while tripped,
 *   a goal (100/102/104/116) while the bus watchdog has tripped       CT_ERR_DATA_RANGE
 *   Goal Position outside Min..Max Position Limit (position mode),
 *   |Goal Velocity| > Velocity Limit, |Goal PWM| > PWM Limit,
 *   |Goal Current| > Current Limit                                    CT_ERR_DATA_LIMIT
 *
 * (The e-manual's error table: Access Error for read-only or undefined addresses and for EEPROM
 * writes under torque, Data Length Error for writing part of an item.)
 */
#ifndef CONTROL_TABLE_H
#define CONTROL_TABLE_H

#include <stdbool.h>
#include <stdint.h>

#include "axis.h"

/* Item addresses: CT_ADDR_<NAME> = address, CT_LEN_<NAME> = width in bytes. */
enum {
#define CT_ITEM(name, addr, size, sign, area, access, def, min, max) CT_ADDR_##name = (addr),
#include "control_table.def"
#undef CT_ITEM
};
enum {
#define CT_ITEM(name, addr, size, sign, area, access, def, min, max) CT_LEN_##name = (size),
#include "control_table.def"
#undef CT_ITEM
};

/* addresses 0..146 (146 is Present Temperature on the X series; hilbridge has none, it reads 0) */
#define CT_SIZE 147u
#define CT_EEPROM_SIZE 64u  /* addresses 0..63 are the EEPROM area, 64.. RAM */

/* Why the table refuses an access (the rules above): its own reasons, which each protocol face
 * reports in its terms -- the Dynamixel slave as the status packet's error number (numbered
 * alike, so it passes them on as they are: dxl_slave.c checks that), a CANopen node as an SDO
 * abort code (canopen.c). */
typedef uint8_t ct_err_t;
enum {
    CT_OK = 0,
    CT_ERR_DATA_RANGE = 4,  /* outside the item's range, or a goal refused */
    CT_ERR_DATA_LENGTH = 5, /* no bytes, or part of an item */
    CT_ERR_DATA_LIMIT = 6,  /* beyond a limit another item sets */
    CT_ERR_ACCESS = 7,      /* beyond the table, no item's, read-only, or EEPROM under torque */
};

/* Bus Watchdog (98) reads this once it has tripped (-1 as a signed byte). */
#define CT_BUS_WATCHDOG_TRIPPED 0xFFu
#define CT_BUS_WATCHDOG_UNIT_MS 20u

/* Factory reset options (FACTORY_RESET parameter 1). */
#define CT_RESET_ALL 0xFFu
#define CT_RESET_KEEP_ID 0x01u
#define CT_RESET_KEEP_ID_BAUD 0x02u

/* The longest write the rules let through: a run of adjacent writable items with no byte between
 * them that is read-only or no item's, Goal PWM .. Goal Position (100..119) in control_table.def.
 * REG_WRITE holds this much (dxl_slave.c refuses a longer one, should the .def ever allow it). */
#define CT_REG_MAX 20u

/* One item's descriptor, as in control_table.def. */
typedef struct {
    uint8_t addr, size;
    bool is_signed, eeprom, writable;
    int32_t def, min, max;
} ct_item_t;

typedef struct {
    uint8_t image[CT_SIZE];
    /* REG_WRITE held until ACTION; valid while Registered Instruction (69) = 1 */
    uint8_t reg_addr;
    uint8_t reg_len;
    uint8_t reg_data[CT_REG_MAX];
} ct_t;

/* Descriptor of the item starting at addr; false if no item starts there. */
bool ct_item_at(uint16_t addr, ct_item_t *item);

/* Factory image of axis k (0-based): every item at its default, ID = CT_DEFAULT_ID + k. */
void ct_factory_defaults(ct_t *t, uint8_t k);
/* FACTORY_RESET of axis k with option CT_RESET_*: defaults, keeping ID and/or baud rate. */
void ct_factory_reset(ct_t *t, uint8_t k, uint8_t option);
/* RAM items back to their defaults (after a reboot); the EEPROM area is kept. */
void ct_ram_defaults(ct_t *t);

/* Unsigned little-endian value of size (1, 2, 4) bytes at addr; ct_get_s sign-extends it. */
uint32_t ct_get(const ct_t *t, uint16_t addr, uint8_t size);
int32_t ct_get_s(const ct_t *t, uint16_t addr, uint8_t size);
/* Store value (two's complement for signed items) without any checks: the firmware's own
 * updates of present values and state. */
void ct_put(ct_t *t, uint16_t addr, uint8_t size, uint32_t value);

/* READ of [addr, addr+len) (the bytes are image + addr): CT_ERR_ACCESS beyond the table,
 * CT_ERR_DATA_LENGTH for len == 0; any address inside the table may be read. */
ct_err_t ct_read_check(uint16_t addr, uint16_t len);
/* The write rules above without changing the table (REG_WRITE validates with this). */
ct_err_t ct_check_write(const ct_t *t, uint16_t addr, const uint8_t *data, uint16_t len);
/* Store data at [addr, addr+len) unchecked: for a write ct_check_write has just passed. */
void ct_store(ct_t *t, uint16_t addr, const uint8_t *data, uint16_t len);
/* Check, then store all of data or nothing (CT_OK: stored). */
ct_err_t ct_write(ct_t *t, uint16_t addr, const uint8_t *data, uint16_t len);
/* True if [addr, addr+len) overlaps the item [item_addr, item_addr+item_size). */
bool ct_range_touches(uint16_t addr, uint16_t len, uint16_t item_addr, uint8_t item_size);

/* The axis settings the table describes, converted from table scaling (see control_table.def). */
void ct_axis_config(const ct_t *t, axis_config_t *cfg);

/* EEPROM copy of axis k's EEPROM area: a slot of magic "HB", layout version, the 64 bytes and a
 * CRC-16 over version + bytes.  Load refuses (returns false, table untouched) a slot that is
 * blank, of another layout, corrupt, or holds a value outside its item's range. */
#define CT_EEPROM_VERSION 1u
#define CT_EEPROM_SLOT_SIZE (2u + 1u + CT_EEPROM_SIZE + 2u)
bool ct_eeprom_save(const ct_t *t, uint8_t k); /* false: slot k beyond HAL_EEPROM_SIZE */
bool ct_eeprom_load(ct_t *t, uint8_t k);

/* Baud Rate (8) value -> bit/s; 0 for a value outside 0..7. */
uint32_t ct_baud_bps(uint8_t code);

#endif
