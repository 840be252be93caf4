"""Plant sources for tuning: a python-control SISO transfer function, validated.

The position loop of the firmware sees the plant from PWM units (885 = 100 % duty, the H-bridge's
average
voltage V = PWM/885 * V_supply) to encoder counts at the motor shaft (x4 decoding). A motor model
gives
theta/V in rad/V (seed 004, section III: theta/V = K / (s[(Js + b)(Ls + R) + K^2])), so

    G(s) = counts_per_rad * (V_supply / PWM_MAX) * theta(s)/V(s)       [counts / PWM unit]

Gains designed on G are then in the firmware's units (Kp in PWM/count, Ki in PWM/(count*s), Kd in
PWM*s/count), the units the control table scales (firmware/core/control_table.def header).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import control
import numpy as np

PWM_MAX = 885  # firmware/hal/hal.h HAL_PWM_MAX: 100 % duty

# A pole counts as an integrator (s = 0, or z = 1) when it is this close, relative to the plant's
# fastest pole: numerical root finding never returns an exact zero.
_INTEGRATOR_RTOL = 1e-9


def loop_scale(counts_per_rev: int, v_supply: float) -> float:
    """c = counts_per_rad * V_supply / PWM_MAX [counts/rad per PWM/V]: the loop plant is
    c theta/V, so a gain on theta/V (V/rad, ...) is C/c in the firmware's PWM/count units."""
    if counts_per_rev <= 0 or v_supply <= 0:
        raise ValueError(
            f"counts_per_rev and v_supply must be > 0, got {counts_per_rev}, {v_supply}"
        )
    return counts_per_rev / (2.0 * math.pi) * v_supply / PWM_MAX


def drive_scale(drive) -> float:
    """loop_scale of a motor_models Drive (its encoder and supply)."""
    return loop_scale(drive.encoder.counts_per_rev, drive.motor.V_supply_V)


def from_theta_v(
    theta_v: control.LTI, counts_per_rev: int, v_supply: float
) -> control.TransferFunction:
    """theta/V [rad/V] -> counts per PWM unit: G = counts_per_rad * V_supply/PWM_MAX * theta/V."""
    return validate(loop_scale(counts_per_rev, v_supply) * control.tf(theta_v))


def from_drive(drive, output: str = "position") -> control.TransferFunction:
    """The loop plant of a motor_models Drive (motor + gearbox + load + encoder), counts per PWM
    unit.

    output="position": counts/PWM (the position loop); "velocity": (counts/s)/PWM (the velocity
    loop).
    Uses motor_models.lti (reflected inertia, gearbox and load included there)."""
    from motor_models import lti

    if output == "position":
        theta_v = lti.motor_tf_theta_v(drive)
    elif output == "velocity":
        theta_v = lti.motor_tf_omega_v(drive)
    else:
        raise ValueError(f"output must be 'position' or 'velocity', got {output!r}")
    return from_theta_v(theta_v, drive.encoder.counts_per_rev, drive.motor.V_supply_V)


def from_preset(name: str, output: str = "position") -> control.TransferFunction:
    """from_drive(motor_models.presets.get_drive(name))."""
    from motor_models import presets

    return from_drive(presets.get_drive(name), output)


def from_coefficients(
    num: Sequence[float], den: Sequence[float], dt=None
) -> control.TransferFunction:
    """Transfer function from polynomial coefficients, highest power first (as control.tf)."""
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if num.ndim != 1 or den.ndim != 1 or not np.any(den) or not np.any(num):
        raise ValueError("num and den must be non-zero 1-D coefficient lists, highest power first")
    if dt is None:
        return validate(control.tf(num, den))
    return validate(control.tf(num, den, dt))


def parse_coefficients(text: str) -> list[float]:
    """'1 2.5 3' or '1, 2.5, 3' -> [1.0, 2.5, 3.0] (the CLI's --tf "NUM" "DEN")."""
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"not a list of numbers: {text!r}") from None


def from_lti(sys: control.LTI) -> control.TransferFunction:
    """Any SISO python-control system (TransferFunction or StateSpace), as a validated TF."""
    if not isinstance(sys, control.LTI):
        raise ValueError(f"expected a python-control LTI system, got {type(sys).__name__}")
    return validate(control.tf(sys))


def integrator_count(g: control.TransferFunction) -> int:
    """Number of poles at s = 0 (continuous) or z = 1 (discrete)."""
    return int(np.sum(_is_integrator(g, g.poles())))


def validate(g: control.LTI) -> control.TransferFunction:
    """Return g as a minimal SISO TF if it is proper and stable apart from integrators, else
    ValueError.

    Integrators are allowed (the position loop's theta/V has one); any other pole on or beyond the
    stability boundary is not, because none of the tuning rules here hold for such a plant."""
    g = control.tf(g)
    if g.ninputs != 1 or g.noutputs != 1:
        raise ValueError(f"plant must be SISO, got {g.noutputs} outputs x {g.ninputs} inputs")
    num, den = np.trim_zeros(g.num[0][0], "f"), np.trim_zeros(g.den[0][0], "f")
    if num.size == 0:
        raise ValueError("plant has zero gain")
    if num.size > den.size:
        raise ValueError(
            f"plant is improper: numerator degree {num.size - 1} > denominator degree "
            f"{den.size - 1}"
        )
    g = control.minreal(g, verbose=False)
    poles = g.poles()
    bad = poles[~_is_integrator(g, poles) & ~_is_stable(g, poles)]
    if bad.size:
        shown = ", ".join(f"{p:.4g}" for p in bad)
        raise ValueError(f"plant is unstable beyond integrators: pole(s) {shown}")
    return g


def _is_integrator(g, poles):
    if g.isdtime(strict=True):
        return np.abs(poles - 1.0) <= _INTEGRATOR_RTOL
    scale = max(1.0, float(np.max(np.abs(poles)))) if poles.size else 1.0
    return np.abs(poles) <= _INTEGRATOR_RTOL * scale


def _is_stable(g, poles):
    if g.isdtime(strict=True):
        return np.abs(poles) < 1.0
    return poles.real < 0.0


def drop_fast_poles(g: control.TransferFunction, w_max: float) -> control.TransferFunction:
    """Replace each stable pole p with |p| > w_max by its low-frequency value 1/(-p) (gain kept).

    For the position loop this drops the electrical pole (R/L ~ 27 000 rad/s for the seed motor),
    far
    above anything a 1 kHz loop can act on, leaving Kv/(s (tau_m s + 1)); continuous plants only."""
    g = validate(g)
    if g.isdtime(strict=True):
        raise ValueError("drop_fast_poles needs a continuous-time plant")
    poles, zeros = g.poles(), g.zeros()
    fast = (np.abs(poles) > w_max) & (poles.real < 0)
    if not np.any(fast):
        return g
    k = g.num[0][0][np.flatnonzero(g.num[0][0])[0]] / g.den[0][0][0]
    k = k / np.prod(-poles[fast]).real
    num = np.real(k * np.poly(zeros)) if zeros.size else np.array([k.real])
    return validate(control.tf(num, np.real(np.poly(poles[~fast]))))


def ss_from_drive(drive) -> control.StateSpace:
    """motor_models.lti.motor_ss (x = [i_A, omega_rad_s, theta_rad], u = V, y = theta) rescaled to
    the loop's units: u in PWM units (x V_supply/PWM_MAX), y in counts (x counts_per_rad)."""
    from motor_models import lti

    sys = lti.motor_ss(drive)
    b_scale = drive.motor.V_supply_V / PWM_MAX
    c_scale = drive.encoder.counts_per_rev / (2.0 * math.pi)
    return control.ss(
        sys.A,
        sys.B * b_scale,
        sys.C * c_scale,
        sys.D * b_scale * c_scale,
        states=sys.state_labels,
        inputs=["pwm"],
        outputs=["counts"],
    )
