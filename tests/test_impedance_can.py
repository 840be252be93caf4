"""Goal Current and Present Current over the CANopen face (host/canopen/client.py): 0x6071 and
0x6077 in per mille of 0x6075, which the drive reports as its Current Limit, converted to mA so
that a host's current loop writes the same numbers on either face."""

from __future__ import annotations

import time

import pytest

import host
from host.errors import ValueOutOfRange


def test_goal_current_in_ma_over_can(can_emulator):
    with host.connect(can_emulator.can, timeout_s=0.5) as dev:
        client = dev.client
        assert client.rated_current_ma(1) == 3000  # the factory Current Limit
        client.write_item(1, "operating_mode", 0)  # Current: CiA 402 cyclic synchronous torque
        try:
            assert client.upload(1, 0x6060) == 10
            client.write_item(1, "goal_current", -150)
            assert client.upload(1, 0x6071) == -50  # per mille of 3000 mA
            assert client.read_item(1, "goal_current") == -150
            client.write_item(1, "torque_enable", 1)
            time.sleep(0.05)
            present = client.read_item(1, "present_current")
            assert present % 3 == 0 and -200 <= present <= 0  # 3 mA steps; driving backwards
            with pytest.raises(ValueOutOfRange, match=r"goal_current \(Current Limit, 0x6075\) = "
                                                      r"3001 mA is outside its limit \[-3000"):
                client.write_item(1, "goal_current", 3001)
        finally:
            client.write_item(1, "goal_current", 0)
            client.write_item(1, "torque_enable", 0)
            client.write_item(1, "operating_mode", 3)
