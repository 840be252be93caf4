"""Axes in Current mode (Operating Mode 0) for a host's torque loop, over the wire only
(docs/current-mode.md "What a host writes"):

    enter_current_mode(dev, ids, drives, limits_ma, initial_ma, watchdog_s=0.1)
    send_currents(dev, {1: 120, 2: 3940, 3: 2810})    # Goal Current (102), mA: one SYNC_WRITE
    hold_position(dev, ids)                           # back to Position mode where the arm is

The current loop's gains come from the design rule of docs/current-mode.md (the firmware's
factory gains are a design for the seed 004 motor; a maxon RE 65 needs its own):
    i[k+1] = a i[k] + (1 - a) g u[k],   a = exp(-T R / L),   g = V_supply / 885 / R  mA per PWM
    Kp + Ki T = (1 - p) / ((1 - a) g),   Kp = a (Kp + Ki T)        (the PI's zero cancels a)
and the back-EMF feed-forward Kff = Ke / (counts per rad) * 885 / V_supply PWM s/count.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from host import control_table as ct
from host.device import MODES, Device
from motor_models.dc_motor import Drive

PWM_MAX = ct.GOAL_PWM.max  # 885 = 100 %
CONTROL_TICK_S = 1e-3  # the firmware's control tick (1 kHz on both tiers)
CURRENT_LOOP_POLE = 0.5  # the design's one closed-loop pole, per tick (docs/current-mode.md)


def current_pi_items(drive: Drive, pole: float = CURRENT_LOOP_POLE,
                     tick_s: float = CONTROL_TICK_S) -> tuple[int, int]:
    """(Current I Gain (92), Current P Gain (94)) item values for `drive` by the design rule
    (module docstring): 1047, 0 for the seed 004 motor (its factory values), 27, 3 for the maxon
    RE 65 48 V."""
    m = drive.motor
    a = math.exp(-tick_s * m.R_ohm / m.L_H)
    g = m.V_supply_V / PWM_MAX / m.R_ohm * 1000.0
    total = (1.0 - pole) / ((1.0 - a) * g)
    return (round((1.0 - a) * total / tick_s / ct.CURRENT_I_GAIN.scale),
            round(a * total / ct.CURRENT_P_GAIN.scale))


def bemf_gain_item(drive: Drive) -> int:
    """Back-EMF Gain (96) for drive: Kff = Ke / (counts per rad) * 885 / V_supply PWM s/count."""
    m = drive.motor
    counts_per_rad = drive.encoder.counts_per_rev / (2 * math.pi)
    return round(m.Ke_V_s_per_rad / counts_per_rad * PWM_MAX / m.V_supply_V
                 / ct.BACK_EMF_GAIN.scale)


def send_currents(dev: Device, currents_ma: Mapping[int, int]) -> None:
    """Goal Current (mA) of several axes at once: one SYNC_WRITE on the Dynamixel face (no
    answer), a write per axis on a face without one (CANopen: 0x6071 by SDO). Each value must be
    within its axis' Current Limit: the firmware refuses one beyond it (Data Limit Error)."""
    values = {i: ct.GOAL_CURRENT.check(int(v)) for i, v in currents_ma.items()}
    sync_write = getattr(dev.client, "sync_write_item", None)
    if sync_write is not None:
        sync_write(ct.GOAL_CURRENT, values)
        return
    for i, v in values.items():
        dev.client.write_item(i, ct.GOAL_CURRENT, v)


def enter_current_mode(dev: Device, ids: Sequence[int], drives: Sequence[Drive],
                       limits_ma: Sequence[int], initial_ma: Sequence[int],
                       watchdog_s: float | None = 0.1, *, pole: float = CURRENT_LOOP_POLE,
                       tick_s: float = CONTROL_TICK_S) -> None:
    """Each axis to Current mode with its drive's current-loop gains and its Current Limit
    (EEPROM: torque off for it), Goal Current = initial_ma (e.g. the gravity currents where the
    arm is, so it holds when torque comes on), the bus watchdog set (None: left as it is), and
    torque on; the current PI by the design rule for a closed-loop pole at `pole` per control
    tick of tick_s. The torque is off for the few packets of the switch: an arm sags there."""
    for i, drive, limit, start in zip(ids, drives, limits_ma, initial_ma, strict=True):
        ki, kp = current_pi_items(drive, pole, tick_s)
        axis = dev.axis(i)
        axis.disable()
        for item, value in ((ct.OPERATING_MODE, MODES["current"]), (ct.CURRENT_LIMIT, limit),
                            (ct.CURRENT_I_GAIN, ki), (ct.CURRENT_P_GAIN, kp),
                            (ct.BACK_EMF_GAIN, bemf_gain_item(drive)),
                            (ct.GOAL_CURRENT, start)):
            dev.client.write_item(i, item, item.check(int(value)))
    if watchdog_s is not None:
        dev.set_watchdog(watchdog_s, ids)
    for i in ids:
        dev.axis(i).enable()


def hold_position(dev: Device, ids: Iterable[int]) -> dict[int, int]:
    """The axes back in Position mode, holding where they are (the watchdog cleared first): the
    position loop's goal is the present position, read just before torque goes off; returns the
    goals (counts)."""
    ids = list(ids)
    dev.set_watchdog(0.0, ids)
    states = dev.read_state(ids)
    goals = {}
    for i in ids:
        axis = dev.axis(i)
        axis.disable()
        dev.client.write_item(i, ct.OPERATING_MODE, MODES["position"])
        goals[i] = states[i].position
        dev.client.write_item(i, ct.GOAL_POSITION, goals[i])
        axis.enable()
    dev.goals.update(goals)
    return goals
