"""The enumerations the firmware and the host share, generated from
firmware/core/enums.def -- do not edit.

Regenerate with `python -m host.tools.gen_control_table`. host/enums.py and
sim_device/enums.py are this one text: the host and the virtual board never import each
other.
"""

# fmt: off

# Operating Mode (11) values
AXIS_MODE_CURRENT = 0
AXIS_MODE_VELOCITY = 1
AXIS_MODE_POSITION = 3
AXIS_MODE_EXTENDED_POSITION = 4
AXIS_MODE_CURRENT_BASED_POSITION = 5
AXIS_MODE_PWM = 16
AXIS_MODES = {
    "current": AXIS_MODE_CURRENT,
    "velocity": AXIS_MODE_VELOCITY,
    "position": AXIS_MODE_POSITION,
    "extended_position": AXIS_MODE_EXTENDED_POSITION,
    "current_based_position": AXIS_MODE_CURRENT_BASED_POSITION,
    "pwm": AXIS_MODE_PWM,
}

# Hardware Error Status (70) bits
AXIS_HW_ERR_INPUT_VOLTAGE = 0x01
AXIS_HW_ERR_OVERHEATING = 0x04
AXIS_HW_ERR_ENCODER = 0x08
AXIS_HW_ERR_ELECTRICAL_SHOCK = 0x10
AXIS_HW_ERR_OVERLOAD = 0x20
AXIS_HW_ERR_CONTROL_LOST = 0x40
AXIS_HW_ERRORS = {
    AXIS_HW_ERR_INPUT_VOLTAGE: "input_voltage",
    AXIS_HW_ERR_OVERHEATING: "overheating",
    AXIS_HW_ERR_ENCODER: "encoder",
    AXIS_HW_ERR_ELECTRICAL_SHOCK: "electrical_shock",
    AXIS_HW_ERR_OVERLOAD: "overload",
    AXIS_HW_ERR_CONTROL_LOST: "control_lost",
}

# CiA 402 modes of operation (0x6060), and the Operating Mode each runs the axis
CIA402_MODE_PROFILE_POSITION = 1
CIA402_MODE_PROFILE_VELOCITY = 3
CIA402_MODE_CYCLIC_SYNC_POSITION = 8
CIA402_MODE_CYCLIC_SYNC_TORQUE = 10
CIA402_MODES = {
    "profile_position": CIA402_MODE_PROFILE_POSITION,
    "profile_velocity": CIA402_MODE_PROFILE_VELOCITY,
    "cyclic_sync_position": CIA402_MODE_CYCLIC_SYNC_POSITION,
    "cyclic_sync_torque": CIA402_MODE_CYCLIC_SYNC_TORQUE,
}
CIA402_AXIS_MODE = {
    CIA402_MODE_PROFILE_POSITION: AXIS_MODE_POSITION,
    CIA402_MODE_PROFILE_VELOCITY: AXIS_MODE_VELOCITY,
    CIA402_MODE_CYCLIC_SYNC_POSITION: AXIS_MODE_POSITION,
    CIA402_MODE_CYCLIC_SYNC_TORQUE: AXIS_MODE_CURRENT,
}
# the 402 mode that selects an Operating Mode: the first that runs it
AXIS_MODE_CIA402 = {
    AXIS_MODE_POSITION: CIA402_MODE_PROFILE_POSITION,
    AXIS_MODE_VELOCITY: CIA402_MODE_PROFILE_VELOCITY,
    AXIS_MODE_CURRENT: CIA402_MODE_CYCLIC_SYNC_TORQUE,
}
CIA402_SUPPORTED_DRIVE_MODES = 0x285  # 0x6502
