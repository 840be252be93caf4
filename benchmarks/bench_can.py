"""The control cycle over CANopen PDOs, through socketcand, against the realtime emulator.

One cycle = three RPDO3 frames out (controlword + target position of nodes 1..3 in CiA 402's
predefined set, cyclic synchronous position mode, so every target is the goal at once) and a SYNC,
then three TPDO3 frames in (statusword + position actual, transmission type 1 = sent at every
SYNC). The host side
is python-can's unmodified `socketcand` client with tcp_tune; the emulator is
`hilbridge emulate --can 0` in its own process (its C loop and hub thread outside our GIL).

Beside it, in the same run and interleaved: the raw socketcand round trip of the same frames, the
same client against a second hub (sim_device.can_bus.CanBus in a child process) whose board end
is an echo answering each SYNC with three frames. The ratio is what the device (firmware, C serve
loop, the board socket) adds to the hub and the wire.
"""

from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import can
from bench_protocol import _stats  # benchmarks/ is on sys.path (run.py, or run directly)

NODES = (1, 2, 3)
CYCLES = 3000
WARMUP = 200
BLOCK = 100
ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 20.0
_POS = struct.Struct("<Hi")  # statusword/controlword + position/target (TPDO3/RPDO3 mapping)


def _line(proc: subprocess.Popen) -> str:
    deadline = time.monotonic() + START_TIMEOUT_S
    line = b""
    while not line.endswith(b"\n"):
        if time.monotonic() > deadline:
            raise RuntimeError("the emulator did not start")
        ch = proc.stdout.read(1)
        if not ch:
            raise RuntimeError(f"the emulator exited: {proc.stderr.read().decode()}")
        line += ch
    return line.decode()


def _start_emulator() -> tuple[subprocess.Popen, str, int]:
    proc = subprocess.Popen([sys.executable, "-m", "host", "emulate", "--axes", "3", "--can", "0"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _line(proc)  # serial:
    words = _line(proc).split()  # can: socketcand HOST:PORT channel NAME
    host, port = words[2].rsplit(":", 1)
    return proc, host, int(port)


def _echo_child(ready_w: int) -> None:
    """A hub whose board answers each SYNC with one frame per node (the TPDO sizes)."""
    from sim_device.can_bus import FRAME, CanBus

    bus = CanBus()
    _, port = bus.serve_socketcand("127.0.0.1", 0)
    board = socket.socket(fileno=os.dup(bus.board_fd))
    bus.start()
    os.write(ready_w, f"{port}\n".encode())
    replies = [FRAME.pack(0x380 + n, _POS.size, _POS.pack(0x1237, 0).ljust(8, b"\0"))
               for n in NODES]
    while True:
        record = board.recv(FRAME.size)
        if not record:
            os._exit(0)
        if FRAME.unpack(record)[0] == 0x080:
            for r in replies:
                board.send(r)


def _configure(bus: can.BusABC) -> None:
    """NMT start, TPDO3 at every SYNC, cyclic synchronous position, OPERATION ENABLED -- by SDO
    with canopen, then the cycle runs on the raw bus."""
    import canopen

    from host.canopen.eds import EDS_PATH

    net = canopen.Network(bus)
    net.connect()
    try:
        for n in NODES:
            node = canopen.BaseNode402(n, str(EDS_PATH))
            net.add_node(node)
            node.nmt.state = "OPERATIONAL"
            node.sdo[0x1802][2].raw = 1
            node.sdo[0x6060].raw = 8
            for cw in (0x06, 0x07, 0x0F):
                node.sdo[0x6040].raw = cw
    finally:
        net.notifier.stop()  # keep the bus; drop canopen's reader thread


def _cycle_block(bus: can.BusABC, targets: list[int], n: int, out: list) -> None:
    rpdos = [can.Message(arbitration_id=0x400 + node, data=_POS.pack(0x0F, t),
                         is_extended_id=False) for node, t in zip(NODES, targets, strict=True)]
    sync = can.Message(arbitration_id=0x080, data=b"", is_extended_id=False)
    for _ in range(n):
        t0 = time.perf_counter_ns()
        for m in rpdos:
            bus.send(m)
        bus.send(sync)
        seen = 0
        while seen < len(NODES):
            m = bus.recv(1.0)
            if m is None:
                raise RuntimeError("no TPDO within 1 s")
            if 0x381 <= m.arbitration_id <= 0x380 + len(NODES):
                seen += 1
        out.append(time.perf_counter_ns() - t0)


def run() -> list[tuple[str, float, str]]:
    ready_r, ready_w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(ready_r)
        _echo_child(ready_w)
    os.close(ready_w)
    announced = os.read(ready_r, 64).decode()
    os.close(ready_r)
    if not announced:
        os.waitpid(pid, 0)
        raise RuntimeError("the echo hub did not start (is the repository root on sys.path?)")
    echo_port = int(announced)
    proc, host, port = _start_emulator()
    cycle: list[int] = []
    echo: list[int] = []
    busy_s = 0.0
    try:
        dev = can.Bus(interface="socketcand", channel="can0", host=host, port=port, tcp_tune=True)
        ref = can.Bus(interface="socketcand", channel="can0", host="127.0.0.1", port=echo_port,
                      tcp_tune=True)
        try:
            _configure(dev)
            targets = [0, 0, 0]  # the held positions: the axes stay where they are
            _cycle_block(dev, targets, WARMUP, [])
            _cycle_block(ref, targets, WARMUP, [])
            # interleaved blocks: both see the same machine load
            for _ in range(CYCLES // BLOCK):
                while dev.recv(0) is not None:
                    pass  # heartbeats, event-timer TPDOs of the idle time: not this cycle's
                t0 = time.perf_counter()
                _cycle_block(dev, targets, BLOCK, cycle)
                busy_s += time.perf_counter() - t0
                _cycle_block(ref, targets, BLOCK, echo)
        finally:
            dev.shutdown()
            ref.shutdown()
    finally:
        proc.terminate()
        proc.wait(10)
        os.kill(pid, 9)
        os.waitpid(pid, 0)
    c_med, c_p99 = _stats(cycle)
    e_med, e_p99 = _stats(echo)
    return [
        ("can_pdo_cycle_rpdo3_sync_tpdo3_median", round(c_med, 1), "us"),
        ("can_pdo_cycle_rpdo3_sync_tpdo3_p99", round(c_p99, 1), "us"),
        ("can_pdo_cycle_rate", round(len(cycle) / busy_s), "cycles/s"),
        ("socketcand_echo_4in_3out_median", round(e_med, 1), "us"),
        ("socketcand_echo_4in_3out_p99", round(e_p99, 1), "us"),
        ("can_pdo_cycle_over_socketcand_echo_median", round(c_med / e_med, 2), "x"),
    ]


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value} {unit}")
