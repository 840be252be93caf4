"""Testing one's own host code or firmware against hilbridge's emulator: the pytest plugin
(plugin.py, loaded by pytest when hilbridge is installed: fixtures hilbridge_emulator and
hilbridge_board, the hilbridge marker, --hilbridge-* options) and the assertions its tests use,
whose failures show the last packets on the wire. docs/testing.md is the tutorial.

    from host.testing import assert_reached, assert_device_error, assert_all_answered
"""

from host.testing.asserts import (
    WireAssertionError,
    assert_all_answered,
    assert_device_error,
    assert_reached,
    assert_replays,
    assert_status,
    last_packets,
    unanswered,
)

__all__ = [
    "WireAssertionError",
    "assert_all_answered",
    "assert_device_error",
    "assert_reached",
    "assert_replays",
    "assert_status",
    "last_packets",
    "unanswered",
]
