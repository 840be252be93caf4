"""First test: my script sends goals, and the arm holds them (the realtime emulator, or the
board given by --hilbridge-port)."""

import host
from host.testing import assert_all_answered, assert_reached

from mybot.goals import main


def test_script_moves_the_arm_to_its_goals(hilbridge_emulator, capsys):
    assert main(["--port", hilbridge_emulator.port, "1:2000", "2:-1000"]) == 0
    assert "ID 1:" in capsys.readouterr().out
    with host.connect(hilbridge_emulator.port) as dev:
        assert_reached(dev, {1: 2000, 2: -1000}, tol=20, within_s=1.0)
    assert_all_answered()  # every request the script made was answered, nothing stray
