"""hilbridge's pytest plugin: an emulator or a lockstep board for each test, the wire shown when
one fails. pytest loads it through the `pytest11` entry point once hilbridge is installed
(`pytest -p no:hilbridge` leaves it out).

    def test_goal(hilbridge_emulator):                 # `hilbridge emulate` on a pty, per test
        with host.connect(hilbridge_emulator.port) as dev:
            ...

    @pytest.mark.hilbridge(axes=1)
    def test_glitch(hilbridge_board):                  # the lockstep board: the test owns time
        hilbridge_board.inject_encoder_glitch(0)
        hilbridge_board.step(0.01)

Marker: @pytest.mark.hilbridge(axes=, robot=, motor=, model=, faults=, tier="native"|"avr",
can=) says what to emulate; the --hilbridge-* options give the same for every test (the marker
wins). model= and faults= name features of newer emulators: passed on as `hilbridge emulate
--model/--fault` where this hilbridge has those options, else the test fails saying so.
tier="avr" skips with the reason where the avr tier is not built.

Against a real board: `pytest --hilbridge-port /dev/ttyUSB0` (or $HILBRIDGE_PORT) gives every
hilbridge_emulator test that port (through a recording proxy), and skips the tests that need the
lockstep board or faults=. Every fixture's wire is recorded (the emulator's `--trace`, the
board's wire bytes); a failing test's report shows its last packets, decoded.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from host.errors import HilbridgeError, UsageError
from host.testing import asserts
from host.testing.emulator import EmulatorConfig, start_emulator
from host.wire.trace import Entry, read_trace

REPORT_PACKETS = 30  # packets a failing test's report shows per wire
_WIRES = pytest.StashKey[list]()


def pytest_addoption(parser) -> None:
    g = parser.getgroup("hilbridge", "hilbridge: the emulator and board fixtures")
    g.addoption("--hilbridge-port", metavar="PORT",
                help="run hilbridge_emulator tests on this device (a real board) instead of an "
                     "emulator; default $HILBRIDGE_PORT. hilbridge_board tests skip")
    g.addoption("--hilbridge-baud", type=int, default=1_000_000, metavar="BAUD",
                help="the link rate of --hilbridge-port (default 1000000)")
    g.addoption("--hilbridge-axes", type=int, metavar="N",
                help="axes to emulate (Dynamixel IDs 1..N; default 3)")
    g.addoption("--hilbridge-robot", metavar="NAME|FILE",
                help="emulate a robot description instead of --hilbridge-axes")
    g.addoption("--hilbridge-motor", metavar="PRESET", help="the drive preset of each axis")
    g.addoption("--hilbridge-model", metavar="MODEL",
                help="the model the emulator presents (hilbridge emulate --model)")
    g.addoption("--hilbridge-fault", action="append", default=[], metavar="SPEC",
                help="a fault to inject (hilbridge emulate --fault; repeatable)")
    g.addoption("--hilbridge-tier", choices=("native", "avr"),
                help="native (the host build, default) or avr (the Mega ELF in simavr)")
    g.addoption("--hilbridge-no-trace", action="store_true",
                help="no recording proxy in front of the emulator or board port")


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", "hilbridge(axes=None, robot=None, motor=None, model=None, faults=(), "
                   "tier='native', can=False): what the test's hilbridge_emulator or "
                   "hilbridge_board emulates")


def _hardware_port(config) -> str | None:
    return config.getoption("hilbridge_port") or os.environ.get("HILBRIDGE_PORT") or None


def _failing(fn, *args, prefix: str = "", errors=(HilbridgeError,)):
    """fn(*args), or the test failed with the error's one line (outside the except block, so
    the report shows no chained traceback)."""
    try:
        return fn(*args)
    except errors as exc:
        why = f"{prefix}{exc}"
    pytest.fail(why, pytrace=False)


def _config(request) -> EmulatorConfig:
    return _failing(_read_config, request)


def _read_config(request) -> EmulatorConfig:
    """The options' config, with the closest hilbridge marker's keys taken over."""
    opt = request.config.getoption
    base = EmulatorConfig.from_mapping(
        {"axes": opt("hilbridge_axes"), "robot": opt("hilbridge_robot"),
         "motor": opt("hilbridge_motor"), "model": opt("hilbridge_model"),
         "faults": opt("hilbridge_fault"), "tier": opt("hilbridge_tier")},
        "--hilbridge-* options")
    marker = request.node.get_closest_marker("hilbridge")
    if marker is None:
        return base
    if marker.args:
        raise UsageError("@pytest.mark.hilbridge takes keyword arguments only, got "
                         f"{marker.args!r}")
    override = EmulatorConfig.from_mapping(marker.kwargs, "@pytest.mark.hilbridge")
    return base.merged(override, set(marker.kwargs))


def _avr_skip(cfg: EmulatorConfig) -> None:
    if cfg.tier == "avr":
        from host.testing.board import avr_unavailable

        if (why := avr_unavailable()) is not None:
            pytest.skip(f"tier='avr': {why}")


def _register(request, source) -> None:
    request.node.stash.setdefault(_WIRES, []).append(source)
    asserts.watch(source)


class HilbridgeEmulator:
    """What hilbridge_emulator yields: `port` to open (a pty), the emulator's axes (None on a
    real board), `can` (the socketcand URL with can=True), `trace` (the wire's recording) and
    wire(), the packets so far, decoded."""

    realtime = True

    def __init__(self, port: str, *, axes: int | None, trace: Path | None, hardware: bool,
                 config: EmulatorConfig, can: str | None = None) -> None:
        self.port = port
        self.axes = axes
        self.trace = trace
        self.hardware = hardware
        self.config = config
        self.can = can
        self.wire_name = f"the board at {port}" if hardware else f"the emulator at {port}"

    def wire(self) -> list[Entry]:
        if self.trace is None or not self.trace.exists():
            return []
        return read_trace(self.trace, live=True).entries

    def connect(self, **kwargs):
        """host.connect(self.port, **kwargs)."""
        import host

        return host.connect(self.port, **kwargs)

    def __repr__(self) -> str:
        return f"<HilbridgeEmulator {self.port}{' (hardware)' if self.hardware else ''}>"


def _axes(cfg: EmulatorConfig) -> int:
    if cfg.robot is None:
        return cfg.axes or 3
    from host.robot import load_description

    return len(load_description(cfg.robot).model().joints)


def _on_emulator(cfg: EmulatorConfig, trace: Path | None, tmp_path: Path):
    _avr_skip(cfg)
    args = _failing(cfg.emulate_args)
    if trace is not None:
        args += ["--trace", str(trace)]
    err_path = tmp_path / "hilbridge-emulate.stderr"
    with open(err_path, "wb") as err:
        emu = _failing(lambda: start_emulator(*args, stderr=err), errors=(AssertionError,),
                       prefix=f"hilbridge emulate {' '.join(args)} did not start: ")
    handle = HilbridgeEmulator(emu.port, axes=_axes(cfg), trace=trace, hardware=False,
                               config=cfg, can=emu.can)

    def stop() -> None:
        try:
            status = emu.stop()
        except subprocess.TimeoutExpired:
            status = "killed after not stopping on SIGTERM"
        if status != 0:
            why = err_path.read_text(errors="replace").strip()
            pytest.fail(f"hilbridge emulate exited {status}: {why}", pytrace=False)

    return handle, stop


def _on_hardware(port: str, cfg: EmulatorConfig, trace: Path | None, baud: int):
    if cfg.faults:
        pytest.skip("faults= needs the emulator: --hilbridge-port runs on a real board")
    if trace is None or "://" in port:  # a URL has no device node to put a pty in front of
        return HilbridgeEmulator(port, axes=None, trace=None, hardware=True, config=cfg), None
    from host.wire.proxy import RecordingProxy

    recorder = RecordingProxy(port, trace=trace, baudrate=baud, source="hilbridge pytest plugin")
    proxy_port = _failing(recorder.start, prefix=f"--hilbridge-port {port}: ")
    handle = HilbridgeEmulator(proxy_port, axes=None, trace=trace, hardware=True, config=cfg)
    handle.wire_name = f"the board at {port}"
    return handle, recorder.stop


@pytest.fixture
def hilbridge_emulator(request, tmp_path):
    """A realtime emulator (`hilbridge emulate`) for this test, its pty at .port; or, with
    --hilbridge-port, that device. Configured by @pytest.mark.hilbridge / --hilbridge-*."""
    cfg = _config(request)
    no_trace = request.config.getoption("hilbridge_no_trace")
    trace = None if no_trace else tmp_path / "hilbridge-wire.jsonl"
    port = _hardware_port(request.config)
    if port:
        handle, stop = _on_hardware(port, cfg, trace,
                                    request.config.getoption("hilbridge_baud"))
    else:
        handle, stop = _on_emulator(cfg, trace, tmp_path)
    _register(request, handle)
    try:
        yield handle
    finally:
        asserts.unwatch(handle)
        if stop is not None:
            stop()


@pytest.fixture
def hilbridge_board(request):
    """A fresh lockstep board (host.testing.board.TracedBoard) for a deterministic test: it
    moves only when the test steps it. Configured by @pytest.mark.hilbridge / --hilbridge-*;
    skipped with --hilbridge-port (a real board cannot be stepped)."""
    if _hardware_port(request.config):
        pytest.skip("hilbridge_board is the lockstep emulator, and --hilbridge-port runs on a "
                    "real board, whose clock the test cannot step")
    cfg = _config(request)
    _avr_skip(cfg)
    from host.testing.board import TracedBoard, make_board

    board = TracedBoard(_failing(make_board, cfg, errors=(HilbridgeError, ValueError)))
    _register(request, board)
    try:
        yield board
    finally:
        asserts.unwatch(board)
        board.close()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if report.failed and call.when == "call":
        shown = call.excinfo is not None and isinstance(call.excinfo.value,
                                                        asserts.WireAssertionError)
        for source in item.stash.get(_WIRES, []):
            lines = []
            if getattr(source, "trace", None) is not None:
                lines.append(f"trace: {source.trace}")
            if not shown:
                lines.append(asserts.last_packets(REPORT_PACKETS, wire=source))
            if lines:
                report.sections.append((f"hilbridge wire: {source.wire_name}", "\n".join(lines)))
    return report
