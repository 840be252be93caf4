"""Record tests/golden/move.jsonl: a session on a fresh emulator, through its recording proxy
(`hilbridge emulate --trace`). On a real board: `hilbridge proxy --device /dev/ttyUSB0 --trace
tests/golden/move.jsonl`, and point the session at the pty it prints.

    python record_golden.py

The session reads the arm only once it has settled: a read during fast motion differs from run
to run by the motion's speed times the timing jitter, which says nothing about the firmware.
"""

import time
from pathlib import Path

import host
from host.errors import DataLimitError
from host.testing.emulator import start_emulator

GOLDEN = Path(__file__).parent / "tests" / "golden" / "move.jsonl"
SETTLE_S = 0.6


def session(port: str) -> None:
    with host.connect(port) as dev:
        dev.axis(1).read("position_p_gain")  # a changed default shows here
        dev.enable()
        dev.sync_goals({1: 2000, 2: -1000})
        time.sleep(SETTLE_S)
        dev.read_state()
        try:  # past Max Position Limit (48): the device must refuse it
            dev.client.write(3, 116, (2_000_000).to_bytes(4, "little"))
        except DataLimitError:
            pass
        dev.sync_goals({1: -500, 3: 1200})
        time.sleep(SETTLE_S)
        dev.read_state()


if __name__ == "__main__":
    emu = start_emulator("--axes", "3", "--trace", str(GOLDEN))
    try:
        session(emu.port)
    finally:
        assert emu.stop() == 0
    print(f"recorded {GOLDEN}")
