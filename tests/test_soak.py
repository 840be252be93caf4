"""The soak (fuzz/soak.py) short: half a minute of random valid and invalid traffic on the native
board with its axes moving, and a few seconds of it on the Uno build in simavr (`python
fuzz/soak.py --seconds 3600` is the hour, docs/robustness.md).  Every request must get the
statuses the protocol gives it (soak() raises at the first that does not), memory must stay
flat, and on the Uno's 2 KB the stack must keep its headroom."""

from __future__ import annotations

import sys

from avr_support import ROOT, requires_avr

sys.path.insert(0, str(ROOT / "fuzz"))
import soak  # noqa: E402

# the avr tests' margin below the stack's deepest point (tests/test_avr_link.py STACK_MARGIN)
STACK_MARGIN = 64
# resident set and Python heap growth allowed after the warm-up sample, over the short soak
RSS_GROWTH_KB = 2048
PY_HEAP_GROWTH_B = 16 * 1024


def test_half_a_simulated_minute_of_traffic_is_answered_throughout():
    """30 simulated seconds (~5 s here; the suite's budget on a 2-core machine): ~3000 host
    cycles, ~12000 packets."""
    report = soak.run("native", seconds=30.0, seed=1, sample_s=5.0)
    assert report.simulated_s >= 30.0 and report.cycles >= 2500
    # each cycle: SYNC_WRITE, SYNC_READ and a valid request; every other one an invalid request
    assert report.packets == 3 * report.cycles + report.invalid_requests
    assert report.invalid_requests == report.cycles // 2 and report.noise_bursts > 0
    # every status accounted for: a SYNC_READ's 3, the valid request's, the invalid ones'
    assert report.statuses == report.cycles * (3 + 1) + report.invalid_requests
    assert report.rss_growth_kB() <= RSS_GROWTH_KB
    assert report.py_growth_B() <= PY_HEAP_GROWTH_B


@requires_avr()
def test_the_uno_keeps_its_stack_headroom_under_traffic():
    """5 simulated seconds on the Uno build (2 axes, 2 KB of RAM): the deepest stack of the
    loop's two paths leaves STACK_MARGIN bytes above .bss never touched, no byte lost."""
    report = soak.run("avr", seconds=5.0, seed=2, sample_s=1.0, avr_build="uno")
    assert report.stack["rx_overruns"] == 0
    assert report.stack["stack_unused_B"] >= STACK_MARGIN
    assert report.packets >= 5 * 50 * 3  # the AVR answers later than the native board
