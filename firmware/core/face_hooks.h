/* face_hooks.h -- what a protocol face asks of the board it serves.
 *
 * The faces (the Dynamixel slave, dxl_slave.h; a CANopen node per axis, canopen.h) edit the
 * axes' control tables and leave it to the board to apply the change: fw.c implements these
 * and hands the same hooks to both, so that neither face needs the other's header.  Each hook
 * gets the board's ctx and the axis (0-based) the request was for.
 */
#ifndef FACE_HOOKS_H
#define FACE_HOOKS_H

#include <stdint.h>

typedef struct {
    /* [addr, addr+len) of axis' table was written (after the face's answer was queued): apply
     * it to the axis */
    void (*written)(void *ctx, uint8_t axis, uint16_t addr, uint16_t len);
    /* reboot the axis (the answer already queued) */
    void (*reboot)(void *ctx, uint8_t axis);
    /* factory reset with a CT_RESET_* option (control_table.h; the answer already queued) */
    void (*factory_reset)(void *ctx, uint8_t axis, uint8_t option);
    /* a valid request addressed to axis arrived: communication for its bus watchdog */
    void (*heard)(void *ctx, uint8_t axis);
    /* multi-turn reset of an axis at rest (Dynamixel CLEAR; the answer already queued); NULL in
     * a build without compatibility profiles */
    void (*clear)(void *ctx, uint8_t axis);
} face_hooks_t;

#endif
