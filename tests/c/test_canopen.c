/* CiA 301 face of the firmware: NMT, heartbeat, SDO server (every object, every abort), PDOs,
 * SYNC -- driven as a CANopen master would, through fw_can_rx and the recorded CAN frames. */
#include <string.h>

#include "co_client.h"
#include "harness.h"

static fw_t fw;

static int64_t sdo_value(uint8_t node, uint16_t index, uint8_t sub)
{
    int64_t v = 0;
    uint32_t r = coc_sdo_read(&fw, node, index, sub, &v);
    CHECK_EQ_INT(r, 0);
    return v;
}

static uint32_t sdo_write(uint8_t node, uint16_t index, uint8_t sub, uint32_t value, uint8_t size)
{
    return coc_sdo_write(&fw, node, index, sub, value, size);
}

TEST(canopen_bootup_after_init)
{
    hal_test_reset();
    fw_init(&fw, 3);
    CHECK_EQ_INT(hal_test_can_len, 3);
    for (int k = 0; k < 3; k++) {
        CHECK_EQ_INT(hal_test_can[k].cob_id, 0x701 + k);
        CHECK_EQ_INT(hal_test_can[k].len, 1);
        CHECK_EQ_INT(hal_test_can[k].data[0], 0x00);
    }
}

TEST(canopen_heartbeat_every_producer_time)
{
    coc_boot(&fw, 2);
    coc_tick_ms(&fw, 99);
    CHECK_EQ_INT(coc_count(0x701), 0);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_count(0x701), 1);
    CHECK_EQ_INT(coc_count(0x702), 1);
    CHECK_EQ_INT(coc_last(0x701)->data[0], 0x7F); /* pre-operational */
    coc_tick_ms(&fw, 900);
    CHECK_EQ_INT(coc_count(0x701), 10);
    /* 0x1017 changes the period at once; 0 stops the heartbeat */
    CHECK_EQ_INT(sdo_write(1, 0x1017, 0, 30, 2), 0);
    hal_test_can_clear();
    coc_tick_ms(&fw, 300);
    CHECK_EQ_INT(coc_count(0x701), 10);
    CHECK_EQ_INT(coc_count(0x702), 3);
    CHECK_EQ_INT(sdo_write(1, 0x1017, 0, 0, 2), 0);
    hal_test_can_clear();
    coc_tick_ms(&fw, 500);
    CHECK_EQ_INT(coc_count(0x701), 0);
    /* a long tick sends one heartbeat, not a burst */
    hal_test_can_clear();
    fw_control_tick(&fw, 1.0f);
    CHECK_EQ_INT(coc_count(0x702), 1);
}

static int heartbeat_state(uint8_t node)
{
    hal_test_can_clear();
    coc_tick_ms(&fw, 100);
    const hal_test_can_frame_t *f = coc_last((uint16_t)(0x700 + node));
    return f ? f->data[0] : -1;
}

TEST(canopen_nmt_states_and_addressing)
{
    coc_boot(&fw, 3);
    coc_nmt(&fw, 0x01, 2); /* start node 2 only */
    CHECK_EQ_INT(heartbeat_state(2), 0x05);
    CHECK_EQ_INT(heartbeat_state(1), 0x7F);
    coc_nmt(&fw, 0x01, 0); /* all */
    CHECK_EQ_INT(heartbeat_state(1), 0x05);
    CHECK_EQ_INT(heartbeat_state(3), 0x05);
    coc_nmt(&fw, 0x02, 3);
    CHECK_EQ_INT(heartbeat_state(3), 0x04);
    /* stopped: no SDO answer */
    uint8_t req[8] = {0x40, 0x00, 0x10, 0x00};
    CHECK(coc_sdo_raw(&fw, 3, req) == NULL);
    coc_nmt(&fw, 0x80, 3);
    CHECK_EQ_INT(heartbeat_state(3), 0x7F);
    CHECK(coc_sdo_raw(&fw, 3, req) != NULL);
    /* malformed NMT (one byte) and unknown commands change nothing */
    uint8_t one[1] = {0x01};
    coc_send(&fw, 0x000, one, 1);
    coc_nmt(&fw, 0x55, 0);
    CHECK_EQ_INT(heartbeat_state(3), 0x7F);
}

TEST(canopen_nmt_reset_communication_restores_objects)
{
    coc_boot(&fw, 1);
    CHECK_EQ_INT(sdo_write(1, 0x1017, 0, 0, 2), 0);
    CHECK_EQ_INT(sdo_write(1, 0x1800, 2, 1, 1), 0);
    coc_nmt(&fw, 0x01, 1);
    hal_test_can_clear();
    coc_nmt(&fw, 0x82, 1);
    CHECK_EQ_INT(hal_test_can_len, 1); /* the boot-up */
    CHECK_EQ_INT(hal_test_can[0].cob_id, 0x701);
    CHECK_EQ_INT(hal_test_can[0].data[0], 0x00);
    CHECK_EQ_INT(sdo_value(1, 0x1017, 0), 100);
    CHECK_EQ_INT(sdo_value(1, 0x1800, 2), 255);
    CHECK_EQ_INT(heartbeat_state(1), 0x7F);
}

TEST(canopen_nmt_reset_node_reboots_the_axis)
{
    coc_boot(&fw, 2);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_write(2, 0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(sdo_write(2, 0x6040, 0, 0x0F, 2), 0);
    CHECK(fw.axis[1].torque_on);
    hal_test_can_clear();
    coc_nmt(&fw, 0x81, 2);
    CHECK(!fw.axis[1].torque_on);
    CHECK_EQ_INT(fw_table_read(&fw, 1, 64, 1), 0); /* Torque Enable */
    CHECK_EQ_INT(coc_count(0x702), 1);
    CHECK_EQ_INT(coc_last(0x702)->data[0], 0x00);
    CHECK_EQ_INT(coc_count(0x701), 0);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_statusword(&fw, 2) & 0x4F, 0x40); /* SWITCH ON DISABLED */
}

/* Every object of object_dictionary.def, read by expedited upload on node 2. */
TEST(canopen_sdo_upload_every_object)
{
    coc_boot(&fw, 2);
    coc_tick_ms(&fw, 1);
    static const struct {
        uint16_t index;
        uint8_t sub;
        int64_t value;
    } expect[] = {
        {0x1000, 0, 0x00020192}, {0x1001, 0, 0}, {0x1005, 0, 0x80}, {0x1014, 0, 0x82},
        {0x1016, 0, 4},          {0x1016, 1, 0},    {0x1016, 2, 0},    {0x1016, 3, 0},
        {0x1016, 4, 0},
        {0x1017, 0, 100},        {0x1018, 0, 4}, {0x1018, 1, 0},    {0x1018, 2, 18498},
        {0x1018, 3, 1},          {0x1018, 4, 2},
        {0x1010, 0, 3},          {0x1010, 1, 1},                    {0x1010, 3, 1},
        {0x1011, 0, 3},          {0x1011, 2, 1},
        /* CiA 402's predefined PDO set, PDO 5 the torque one (not valid) */
        {0x1400, 0, 2},          {0x1400, 1, 0x202},                {0x1400, 2, 255},
        {0x1401, 1, 0x302},      {0x1402, 1, 0x402},                {0x1403, 1, 0x502},
        {0x1404, 1, 0x80000682},
        {0x1600, 0, 1},          {0x1600, 1, 0x60400010},           {0x1600, 2, 0},
        {0x1601, 0, 2},          {0x1601, 1, 0x60400010},           {0x1601, 2, 0x60600008},
        {0x1602, 0, 2},          {0x1602, 2, 0x607A0020},           {0x1603, 2, 0x60FF0020},
        {0x1604, 0, 2},          {0x1604, 2, 0x60710010},           {0x1604, 8, 0},
        {0x1800, 0, 5},          {0x1800, 1, 0x40000182},           {0x1800, 2, 255},
        {0x1800, 3, 50},         {0x1800, 5, 20},
        {0x1801, 1, 0x40000282}, {0x1801, 5, 100},                    {0x1802, 1, 0x40000382},
        {0x1803, 1, 0xC0000482}, {0x1804, 1, 0xC00006C2},           {0x1804, 3, 50},
        {0x1A00, 0, 1},          {0x1A00, 1, 0x60410010},
        {0x1A01, 0, 2},          {0x1A01, 1, 0x60410010},           {0x1A01, 2, 0x60610008},
        {0x1A02, 2, 0x60640020}, {0x1A03, 2, 0x606C0020},           {0x1A04, 2, 0x60770010},
        {0x6007, 0, 1},
        {0x603F, 0, 0},          {0x6040, 0, 0},                    {0x6041, 0, 0x0240},
        {0x605A, 0, 6},          {0x6060, 0, 1},                    {0x6061, 0, 1},
        {0x6064, 0, 0},          {0x606C, 0, 0},                    {0x607A, 0, 0},
        {0x607D, 0, 2},          {0x607D, 1, (uint32_t)-1048575},             {0x607D, 2, 1048575},
        {0x6071, 0, 0},          {0x6075, 0, 3000},                 {0x6076, 0, 78},
        {0x6077, 0, 0},
        {0x6081, 0, 0},          {0x6083, 0, 0},                    {0x60FF, 0, 0},
        {0x6502, 0, 0x285}, /* bits 0, 2, 7, 9: PP, PV, CSP, CST */
    };
    for (size_t i = 0; i < sizeof expect / sizeof expect[0]; i++) {
        int64_t v = -12345;
        uint32_t r = coc_sdo_read(&fw, 2, expect[i].index, expect[i].sub, &v);
        if (r != 0 || v != expect[i].value)
            fprintf(stderr, "0x%04X/%u: abort 0x%08X value %lld\n", expect[i].index,
                    expect[i].sub, r, (long long)v);
        CHECK_EQ_INT(r, 0);
        CHECK_EQ_INT(v, expect[i].value);
    }
}

TEST(canopen_sdo_upload_indicates_the_object_size)
{
    coc_boot(&fw, 1);
    uint8_t req[8] = {0x40, 0x17, 0x10, 0x00}; /* 0x1017 UNSIGNED16 */
    const hal_test_can_frame_t *f = coc_sdo_raw(&fw, 1, req);
    CHECK(f != NULL);
    CHECK_EQ_INT(f->data[0], 0x4B);
    uint8_t req8[8] = {0x40, 0x60, 0x60, 0x00}; /* 0x6060 INTEGER8 */
    f = coc_sdo_raw(&fw, 1, req8);
    CHECK(f != NULL);
    CHECK_EQ_INT(f->data[0], 0x4F);
    uint8_t req32[8] = {0x40, 0x00, 0x10, 0x00};
    f = coc_sdo_raw(&fw, 1, req32);
    CHECK(f != NULL);
    CHECK_EQ_INT(f->data[0], 0x43);
    CHECK_EQ_INT(coc_le(f->data + 4, 4), 0x00020192);
}

TEST(canopen_sdo_segmented_upload_of_device_name)
{
    coc_boot(&fw, 1);
    uint8_t req[8] = {0x40, 0x08, 0x10, 0x00};
    const hal_test_can_frame_t *f = coc_sdo_raw(&fw, 1, req);
    CHECK(f != NULL);
    CHECK_EQ_INT(f->data[0], 0x41);
    uint32_t size = coc_le(f->data + 4, 4);
    CHECK_EQ_INT(size, strlen("hilbridge axis"));
    char name[32] = {0};
    uint32_t got = 0;
    uint8_t toggle = 0;
    for (int seg = 0; seg < 5 && got < size; seg++) {
        uint8_t s[8] = {(uint8_t)(0x60 | toggle)};
        f = coc_sdo_raw(&fw, 1, s);
        CHECK(f != NULL);
        if (f == NULL)
            return;
        CHECK_EQ_INT(f->data[0] & 0xE0, 0x00);
        CHECK_EQ_INT(f->data[0] & 0x10, toggle);
        int n = 7 - ((f->data[0] >> 1) & 7);
        memcpy(name + got, f->data + 1, (size_t)n);
        got += (uint32_t)n;
        CHECK_EQ_INT(f->data[0] & 1, got == size);
        toggle ^= 0x10;
    }
    CHECK(strcmp(name, "hilbridge axis") == 0);
    /* a segment request with no transfer in progress */
    uint8_t s[8] = {0x60};
    CHECK_EQ_INT(coc_abort_code(coc_sdo_raw(&fw, 1, s)), 0x05040001);
    /* a toggle bit not alternated aborts the transfer */
    coc_sdo_raw(&fw, 1, req);
    coc_sdo_raw(&fw, 1, s);
    f = coc_sdo_raw(&fw, 1, s);
    CHECK_EQ_INT(coc_abort_code(f), 0x05030000);
    CHECK_EQ_INT(coc_le(f->data + 1, 2), 0x1008);
}

TEST(canopen_sdo_segmented_download)
{
    coc_boot(&fw, 1);
    uint8_t init[8] = {0x21, 0x17, 0x10, 0x00, 2, 0, 0, 0}; /* size indicated: 2 */
    const hal_test_can_frame_t *f = coc_sdo_raw(&fw, 1, init);
    CHECK(f != NULL && f->data[0] == 0x60);
    uint8_t seg[8] = {(uint8_t)(0x00 | (5 << 1) | 1), 0xF4, 0x01}; /* 500, last */
    f = coc_sdo_raw(&fw, 1, seg);
    CHECK(f != NULL && f->data[0] == 0x20);
    CHECK_EQ_INT(sdo_value(1, 0x1017, 0), 500);
    /* a size that is not the object's */
    uint8_t bad[8] = {0x21, 0x17, 0x10, 0x00, 3, 0, 0, 0};
    CHECK_EQ_INT(coc_abort_code(coc_sdo_raw(&fw, 1, bad)), 0x06070010);
    /* more bytes in the segments than the object has */
    uint8_t open_size[8] = {0x20, 0x17, 0x10, 0x00};
    coc_sdo_raw(&fw, 1, open_size);
    uint8_t three[8] = {(uint8_t)((4 << 1) | 1), 1, 2, 3};
    CHECK_EQ_INT(coc_abort_code(coc_sdo_raw(&fw, 1, three)), 0x06070010);
    CHECK_EQ_INT(sdo_value(1, 0x1017, 0), 500);
}

TEST(canopen_sdo_abort_codes)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    int64_t v;
    CHECK_EQ_INT(coc_sdo_read(&fw, 1, 0x2000, 0, &v), 0x06020000);
    CHECK_EQ_INT(coc_sdo_read(&fw, 1, 0x1018, 9, &v), 0x06090011);
    CHECK_EQ_INT(sdo_write(1, 0x1000, 0, 0, 4), 0x06010002);
    CHECK_EQ_INT(sdo_write(1, 0x6041, 0, 0, 2), 0x06010002);
    CHECK_EQ_INT(sdo_write(1, 0x6064, 0, 0, 4), 0x06010002); /* Present Position */
    CHECK_EQ_INT(sdo_write(1, 0x1A00, 0, 0, 1), 0x08000022); /* mapping of a valid PDO */
    CHECK_EQ_INT(sdo_write(1, 0x2000, 0, 0, 4), 0x06020000);
    CHECK_EQ_INT(sdo_write(1, 0x1017, 0, 10, 4), 0x06070010);
    CHECK_EQ_INT(sdo_write(1, 0x6040, 0, 6, 1), 0x06070010);
    CHECK_EQ_INT(sdo_write(1, 0x6060, 0, 2, 1), 0x06090030);   /* not in 0x6502 */
    CHECK_EQ_INT(sdo_write(1, 0x1800, 2, 250, 1), 0x06090030); /* reserved type */
    CHECK_EQ_INT(sdo_write(1, 0x607A, 0, 1048576, 4), 0x06090030);
    CHECK_EQ_INT(sdo_write(1, 0x607A, 0, (uint32_t)-1048576, 4), 0x06090030);
    CHECK_EQ_INT(sdo_write(1, 0x6081, 0, 1000001, 4), 0x06090030); /* Profile Velocity range */
    /* a valid PDO's COB-ID changes only through "not valid" */
    CHECK_EQ_INT(sdo_write(1, 0x1800, 1, 0x40000190, 4), 0x06090030);
    CHECK_EQ_INT(sdo_write(1, 0x1800, 1, 0xC0000181, 4), 0);
    CHECK_EQ_INT(sdo_write(1, 0x1800, 1, 0x40000190, 4), 0);
    CHECK_EQ_INT(sdo_write(1, 0x1800, 1, 0x20000190, 4), 0x06090030); /* 29-bit */
    /* Min/Max Position Limit are EEPROM items: not while the drive is enabled */
    CHECK_EQ_INT(sdo_write(1, 0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(sdo_write(1, 0x6040, 0, 0x0F, 2), 0);
    CHECK_EQ_INT(sdo_write(1, 0x607D, 1, (uint32_t)-1000, 4), 0x08000022);
    CHECK_EQ_INT(sdo_write(1, 0x6040, 0, 0x00, 2), 0);
    CHECK_EQ_INT(sdo_write(1, 0x607D, 1, (uint32_t)-1000, 4), 0);
    CHECK_EQ_INT(sdo_value(1, 0x607D, 1), (uint32_t)-1000);
    /* command specifiers: block upload/download and 7 */
    uint8_t block_up[8] = {0xA0, 0x00, 0x10, 0x00};
    uint8_t block_down[8] = {0xC0, 0x00, 0x10, 0x00};
    uint8_t seven[8] = {0xE0, 0x00, 0x10, 0x00};
    CHECK_EQ_INT(coc_abort_code(coc_sdo_raw(&fw, 1, block_up)), 0x05040001);
    CHECK_EQ_INT(coc_abort_code(coc_sdo_raw(&fw, 1, block_down)), 0x05040001);
    CHECK_EQ_INT(coc_abort_code(coc_sdo_raw(&fw, 1, seven)), 0x05040001);
    /* a client abort gets no answer; a short SDO frame is dropped */
    uint8_t client_abort[8] = {0x80, 0x08, 0x10, 0x00};
    CHECK(coc_sdo_raw(&fw, 1, client_abort) == NULL);
    hal_test_can_clear();
    coc_send(&fw, 0x601, block_up, 7);
    CHECK_EQ_INT(hal_test_can_len, 0);
}

TEST(canopen_sdo_writes_reach_the_dynamixel_table)
{
    coc_boot(&fw, 1);
    CHECK_EQ_INT(sdo_write(1, 0x6081, 0, 20000, 4), 0);
    CHECK_EQ_INT(sdo_write(1, 0x6083, 0, 50000, 4), 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 112, 4), 20000); /* Profile Velocity */
    CHECK_EQ_INT(fw_table_read(&fw, 0, 108, 4), 50000); /* Profile Acceleration */
    CHECK_EQ_INT(fw.axis[0].cfg.profile_vel_cps, 20000);
    CHECK_EQ_INT(sdo_write(1, 0x607D, 2, 5000, 4), 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 48, 4), 5000); /* Max Position Limit, in the EEPROM too */
    CHECK_EQ_INT(fw.axis[0].cfg.pos_max_counts, 5000);
    /* and after a reboot (NMT reset node) the EEPROM value is back */
    coc_nmt(&fw, 0x81, 1);
    CHECK_EQ_INT(sdo_value(1, 0x607D, 2), 5000);
    CHECK_EQ_INT(sdo_value(1, 0x6081, 0), 0); /* a RAM item */
}

/* Walk to OPERATION ENABLED by SDO. */
static void enable(uint8_t node)
{
    CHECK_EQ_INT(sdo_write(node, 0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(sdo_write(node, 0x6040, 0, 0x07, 2), 0);
    CHECK_EQ_INT(sdo_write(node, 0x6040, 0, 0x0F, 2), 0);
    CHECK_EQ_INT(coc_statusword(&fw, node) & 0x6F, 0x27);
}

TEST(canopen_rpdo_sets_the_axis_goal)
{
    coc_boot(&fw, 2);
    coc_tick_ms(&fw, 1);
    enable(2);
    uint8_t rpdo[6];
    coc_put_le(rpdo, 0x1F, 2); /* enable operation + new set-point */
    coc_put_le(rpdo + 2, 3000, 4);
    coc_send(&fw, 0x402, rpdo, 6); /* pre-operational: not processed */
    CHECK_EQ_INT(fw.axis[1].goal_position, 0);
    coc_nmt(&fw, 0x01, 0);
    coc_send(&fw, 0x402, rpdo, 6);
    CHECK_EQ_INT(fw.axis[1].goal_position, 3000);
    CHECK_EQ_INT((int32_t)fw_table_read(&fw, 1, 116, 4), 3000); /* Goal Position */
    CHECK_EQ_INT(sdo_value(2, 0x607A, 0), 3000);
    CHECK_EQ_INT(fw.axis[0].goal_position, 0); /* node 1 untouched */
    /* a frame shorter than the mapping is not processed */
    coc_put_le(rpdo, 0x0F, 2);
    coc_send(&fw, 0x402, rpdo, 2);
    CHECK_EQ_INT(sdo_value(2, 0x6040, 0), 0x1F);
    /* an invalid RPDO (bit 31) is not received */
    CHECK_EQ_INT(sdo_write(2, 0x1402, 1, 0x80000402, 4), 0);
    coc_put_le(rpdo, 0x0F, 2);
    coc_send(&fw, 0x402, rpdo, 6);
    CHECK_EQ_INT(sdo_value(2, 0x6040, 0), 0x1F);
}

/* The torque PDOs (not valid by default): RPDO5 = controlword + target torque, TPDO5 =
 * statusword + torque actual value, for cyclic synchronous torque at each SYNC. */
TEST(canopen_torque_pdos)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_write(1, 0x6060, 0, 10, 1), 0);
    enable(1);
    CHECK_EQ_INT(sdo_write(1, 0x1404, 1, 0x681, 4), 0);        /* RPDO5 valid */
    CHECK_EQ_INT(sdo_write(1, 0x1804, 1, 0x400006C1, 4), 0);   /* TPDO5 valid ... */
    CHECK_EQ_INT(sdo_write(1, 0x1804, 2, 1, 1), 0);            /* ... at every SYNC */
    coc_nmt(&fw, 0x01, 0);
    uint8_t rpdo[4];
    coc_put_le(rpdo, 0x0F, 2);
    coc_put_le(rpdo + 2, (uint16_t)-250, 2);
    coc_send(&fw, 0x681, rpdo, 4);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, -750);
    CHECK_EQ_INT((int16_t)fw_table_read(&fw, 0, 102, 2), -750);
    hal_test_current_mA[0] = -600;
    coc_tick_ms(&fw, 1);
    hal_test_can_clear();
    coc_send(&fw, 0x080, NULL, 0); /* SYNC */
    const hal_test_can_frame_t *f = coc_last(0x6C1);
    CHECK(f != NULL);
    CHECK_EQ_INT(f->len, 4);
    CHECK_EQ_INT(coc_le(f->data, 2) & 0x6F, 0x27);              /* OPERATION ENABLED */
    CHECK_EQ_INT((int16_t)coc_le(f->data + 2, 2), -200);        /* -600 of 3000 mA */
    hal_test_current_mA[0] = 0;
}

TEST(canopen_tpdo_on_change_and_cyclic)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_write(1, 0x1017, 0, 0, 2), 0);
    coc_tick_ms(&fw, 50);
    CHECK_EQ_INT(coc_count(0x181), 0); /* pre-operational */
    coc_nmt(&fw, 0x01, 1);
    coc_tick_ms(&fw, 1);
    /* at once when started: TPDO1 statusword, TPDO2 + mode display, TPDO3 + position */
    CHECK_EQ_INT(coc_count(0x181), 1);
    CHECK_EQ_INT(coc_last(0x181)->len, 2);
    CHECK_EQ_INT(coc_le(coc_last(0x181)->data, 2), 0x0240);
    CHECK_EQ_INT(coc_count(0x281), 1);
    CHECK_EQ_INT(coc_last(0x281)->len, 3);
    CHECK_EQ_INT(coc_last(0x281)->data[2], 1); /* profile position */
    const hal_test_can_frame_t *f = coc_last(0x381);
    CHECK_EQ_INT(f->len, 6);
    CHECK_EQ_INT(coc_le(f->data, 2), 0x0240);
    CHECK_EQ_INT(coc_le(f->data + 2, 4), 0);
    CHECK_EQ_INT(coc_count(0x481), 0); /* TPDO4 is not valid by default */
    /* unchanged: every event timer, TPDO1 20 ms, TPDO2/3 100 ms */
    hal_test_can_clear();
    coc_tick_ms(&fw, 100);
    CHECK_EQ_INT(coc_count(0x181), 5);
    CHECK_EQ_INT(coc_count(0x281), 1);
    CHECK_EQ_INT(coc_count(0x381), 1);
    /* a change goes out at the next tick after the inhibit time (5 ms) */
    hal_test_can_clear();
    coc_tick_ms(&fw, 10);
    CHECK_EQ_INT(coc_count(0x181), 0);
    CHECK_EQ_INT(sdo_write(1, 0x6040, 0, 0x06, 2), 0);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_count(0x181), 1);
    CHECK_EQ_INT(coc_count(0x381), 1);
    CHECK_EQ_INT(coc_le(coc_last(0x181)->data, 2) & 0x6F, 0x21);
    /* two changes inside the inhibit time: the second waits for it */
    CHECK_EQ_INT(sdo_write(1, 0x6040, 0, 0x07, 2), 0);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_count(0x181), 0);
    coc_tick_ms(&fw, 4);
    CHECK_EQ_INT(coc_count(0x181), 1);
    CHECK_EQ_INT(coc_le(coc_last(0x181)->data, 2) & 0x6F, 0x23);
    /* the position changes with the encoder */
    static const uint8_t gray[4] = {2, 3, 1, 0};
    for (int i = 0; i < 8; i++)
        fw_encoder_edge(&fw, 0, gray[i % 4]);
    hal_test_can_clear();
    coc_tick_ms(&fw, 5);
    CHECK_EQ_INT(coc_count(0x381), 1);
    CHECK_EQ_INT((int32_t)coc_le(coc_last(0x381)->data + 2, 4), 8);
    /* TPDO4 enabled: statusword + velocity actual */
    CHECK_EQ_INT(sdo_write(1, 0x1803, 1, 0x40000481, 4), 0);
    hal_test_can_clear();
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_count(0x481), 1);
    CHECK_EQ_INT(coc_last(0x481)->len, 6);
    /* stopped: no PDOs */
    coc_nmt(&fw, 0x02, 1);
    hal_test_can_clear();
    coc_tick_ms(&fw, 100);
    CHECK_EQ_INT(coc_count(0x181), 0);
}

TEST(canopen_sync_pdos)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_write(1, 0x1800, 2, 2, 1), 0);  /* TPDO1 every 2nd SYNC */
    CHECK_EQ_INT(sdo_write(1, 0x1402, 2, 0, 1), 0);  /* RPDO3 applied at the next SYNC */
    CHECK_EQ_INT(sdo_write(1, 0x1803, 1, 0x40000481, 4), 0);
    CHECK_EQ_INT(sdo_write(1, 0x1803, 2, 0, 1), 0);  /* TPDO4 at a SYNC after a change */
    coc_nmt(&fw, 0x01, 1);
    hal_test_can_clear();
    coc_tick_ms(&fw, 100);
    CHECK_EQ_INT(coc_count(0x181), 0); /* synchronous: no event timer */
    coc_send(&fw, 0x080, NULL, 0);
    CHECK_EQ_INT(coc_count(0x181), 0);
    CHECK_EQ_INT(coc_count(0x481), 1);
    coc_send(&fw, 0x080, NULL, 0);
    CHECK_EQ_INT(coc_count(0x181), 1);
    CHECK_EQ_INT(coc_count(0x481), 1); /* unchanged */
    uint8_t rpdo[6];
    coc_put_le(rpdo, 0x06, 2);
    coc_put_le(rpdo + 2, 0, 4);
    hal_test_can_clear();
    coc_send(&fw, 0x401, rpdo, 6);
    CHECK_EQ_INT(fw.can[0].drive.controlword, 0); /* held until the SYNC */
    uint8_t counter = 1;
    coc_send(&fw, 0x080, &counter, 1);
    CHECK_EQ_INT(fw.can[0].drive.controlword, 6);
    /* the SYNC's TPDO is sampled after its RPDO took effect */
    CHECK_EQ_INT(coc_count(0x481), 1);
    CHECK_EQ_INT(coc_le(coc_last(0x481)->data, 2) & 0x6F, 0x21);
}
