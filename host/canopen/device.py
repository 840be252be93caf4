"""The device API over CAN: hilbridge's CANopen CiA 402 face, driven with the `canopen` package.

    import host
    with host.connect("socketcand://127.0.0.1:29536/can0") as dev:    # a CAN URL: this face
        dev.enable()                           # 402 state machine to OPERATION ENABLED
        dev.sync_goals({1: 2000, 2: -1000})    # profile position targets by RPDO
        dev.wait_reached(tol=20)
        dev.read_state()                       # positions from the TPDOs, the rest by SDO

Device's API is the same as on the serial face (CanDevice is a host.device.Device); items go
through host.canopen.client.CanopenClient.

A goal in profile position mode is two controlword + target frames with the same target: bit 4
(new set-point) low, then high. The drive takes 0x607A on the 0->1 edge of bit 4 at reception
(firmware/core/cia402.h) and every new set-point replaces the running one, so the pair is a goal
whatever order the drive applies a PDO's mapped objects in, and needs no round trip; the
statusword's set-point acknowledge (bit 12) confirms it.

Over CAN, AxisState.pwm and .current are None (the drive has no 402 object for them), and
.hardware_error is the CiA 301 error register 0x1001 (bit 0 generic, 1 current, 2 voltage,
3 temperature, 7 encoder), read when the statusword shows a fault or a warning.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping

from host import control_table as ct
from host.canopen.client import (
    CW_ENABLE_OPERATION,
    CW_NEW_SET_POINT,
    SW_FAULT,
    SW_TARGET_REACHED,
    SW_WARNING,
    CanopenClient,
    UnsupportedOverCan,
    open_client,
)
from host.device import AxisState, Device


def _find(pdos, index: int, also: int | None = None):
    """The (map, variable) of the first valid PDO that maps object `index` (and `also`)."""
    for pdo_map in pdos.values():
        indices = {var.index for var in pdo_map}
        if not pdo_map.enabled or index not in indices or (also is not None
                                                           and also not in indices):
            continue
        return pdo_map, next(var for var in pdo_map if var.index == index)
    return None, None


class CanDevice(Device):
    """host.device.Device over CANopen: the same API; goals by RPDO, positions from TPDOs."""

    client: CanopenClient
    scan_name = "node scan"
    open_client = staticmethod(open_client)

    @staticmethod
    def hardware_error_text(status: int) -> str:
        """AxisState.hardware_error here is the CiA 301 error register (0x1001)."""
        return f"error register 0x{status:02x} (CiA 301 0x1001)"

    def __init__(self, client: CanopenClient, robot=None, ids: Iterable[int] | None = None,
                 scan_timeout_s: float = 0.05):
        super().__init__(client, robot, ids=ids, scan_timeout_s=scan_timeout_s)
        self._pdo: dict[int, dict] = {}
        for i in self.axes:
            node = client.node(i)
            # the drive's PDO configuration as it is (a master may have remapped and stored it)
            node.tpdo.read()
            node.rpdo.read()
            rpdo, target = _find(node.rpdo, 0x607A, also=0x6040)
            _, cw = _find(node.rpdo, 0x6040, also=0x607A)
            tpdo_pos, pos = _find(node.tpdo, 0x6064, also=0x6041)
            _, sw = _find(node.tpdo, 0x6041, also=0x6064)
            self._pdo[i] = {"rpdo": rpdo, "target": target, "cw": cw, "tpdo": tpdo_pos,
                            "position": pos, "statusword": sw}
            client.start(i)

    def __repr__(self) -> str:
        return f"<CanDevice {self.client.transport.channel} nodes={list(self.axes)}>"

    def _fresh_tpdo(self, i: int):
        p = self._pdo[i]
        tpdo = p["tpdo"]
        return p if tpdo is not None and tpdo.timestamp is not None else None

    def _send_goals(self, counts: Mapping[int, int]) -> None:
        """Goal positions by RPDO (controlword + target), acknowledged through the TPDOs; by SDO
        for a node whose RPDOs do not map them."""
        for i, target in counts.items():
            p = self._pdo[i]
            if p["rpdo"] is None or p["cw"] is None:
                self.client.new_set_point(i, target)
                continue
            p["target"].raw = target
            for cw in (CW_ENABLE_OPERATION, CW_ENABLE_OPERATION | CW_NEW_SET_POINT):
                p["cw"].raw = cw
                p["rpdo"].transmit()

    def read_state(self, ids: Iterable[int] | None = None) -> dict[int, AxisState]:
        """Position and statusword from the newest TPDO (sent on change: current), velocity,
        current and the error register by SDO."""
        ids = self._ids(ids)
        out = {}
        for i in ids:
            p = self._fresh_tpdo(i)
            if p is not None:
                position, sw = p["position"].raw, p["statusword"].raw
            else:
                position = self.client.upload(i, 0x6064)
                sw = self.client.statusword(i)
            out[i] = AxisState(
                id=i,
                position=position,
                velocity=self.client.upload(i, 0x606C),
                pwm=None,
                current=None,
                moving=not sw & SW_TARGET_REACHED,
                hardware_error=self.client.upload(i, 0x1001) if sw & (SW_FAULT | SW_WARNING)
                else 0,
                t=time.monotonic(),
                joint=self.axes[i].joint,
            )
        return out

    def set_watchdog(self, timeout_s: float, ids: Iterable[int] | None = None) -> None:
        raise UnsupportedOverCan(ct.BUS_WATCHDOG)
