"""Third test: a firmware (or emulator) change keeps the session recorded in tests/golden --
the packets are sent again at their recorded times and every answer compared, item by item."""

from pathlib import Path

from host.testing import assert_replays

GOLDEN = Path(__file__).parent / "golden" / "move.jsonl"


def test_recorded_move_replays_unchanged(hilbridge_emulator):
    assert_replays(GOLDEN, hilbridge_emulator, position_counts=20)


def test_recorded_move_replays_exactly_in_lockstep(hilbridge_board):
    assert_replays(GOLDEN, hilbridge_board, position_counts=20)
