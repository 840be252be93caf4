/* canopen.h -- one CANopen (CiA 301) slave per axis: NMT, heartbeat, SDO server, PDOs, SYNC, EMCY,
 * with the CiA 402 drive profile (cia402.h) on top of the same axis_t the Dynamixel slave drives.
 *
 * Node-ID = axis index + 1 (axis 0 is node 1); all nodes of a board share one bus.  The object
 * dictionary is object_dictionary.def (the EDS is generated from it).  COB-IDs (node-ID n):
 *   0x000 NMT in [cs, node] (node 0 = all): 0x01 start, 0x02 stop, 0x80 pre-operational,
 *         0x81 reset node (= Dynamixel REBOOT of the axis), 0x82 reset communication
 *   0x080 SYNC in                    0x080 + n  EMCY out
 *   PDOs (CiA 402's predefined set; COB-IDs, transmission types and mappings are the defaults of
 *   object_dictionary.def, all can be changed):
 *   0x200 + n RPDO1 in  (controlword 0x6040)
 *   0x300 + n RPDO2 in  (controlword, modes of operation 0x6060)
 *   0x400 + n RPDO3 in  (controlword, target position 0x607A)
 *   0x500 + n RPDO4 in  (controlword, target velocity 0x60FF)
 *   0x680 + n RPDO5 in  (controlword, target torque 0x6071; not valid by default)
 *   0x180 + n TPDO1 out (statusword 0x6041)
 *   0x280 + n TPDO2 out (statusword, modes of operation display 0x6061)
 *   0x380 + n TPDO3 out (statusword, position actual 0x6064)
 *   0x480 + n TPDO4 out (statusword, velocity actual 0x606C; not valid by default)
 *   0x6C0 + n TPDO5 out (statusword, torque actual 0x6077; not valid by default)
 *   0x580 + n SDO response out       0x600 + n SDO request in
 *   0x700 + n heartbeat out (0x00 boot-up, 0x04 stopped, 0x05 operational, 0x7F pre-operational)
 *   0x700 + p heartbeat in from the producers 0x1016 watches
 *
 * Heartbeat consumer (0x1016, CiA 301): each used entry watches producer p for its time T ms.
 * Monitoring starts at p's first heartbeat (any 1-byte frame on 0x700 + p, boot-up included);
 * when none follows within T (more than T ms since the last), the heartbeat event: EMCY 0x8130
 * (life guard / heartbeat error, error register bit 4) and the drive's reaction of 0x6007
 * (cia402_heartbeat_event).  The entry then waits: p's next heartbeat re-arms it, and when no
 * entry is in error and the drive has no fault, EMCY 0x0000 tells the error is gone.  Writing an
 * entry restarts it (waiting for a first heartbeat).  The consumer runs in every NMT state.
 *
 * Dynamic PDO mapping (CiA 301): 1. make the PDO not valid (COB-ID bit 31), 2. write sub 0 of its
 * mapping 0, 3. write the entries, 4. write sub 0 = their number, 5. make it valid.  Refused:
 *   a mapping write (sub 0 or entry) while the PDO is valid, an entry while sub 0 is not 0:
 *     0x08000022 (state);  sub 0 above OD_MAP_ENTRIES: 0x06090030
 *   an entry naming no object: 0x06020000 / 0x06090011; an object that is not mappable (no
 *     CO_PDO), a read-only one in an RPDO, or bits other than the object's width: 0x06040041
 *   sub 0 = n whose entries 1..n hold an empty one or more than 64 bits: 0x06040042
 *
 * Store and restore (0x1010 / 0x1011, CiA 301): writing "save" (0x65766173) to 0x1010 sub 1/2/3
 * stores all / the communication (0x1000..0x1FFF) / the application (0x6000..0x9FFF) parameters
 * of the node in the EEPROM: the VAR objects, and the control-table objects of the RAM area
 * (0x6081, 0x6083; those of the EEPROM area, 0x607D, are stored at every write as on the
 * Dynamixel side).  Power-on and reset node take the stored values (else the defaults), reset
 * communication the stored communication ones.  "load" (0x64616F6C) to 0x1011 forgets what is
 * stored: the defaults come back at the next reset.  Another value: 0x08000020.
 * EEPROM: node k's record at CO_STORE_BASE(k), above the first KB (fw.c checks the layout):
 * communication part then application part, each magic "CO", the group, a
 * CRC-16 of the object table's layout (a firmware with another dictionary ignores it), the
 * values, a CRC-16; a mapping entry is stored as the row of its object.
 *
 * SDO server: expedited upload/download of every object; segmented upload of strings (0x1008);
 * segmented download of up to 4 bytes; block transfer is refused.  Abort codes:
 *   0x05030000 toggle bit not alternated      0x05040001 command specifier not valid or unknown
 *   0x06010002 write to a read-only object    0x06020000 object does not exist
 *   0x06070010 data length does not match     0x06090011 sub-index does not exist
 *   0x06040043 a 0x1016 entry watching a node-ID another used entry watches
 *   0x06040041 / 0x06040042 / 0x08000022 PDO mapping (above)
 *   0x08000020 a store / restore without its signature     0x06060000 the EEPROM has no room
 *   0x06090030 value outside the object's range (incl. a target position outside 0x607D, a mode
 *              not in 0x6502, a reserved transmission type, changing a valid PDO's COB-ID,
 *              a valid PDO on a CAN-ID CiA 301 restricts: 0x000..0x07F, 0x101..0x180,
 *              0x581..0x5FF, 0x601..0x67F, 0x6E0..0x6FF, 0x701..0x7FF)
 *   0x08000022 not possible in the present device state (a control table EEPROM item such as
 *              0x607D while the drive is enabled, as the Dynamixel side's Access Error)
 * No object is write-only, so 0x06010001 is never sent.
 * NMT state gates: SDO in pre-operational and operational, PDOs and SYNC in operational only;
 * stopped answers NMT only (heartbeat continues).  The NMT state never touches the drive.
 *
 * Time: co_tick() gets the ms elapsed since its last call (fw_control_tick passes them in).
 */
#ifndef CANOPEN_H
#define CANOPEN_H

#include <stdbool.h>
#include <stdint.h>

#include "axis.h"
#include "cia402.h"
#include "control_table.h"
#include "face_hooks.h"
#include "hal.h"

#define CO_NMT_BOOTUP 0x00u
#define CO_NMT_STOPPED 0x04u
#define CO_NMT_OPERATIONAL 0x05u
#define CO_NMT_PRE_OPERATIONAL 0x7Fu

/* NMT commands: byte 0 of an NMT frame (CiA 301 "NMT services") */
#define CO_NMT_CS_START 0x01u
#define CO_NMT_CS_STOP 0x02u
#define CO_NMT_CS_PRE_OPERATIONAL 0x80u
#define CO_NMT_CS_RESET_NODE 0x81u
#define CO_NMT_CS_RESET_COMMUNICATION 0x82u

#define CO_NODE_ID_MAX 127u

#define CO_COB_NMT 0x000u
#define CO_COB_SYNC 0x080u
#define CO_COB_EMCY 0x080u
#define CO_COB_TPDO1 0x180u
#define CO_COB_RPDO1 0x200u
#define CO_COB_TPDO2 0x280u
#define CO_COB_RPDO2 0x300u
#define CO_COB_TPDO3 0x380u
#define CO_COB_RPDO3 0x400u
#define CO_COB_TPDO4 0x480u
#define CO_COB_RPDO4 0x500u
#define CO_COB_RPDO5 0x680u
#define CO_COB_TPDO5 0x6C0u
#define CO_COB_SDO_TX 0x580u
#define CO_COB_SDO_RX 0x600u
#define CO_COB_HEARTBEAT 0x700u

#define CO_PDO_COB_INVALID 0x80000000u
#define CO_PDO_COB_NO_RTR 0x40000000u
#define CO_COB_ID_MASK 0x7FFu /* 11-bit identifiers */

/* Error register (0x1001) bits */
#define CO_ERR_REG_GENERIC 0x01u
#define CO_ERR_REG_CURRENT 0x02u
#define CO_ERR_REG_VOLTAGE 0x04u
#define CO_ERR_REG_TEMPERATURE 0x08u
#define CO_ERR_REG_COMMUNICATION 0x10u
#define CO_ERR_REG_MANUFACTURER 0x80u

#define CO_SDO_ABORT_TOGGLE 0x05030000u
#define CO_SDO_ABORT_COMMAND 0x05040001u
#define CO_SDO_ABORT_READ_ONLY 0x06010002u
#define CO_SDO_ABORT_NO_OBJECT 0x06020000u
#define CO_SDO_ABORT_LENGTH 0x06070010u
#define CO_SDO_ABORT_NO_SUB 0x06090011u
#define CO_SDO_ABORT_NOT_MAPPABLE 0x06040041u
#define CO_SDO_ABORT_MAP_LENGTH 0x06040042u
#define CO_SDO_ABORT_PARAM_INCOMPATIBLE 0x06040043u
#define CO_SDO_ABORT_HARDWARE 0x06060000u
#define CO_SDO_ABORT_RANGE 0x06090030u
#define CO_SDO_ABORT_STORE 0x08000020u
#define CO_SDO_ABORT_STATE 0x08000022u

/* 0x1010 / 0x1011 signatures: "save" / "load", little endian */
#define CO_SIGNATURE_SAVE 0x65766173u
#define CO_SIGNATURE_LOAD 0x64616F6Cu

#define CO_N_RPDO 5u
#define CO_N_TPDO 5u
#define CO_MAP_ENTRIES OD_MAP_ENTRIES

/* The EEPROM record of node k (axis k): CO_STORE_SLOT_SIZE bytes from CO_STORE_BASE(k), above
 * the first KB (the control tables' slots and the profiles' configuration records, fw.c): eight
 * nodes end at 2752, within a 4 KB EEPROM (hal.h; fw.c checks FW_MAX_AXES' fit). */
#define CO_STORE_ORIGIN 1024u
#define CO_STORE_COMM_SIZE 192u
#define CO_STORE_APP_SIZE 24u
#define CO_STORE_SLOT_SIZE (CO_STORE_COMM_SIZE + CO_STORE_APP_SIZE)
#define CO_STORE_BASE(k) (CO_STORE_ORIGIN + (k) * CO_STORE_SLOT_SIZE)
#define CO_N_HB_CONSUMERS OD_N_HEARTBEAT_CONSUMERS

/* Object table flags (object_dictionary.def FLAGS column). */
#define CO_PDO 0x01u
#define CO_NODEID 0x02u

/* One slot per VAR object of object_dictionary.def. */
enum {
#define OD_VAR_SLOT_VAR(name) CO_VAR_##name,
#define OD_VAR_SLOT_CONST(name)
#define OD_VAR_SLOT_LIVE(name)
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname)             \
    OD_VAR_SLOT_##store(name)
#define OD_CT(index, sub, name, type, flags, ct_name, pname)
#define OD_STRING(index, name, pname, value)
#define OD_RECORD(index, name, pname)
#define OD_ARRAY(index, name, pname)
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING
#undef OD_RECORD
#undef OD_ARRAY
#undef OD_VAR_SLOT_VAR
#undef OD_VAR_SLOT_CONST
#undef OD_VAR_SLOT_LIVE
    CO_N_VARS
};

/* The slots of the PDOs' objects, PDO 1..5 in order: WHAT = COB_ID, TYPE (and a TPDO's INHIBIT,
 * EVENT_TIMER), MAP_N (the mapping's sub 0; its entries are the CO_MAP_ENTRIES slots after it). */
#define CO_PDO_SLOTS(P, WHAT)                                                                     \
    {CO_VAR_##P##1_##WHAT, CO_VAR_##P##2_##WHAT, CO_VAR_##P##3_##WHAT, CO_VAR_##P##4_##WHAT,      \
     CO_VAR_##P##5_##WHAT}

typedef struct {
    uint8_t last[8];         /* bytes of the last transmission */
    bool sent;               /* last[] is valid (false: the next chance sends) */
    uint8_t sync_count;      /* SYNCs since the last synchronous transmission */
    uint16_t since_ms;       /* since the last transmission, saturating */
} co_tpdo_t;

typedef enum {
    CO_HB_WAITING = 0, /* no heartbeat from the producer since the entry was (re)set */
    CO_HB_ARMED,       /* monitoring: since_ms counts from its last heartbeat */
    CO_HB_LOST,        /* the heartbeat event happened; the next heartbeat re-arms */
} co_hb_state_t;

typedef struct {
    uint8_t state;           /* co_hb_state_t */
    uint16_t since_ms;       /* since the producer's last heartbeat, saturating */
} co_hb_consumer_t;

typedef struct {
    uint8_t data[8];         /* synchronous RPDO held until the next SYNC */
    bool pending;
} co_rpdo_t;

typedef struct {
    uint8_t node_id;                 /* 1..127 */
    uint8_t axis_index;              /* node_id - 1: the axis and its control table slot */
    uint8_t nmt_state;               /* CO_NMT_* */
    uint16_t heartbeat_ms;           /* since the last heartbeat */
    uint32_t var[CO_N_VARS];
    /* SDO segmented transfer in progress (one at a time per server) */
    uint8_t sdo_entry;               /* object table row */
    uint8_t sdo_offset;              /* bytes moved so far */
    uint8_t sdo_toggle;              /* toggle bit expected in the next segment (0x00/0x10) */
    uint8_t sdo_mode;                /* 0 none, 1 upload, 2 download */
    uint8_t sdo_buf[4];              /* segmented download of a numeric object */
    co_tpdo_t tpdo[CO_N_TPDO];
    co_rpdo_t rpdo[CO_N_RPDO];
    co_hb_consumer_t hb_consumer[CO_N_HB_CONSUMERS]; /* of 0x1016 sub 1.. */
    cia402_t drive;
    /* the axis and its control table, owned by the board's fw_t; writes of control-table objects
     * are reported through hooks->written exactly as the Dynamixel slave reports its writes */
    axis_t *ax;
    ct_t *ct;
    const face_hooks_t *hooks;
    void *hooks_ctx;
} co_node_t;

/* What the firmware must do after co_rx(). */
typedef enum {
    CO_ACT_NONE = 0,   /* nothing the axis' other views depend on changed */
    CO_ACT_AXIS,       /* the axis' goals/mode/torque may have changed: refresh the table */
    CO_ACT_RESET_NODE, /* NMT reset node: reboot the axis, then co_init() the node again */
} co_action_t;

/* Power-on / reset node: communication and drive objects as stored (0x1010) or at their
 * defaults, CiA 402 state NOT
 * READY TO SWITCH ON, NMT pre-operational, and the boot-up message (0x700 + node_id, [0x00])
 * sent.  ax/ct/hooks belong to axis node_id - 1 of the board. */
void co_init(co_node_t *n, uint8_t node_id, axis_t *ax, ct_t *ct, const face_hooks_t *hooks,
             void *hooks_ctx);

/* One received frame (standard 11-bit ID, len 0..8, data frames only).  Frames addressed to
 * another node or of no interest are ignored; malformed ones (wrong length) are dropped. */
co_action_t co_rx(co_node_t *n, uint16_t cob_id, const uint8_t *data, uint8_t len);

/* After the axis tick: CiA 402 follow-up (faults, target reached), heartbeat producer and
 * consumer, event-driven and cyclic TPDOs.  elapsed_ms: time since the last call.  CO_ACT_AXIS
 * when the drive's state changed (a fault reaction or a heartbeat event may have stopped the
 * axis: its goals changed). */
co_action_t co_tick(co_node_t *n, uint16_t elapsed_ms);

#endif
