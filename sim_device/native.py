"""ctypes bindings of the virtual board's C API (sim_device/csrc/board.h, serve.h, plant.h;
bench_baseline.h: the bare plant the benchmarks time beside the board).

The C code is compiled into the extension sim_device._native (setup.py); ctypes loads its entry
points from the module's own file, so nothing is compiled at import or run time. ctypes releases the
GIL for the duration of every call, which lets sim_board_serve run in a Python thread.
"""

from __future__ import annotations

import ctypes
from ctypes import (
    POINTER,
    c_char_p,
    c_double,
    c_int,
    c_int32,
    c_int64,
    c_uint32,
    c_uint64,
    c_void_p,
)

import sim_device._native as _native_module
from motor_models.dc_motor import Drive, motor_params
from sim_device.faults import FaultC, FaultEventC


class PlantParams(ctypes.Structure):
    """plant_params_t: one axis' motor, all at the motor shaft (J reflected)."""

    _fields_ = [
        ("R_ohm", c_double),
        ("L_H", c_double),
        ("Kt_Nm_per_A", c_double),
        ("Ke_V_s_per_rad", c_double),
        ("J_kg_m2", c_double),
        ("b_Nm_s_per_rad", c_double),
        ("tau_c_Nm", c_double),
        ("counts_per_rev", c_uint32),
    ]

    @classmethod
    def from_drive(cls, drive: Drive) -> PlantParams:
        p = motor_params(drive)
        return cls(**{name: p[name] for name, _ in cls._fields_ if name in p},
                   counts_per_rev=drive.encoder.counts_per_rev)


class BoardConfig(ctypes.Structure):
    """sim_board_config_t."""

    _fields_ = [
        ("n_axes", c_uint32),
        ("control_hz", c_double),
        ("physics_dt_max_s", c_double),
        ("v_supply_V", c_double),
        ("paced_uart", c_uint32),
        ("eeprom", c_void_p),
    ]


class AxisStateC(ctypes.Structure):
    """sim_axis_state_t."""

    _fields_ = [
        ("theta_rad", c_double),
        ("omega_rad_s", c_double),
        ("current_A", c_double),
        ("voltage_V", c_double),
        ("tau_load_Nm", c_double),
        ("count", c_int64),
        ("duty", c_int32),
        ("present_position", c_int32),
        ("hardware_error_status", c_uint32),
        ("edges", c_uint64),
        ("glitches", c_uint64),
        ("winding_C", c_double),
        ("housing_C", c_double),
    ]


class ThermalC(ctypes.Structure):
    """plant_thermal_params_t (all 0: no thermal model)."""

    _fields_ = [("Rth1_K_per_W", c_double), ("Rth2_K_per_W", c_double), ("tau_w1_s", c_double),
                ("tau_w2_s", c_double)]

    @classmethod
    def from_drive(cls, drive: Drive) -> ThermalC:
        th = drive.motor.thermal
        if th is None:
            return cls()
        return cls(th.Rth1_K_per_W, th.Rth2_K_per_W, th.tau_w1_s, th.tau_w2_s)


lib = ctypes.CDLL(_native_module.__file__)

_SIGNATURES = {
    "sim_board_max_axes": (c_uint32, []),
    "sim_board_new": (c_void_p, [POINTER(BoardConfig), POINTER(PlantParams), POINTER(c_char_p)]),
    "sim_board_free": (None, [c_void_p]),
    "sim_board_step_s": (c_double, [c_void_p]),
    "sim_board_tick_s": (c_double, [c_void_p]),
    "sim_board_steps": (c_uint64, [c_void_p]),
    "sim_board_time_s": (c_double, [c_void_p]),
    "sim_board_run": (None, [c_void_p, c_uint64]),
    "sim_board_step": (c_uint64, [c_void_p, c_double]),
    "sim_board_rx": (None, [c_void_p, c_char_p, c_uint32]),
    "sim_board_tx": (c_uint32, [c_void_p, c_char_p, c_uint32]),
    "sim_board_tx_dropped": (c_uint32, [c_void_p]),
    "sim_board_baud": (c_uint32, [c_void_p]),
    "sim_board_eeprom_size": (c_uint32, []),
    "sim_board_eeprom": (c_uint32, [c_void_p, c_char_p, c_uint32]),
    "sim_board_axis_state": (c_int, [c_void_p, c_uint32, POINTER(AxisStateC)]),
    "sim_board_set_load_torque": (c_int, [c_void_p, c_uint32, c_double]),
    "sim_board_table_read": (c_uint32, [c_void_p, c_uint32, c_uint32, c_uint32]),
    "sim_board_inject_encoder_glitch": (c_int, [c_void_p, c_uint32]),
    "sim_board_set_fault_seed": (c_int, [c_void_p, c_uint64]),
    "sim_board_add_fault": (c_int, [c_void_p, POINTER(FaultC)]),
    "sim_board_fault_event": (c_int, [c_void_p, POINTER(FaultEventC)]),
    "sim_board_fault_events_lost": (c_uint32, [c_void_p]),
    "sim_board_set_thermal": (c_int, [c_void_p, c_uint32, POINTER(ThermalC)]),
    "sim_board_resets": (c_uint32, [c_void_p]),
    "sim_board_tx_due_s": (c_double, [c_void_p]),
    "sim_board_rx_due_s": (c_double, [c_void_p]),
    "sim_board_serve": (c_int, [c_void_p, c_int, POINTER(c_int32)]),
    "sim_board_serve_io": (c_int, [c_void_p, c_int, c_int, POINTER(c_int32)]),
    "sim_board_can_rx": (c_int, [c_void_p, c_uint32, c_char_p, c_uint32]),
    "sim_board_can_tx": (c_int, [c_void_p, POINTER(c_uint32), c_char_p]),
    "sim_board_can_tx_dropped": (c_uint32, [c_void_p]),
    "sim_board_bench_control_tick_ns": (c_double, [c_void_p, c_uint32]),
    "sim_plant_new": (c_void_p, [POINTER(PlantParams), c_double]),
    "sim_plant_free": (None, [c_void_p]),
    "sim_plant_set_load_torque": (None, [c_void_p, c_double]),
    "sim_plant_run": (None, [c_void_p, c_double, c_uint32, POINTER(c_double), POINTER(c_double),
                             POINTER(c_double)]),
    # bench_baseline.h; the arm and its drives are sim_device.arm's ArmParams / ArmDrive (by ref)
    "sim_bare_plant_new": (c_void_p, [POINTER(PlantParams), c_uint32, c_double, c_void_p,
                                      c_void_p, c_uint32]),
    "sim_bare_plant_free": (None, [c_void_p]),
    "sim_bare_plant_run": (None, [c_void_p, POINTER(c_double), c_uint64, c_uint32]),
    "sim_bare_plant_axis": (c_int, [c_void_p, c_uint32, POINTER(c_double), POINTER(c_int64)]),
}

for _name, (_restype, _argtypes) in _SIGNATURES.items():
    _fn = getattr(lib, _name)
    _fn.restype = _restype
    _fn.argtypes = _argtypes

FW_MAX_AXES: int = lib.sim_board_max_axes()
"""firmware/core/fw.h FW_MAX_AXES of this build: the most axes one board can host."""
