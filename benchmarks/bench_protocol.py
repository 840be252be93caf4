"""The control cycle a host controller runs, over a pty against the realtime emulator.

One cycle = SYNC_WRITE Goal Position of 3 axes + SYNC_READ Present Position of 3 axes (the host's
DynamixelClient over pyserial, the emulator's C serve loop on the other side). Beside it, in the
same run, the raw pty round trip of the same bytes: the same transport writes the cycle's two
request packets, as two writes like the client's, to an echo server on a second pty (a child
process, as the emulator's loop runs outside the GIL), which answers, in one write like the
emulator's, with the three status packets once both requests are in. The ratios are what the
protocol (the host's codec and parsing, the firmware's work, the serve loop) adds to the wire.
The same client against the echo server splits that: its excess over the raw echo is the host's
own share, the cycle's excess over it the device's (firmware + serve loop).

All of it twice: with a write per packet (the client's calls as they are, dynamixel_sdk's way),
and with both requests in one write (`with client.batch():`, `_one_write` figures), each beside an
echo baseline that writes the same bytes the same way.

The machine is shared and noisy: the kinds run in short blocks, in an order that rotates every
round, so all see the same disturbances, and each figure is over thousands of round trips.

Beside them, in process (no system call, no other process): the host's CPU per cycle, the client
over a transport that answers each SYNC_READ at once with the same three statuses, next to the
same transport's two writes and one read alone; and the codec's share of it (build the two
requests, parse the three answers) in C (host.dynamixel._codec) and in the pure-Python reference
(host.dynamixel.protocol.reference_*; its CRC is the same C one).
"""

from __future__ import annotations

import os
import statistics
import threading
import time
import tty

from host import control_table as ct
from host.cli.emulators import embedded_emulator
from host.dynamixel import protocol as p
from host.dynamixel.client import DynamixelClient
from host.robot import default_robot
from host.transport import SerialTransport, Transport

IDS = (1, 2, 3)
ROUNDS = 60  # each round: one block of each kind
BLOCK = 50
WARMUP = 200
CPU_BLOCKS = 60  # in-process figures: the median of this many blocks of CPU_BLOCK calls
CPU_BLOCK = 200


def _params(goals: dict[int, int]) -> tuple[bytes, bytes]:
    """The PARAM fields of the cycle's SYNC_WRITE and SYNC_READ."""
    gp, pp = ct.GOAL_POSITION, ct.PRESENT_POSITION
    sync_write = bytes([gp.address, 0, gp.size, 0]) + b"".join(
        bytes([i]) + gp.encode(g) for i, g in goals.items()
    )
    return sync_write, bytes([pp.address, 0, pp.size, 0, *IDS])


def _messages(goals: dict[int, int]) -> tuple[bytes, bytes, bytes]:
    """The cycle's two request packets and its answer (the status packets of a device at the
    goals)."""
    sync_write, sync_read = _params(goals)
    answer = b"".join(p.build_status(i, 0, ct.PRESENT_POSITION.encode(goals[i])) for i in IDS)
    return (p.build_packet(p.BROADCAST_ID, p.SYNC_WRITE, sync_write),
            p.build_packet(p.BROADCAST_ID, p.SYNC_READ, sync_read), answer)


def _stats(ns: list[int]) -> tuple[float, float]:
    """Median and p99 in us of latencies in ns (bench_can uses it too)."""
    us = sorted(x / 1000.0 for x in ns)
    return statistics.median(us), us[min(len(us) - 1, int(0.99 * len(us)))]


def _echo_child(master: int, request_len: int, reply: bytes) -> None:
    got = 0
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            os._exit(0)
        if not chunk:
            os._exit(0)
        got += len(chunk)
        while got >= request_len:
            got -= request_len
            os.write(master, reply)


class EchoServer:
    """A child process on a second pty answering every `request_len` bytes with `reply`."""

    def __init__(self, request_len: int, reply: bytes):
        master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.pid = os.fork()
        if self.pid == 0:
            os.close(self._slave)
            _echo_child(master, request_len, reply)
        os.close(master)

    def close(self) -> None:
        os.kill(self.pid, 9)
        os.waitpid(self.pid, 0)
        os.close(self._slave)


def echo_block(t: SerialTransport, requests: tuple[bytes, ...], reply_len: int, n: int,
               out: list) -> None:
    for _ in range(n):
        t0 = time.perf_counter_ns()
        for request in requests:
            t.write(request)
        if len(t.read(reply_len)) != reply_len:
            raise RuntimeError("the echo server did not answer")
        out.append(time.perf_counter_ns() - t0)


def cycle_block(client: DynamixelClient, goals: dict[int, int], n: int, out: list) -> None:
    for _ in range(n):
        t0 = time.perf_counter_ns()
        client.sync_write_item(ct.GOAL_POSITION, goals)
        client.sync_read_item(IDS, ct.PRESENT_POSITION)
        out.append(time.perf_counter_ns() - t0)


def batched_cycle_block(client: DynamixelClient, goals: dict[int, int], n: int,
                        out: list) -> None:
    """The cycle in a client.batch(): both requests in one write."""
    for _ in range(n):
        t0 = time.perf_counter_ns()
        with client.batch():
            client.sync_write_item(ct.GOAL_POSITION, goals)
            client.sync_read_item(IDS, ct.PRESENT_POSITION)
        out.append(time.perf_counter_ns() - t0)


class AnswerTransport(Transport):
    """In process: every write that ends with `request` is answered at once with `answer`."""

    name = "answer"

    def __init__(self, request: bytes, answer: bytes):
        super().__init__("answer://", 0.1)
        self.request = request
        self.answer = answer
        self.pending = b""

    def write(self, data: bytes) -> None:
        if data.endswith(self.request):
            self.pending = self.answer

    def read(self, n: int) -> bytes:
        out, self.pending = self.pending[:n], self.pending[n:]
        return out

    def reset_input(self) -> None:
        self.pending = b""

    def close(self) -> None:
        pass


def _cpu_us(call) -> float:
    """Median over blocks of the thread's CPU time per call, in us (preemptions not counted)."""
    for _ in range(CPU_BLOCK):
        call()
    per_call = []
    for _ in range(CPU_BLOCKS):
        t0 = time.thread_time_ns()
        for _ in range(CPU_BLOCK):
            call()
        per_call.append((time.thread_time_ns() - t0) / CPU_BLOCK / 1000.0)
    return statistics.median(per_call)


def host_cpu(goals: dict[int, int]) -> dict:
    """The in-process figures (us per cycle): the client, the bare transport calls, the codec in
    C and in the Python reference."""
    sync_write, sync_read, answer = _messages(goals)
    sw_params, sr_params = _params(goals)
    client = DynamixelClient(AnswerTransport(sync_read, answer))
    transport = client.transport

    def codec(build, parser_type):
        def cycle():
            build(p.BROADCAST_ID, p.SYNC_WRITE, sw_params)
            build(p.BROADCAST_ID, p.SYNC_READ, sr_params)
            parser = parser_type()
            parser.feed(answer)
            parser.next(), parser.next(), parser.next()
        return cycle

    def bare():
        transport.write(sync_write)
        transport.write(sync_read)
        transport.read(len(answer))

    return {
        "client": _cpu_us(lambda: cycle_block(client, goals, 1, [])),
        "client_one_write": _cpu_us(lambda: batched_cycle_block(client, goals, 1, [])),
        "transport": _cpu_us(bare),
        "codec_c": _cpu_us(codec(p.build_packet, p.StatusParser)),
        "codec_py": _cpu_us(codec(p.reference_build_packet, p.ReferenceStatusParser)),
    }


def _schedstat(path: str) -> tuple[int, int] | None:
    """A task's CPU time (ns) and the times it was put on a CPU (wake-ups, and preemptions
    resumed) from /proc/.../schedstat, or None where the kernel does not keep it."""
    try:
        with open(f"{path}/schedstat") as f:
            run_ns, _, slices = (int(x) for x in f.read().split())
    except (OSError, ValueError):
        return None
    return run_ns, slices


class Profile:
    """Per block of n cycles: the CPU time and the wake-ups per cycle of the host's thread and of
    the server (the emulator's serve thread, or the echo child), from the kernel's schedstat of
    each: the same count for both sides, whatever the process."""

    def __init__(self):
        self.host_us: list[float] = []
        self.server_us: list[float] = []
        self.server_wakes: list[float] = []

    def measure(self, server: str, block, n: int, out: list) -> None:
        host = f"/proc/self/task/{threading.get_native_id()}"
        h0, s0 = _schedstat(host), _schedstat(server)
        block(n, out)
        h1, s1 = _schedstat(host), _schedstat(server)
        if None in (h0, h1, s0, s1):
            return
        self.host_us.append((h1[0] - h0[0]) / n / 1000.0)
        self.server_us.append((s1[0] - s0[0]) / n / 1000.0)
        self.server_wakes.append((s1[1] - s0[1]) / n)


def _figures(tag: str, echo_name: str, samples: dict, profiles: dict, cycle_s: float) -> list:
    """The cycle, the echo, their ratios, the split and the profile of one write pattern."""
    c_med, c_p99 = _stats(samples["cycle"])
    e_med, e_p99 = _stats(samples["echo"])
    h_med, _ = _stats(samples["client_on_echo"])
    rows = [
        (f"dxl_cycle{tag}_sync_write3_sync_read3_median", round(c_med, 1), "us"),
        (f"dxl_cycle{tag}_sync_write3_sync_read3_p99", round(c_p99, 1), "us"),
        (f"dxl_cycle{tag}_rate", round(len(samples["cycle"]) / cycle_s), "cycles/s"),
        (f"{echo_name}_median", round(e_med, 1), "us"),
        (f"{echo_name}_p99", round(e_p99, 1), "us"),
        (f"dxl_cycle{tag}_over_pty_echo_median", round(c_med / e_med, 2), "x"),
        (f"dxl_cycle{tag}_over_pty_echo_p99", round(c_p99 / e_p99, 2), "x"),
        # the split: the same client against the echo server (the host's own cost) ...
        (f"dxl_cycle{tag}_on_echo_median", round(h_med, 1), "us"),
        (f"dxl_cycle{tag}_on_echo_over_pty_echo_median", round(h_med / e_med, 2), "x"),
        # ... and the cycle against it (the device's: firmware + serve loop)
        (f"dxl_cycle{tag}_over_cycle_on_echo_median", round(c_med / h_med, 2), "x"),
    ]
    # where the time goes, per cycle (medians over blocks): CPU of each side, server wake-ups
    names = {"cycle": f"dxl_cycle{tag}", "echo": echo_name,
             "client_on_echo": f"dxl_cycle{tag}_on_echo"}
    for kind, prof in profiles.items():
        if not prof.host_us:
            continue
        server = "emulator" if kind == "cycle" else "echo_server"
        rows += [
            (f"{names[kind]}_host_cpu", round(statistics.median(prof.host_us), 1), "us"),
            (f"{names[kind]}_{server}_cpu", round(statistics.median(prof.server_us), 1), "us"),
            (f"{names[kind]}_{server}_wakeups", round(statistics.median(prof.server_wakes), 2),
             "per cycle"),
        ]
    return rows


def run() -> list[tuple[str, float, str]]:
    # Torque stays off, so the goals move nothing; they are zeros so that the echo's answer (the
    # emulator's, at rest at 0) is known before the child is forked (before the emulator's thread
    # exists).
    goals = dict.fromkeys(IDS, 0)
    sync_write, sync_read, answer = _messages(goals)
    requests = (sync_write, sync_read)
    echo_server = EchoServer(len(sync_write) + len(sync_read), answer)
    # two write patterns, each with its own baseline: a write per packet (the client's calls as
    # they are, dynamixel_sdk's way), and one write of both (client.batch(), the same bytes)
    patterns = {"": (cycle_block, requests), "_one_write": (batched_cycle_block,
                                                            (sync_write + sync_read,))}
    kinds = ("cycle", "echo", "client_on_echo")
    samples = {tag: {kind: [] for kind in kinds} for tag in patterns}
    profiles = {tag: {kind: Profile() for kind in kinds} for tag in patterns}
    busy_s = dict.fromkeys(patterns, 0.0)
    try:
        with (
            embedded_emulator(default_robot()) as port,
            DynamixelClient(SerialTransport(port, timeout_s=0.1)) as client,
            DynamixelClient(SerialTransport(echo_server.port, timeout_s=1.0)) as echo_client,
        ):
            emulator = f"/proc/self/task/{_serving_thread(port).native_id}"
            echo = f"/proc/{echo_server.pid}"

            def blocks_of(cycle, writes):
                return {
                    "cycle": (emulator, lambda n, out: cycle(client, goals, n, out)),
                    "echo": (echo, lambda n, out: echo_block(echo_client.transport, writes,
                                                             len(answer), n, out)),
                    "client_on_echo": (echo, lambda n, out: cycle(echo_client, goals, n, out)),
                }

            blocks = [(tag, kind, *block) for tag, (cycle, writes) in patterns.items()
                      for kind, block in blocks_of(cycle, writes).items()]
            for *_, block in blocks:
                block(WARMUP, [])
            for k in range(ROUNDS):
                for tag, kind, server, block in blocks[k % len(blocks):] + blocks[:k % len(blocks)]:
                    t0 = time.perf_counter()
                    profiles[tag][kind].measure(server, block, BLOCK, samples[tag][kind])
                    if kind == "cycle":
                        busy_s[tag] += time.perf_counter() - t0
    finally:
        echo_server.close()
    cpu = host_cpu(goals)
    echo = f"pty_echo_{len(sync_write)}B+{len(sync_read)}B_{len(answer)}B"
    return [
        *_figures("", echo, samples[""], profiles[""], busy_s[""]),
        *_figures("_one_write", f"pty_echo_one_write_{len(sync_write) + len(sync_read)}B_"
                  f"{len(answer)}B", samples["_one_write"], profiles["_one_write"],
                  busy_s["_one_write"]),
        # in process: the host's CPU per cycle beside the same transport calls alone ...
        ("dxl_cycle_host_cpu_in_process", round(cpu["client"], 2), "us"),
        ("dxl_cycle_one_write_host_cpu_in_process", round(cpu["client_one_write"], 2), "us"),
        ("dxl_cycle_transport_calls_in_process", round(cpu["transport"], 2), "us"),
        # ... and the codec's part (2 requests built, 3 answers parsed): C, Python reference
        ("dxl_cycle_codec_c", round(cpu["codec_c"], 2), "us"),
        ("dxl_cycle_codec_python_reference", round(cpu["codec_py"], 2), "us"),
    ]


def _serving_thread(port: str) -> threading.Thread:
    """The thread of sim_device.realtime.PtyServer serving port (named after it)."""
    return next(t for t in threading.enumerate() if t.name == f"pty-server {port}")


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value} {unit}")
