"""The control table, generated from firmware/core/control_table.def -- do not edit.

Regenerate with `python -m host.tools.gen_control_table`.
"""

# fmt: off
from host.items import Item

CT_MODEL_NUMBER = 18498
CT_FIRMWARE_VERSION = 1
CT_DEFAULT_ID = 1
CT_POSITION_LIMIT = 1048575
CT_VELOCITY_LIMIT = 30000

MODEL_NUMBER = Item(
    name="model_number", address=0, size=2, signed=False,
    area="EEPROM", access="R", default=18498, min=0, max=65535,
    unit="", scale=1.0, si_unit="",
)
FIRMWARE_VERSION = Item(
    name="firmware_version", address=6, size=1, signed=False,
    area="EEPROM", access="R", default=1, min=0, max=255,
    unit="", scale=1.0, si_unit="",
)
ID = Item(
    name="id", address=7, size=1, signed=False,
    area="EEPROM", access="RW", default=1, min=0, max=252,
    unit="", scale=1.0, si_unit="",
)
BAUD_RATE = Item(
    name="baud_rate", address=8, size=1, signed=False,
    area="EEPROM", access="RW", default=3, min=0, max=7,
    unit="", scale=1.0, si_unit="",
)
RETURN_DELAY_TIME = Item(
    name="return_delay_time", address=9, size=1, signed=False,
    area="EEPROM", access="RW", default=0, min=0, max=254,
    unit="2us", scale=2e-06, si_unit="s",
)
OPERATING_MODE = Item(
    name="operating_mode", address=11, size=1, signed=False,
    area="EEPROM", access="RW", default=3, min=0, max=16,
    unit="", scale=1.0, si_unit="",
)
MOVING_THRESHOLD = Item(
    name="moving_threshold", address=24, size=4, signed=False,
    area="EEPROM", access="RW", default=80, min=0, max=1000000,
    unit="count/s", scale=1.0, si_unit="count/s",
)
TEMPERATURE_LIMIT = Item(
    name="temperature_limit", address=31, size=1, signed=False,
    area="EEPROM", access="RW", default=80, min=0, max=100,
    unit="degC", scale=1.0, si_unit="degC",
)
MAX_VOLTAGE_LIMIT = Item(
    name="max_voltage_limit", address=32, size=2, signed=False,
    area="EEPROM", access="RW", default=550, min=0, max=700,
    unit="0.1V", scale=0.1, si_unit="V",
)
MIN_VOLTAGE_LIMIT = Item(
    name="min_voltage_limit", address=34, size=2, signed=False,
    area="EEPROM", access="RW", default=60, min=0, max=700,
    unit="0.1V", scale=0.1, si_unit="V",
)
PWM_LIMIT = Item(
    name="pwm_limit", address=36, size=2, signed=False,
    area="EEPROM", access="RW", default=885, min=0, max=885,
    unit="pwm", scale=0.11299435028248588, si_unit="%",
)
CURRENT_LIMIT = Item(
    name="current_limit", address=38, size=2, signed=False,
    area="EEPROM", access="RW", default=3000, min=0, max=10000,
    unit="mA", scale=0.001, si_unit="A",
)
VELOCITY_LIMIT = Item(
    name="velocity_limit", address=44, size=4, signed=False,
    area="EEPROM", access="RW", default=30000, min=0, max=1000000,
    unit="count/s", scale=1.0, si_unit="count/s",
)
MAX_POSITION_LIMIT = Item(
    name="max_position_limit", address=48, size=4, signed=True,
    area="EEPROM", access="RW", default=1048575, min=-2147483647, max=2147483647,
    unit="count", scale=1.0, si_unit="count",
)
MIN_POSITION_LIMIT = Item(
    name="min_position_limit", address=52, size=4, signed=True,
    area="EEPROM", access="RW", default=-1048575, min=-2147483647, max=2147483647,
    unit="count", scale=1.0, si_unit="count",
)
SHUTDOWN = Item(
    name="shutdown", address=63, size=1, signed=False,
    area="EEPROM", access="RW", default=52, min=0, max=255,
    unit="", scale=1.0, si_unit="",
)
TORQUE_ENABLE = Item(
    name="torque_enable", address=64, size=1, signed=False,
    area="RAM", access="RW", default=0, min=0, max=1,
    unit="", scale=1.0, si_unit="",
)
LED = Item(
    name="led", address=65, size=1, signed=False,
    area="RAM", access="RW", default=0, min=0, max=1,
    unit="", scale=1.0, si_unit="",
)
STATUS_RETURN_LEVEL = Item(
    name="status_return_level", address=68, size=1, signed=False,
    area="RAM", access="RW", default=2, min=0, max=2,
    unit="", scale=1.0, si_unit="",
)
REGISTERED_INSTRUCTION = Item(
    name="registered_instruction", address=69, size=1, signed=False,
    area="RAM", access="R", default=0, min=0, max=1,
    unit="", scale=1.0, si_unit="",
)
HARDWARE_ERROR_STATUS = Item(
    name="hardware_error_status", address=70, size=1, signed=False,
    area="RAM", access="R", default=0, min=0, max=255,
    unit="", scale=1.0, si_unit="",
)
VELOCITY_I_GAIN = Item(
    name="velocity_i_gain", address=76, size=2, signed=False,
    area="RAM", access="RW", default=600, min=0, max=16383,
    unit="", scale=0.0009765625, si_unit="PWM/count",
)
VELOCITY_P_GAIN = Item(
    name="velocity_p_gain", address=78, size=2, signed=False,
    area="RAM", access="RW", default=58, min=0, max=16383,
    unit="", scale=6.103515625e-05, si_unit="PWM*s/count",
)
POSITION_D_GAIN = Item(
    name="position_d_gain", address=80, size=2, signed=False,
    area="RAM", access="RW", default=24, min=0, max=16383,
    unit="", scale=6.103515625e-05, si_unit="PWM*s/count",
)
POSITION_I_GAIN = Item(
    name="position_i_gain", address=82, size=2, signed=False,
    area="RAM", access="RW", default=32, min=0, max=16383,
    unit="", scale=0.0625, si_unit="PWM/(count*s)",
)
POSITION_P_GAIN = Item(
    name="position_p_gain", address=84, size=2, signed=False,
    area="RAM", access="RW", default=64, min=0, max=16383,
    unit="", scale=0.0078125, si_unit="PWM/count",
)
CURRENT_I_GAIN = Item(
    name="current_i_gain", address=92, size=2, signed=False,
    area="RAM", access="RW", default=1047, min=0, max=16383,
    unit="", scale=0.125, si_unit="PWM/(mA*s)",
)
CURRENT_P_GAIN = Item(
    name="current_p_gain", address=94, size=2, signed=False,
    area="RAM", access="RW", default=0, min=0, max=16383,
    unit="", scale=0.0001220703125, si_unit="PWM/mA",
)
BACK_EMF_GAIN = Item(
    name="back_emf_gain", address=96, size=2, signed=False,
    area="RAM", access="RW", default=3093, min=0, max=16383,
    unit="", scale=9.5367431640625e-07, si_unit="PWM*s/count",
)
BUS_WATCHDOG = Item(
    name="bus_watchdog", address=98, size=1, signed=True,
    area="RAM", access="RW", default=0, min=-1, max=127,
    unit="20ms", scale=0.02, si_unit="s",
)
GOAL_PWM = Item(
    name="goal_pwm", address=100, size=2, signed=True,
    area="RAM", access="RW", default=0, min=-885, max=885,
    unit="pwm", scale=0.11299435028248588, si_unit="%",
)
GOAL_CURRENT = Item(
    name="goal_current", address=102, size=2, signed=True,
    area="RAM", access="RW", default=0, min=-10000, max=10000,
    unit="mA", scale=0.001, si_unit="A",
)
GOAL_VELOCITY = Item(
    name="goal_velocity", address=104, size=4, signed=True,
    area="RAM", access="RW", default=0, min=-1000000, max=1000000,
    unit="count/s", scale=1.0, si_unit="count/s",
)
PROFILE_ACCELERATION = Item(
    name="profile_acceleration", address=108, size=4, signed=False,
    area="RAM", access="RW", default=0, min=0, max=100000000,
    unit="count/s^2", scale=1.0, si_unit="count/s^2",
)
PROFILE_VELOCITY = Item(
    name="profile_velocity", address=112, size=4, signed=False,
    area="RAM", access="RW", default=0, min=0, max=1000000,
    unit="count/s", scale=1.0, si_unit="count/s",
)
GOAL_POSITION = Item(
    name="goal_position", address=116, size=4, signed=True,
    area="RAM", access="RW", default=0, min=-2147483647, max=2147483647,
    unit="count", scale=1.0, si_unit="count",
)
REALTIME_TICK = Item(
    name="realtime_tick", address=120, size=2, signed=False,
    area="RAM", access="R", default=0, min=0, max=32767,
    unit="ms", scale=0.001, si_unit="s",
)
MOVING = Item(
    name="moving", address=122, size=1, signed=False,
    area="RAM", access="R", default=0, min=0, max=1,
    unit="", scale=1.0, si_unit="",
)
MOVING_STATUS = Item(
    name="moving_status", address=123, size=1, signed=False,
    area="RAM", access="R", default=0, min=0, max=255,
    unit="", scale=1.0, si_unit="",
)
PRESENT_PWM = Item(
    name="present_pwm", address=124, size=2, signed=True,
    area="RAM", access="R", default=0, min=-885, max=885,
    unit="pwm", scale=0.11299435028248588, si_unit="%",
)
PRESENT_CURRENT = Item(
    name="present_current", address=126, size=2, signed=True,
    area="RAM", access="R", default=0, min=-32768, max=32767,
    unit="mA", scale=0.001, si_unit="A",
)
PRESENT_VELOCITY = Item(
    name="present_velocity", address=128, size=4, signed=True,
    area="RAM", access="R", default=0, min=-2147483647, max=2147483647,
    unit="count/s", scale=1.0, si_unit="count/s",
)
PRESENT_POSITION = Item(
    name="present_position", address=132, size=4, signed=True,
    area="RAM", access="R", default=0, min=-2147483647, max=2147483647,
    unit="count", scale=1.0, si_unit="count",
)
VELOCITY_TRAJECTORY = Item(
    name="velocity_trajectory", address=136, size=4, signed=True,
    area="RAM", access="R", default=0, min=-2147483647, max=2147483647,
    unit="count/s", scale=1.0, si_unit="count/s",
)
POSITION_TRAJECTORY = Item(
    name="position_trajectory", address=140, size=4, signed=True,
    area="RAM", access="R", default=0, min=-2147483647, max=2147483647,
    unit="count", scale=1.0, si_unit="count",
)
PRESENT_INPUT_VOLTAGE = Item(
    name="present_input_voltage", address=144, size=2, signed=False,
    area="RAM", access="R", default=0, min=0, max=65535,
    unit="0.1V", scale=0.1, si_unit="V",
)
PRESENT_TEMPERATURE = Item(
    name="present_temperature", address=146, size=1, signed=False,
    area="RAM", access="R", default=0, min=0, max=255,
    unit="degC", scale=1.0, si_unit="degC",
)
LINK_RX_OVERRUNS = Item(
    name="link_rx_overruns", address=148, size=2, signed=False,
    area="RAM", access="R", default=0, min=0, max=65535,
    unit="", scale=1.0, si_unit="",
)
LINK_CRC_ERRORS = Item(
    name="link_crc_errors", address=150, size=2, signed=False,
    area="RAM", access="R", default=0, min=0, max=65535,
    unit="", scale=1.0, si_unit="",
)
LINK_DROPPED_BYTES = Item(
    name="link_dropped_bytes", address=152, size=2, signed=False,
    area="RAM", access="R", default=0, min=0, max=65535,
    unit="", scale=1.0, si_unit="",
)

ITEMS = (
    MODEL_NUMBER,
    FIRMWARE_VERSION,
    ID,
    BAUD_RATE,
    RETURN_DELAY_TIME,
    OPERATING_MODE,
    MOVING_THRESHOLD,
    TEMPERATURE_LIMIT,
    MAX_VOLTAGE_LIMIT,
    MIN_VOLTAGE_LIMIT,
    PWM_LIMIT,
    CURRENT_LIMIT,
    VELOCITY_LIMIT,
    MAX_POSITION_LIMIT,
    MIN_POSITION_LIMIT,
    SHUTDOWN,
    TORQUE_ENABLE,
    LED,
    STATUS_RETURN_LEVEL,
    REGISTERED_INSTRUCTION,
    HARDWARE_ERROR_STATUS,
    VELOCITY_I_GAIN,
    VELOCITY_P_GAIN,
    POSITION_D_GAIN,
    POSITION_I_GAIN,
    POSITION_P_GAIN,
    CURRENT_I_GAIN,
    CURRENT_P_GAIN,
    BACK_EMF_GAIN,
    BUS_WATCHDOG,
    GOAL_PWM,
    GOAL_CURRENT,
    GOAL_VELOCITY,
    PROFILE_ACCELERATION,
    PROFILE_VELOCITY,
    GOAL_POSITION,
    REALTIME_TICK,
    MOVING,
    MOVING_STATUS,
    PRESENT_PWM,
    PRESENT_CURRENT,
    PRESENT_VELOCITY,
    PRESENT_POSITION,
    VELOCITY_TRAJECTORY,
    POSITION_TRAJECTORY,
    PRESENT_INPUT_VOLTAGE,
    PRESENT_TEMPERATURE,
    LINK_RX_OVERRUNS,
    LINK_CRC_ERRORS,
    LINK_DROPPED_BYTES,
)
BY_NAME = {item.name: item for item in ITEMS}
BY_ADDRESS = {item.address: item for item in ITEMS}
