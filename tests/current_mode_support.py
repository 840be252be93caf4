"""The current loop for the tests: its control-table items, writes over a lockstep board's wire,
and the prediction of a current step from the motor's model and the firmware's PI.

The prediction is the firmware's loop (firmware/core/axis.c axis_current_loop, pid.c) written
again from its equations, on the motor's exact zero-order-hold discretisation (python-control's
c2d of motor_models.lti.motor_ss, seed 004 eq. 1-4: L di/dt = V - R i - Ke w, J dw/dt = Kt i -
b w - tau_load), so a test compares the emulated firmware against the model it is meant to be:

    e[k] = r - y[k]                          y[k]: the sensed current at tick k (mA, rounded)
    I[k] = I[k-1] + Ki*T*e[k]                but not past the PWM clamp (pid_update_to_clamp)
    u[k] = round(Kp*e[k] + I[k]) PWM         clamped to +-PWM Limit, held until the next tick
    V    = u[k] / 885 * V_supply
"""

from __future__ import annotations

import control
import numpy as np
from dxl_wire import write

from host.arm.current_mode import bemf_gain_item, current_pi_items  # noqa: F401 (the design rule)
from motor_models.dc_motor import Drive
from motor_models.lti import motor_ss

OPERATING_MODE, TORQUE_ENABLE, GOAL_CURRENT, PRESENT_CURRENT = 11, 64, 102, 126
CURRENT_I_GAIN, CURRENT_P_GAIN, BACK_EMF_GAIN = 92, 94, 96
CURRENT_LIMIT, PWM_LIMIT, BUS_WATCHDOG, GOAL_POSITION = 38, 36, 98, 116
PROFILE_ACCELERATION, PROFILE_VELOCITY, PRESENT_PWM, PRESENT_POSITION = 108, 112, 124, 132
MODE_CURRENT, MODE_VELOCITY, MODE_POSITION, MODE_CBP, MODE_PWM = 0, 1, 3, 5, 16
# the item scalings (firmware/core/control_table.def)
KI_PER_ITEM = 1 / 8  # PWM/(mA s)
KP_PER_ITEM = 1 / 8192  # PWM/mA
KFF_PER_ITEM = 1 / 2**20  # PWM s/count
PWM_MAX = 885
TICK_S = 1e-3


def put(board, addr: int, value: int, size: int, dxl_id: int = 1) -> None:
    """WRITE of one item (little endian, two's complement) to dxl_id; AssertionError on an error
    status."""
    write(board, dxl_id, addr, int(value).to_bytes(size, "little", signed=value < 0))


def predict_current_step(drive: Drive, goal_mA: int, ticks: int, *, ki_item: int,
                         kp_item: int = 0, load_Nm: float = 0.0,
                         pwm_limit: int = PWM_MAX) -> np.ndarray:
    """The current (mA) at ticks 1..ticks after torque goes on with Goal Current goal_mA in
    Current mode (no back-EMF feed-forward), the shaft at rest and load_Nm at the motor shaft
    from tick 0 on."""
    m = drive.motor
    base = motor_ss(drive, outputs=("i_A",))
    b_load = np.array([[0.0], [-1.0 / drive.J_total_kg_m2], [0.0]])
    plant = control.ss(base.A, np.hstack([base.B, b_load]), base.C, np.zeros((1, 2)))
    plantd = control.c2d(plant, TICK_S, method="zoh")
    ad, bd, c = np.asarray(plantd.A), np.asarray(plantd.B), np.asarray(plantd.C)[0]
    ki_t, kp = ki_item * KI_PER_ITEM * TICK_S, kp_item * KP_PER_ITEM
    volts_per_pwm = m.V_supply_V / PWM_MAX
    x = np.zeros(3)
    integ, out = 0.0, []
    for _ in range(ticks):
        y = round(float(c @ x) * 1000.0)  # the sense, 1 mA
        e = goal_mA - y
        u = kp * e + integ + ki_t * e
        if (u > pwm_limit and e > 0) or (u < -pwm_limit and e < 0):
            integ = float(np.clip(np.sign(e) * pwm_limit - kp * e, -pwm_limit, pwm_limit))
        else:
            integ = float(np.clip(integ + ki_t * e, -pwm_limit, pwm_limit))
        pwm = int(np.clip(np.round(kp * e + integ), -pwm_limit, pwm_limit))
        x = ad @ x + bd @ np.array([pwm * volts_per_pwm, load_Nm])
        out.append(float(c @ x) * 1000.0)
    return np.array(out)
