/* CiA 301 dynamic PDO mapping (each step of the procedure and each refusal) and store / restore
 * (0x1010 / 0x1011) across reset node, reset communication and a power cycle. */
#include <string.h>

#include "co_client.h"
#include "harness.h"

static fw_t fw;

#define SAVE 0x65766173u /* "save" */
#define LOAD 0x64616F6Cu /* "load" */

static int64_t value(uint8_t node, uint16_t index, uint8_t sub)
{
    int64_t v = 0;
    CHECK_EQ_INT(coc_sdo_read(&fw, node, index, sub, &v), 0);
    return v;
}

static uint32_t write(uint8_t node, uint16_t index, uint8_t sub, uint32_t v, uint8_t size)
{
    return coc_sdo_write(&fw, node, index, sub, v, size);
}

/* RPDO1 of node 1 remapped to controlword + target position, by the CiA 301 procedure. */
static void remap_rpdo1(void)
{
    CHECK_EQ_INT(write(1, 0x1400, 1, 0x80000201u, 4), 0); /* 1. not valid */
    CHECK_EQ_INT(write(1, 0x1600, 0, 0, 1), 0);           /* 2. no entries */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x60400010u, 4), 0); /* 3. the entries */
    CHECK_EQ_INT(write(1, 0x1600, 2, 0x607A0020u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1600, 0, 2, 1), 0);           /* 4. their number */
    CHECK_EQ_INT(write(1, 0x1400, 1, 0x201, 4), 0);       /* 5. valid */
}

TEST(canopen_pdo_remap_refusals)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    /* the PDO is valid: its mapping stays */
    CHECK_EQ_INT(write(1, 0x1600, 0, 0, 1), 0x08000022);
    CHECK_EQ_INT(write(1, 0x1600, 2, 0x607A0020u, 4), 0x08000022);
    CHECK_EQ_INT(write(1, 0x1400, 1, 0x80000201u, 4), 0);
    /* sub 0 is not 0: no entry changes */
    CHECK_EQ_INT(write(1, 0x1600, 2, 0x607A0020u, 4), 0x08000022);
    CHECK_EQ_INT(write(1, 0x1600, 0, 0, 1), 0);
    CHECK_EQ_INT(write(1, 0x1600, 0, 9, 1), 0x06090030); /* more than 8 entries */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x20000020u, 4), 0x06020000); /* no object */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x10180920u, 4), 0x06090011); /* no sub-index */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x10000020u, 4), 0x06040041); /* not mappable */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x60410010u, 4), 0x06040041); /* read-only in an RPDO */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x607A0010u, 4), 0x06040041); /* not the object's width */
    CHECK_EQ_INT(write(1, 0x1600, 9, 0x60400010u, 4), 0x06090011); /* entries are 1..8 */
    CHECK_EQ_INT(write(1, 0x1600, 1, 0x60400010u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1600, 2, 0x607A0020u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1600, 0, 3, 1), 0x06040042); /* entry 3 is empty */
    CHECK_EQ_INT(write(1, 0x1600, 3, 0x60FF0020u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1600, 0, 3, 1), 0x06040042); /* 80 bits */
    CHECK_EQ_INT(write(1, 0x1600, 3, 0, 4), 0);           /* cleared again */
    CHECK_EQ_INT(write(1, 0x1600, 0, 2, 1), 0);
    CHECK_EQ_INT(value(1, 0x1600, 0), 2);
    /* a TPDO maps read-only objects */
    CHECK_EQ_INT(write(1, 0x1800, 1, 0xC0000181u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 0, 0, 1), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 2, 0x60640020u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 2, 0x10080008u, 4), 0x06040041); /* a string */
}

TEST(canopen_pdo_remap_takes_effect)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    remap_rpdo1();
    /* TPDO1: statusword + position actual + modes of operation display (7 bytes) */
    CHECK_EQ_INT(write(1, 0x1800, 1, 0xC0000181u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 0, 0, 1), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 2, 0x60640020u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 3, 0x60610008u, 4), 0);
    CHECK_EQ_INT(write(1, 0x1A00, 0, 3, 1), 0);
    CHECK_EQ_INT(write(1, 0x1800, 1, 0x40000181u, 4), 0);
    coc_nmt(&fw, 0x01, 1);
    CHECK_EQ_INT(write(1, 0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(write(1, 0x6040, 0, 0x0F, 2), 0);
    uint8_t rpdo[6];
    coc_put_le(rpdo, 0x1F, 2); /* new set-point with its target in one frame */
    coc_put_le(rpdo + 2, 2500, 4);
    coc_send(&fw, 0x201, rpdo, 6);
    CHECK_EQ_INT(fw.axis[0].goal_position, 2500);
    hal_test_can_clear();
    coc_tick_ms(&fw, 1);
    const hal_test_can_frame_t *f = coc_last(0x181);
    CHECK(f != NULL);
    CHECK_EQ_INT(f->len, 7);
    CHECK_EQ_INT(coc_le(f->data, 2) & 0x6F, 0x27);
    CHECK_EQ_INT(f->data[6], 1); /* profile position */
}

TEST(canopen_store_survives_reset_and_power_cycle)
{
    coc_boot(&fw, 2);
    coc_tick_ms(&fw, 1);
    remap_rpdo1();
    CHECK_EQ_INT(write(1, 0x1017, 0, 500, 2), 0);
    CHECK_EQ_INT(write(1, 0x6007, 0, 2, 2), 0);
    CHECK_EQ_INT(write(1, 0x6081, 0, 12345, 4), 0); /* a RAM item of the control table */
    CHECK_EQ_INT(write(1, 0x1010, 1, 0x1234, 4), 0x08000020); /* not "save" */
    CHECK_EQ_INT(write(1, 0x1011, 1, SAVE, 4), 0x08000020);   /* not "load" */
    CHECK_EQ_INT(value(1, 0x1010, 1), 1);                     /* saves on command */
    CHECK_EQ_INT(write(1, 0x1010, 1, SAVE, 4), 0);
    coc_nmt(&fw, 0x81, 1); /* reset node */
    CHECK_EQ_INT(value(1, 0x1600, 0), 2);
    CHECK_EQ_INT(value(1, 0x1600, 2), 0x607A0020);
    CHECK_EQ_INT(value(1, 0x1017, 0), 500);
    CHECK_EQ_INT(value(1, 0x6007, 0), 2);
    CHECK_EQ_INT(value(1, 0x6081, 0), 12345);
    CHECK_EQ_INT(value(2, 0x1600, 0), 1); /* node 2 has its own record */
    /* power cycle, the EEPROM kept */
    fw_init(&fw, 2);
    CHECK_EQ_INT(value(1, 0x1600, 2), 0x607A0020);
    CHECK_EQ_INT(value(1, 0x6081, 0), 12345);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 7, 1), 1); /* the control table's slot is intact */
    CHECK_EQ_INT(fw_table_read(&fw, 1, 7, 1), 2);
    /* restore communication: at the next reset communication, the application stays */
    CHECK_EQ_INT(write(1, 0x1011, 2, LOAD, 4), 0);
    CHECK_EQ_INT(value(1, 0x1017, 0), 500);
    coc_nmt(&fw, 0x82, 1);
    CHECK_EQ_INT(value(1, 0x1600, 0), 1);
    CHECK_EQ_INT(value(1, 0x1600, 2), 0);
    CHECK_EQ_INT(value(1, 0x1017, 0), 100);
    coc_nmt(&fw, 0x81, 1);
    CHECK_EQ_INT(value(1, 0x6007, 0), 2);
    /* store the communication part only: the application comes back from its own record */
    CHECK_EQ_INT(write(1, 0x6007, 0, 3, 2), 0);
    CHECK_EQ_INT(write(1, 0x1017, 0, 250, 2), 0);
    CHECK_EQ_INT(write(1, 0x1010, 2, SAVE, 4), 0);
    coc_nmt(&fw, 0x81, 1);
    CHECK_EQ_INT(value(1, 0x1017, 0), 250);
    CHECK_EQ_INT(value(1, 0x6007, 0), 2);
    /* restore all: the defaults at reset node */
    CHECK_EQ_INT(write(1, 0x1011, 1, LOAD, 4), 0);
    coc_nmt(&fw, 0x81, 1);
    CHECK_EQ_INT(value(1, 0x1017, 0), 100);
    CHECK_EQ_INT(value(1, 0x6007, 0), 1);
    CHECK_EQ_INT(value(1, 0x6081, 0), 0);
}

TEST(canopen_store_of_a_broken_record_is_not_taken)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(write(1, 0x1017, 0, 500, 2), 0);
    CHECK_EQ_INT(write(1, 0x1010, 2, SAVE, 4), 0);
    /* one bit of the record flipped: its CRC fails, the defaults stand */
    hal_test_eeprom[CO_STORE_BASE(0) + 8] ^= 0x01u;
    coc_nmt(&fw, 0x82, 1);
    CHECK_EQ_INT(value(1, 0x1017, 0), 100);
}
