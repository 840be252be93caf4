/* The Dynamixel Protocol 2.0 slave, driven as a host would: instruction packets byte by byte
 * into fw_uart_rx, status packets read back from the recording HAL's UART output. */
#include <string.h>

#include "crc16.h"
#include "dxl_packet.h"
#include "fw.h"
#include "hal_test.h"
#include "harness.h"

static fw_t fw;
static dxlp_status_t st[8];

static void boot(uint8_t n_axes)
{
    hal_test_reset();
    fw_init(&fw, n_axes);
    hal_test_tx_clear();
}

static void send_raw(const uint8_t *b, uint16_t n)
{
    for (uint16_t i = 0; i < n; i++)
        fw_uart_rx(&fw, b[i]);
}

static void send(uint8_t id, uint8_t inst, const uint8_t *params, uint16_t n)
{
    uint8_t pkt[600];
    send_raw(pkt, dxlp_build(pkt, id, inst, params, n));
}

static int replies(void)
{
    return dxlp_replies(st, 8);
}

static void tick_ms(unsigned ms)
{
    for (unsigned i = 0; i < ms; i++)
        fw_control_tick(&fw, 0.001f);
}

/* WRITE to one axis; returns the status' error byte (-1: no single status). */
static int write_item(uint8_t id, uint16_t addr, uint32_t value, int size)
{
    uint8_t p[6];
    dxlp_put_le(p, addr, 2);
    dxlp_put_le(p + 2, value, size);
    send(id, DXL_INST_WRITE, p, (uint16_t)(2 + size));
    return replies() == 1 ? st[0].error : -1;
}

/* READ from one axis; the value, or -1 without a clean status. */
static long long read_item(uint8_t id, uint16_t addr, int size)
{
    uint8_t p[4];
    dxlp_put_le(p, addr, 2);
    dxlp_put_le(p + 2, (uint32_t)size, 2);
    send(id, DXL_INST_READ, p, 4);
    if (replies() != 1 || st[0].error != 0 || st[0].n != size || st[0].id != id)
        return -1;
    return dxlp_le(st[0].params, size);
}

static void check_ping_reply(const dxlp_status_t *s, uint8_t id)
{
    CHECK_EQ_INT(s->id, id);
    CHECK_EQ_INT(s->error, 0);
    CHECK_EQ_INT(s->n, 3);
    CHECK_EQ_INT(dxlp_le(s->params, 2), CT_MODEL_NUMBER);
    CHECK_EQ_INT(s->params[2], CT_FIRMWARE_VERSION);
}

TEST(dxl_emanual_ping_vector)
{
    boot(3);
    static const uint8_t ping[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E};
    send_raw(ping, sizeof ping);
    /* the e-manual's status with hilbridge's model number (0x4842) and firmware version (1):
     * FF FF FD 00 01 07 00 55 00 42 48 01 CRC_L CRC_H */
    uint8_t expect[14] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00,
                          CT_MODEL_NUMBER & 0xFF, CT_MODEL_NUMBER >> 8, CT_FIRMWARE_VERSION};
    uint16_t crc = crc16_update(0, expect, 12);
    expect[12] = (uint8_t)crc;
    expect[13] = (uint8_t)(crc >> 8);
    CHECK_EQ_INT(hal_test_tx_len, sizeof expect);
    CHECK(memcmp(hal_test_tx, expect, sizeof expect) == 0);
}

TEST(dxl_emanual_write_and_read_vectors)
{
    boot(3);
    static const uint8_t write[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03,
                                    0x74, 0x00, 0x00, 0x02, 0x00, 0x00, 0xCA, 0x89};
    static const uint8_t ok[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x04, 0x00, 0x55, 0x00, 0xA1, 0x0C};
    send_raw(write, sizeof write);
    CHECK_EQ_INT(hal_test_tx_len, sizeof ok);
    CHECK(memcmp(hal_test_tx, ok, sizeof ok) == 0);
    hal_test_tx_clear();
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_POSITION, 4), 512);

    /* READ Present Position: the e-manual packet, answered with 4 bytes */
    static const uint8_t read[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00,
                                   0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15};
    fw_encoder_edge(&fw, 0, 0x0);
    fw_encoder_edge(&fw, 0, 0x2);
    fw_encoder_edge(&fw, 0, 0x3);
    tick_ms(1);
    send_raw(read, sizeof read);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].id, 1);
    CHECK_EQ_INT(st[0].n, 4);
    CHECK_EQ_INT(st[0].raw_len, 8);
    int32_t pos = (int32_t)dxlp_le(st[0].params, 4);
    CHECK(pos == 2 || pos == -2); /* two quadrature edges reached the axis */
    CHECK_EQ_INT(pos, fw.axis[0].present_position);
}

TEST(dxl_broadcast_ping_answers_every_axis_in_id_order)
{
    boot(3);
    send(DXL_ID_BROADCAST, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 3);
    for (int k = 0; k < 3; k++)
        check_ping_reply(&st[k], (uint8_t)(1 + k));
    /* axis 0 moves to ID 10: the order follows the IDs, not the axes */
    CHECK_EQ_INT(write_item(1, CT_ADDR_ID, 10, 1), 0);
    send(DXL_ID_BROADCAST, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 3);
    check_ping_reply(&st[0], 2);
    check_ping_reply(&st[1], 3);
    check_ping_reply(&st[2], 10);
}

TEST(dxl_id_change_and_duplicate_id)
{
    boot(3);
    uint8_t p[3] = {CT_ADDR_ID, 0, 20};
    send(1, DXL_INST_WRITE, p, 3);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].id, 1); /* the status still comes from the ID the packet was sent to */
    CHECK_EQ_INT(st[0].error, 0);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 0);
    send(20, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 20);
    /* an ID another axis of the board has would make one of them unreachable */
    CHECK_EQ_INT(write_item(20, CT_ADDR_ID, 2, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_ID, 1), 20);
}

TEST(dxl_instruction_and_length_errors)
{
    boot(3);
    send(2, 0x7F, NULL, 0); /* no such instruction */
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].id, 2);
    CHECK_EQ_INT(st[0].error, DXL_ERR_INSTRUCTION);
    static const uint8_t clear[] = {0x01, 0x44, 0x58, 0x4C, 0x22};
    send(2, DXL_INST_CLEAR, clear, sizeof clear); /* not supported */
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_INSTRUCTION);
    send(2, DXL_INST_SYNC_READ, clear, 5); /* SYNC/BULK are broadcast instructions */
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_INSTRUCTION);
    send(2, DXL_INST_ACTION, NULL, 0); /* ACTION without REG_WRITE */
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_INSTRUCTION);

    uint8_t p[8] = {0x84, 0x00, 0x04, 0x00, 0, 0, 0, 0};
    struct {
        uint8_t inst;
        uint16_t n;
    } bad[] = {
        {DXL_INST_PING, 1}, {DXL_INST_READ, 3},  {DXL_INST_READ, 5},   {DXL_INST_WRITE, 2},
        {DXL_INST_REG_WRITE, 2}, {DXL_INST_ACTION, 1}, {DXL_INST_REBOOT, 1},
        {DXL_INST_FACTORY_RESET, 0}, {DXL_INST_FACTORY_RESET, 2},
    };
    for (unsigned i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        send(3, bad[i].inst, p, bad[i].n);
        CHECK_EQ_INT(replies(), 1);
        CHECK_EQ_INT(st[0].error, DXL_ERR_DATA_LENGTH);
        CHECK_EQ_INT(st[0].n, 0);
    }
    /* part of an item, and a READ of nothing */
    CHECK_EQ_INT(write_item(3, CT_ADDR_GOAL_POSITION, 5, 2), DXL_ERR_DATA_LENGTH);
    uint8_t r[4] = {CT_ADDR_GOAL_POSITION, 0, 0, 0};
    send(3, DXL_INST_READ, r, 4);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_DATA_LENGTH);
}

TEST(dxl_range_limit_access_errors)
{
    boot(1);
    CHECK_EQ_INT(write_item(1, CT_ADDR_OPERATING_MODE, 2, 1), DXL_ERR_DATA_RANGE); /* no mode 2 */
    CHECK_EQ_INT(write_item(1, CT_ADDR_STATUS_RETURN_LEVEL, 3, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_POSITION, CT_POSITION_LIMIT + 1, 4),
                 DXL_ERR_DATA_LIMIT);
    CHECK_EQ_INT(write_item(1, CT_ADDR_PWM_LIMIT, 300, 2), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_PWM, 301, 2), DXL_ERR_DATA_LIMIT);
    CHECK_EQ_INT(write_item(1, CT_ADDR_PRESENT_POSITION, 0, 4), DXL_ERR_ACCESS);
    CHECK_EQ_INT(write_item(1, 12, 0, 1), DXL_ERR_ACCESS); /* no item at 12 */
    uint8_t r[4] = {CT_SIZE - 6, 0, 10, 0};                /* READ 10 bytes: beyond the table */
    send(1, DXL_INST_READ, r, 4);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_ACCESS);
    CHECK_EQ_INT(write_item(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_VELOCITY, 1), DXL_ERR_ACCESS);
    CHECK_EQ_INT(fw.axis[0].mode, AXIS_MODE_POSITION);
    /* reading across unused addresses is allowed and gives 0 there */
    uint8_t all[4] = {0, 0, CT_SIZE, 0};
    send(1, DXL_INST_READ, all, 4);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    CHECK_EQ_INT(st[0].n, CT_SIZE);
    CHECK_EQ_INT(st[0].params[CT_ADDR_TORQUE_ENABLE], 1);
    CHECK_EQ_INT(st[0].params[10] | st[0].params[66], 0);
}

TEST(dxl_crc_error_status_and_resync)
{
    boot(3);
    uint8_t pkt[32];
    uint16_t n = dxlp_build(pkt, 2, DXL_INST_PING, NULL, 0);
    pkt[n - 1] ^= 0x40;
    send_raw(pkt, n);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].id, 2);
    CHECK_EQ_INT(st[0].error, DXL_ERR_CRC);
    /* broadcast and other IDs never answer a CRC error */
    n = dxlp_build(pkt, DXL_ID_BROADCAST, DXL_INST_PING, NULL, 0);
    pkt[n - 2] ^= 0x01;
    send_raw(pkt, n);
    n = dxlp_build(pkt, 9, DXL_INST_PING, NULL, 0);
    pkt[n - 2] ^= 0x01;
    send_raw(pkt, n);
    CHECK_EQ_INT(replies(), 0);
    CHECK_EQ_INT(fw.dxl.crc_errors, 3);
    /* and the link still works */
    send(3, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 3);
}

TEST(dxl_link_counters_read_back_over_the_wire)
{
    boot(2);
    uint8_t pkt[32];
    uint16_t n = dxlp_build(pkt, 1, DXL_INST_PING, NULL, 0);
    pkt[n - 1] ^= 0x40;
    send_raw(pkt, n); /* one CRC error (answered) */
    CHECK_EQ_INT(replies(), 1);
    static const uint8_t noise[] = {0x00, 0x12, 0x34};
    send_raw(noise, sizeof noise); /* three bytes that start no header */
    hal_test_rx_overruns = 5;      /* and the board lost five */
    tick_ms(1);                    /* the table's present values are the last tick's */
    CHECK_EQ_INT(read_item(2, CT_ADDR_LINK_CRC_ERRORS, 2), 1);
    CHECK_EQ_INT(read_item(2, CT_ADDR_LINK_DROPPED_BYTES, 2), (long long)fw.dxl.dropped);
    CHECK(fw.dxl.dropped >= sizeof noise);
    CHECK_EQ_INT(read_item(1, CT_ADDR_LINK_RX_OVERRUNS, 2), 5);
}

TEST(dxl_resync_after_garbage)
{
    boot(3);
    static const uint8_t garbage[] = {0x00, 0xFF, 0x12, 0xFF, 0xFF, 0xFF, 0xFD, 0x01, 0xFD,
                                      0xFF, 0xFF, 0xFD, 0x00, 0xFD, 0x55, 0xFF, 0xFF};
    send_raw(garbage, sizeof garbage);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 1);
    /* LEN < 3 is impossible: that header is dropped at once */
    static const uint8_t short_len[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x02, 0x00};
    send_raw(short_len, sizeof short_len);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 1);
}

TEST(dxl_partial_packet_then_valid_packet_without_gap)
{
    boot(3);
    /* a READ to ID 2 cut after its first parameter byte, then a whole PING to ID 1: the PING's
     * bytes complete the cut packet, its CRC fails (a CRC Error from ID 2), and the rescan
     * finds the PING inside */
    uint8_t pkt[32];
    uint8_t p[4] = {0x84, 0, 4, 0};
    dxlp_build(pkt, 2, DXL_INST_READ, p, 4);
    send_raw(pkt, 9);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 2);
    CHECK_EQ_INT(st[0].id, 2);
    CHECK_EQ_INT(st[0].error, DXL_ERR_CRC);
    check_ping_reply(&st[1], 1);
}

TEST(dxl_partial_packet_is_dropped_after_the_inter_byte_timeout)
{
    boot(3);
    uint8_t pkt[64];
    uint8_t p[4] = {0x84, 0, 4, 0};
    /* a READ to ID 2 cut after 12 of 14 bytes */
    uint16_t n = dxlp_build(pkt, 2, DXL_INST_READ, p, 4);
    send_raw(pkt, (uint16_t)(n - 2));
    tick_ms(DXL_RX_TIMEOUT_MS - 1);
    CHECK_EQ_INT(fw.dxl.len, n - 2); /* still waiting */
    tick_ms(1);
    CHECK_EQ_INT(fw.dxl.len, 0);
    CHECK_EQ_INT(replies(), 0);
    send(2, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 2);

    /* a long cut packet that swallowed a whole PING: after the timeout the PING is found */
    uint8_t w[40] = {CT_ADDR_GOAL_POSITION, 0};
    n = dxlp_build(pkt, 3, DXL_INST_WRITE, w, 30);
    send_raw(pkt, 9);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 0);
    tick_ms(DXL_RX_TIMEOUT_MS);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 1);
}

TEST(dxl_other_id_packets_are_skipped_whole)
{
    boot(3);
    /* a WRITE for ID 9 whose data holds FF FF FD (stuffed on the wire) and a PING header */
    uint8_t p[14] = {CT_ADDR_GOAL_POSITION, 0, 0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01};
    send(9, DXL_INST_WRITE, p, 14);
    send(DXL_ID_BROADCAST + 1, DXL_INST_PING, NULL, 0); /* ID 0xFF is not an ID */
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 1);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_POSITION, 4), 0);
    CHECK_EQ_INT(fw.dxl.crc_errors, 0);
}

TEST(dxl_oversize_packet_is_dropped)
{
    boot(3);
    /* LEN 300 for ID 1 does not fit the receive buffer: dropped at once, PING right after */
    static const uint8_t big[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x2C, 0x01, 0x03, 0x74, 0x00};
    send_raw(big, sizeof big);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 1);
    /* the longest packet that fits is still accepted: a SYNC_WRITE of 4-byte entries */
    uint8_t p[DXL_RX_BUF];
    uint16_t n = 0;
    dxlp_put_le(p, CT_ADDR_GOAL_POSITION, 2);
    dxlp_put_le(p + 2, 4, 2);
    n = 4;
    while (n + 5u <= DXL_RX_BUF - 10u) { /* 10 = header, INST, CRC */
        p[n] = (uint8_t)(n < 9 ? 3 : 100); /* axis 3 first, then IDs nobody has */
        dxlp_put_le(p + n + 1, 77, 4);
        n = (uint16_t)(n + 5);
    }
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_WRITE, p, n);
    CHECK_EQ_INT(replies(), 0);
    CHECK_EQ_INT(fw_table_read(&fw, 2, CT_ADDR_GOAL_POSITION, 4), 77);
}

TEST(dxl_byte_stuffing_both_ways)
{
    boot(1);
    CHECK_EQ_INT(write_item(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_EXTENDED_POSITION, 1), 0);
    /* Goal Position 0x00FDFFFF: bytes FF FF FD 00, stuffed by the host's packet builder */
    uint8_t p[6] = {CT_ADDR_GOAL_POSITION, 0, 0xFF, 0xFF, 0xFD, 0x00};
    uint8_t pkt[32];
    uint16_t n = dxlp_build(pkt, 1, DXL_INST_WRITE, p, 6);
    CHECK_EQ_INT(n, 17); /* one stuffing byte */
    CHECK_EQ_INT(pkt[5], 10);
    send_raw(pkt, n);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_POSITION, 4), 0x00FDFFFF);
    /* and the status of its READ is stuffed: LEN counts the extra FD, CRC covers it */
    uint8_t r[4] = {CT_ADDR_GOAL_POSITION, 0, 4, 0};
    send(1, DXL_INST_READ, r, 4);
    static const uint8_t stuffed[] = {0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x00};
    CHECK_EQ_INT(hal_test_tx_len, 7 + 9);
    CHECK(memcmp(hal_test_tx + 7, stuffed, sizeof stuffed) == 0);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].raw_len, 9);
    CHECK_EQ_INT(st[0].n, 4);
    CHECK_EQ_INT(dxlp_le(st[0].params, 4), 0x00FDFFFF);
}

TEST(dxl_sync_read_answers_in_listed_order)
{
    boot(3);
    for (int k = 0; k < 3; k++)
        CHECK_EQ_INT(write_item((uint8_t)(1 + k), CT_ADDR_PROFILE_VELOCITY, 100u * (k + 1), 4), 0);
    uint8_t p[] = {CT_ADDR_PROFILE_VELOCITY, 0, 4, 0, 3, 7, 1, 2}; /* ID 7 does not exist */
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_READ, p, sizeof p);
    CHECK_EQ_INT(replies(), 3);
    static const uint8_t order[] = {3, 1, 2};
    for (int i = 0; i < 3; i++) {
        CHECK_EQ_INT(st[i].id, order[i]);
        CHECK_EQ_INT(st[i].error, 0);
        CHECK_EQ_INT(st[i].n, 4);
        CHECK_EQ_INT(dxlp_le(st[i].params, 4), 100u * order[i]);
    }
    /* an invalid range: every listed axis answers the error, without data */
    uint8_t bad[] = {CT_SIZE - 6, 0, 10, 0, 2, 1};
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_READ, bad, sizeof bad);
    CHECK_EQ_INT(replies(), 2);
    CHECK_EQ_INT(st[0].id, 2);
    CHECK_EQ_INT(st[0].error, DXL_ERR_ACCESS);
    CHECK_EQ_INT(st[1].id, 1);
}

TEST(dxl_bulk_read_answers_in_listed_order)
{
    boot(3);
    hal_test_current_mA[1] = -321;
    hal_test_voltage_dV = 119;
    tick_ms(1);
    uint8_t p[] = {2, CT_ADDR_PRESENT_CURRENT, 0, 2, 0, 1, CT_ADDR_PRESENT_INPUT_VOLTAGE, 0, 2, 0,
                   3, CT_ADDR_ID, 0, 1, 0};
    send(DXL_ID_BROADCAST, DXL_INST_BULK_READ, p, sizeof p);
    CHECK_EQ_INT(replies(), 3);
    CHECK_EQ_INT(st[0].id, 2);
    CHECK_EQ_INT((int16_t)dxlp_le(st[0].params, 2), -321);
    CHECK_EQ_INT(st[1].id, 1);
    CHECK_EQ_INT(dxlp_le(st[1].params, 2), 119);
    CHECK_EQ_INT(st[2].id, 3);
    CHECK_EQ_INT(st[2].n, 1);
    CHECK_EQ_INT(st[2].params[0], 3);
}

TEST(dxl_sync_and_bulk_write)
{
    boot(3);
    /* e-manual layout: Goal Position 150 to ID 1, 170 to ID 2 */
    uint8_t sw[] = {0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0x00, 0x00, 0x00,
                    0x02, 0xAA, 0x00, 0x00, 0x00};
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_WRITE, sw, sizeof sw);
    CHECK_EQ_INT(replies(), 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_POSITION, 4), 150);
    CHECK_EQ_INT(fw_table_read(&fw, 1, CT_ADDR_GOAL_POSITION, 4), 170);
    CHECK_EQ_INT(fw.axis[1].goal_position, 170);
    /* a malformed SYNC_WRITE (entries of the wrong length) changes nothing */
    sw[5] = 0x11;
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_WRITE, sw, sizeof sw - 1);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_POSITION, 4), 150);
    /* BULK_WRITE: LED of ID 3, Profile Velocity of ID 1, an invalid entry for ID 2 */
    uint8_t bw[] = {3, CT_ADDR_LED, 0, 1, 0, 1,
                    1, CT_ADDR_PROFILE_VELOCITY, 0, 4, 0, 0x10, 0x27, 0, 0,
                    2, CT_ADDR_LED, 0, 1, 0, 9};
    send(DXL_ID_BROADCAST, DXL_INST_BULK_WRITE, bw, sizeof bw);
    CHECK_EQ_INT(replies(), 0);
    CHECK_EQ_INT(fw_table_read(&fw, 2, CT_ADDR_LED, 1), 1);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_PROFILE_VELOCITY, 4), 10000);
    CHECK_EQ_INT(fw.axis[0].cfg.profile_vel_cps, 10000);
    CHECK_EQ_INT(fw_table_read(&fw, 1, CT_ADDR_LED, 1), 0);
}

TEST(dxl_broadcast_write_applies_without_status)
{
    boot(3);
    uint8_t p[] = {CT_ADDR_LED, 0, 1};
    send(DXL_ID_BROADCAST, DXL_INST_WRITE, p, 3);
    send(DXL_ID_BROADCAST, DXL_INST_READ, p, 0);
    CHECK_EQ_INT(replies(), 0);
    for (uint8_t k = 0; k < 3; k++)
        CHECK_EQ_INT(fw_table_read(&fw, k, CT_ADDR_LED, 1), 1);
}

TEST(dxl_reg_write_and_action)
{
    boot(3);
    /* the e-manual's REG_WRITE: Goal Velocity 200 to ID 1 (velocity mode first) */
    CHECK_EQ_INT(write_item(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_VELOCITY, 1), 0);
    static const uint8_t reg[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x04,
                                  0x68, 0x00, 0xC8, 0x00, 0x00, 0x00, 0xAE, 0x8E};
    send_raw(reg, sizeof reg);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_VELOCITY, 4), 0);
    CHECK_EQ_INT(read_item(1, CT_ADDR_REGISTERED_INSTRUCTION, 1), 1);
    static const uint8_t action[] = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x05, 0x02, 0xCE};
    send_raw(action, sizeof action);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_GOAL_VELOCITY, 4), 200);
    CHECK_EQ_INT(fw.axis[0].goal_velocity_cps, 200);
    CHECK_EQ_INT(read_item(1, CT_ADDR_REGISTERED_INSTRUCTION, 1), 0);
    /* a REG_WRITE that breaks a rule is refused at once and not registered */
    uint8_t bad[] = {CT_ADDR_PRESENT_POSITION, 0, 1, 2, 3, 4};
    send(2, DXL_INST_REG_WRITE, bad, sizeof bad);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_ACCESS);
    CHECK_EQ_INT(fw_table_read(&fw, 1, CT_ADDR_REGISTERED_INSTRUCTION, 1), 0);
    /* broadcast ACTION runs what axes 2 and 3 registered, at once, without status */
    for (uint8_t id = 2; id <= 3; id++) {
        uint8_t g[] = {CT_ADDR_GOAL_POSITION, 0, (uint8_t)(id * 10), 0, 0, 0};
        send(id, DXL_INST_REG_WRITE, g, sizeof g);
        CHECK_EQ_INT(replies(), 1);
    }
    send(DXL_ID_BROADCAST, DXL_INST_ACTION, NULL, 0);
    CHECK_EQ_INT(replies(), 0);
    CHECK_EQ_INT(fw_table_read(&fw, 1, CT_ADDR_GOAL_POSITION, 4), 20);
    CHECK_EQ_INT(fw_table_read(&fw, 2, CT_ADDR_GOAL_POSITION, 4), 30);
    CHECK_EQ_INT(fw_table_read(&fw, 2, CT_ADDR_REGISTERED_INSTRUCTION, 1), 0);
}

TEST(dxl_status_return_level)
{
    boot(1);
    CHECK_EQ_INT(write_item(1, CT_ADDR_STATUS_RETURN_LEVEL, 1, 1), 0); /* acked: level 2 then */
    CHECK_EQ_INT(write_item(1, CT_ADDR_LED, 1, 1), -1);                  /* no status */
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_LED, 1), 1);              /* but done */
    CHECK_EQ_INT(read_item(1, CT_ADDR_LED, 1), 1);                       /* reads answer */
    uint8_t p[] = {CT_ADDR_LED, 0, 1, 0, 1};
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_READ, p, sizeof p);
    CHECK_EQ_INT(replies(), 1);
    send(1, 0x7F, NULL, 0); /* even errors of other instructions are silent */
    CHECK_EQ_INT(replies(), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_STATUS_RETURN_LEVEL, 0, 1), -1);
    CHECK_EQ_INT(read_item(1, CT_ADDR_LED, 1), -1);
    send(DXL_ID_BROADCAST, DXL_INST_SYNC_READ, p, sizeof p);
    CHECK_EQ_INT(replies(), 0);
    send(1, DXL_INST_PING, NULL, 0); /* PING always answers */
    CHECK_EQ_INT(replies(), 1);
    check_ping_reply(&st[0], 1);
    CHECK_EQ_INT(write_item(1, CT_ADDR_STATUS_RETURN_LEVEL, 2, 1), -1);
    CHECK_EQ_INT(write_item(1, CT_ADDR_LED, 0, 1), 0);
}

TEST(dxl_reboot_keeps_eeprom_and_resets_ram)
{
    boot(3);
    CHECK_EQ_INT(write_item(2, CT_ADDR_ID, 7, 1), 0);
    CHECK_EQ_INT(write_item(7, CT_ADDR_OPERATING_MODE, AXIS_MODE_PWM, 1), 0);
    CHECK_EQ_INT(write_item(7, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write_item(7, CT_ADDR_LED, 1, 1), 0);
    CHECK_EQ_INT(write_item(7, CT_ADDR_GOAL_PWM, 200, 2), 0);
    tick_ms(2);
    CHECK_EQ_INT(hal_test_pwm[1], 200);
    send(7, DXL_INST_REBOOT, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    tick_ms(1);
    CHECK_EQ_INT(hal_test_pwm[1], 0);
    CHECK_EQ_INT(read_item(7, CT_ADDR_TORQUE_ENABLE, 1), 0);
    CHECK_EQ_INT(read_item(7, CT_ADDR_LED, 1), 0);
    CHECK_EQ_INT(read_item(7, CT_ADDR_GOAL_PWM, 2), 0);
    CHECK_EQ_INT(read_item(7, CT_ADDR_OPERATING_MODE, 1), AXIS_MODE_PWM);
    CHECK_EQ_INT(fw.axis[1].mode, AXIS_MODE_PWM);
    /* power cycle: the EEPROM area survives, in every axis' own slot */
    fw_init(&fw, 3);
    hal_test_tx_clear();
    CHECK_EQ_INT(read_item(7, CT_ADDR_OPERATING_MODE, 1), AXIS_MODE_PWM);
    CHECK_EQ_INT(read_item(1, CT_ADDR_OPERATING_MODE, 1), AXIS_MODE_POSITION);
    CHECK_EQ_INT(read_item(3, CT_ADDR_ID, 1), 3);
}

TEST(dxl_factory_reset_options_persist)
{
    boot(3);
    CHECK_EQ_INT(write_item(1, CT_ADDR_ID, 11, 1), 0);
    CHECK_EQ_INT(write_item(11, CT_ADDR_RETURN_DELAY_TIME, 50, 1), 0);
    CHECK_EQ_INT(write_item(11, CT_ADDR_BAUD_RATE, 1, 1), 0); /* 57600 for the whole link */
    CHECK_EQ_INT(hal_test_baud, 57600);
    uint8_t opt = CT_RESET_KEEP_ID_BAUD;
    send(11, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].id, 11);
    CHECK_EQ_INT(read_item(11, CT_ADDR_RETURN_DELAY_TIME, 1), 0);
    CHECK_EQ_INT(read_item(11, CT_ADDR_BAUD_RATE, 1), 1);
    CHECK_EQ_INT(write_item(11, CT_ADDR_RETURN_DELAY_TIME, 50, 1), 0);
    opt = CT_RESET_KEEP_ID;
    send(11, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(hal_test_baud, 1000000); /* default baud again, after the status */
    CHECK_EQ_INT(hal_test_baud_tx_len, st[0].raw_len + 7);
    CHECK_EQ_INT(read_item(11, CT_ADDR_BAUD_RATE, 1), 3);
    CHECK_EQ_INT(read_item(2, CT_ADDR_BAUD_RATE, 1), 3);
    opt = CT_RESET_ALL;
    send(DXL_ID_BROADCAST, DXL_INST_FACTORY_RESET, &opt, 1); /* ignored when broadcast */
    CHECK_EQ_INT(read_item(11, CT_ADDR_ID, 1), 11);
    send(11, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(read_item(1, CT_ADDR_ID, 1), 1); /* axis 0's factory ID */
    opt = 0x03;
    send(1, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_DATA_RANGE);
    /* the reset values were written to the EEPROM */
    CHECK_EQ_INT(write_item(1, CT_ADDR_ID, 30, 1), 0);
    opt = CT_RESET_KEEP_ID;
    send(30, DXL_INST_FACTORY_RESET, &opt, 1);
    fw_init(&fw, 3);
    hal_test_tx_clear();
    CHECK_EQ_INT(read_item(30, CT_ADDR_ID, 1), 30);
    CHECK_EQ_INT(read_item(30, CT_ADDR_RETURN_DELAY_TIME, 1), 0);
}

TEST(dxl_baud_change_after_status_for_the_whole_link)
{
    boot(3);
    CHECK_EQ_INT(hal_test_baud, 1000000); /* fw_init set the link to the stored rate */
    uint8_t p[] = {CT_ADDR_BAUD_RATE, 0, 2};
    send(2, DXL_INST_WRITE, p, 3);
    CHECK_EQ_INT(hal_test_baud, 115200);
    CHECK_EQ_INT(hal_test_baud_tx_len, 11); /* the status went out at the old rate */
    CHECK_EQ_INT(replies(), 1);
    for (uint8_t k = 0; k < 3; k++)
        CHECK_EQ_INT(fw_table_read(&fw, k, CT_ADDR_BAUD_RATE, 1), 2);
    fw_init(&fw, 3);
    CHECK_EQ_INT(hal_test_baud, 115200);
}

TEST(dxl_alert_bit_follows_hardware_error)
{
    boot(1);
    /* an undecodable quadrature transition (both channels at once) is an encoder error */
    fw_encoder_edge(&fw, 0, 0x0);
    fw_encoder_edge(&fw, 0, 0x1);
    fw_encoder_edge(&fw, 0, 0x2);
    tick_ms(1);
    CHECK(fw_table_read(&fw, 0, CT_ADDR_HARDWARE_ERROR_STATUS, 1) & AXIS_HW_ERR_ENCODER);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_ALERT);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_POSITION, CT_POSITION_LIMIT + 1, 4),
                 DXL_ERR_ALERT | DXL_ERR_DATA_LIMIT);
    send(1, DXL_INST_REBOOT, NULL, 0); /* a reboot clears it */
    replies();
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
}

TEST(dxl_present_values_refresh_each_tick)
{
    boot(2);
    hal_test_current_mA[0] = 1234;
    hal_test_voltage_dV = 236;
    tick_ms(1500);
    CHECK_EQ_INT(read_item(1, CT_ADDR_PRESENT_CURRENT, 2), 1234);
    CHECK_EQ_INT(read_item(2, CT_ADDR_PRESENT_INPUT_VOLTAGE, 2), 236);
    CHECK_EQ_INT(read_item(1, CT_ADDR_REALTIME_TICK, 2), 1500);
    tick_ms(32768);
    CHECK_EQ_INT(read_item(1, CT_ADDR_REALTIME_TICK, 2), 1500); /* ms mod 32768 */
    /* a 0.25 ms tick adds up to whole ms */
    for (int i = 0; i < 8; i++)
        fw_control_tick(&fw, 0.00025f);
    CHECK_EQ_INT(read_item(1, CT_ADDR_REALTIME_TICK, 2), 1502);
}

TEST(dxl_link_clock_takes_a_long_tick_as_a_minute)
{
    boot(1);
    fw_control_tick(&fw, 90.0f); /* a stalled board's one catch-up tick */
    CHECK_EQ_INT(read_item(1, CT_ADDR_REALTIME_TICK, 2), 60000 % 32768);
    fw_control_tick(&fw, NAN); /* no period: no time */
    CHECK_EQ_INT(read_item(1, CT_ADDR_REALTIME_TICK, 2), 60000 % 32768);
    fw_control_tick(&fw, 0.001f);
    CHECK_EQ_INT(read_item(1, CT_ADDR_REALTIME_TICK, 2), 60001 % 32768);
}

/* Arm the bus watchdog at 5 x 20 ms on axis 1 with torque on, velocity mode, 500 counts/s. */
static void arm_watchdog(void)
{
    boot(3);
    CHECK_EQ_INT(write_item(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_VELOCITY, 1), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_VELOCITY, 500, 4), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_BUS_WATCHDOG, 5, 1), 0);
}

TEST(dxl_watchdog_trips_after_silence_and_refuses_goals_until_cleared)
{
    arm_watchdog();
    tick_ms(100);
    CHECK_EQ_INT(read_item(1, CT_ADDR_BUS_WATCHDOG, 1), 5); /* 100 ms is not more than 100 ms */
    tick_ms(100);
    CHECK_EQ_INT(read_item(1, CT_ADDR_BUS_WATCHDOG, 1), 5); /* that READ fed it */
    tick_ms(101);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_BUS_WATCHDOG, 1), CT_BUS_WATCHDOG_TRIPPED);
    CHECK(fw.axis[0].stopped);
    CHECK_EQ_INT(fw.axis[0].goal_velocity_cps, 0);
    CHECK_EQ_INT(read_item(1, CT_ADDR_GOAL_VELOCITY, 4), 0);
    /* the other axes (torque off) never trip */
    CHECK_EQ_INT(fw_table_read(&fw, 1, CT_ADDR_BUS_WATCHDOG, 1), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_VELOCITY, 500, 4), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_PWM, 0, 2), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_POSITION, 0, 4), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_item(1, CT_ADDR_BUS_WATCHDOG, 5, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_item(1, CT_ADDR_LED, 1, 1), 0); /* other items stay writable */
    CHECK_EQ_INT(write_item(1, CT_ADDR_BUS_WATCHDOG, 0, 1), 0);
    CHECK(!fw.axis[0].stopped);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_VELOCITY, 500, 4), 0);
    CHECK_EQ_INT(fw.axis[0].goal_velocity_cps, 500);
    tick_ms(1000); /* disarmed */
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_BUS_WATCHDOG, 1), 0);
}

TEST(dxl_watchdog_is_fed_by_any_packet_for_the_axis)
{
    arm_watchdog();
    /* 1 s of traffic at 50 ms intervals: a PING, a SYNC_WRITE, a broadcast PING, a bad CRC to
     * another ID (not for it), ... */
    uint8_t sw[] = {CT_ADDR_LED, 0, 1, 0, 1, 1, 2, 0};
    for (int i = 0; i < 20; i++) {
        tick_ms(50);
        if (i % 3 == 0)
            send(1, DXL_INST_PING, NULL, 0);
        else if (i % 3 == 1)
            send(DXL_ID_BROADCAST, DXL_INST_SYNC_WRITE, sw, sizeof sw);
        else
            send(DXL_ID_BROADCAST, DXL_INST_PING, NULL, 0);
        replies();
    }
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_BUS_WATCHDOG, 1), 5);
    CHECK(!fw.axis[0].stopped);
    /* packets for another axis do not feed it */
    for (int i = 0; i < 3; i++) {
        tick_ms(50);
        send(2, DXL_INST_PING, NULL, 0);
        replies();
    }
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_BUS_WATCHDOG, 1), CT_BUS_WATCHDOG_TRIPPED);
}

TEST(dxl_torque_and_goals_reach_the_axis_and_pwm)
{
    boot(2);
    CHECK_EQ_INT(write_item(2, CT_ADDR_OPERATING_MODE, AXIS_MODE_PWM, 1), 0);
    CHECK_EQ_INT(fw.axis[1].mode, AXIS_MODE_PWM);
    CHECK_EQ_INT(write_item(2, CT_ADDR_GOAL_PWM, (uint32_t)-150, 2), 0);
    tick_ms(1);
    CHECK_EQ_INT(hal_test_pwm[1], 0); /* torque off */
    CHECK_EQ_INT(write_item(2, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK(fw.axis[1].torque_on);
    tick_ms(1);
    CHECK_EQ_INT(hal_test_pwm[1], -150);
    CHECK_EQ_INT((int16_t)read_item(2, CT_ADDR_PRESENT_PWM, 2), -150);
    CHECK_EQ_INT(hal_test_pwm[0], 0);
    /* gains reach the axis scaled (Position P: value/128) */
    CHECK_EQ_INT(write_item(1, CT_ADDR_POSITION_P_GAIN, 640, 2), 0);
    CHECK_NEAR(fw.axis[0].cfg.pos_kp, 5.0, 1e-6);
    /* torque on in position mode: the goal becomes the present position, and the table says so */
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_POSITION, 1000, 4), 0);
    CHECK_EQ_INT(write_item(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(read_item(1, CT_ADDR_GOAL_POSITION, 4), fw.axis[0].goal_position);
    CHECK_EQ_INT(write_item(1, CT_ADDR_GOAL_POSITION, 1000, 4), 0);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1000);
}
