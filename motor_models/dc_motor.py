"""Brushed DC motor, gearbox and incremental encoder: parameters in SI units, nonlinear dynamics.

Source: ../shared/seeds/004_ed5c1e99e9a74ec1.txt, section III, eq. (1)-(4):
    tau = Kt * i                      (1)
    e   = Ke * omega                  (2)
    J domega/dt + b omega = Kt i      (3)   (+ Coulomb friction, load torque; see below)
    L di/dt + R i = V - Ke omega      (4)
The H-bridge is modelled by its average: V = duty * V_supply, duty in [-1, 1].

Coulomb friction, two treatments of the same tau_c:
- motor_update / motor_nlsys (python-control, any ODE solver): regularised,
  tau_f = b*omega + tau_c*tanh(omega/omega_c). One smooth right-hand side, so generic solvers do not
  chatter at omega = 0. Its price: under a constant load |tau_load| < tau_c the shaft creeps at
  omega_c*atanh(tau_load/tau_c) instead of sticking. omega_c is a model parameter, not a datasheet
  value; the default 1 rad/s (9.5 rpm, ~0.1 % of the presets' no-load speeds) keeps the friction
  slope tau_c/omega_c well below the electrical pole's stiffness for every preset.
- motor_models.reference (the plant test's reference) and the C plant: exact stick-slip,
  tau_f = b*omega + tau_c*sign(omega) while turning; at omega = 0 the shaft sticks while
  |Kt*i - tau_load| <= tau_c. Away from omega = 0 (|omega| >> omega_c) the two agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from motor_models.thermal import ThermalParams

if TYPE_CHECKING:
    import control

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


def rpm_to_rad_s(n_rpm: float) -> float:
    """Speed in rpm (min^-1) to rad/s."""
    return n_rpm / RPM_PER_RAD_S


def rad_s_to_rpm(omega_rad_s: float) -> float:
    """Speed in rad/s to rpm (min^-1)."""
    return omega_rad_s * RPM_PER_RAD_S


def mV_per_rpm_to_V_s_per_rad(k_E_mV_per_rpm: float) -> float:
    """Back-EMF constant as datasheets print it (mV/min^-1) to SI (V*s/rad, numerically = N*m/A)."""
    return k_E_mV_per_rpm * 1e-3 * RPM_PER_RAD_S


def rpm_per_V_to_V_s_per_rad(k_n_rpm_per_V: float) -> float:
    """Speed constant k_n (rpm/V) to the SI back-EMF constant Ke = 1/k_n (V*s/rad)."""
    return RPM_PER_RAD_S / k_n_rpm_per_V


def g_cm2_to_kg_m2(J_g_cm2: float) -> float:
    """Inertia in g*cm^2 (datasheet unit) to kg*m^2: 1 g*cm^2 = 1e-3 kg * 1e-4 m^2 = 1e-7 kg*m^2."""
    return J_g_cm2 * 1e-7


@dataclass(frozen=True)
class DCMotor:
    """A brushed DC motor. All fields SI; `source` names the datasheet the values come from."""

    name: str
    R_ohm: float
    L_H: float
    Kt_Nm_per_A: float
    Ke_V_s_per_rad: float
    J_kg_m2: float
    b_Nm_s_per_rad: float
    tau_c_Nm: float
    V_supply_V: float
    source: str = ""
    thermal: ThermalParams | None = None  # the winding's thermal model (motor_models.thermal)

    def __post_init__(self) -> None:
        positive = ("R_ohm", "L_H", "Kt_Nm_per_A", "Ke_V_s_per_rad", "J_kg_m2", "V_supply_V")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"DCMotor {self.name!r}: {name} must be > 0, got {value}")
        for name in ("b_Nm_s_per_rad", "tau_c_Nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"DCMotor {self.name!r}: {name} must be >= 0, got {value}")

    @property
    def tau_e_s(self) -> float:
        """Electrical time constant L/R."""
        return self.L_H / self.R_ohm


@dataclass(frozen=True)
class Gearbox:
    """Reduction between motor shaft and joint: theta_motor = ratio * theta_joint."""

    ratio: float = 1.0
    efficiency: float = 1.0
    J_input_kg_m2: float = 0.0  # gearbox inertia seen at the motor shaft
    name: str = "direct"
    source: str = ""


@dataclass(frozen=True)
class Encoder:
    """Incremental quadrature encoder on the motor shaft; x4 decoding gives 4 counts per line."""

    lines_per_rev: int
    name: str = ""
    source: str = ""

    @property
    def counts_per_rev(self) -> int:
        return 4 * self.lines_per_rev


@dataclass(frozen=True)
class Drive:
    """One joint's drive train: motor + gearbox + encoder, with a load inertia at the joint."""

    motor: DCMotor
    encoder: Encoder
    gearbox: Gearbox = field(default_factory=Gearbox)
    load_J_kg_m2: float = 0.0  # at the joint (output) side

    @property
    def J_total_kg_m2(self) -> float:
        """Inertia reflected to the motor shaft: J_m + J_gear + J_load / (eta * N^2)."""
        g = self.gearbox
        J_load = self.load_J_kg_m2 / (g.efficiency * g.ratio**2)
        return self.motor.J_kg_m2 + g.J_input_kg_m2 + J_load

    def load_torque_at_motor_Nm(self, tau_joint_Nm: float) -> float:
        """A joint-side load torque seen at the motor shaft: tau_joint / (eta * N)."""
        g = self.gearbox
        return tau_joint_Nm / (g.efficiency * g.ratio)

    @property
    def tau_m_s(self) -> float:
        """Mechanical time constant R*J/(Kt*Ke) (b neglected, as datasheets define it)."""
        m = self.motor
        return m.R_ohm * self.J_total_kg_m2 / (m.Kt_Nm_per_A * m.Ke_V_s_per_rad)

    def steady_speed_rad_s(self, V: float, tau_load_Nm: float = 0.0) -> float:
        """Steady speed of eq. (3)-(4) with stick-slip friction tau_c*sign(omega), for V >= 0.

        0 = Kt*(V - Ke*w)/R - b*w - tau_c - tau_load
          =>  w = (Kt*V/R - tau_c - tau_load) / (b + Kt*Ke/R);
        0 when the stall torque Kt*V/R does not exceed friction plus load (it cannot start).
        """
        m = self.motor
        drive_torque = m.Kt_Nm_per_A * V / m.R_ohm - m.tau_c_Nm - tau_load_Nm
        if drive_torque <= 0.0:
            return 0.0
        return drive_torque / (m.b_Nm_s_per_rad + m.Kt_Nm_per_A * m.Ke_V_s_per_rad / m.R_ohm)


def hbridge_voltage(duty: float, V_supply_V: float) -> float:
    """Average H-bridge output V = duty * V_supply; PWM cannot exceed 100 %, so duty is clipped."""
    if not math.isfinite(duty):
        raise ValueError(f"duty must be finite, got {duty}")
    return min(1.0, max(-1.0, duty)) * V_supply_V


STATES = ("i_A", "omega_rad_s", "theta_rad")
INPUTS = ("V", "tau_load_Nm")


OMEGA_C_RAD_S = 1.0  # default Coulomb regularisation velocity of motor_update (module docstring)


def motor_params(drive: Drive, omega_c_rad_s: float = OMEGA_C_RAD_S) -> dict[str, float]:
    """The flat parameter dict motor_update reads (python-control `params`), J reflected."""
    if not omega_c_rad_s > 0.0:
        raise ValueError(f"omega_c_rad_s must be > 0, got {omega_c_rad_s}")
    m = drive.motor
    return {
        "R_ohm": m.R_ohm,
        "L_H": m.L_H,
        "Kt_Nm_per_A": m.Kt_Nm_per_A,
        "Ke_V_s_per_rad": m.Ke_V_s_per_rad,
        "J_kg_m2": drive.J_total_kg_m2,
        "b_Nm_s_per_rad": m.b_Nm_s_per_rad,
        "tau_c_Nm": m.tau_c_Nm,
        "omega_c_rad_s": omega_c_rad_s,
    }


def friction_torque_Nm(omega_rad_s, params: dict[str, float]):
    """tau_f = b*omega + tau_c*tanh(omega/omega_c) (module docstring); works on arrays."""
    return (params["b_Nm_s_per_rad"] * omega_rad_s
            + params["tau_c_Nm"] * np.tanh(omega_rad_s / params["omega_c_rad_s"]))


def motor_update(t, x, u, params):
    """dx/dt for x = [i_A, omega_rad_s, theta_rad], u = [V, tau_load_Nm] (load at the motor shaft).

    L di/dt     = V - R i - Ke omega                        (seed 004 eq. 4)
    J domega/dt = Kt i - b omega - tau_c tanh(omega/omega_c) - tau_load   (eq. 1, 3 + friction)
    dtheta/dt   = omega
    """
    i, omega = x[0], x[1]
    V, tau_load = u[0], u[1]
    p = params
    di = (V - p["R_ohm"] * i - p["Ke_V_s_per_rad"] * omega) / p["L_H"]
    domega = (p["Kt_Nm_per_A"] * i - friction_torque_Nm(omega, p) - tau_load) / p["J_kg_m2"]
    return np.array([di, domega, omega])


def motor_output(t, x, u, params):
    """All three states are outputs."""
    return np.asarray(x)


def motor_nlsys(drive: Drive, name: str | None = None,
                omega_c_rad_s: float = OMEGA_C_RAD_S) -> control.NonlinearIOSystem:
    """The drive as a python-control NonlinearIOSystem (inputs V, tau_load_Nm; outputs = states)."""
    import control  # python-control costs ~1 s to import; only this factory needs it

    return control.nlsys(
        motor_update, motor_output, inputs=list(INPUTS), outputs=list(STATES),
        states=list(STATES), params=motor_params(drive, omega_c_rad_s),
        name=name or drive.motor.name)
