"""The current loop (Operating Mode 0) and the cascade (mode 5) designed from the motor's model:
gains for items 92/94/96 from R and L, the cascade's velocity and position gains (76/78/84) on
the closed current loop, their margins, and the firmware's loops run tick by tick on the motor.

The loops are the firmware's (firmware/core/axis.h, docs/current-mode.md), at its control tick T
(1 kHz on both tiers: the current loop runs at the tick, not at the physics step):

    mode 5:  v* = Kpp (x* - x)                       clamped to +-Velocity Limit
             i* = Kvp (v* - v) + Kvi sum T (v* - v)  clamped to +-|Goal Current|
    mode 0:  i* = Goal Current
    both:    u  = Kip (i* - i) + Kii sum T (i* - i) + Kff v     clamped to +-PWM Limit

The cascade is seed 004 Fig. 3 (position -> speed -> current, each loop closed around the next).

**Current loop** (seed 004 eq. 4, L di/dt = V - R i - Ke w, sampled with the PWM held over the
tick): i[k+1] = a i[k] + (1 - a) g u[k], a = exp(-T R/L), g = V_supply/885/R mA per PWM. The PI
C(z) = Kip + Kii T z/(z - 1) = (Kip + Kii T)(z - a)/(z - 1) when Kip = a (Kip + Kii T): its zero
cancels the electrical pole, the loop gain is L(z) = (1 - p)/(z - 1) and the closed loop
(1 - p)/(z - p), one pole at p. The choice is p: L's gain crossover is wc = 2 asin((1 - p)/2)/T
and its phase margin 90 deg - wc T/2. The default p = 1/2 (wc 505 rad/s, PM 75.5 deg, -3 dB at
~110 Hz) is the factory design for the seed 004 motor; p -> 0 is deadbeat, which the sense's 1 mA
rounding and a model's wrong L would ring. The back-EMF is left to the feed-forward Kff = Ke
(per count) 885/V_supply, which cancels it at the velocity the observer reports.

**Outer loops** on the closed inner loop (the loop gains below are evaluated exactly on the
sampled motor, back-EMF, feed-forward and the firmware's velocity observer included):
the velocity loop's crossover a third of the lower of the current loop's crossover and the
observer's bandwidth (314 rad/s: its phase lag), the PI's zero a fifth of that (lower where
Velocity I Gain's 16383 cannot hold it), Kvp chosen so |L_v| = 1 there; the position loop's
crossover 1/2.5 of the velocity loop's, Kpp so |L_p| = 1 there. On the seed 004 motor this gives
the factory cascade (~100 rad/s, zero 21 rad/s, Kpp 40 /s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from host import control_table as ct
from host.tuning import sampled_margins

TICK_S = 1e-3  # the firmware's control tick, where every loop of modes 0 and 5 runs
PWM_MAX = 885
DEFAULT_POLE = 0.5
# firmware/core/axis.h: mode 5 reads the position/velocity gain items times these
CBP_POS_KP, CBP_VEL_KP, CBP_VEL_KI = 80.0, 2.0, 0.25
# firmware/core/velocity.h: the observer's bandwidth and damping (k1 = 2 zeta w, k2 = w^2)
OBSERVER_W_RAD_S, OBSERVER_ZETA = 314.159265, 1.0
VEL_CROSSOVER_DIVISOR = 3.0  # velocity crossover = min(current crossover, observer) / 3
VEL_ZERO_DIVISOR = 5.0  # the velocity PI's zero = velocity crossover / 5
POS_CROSSOVER_DIVISOR = 2.5  # position crossover = velocity crossover / 2.5
DEFAULT_VELOCITY_PM_DEG = 45.0
# pid.c's outputs: mode 5's position and velocity loops give Q16 of 256 counts/s and 256 mA (LSB
# 1/256 of the next loop's unit), the current loop Q16 PWM
LOOP_LSB, PWM_LSB = 256.0, 65536.0


def _item_value(item, gain: float, per_item: float) -> int:
    """The raw item holding gain (per_item a raw unit's worth); ValueError naming its limit."""
    raw = round(gain / per_item)
    if not item.min <= raw <= item.max:
        raise ValueError(f"{item.name.lower()}: {gain:.4g} needs {raw}, outside the item's "
                         f"{item.min}..{item.max} ({item.max * per_item:.4g} at most)")
    return raw


class _ItemGains:
    """Gains the control table holds: FIELDS maps each field to its item and the factor the
    firmware reads the item's scaled value with (1, or mode 5's axis.h factor)."""

    FIELDS: dict = {}

    def items(self) -> dict[str, int]:
        return {item.name.upper(): _item_value(item, getattr(self, name), item.scale * factor)
                for name, (item, factor) in self.FIELDS.items()}

    @classmethod
    def from_items(cls, raw: dict[str, int]):
        return cls(**{name: raw[item.name.upper()] * item.scale * factor
                      for name, (item, factor) in cls.FIELDS.items()})

    def quantised(self):
        return self.from_items(self.items())


@dataclass(frozen=True)
class CurrentGains(_ItemGains):
    """The current loop: Kii PWM/(mA s), Kip PWM/mA, Kff PWM s/count (the items' real values)."""

    FIELDS = {"kii": (ct.CURRENT_I_GAIN, 1.0), "kip": (ct.CURRENT_P_GAIN, 1.0),
              "kff": (ct.BACK_EMF_GAIN, 1.0)}
    kii: float
    kip: float
    kff: float


@dataclass(frozen=True)
class CascadeGains(_ItemGains):
    """Mode 5's outer loops: Kpp (counts/s)/count, Kvp mA/(count/s), Kvi mA/count (mode 5 reads
    the position/velocity items times axis.h's factors)."""

    FIELDS = {"kpp": (ct.POSITION_P_GAIN, CBP_POS_KP), "kvp": (ct.VELOCITY_P_GAIN, CBP_VEL_KP),
              "kvi": (ct.VELOCITY_I_GAIN, CBP_VEL_KI)}
    kpp: float
    kvp: float
    kvi: float

    def dead_band_counts(self, dt_s: float = TICK_S) -> float:
        """The position error below which the velocity PI's integrator stops: its step Kvi T
        (v* - v), v* = Kpp e at rest, rounds down to 0 under one LSB (1/256 mA)."""
        step = self.kvi * dt_s * self.kpp * LOOP_LSB
        return math.inf if step <= 0 else 1.0 / step


def crossover_of_pole(pole: float, dt_s: float = TICK_S) -> float:
    """wc of L(z) = (1 - p)/(z - 1): |e^{j wc T} - 1| = 2 sin(wc T/2) = 1 - p."""
    return 2.0 * math.asin((1.0 - pole) / 2.0) / dt_s


def pole_of_crossover(wc_rad_s: float, dt_s: float = TICK_S) -> float:
    """The closed-loop pole p whose L = (1 - p)/(z - 1) crosses over at wc; ValueError beyond the
    deadbeat loop's pi/(3T)."""
    top = math.pi / (3.0 * dt_s)
    if not 0 < wc_rad_s <= top:
        raise ValueError(f"the current loop's crossover must be in (0, {top:.0f}] rad/s at a "
                         f"{dt_s * 1e3:g} ms tick (deadbeat at {top:.0f}), got {wc_rad_s:g}")
    return 1.0 - 2.0 * math.sin(wc_rad_s * dt_s / 2.0)


def counts_per_rad(drive) -> float:
    return drive.encoder.counts_per_rev / (2.0 * math.pi)


def design_current(drive, pole: float = DEFAULT_POLE, dt_s: float = TICK_S,
                   feed_forward: bool = True) -> CurrentGains:
    """The PI whose zero cancels a = exp(-T R/L) and whose loop has its one pole at `pole`:
        Kip + Kii T = (1 - p) / ((1 - a) g),    Kip = a (Kip + Kii T)
    and the back-EMF's Kff (0 without feed_forward), as the items hold them: the rule is
    host.arm.current_mode's (what a host's torque loop writes), here with its margins."""
    from host.arm.current_mode import bemf_gain_item, current_pi_items

    if not 0.0 <= pole < 1.0:
        raise ValueError(f"the current loop's pole must be in [0, 1), got {pole:g}")
    ki, kp = current_pi_items(drive, pole, dt_s)
    kff = bemf_gain_item(drive) if feed_forward else 0
    gains = CurrentGains.from_items({"CURRENT_I_GAIN": ki, "CURRENT_P_GAIN": kp,
                                     "BACK_EMF_GAIN": kff})
    gains.items()  # ValueError naming the item a gain does not fit
    return gains


class SampledMotor:
    """The motor (motor_models.lti.motor_ss, x = [i, w, theta]) sampled at the tick with the
    voltage held (ZOH, exact at the ticks), inputs [V, load torque at the shaft]."""

    def __init__(self, drive, dt_s: float = TICK_S) -> None:
        from motor_models.lti import motor_ss

        base = motor_ss(drive)
        b_load = np.array([[0.0], [-1.0 / drive.J_total_kg_m2], [0.0]])
        sys_c = control.ss(base.A, np.hstack([base.B, b_load]), np.eye(3), np.zeros((3, 2)))
        sys_d = control.c2d(sys_c, dt_s, method="zoh")
        self.drive = drive
        self.dt_s = dt_s
        self.A, self.B = np.asarray(sys_d.A), np.asarray(sys_d.B)
        # the shaft held (by static friction): the winding alone
        a = math.exp(-dt_s * drive.motor.R_ohm / drive.motor.L_H)
        self.held_a, self.held_b = a, (1.0 - a) / drive.motor.R_ohm
        self.volts_per_pwm = drive.motor.V_supply_V / PWM_MAX
        self.cpr = counts_per_rad(drive)
        self.tau_c = drive.motor.tau_c_Nm
        self.kt = drive.motor.Kt_Nm_per_A

    def step(self, x: np.ndarray, volts: float, load_Nm: float) -> np.ndarray:
        """One tick with the voltage held, Coulomb friction tau_c included at the tick's level:
        a shaft at rest stays while |Kt i - load| <= tau_c over the tick, a turning one feels
        tau_c against its motion and sticks where its speed would change sign (the emulator's
        plant finds the instants within the tick exactly: sim_device/csrc/plant.c)."""
        if self.tau_c == 0.0:
            return self.A @ x + self.B @ np.array([volts, load_Nm])
        w = x[1]
        if w == 0.0:
            i_end = self.held_a * x[0] + self.held_b * volts
            drive = self.kt * i_end - load_Nm
            if abs(drive) <= self.tau_c:
                return np.array([i_end, 0.0, x[2]])
            direction = math.copysign(1.0, drive)
        else:
            direction = math.copysign(1.0, w)
        nxt = self.A @ x + self.B @ np.array([volts, load_Nm + direction * self.tau_c])
        if nxt[1] * direction < 0.0:
            nxt[1] = 0.0
        return nxt

    def per_pwm(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(mA, counts) per PWM at z: the sampled transfer functions from the held PWM."""
        z = np.asarray(z, dtype=complex)
        b = self.B[:, 0] * self.volts_per_pwm
        m = z[..., None, None] * np.eye(3) - self.A
        x = np.linalg.solve(m, np.broadcast_to(b, (*z.shape, 3))[..., None])[..., 0]
        return x[..., 0] * 1000.0, x[..., 2] * self.cpr


def observer_at(z, dt_s: float = TICK_S):
    """v/count of the firmware's observer outside its cell (velocity.h, linear):
    e = c - x[k-1], x[k] = x[k-1] + (v[k-1] + k1 e) T, v[k] = v[k-1] + k2 e T
    -> V/C = k2 T D / (D^2 + q T (q k2 T + k1 D)),  q = 1/z, D = 1 - q."""
    w = OBSERVER_W_RAD_S
    k1, k2 = 2.0 * OBSERVER_ZETA * w, w * w
    q = 1.0 / np.asarray(z, dtype=complex)
    d = 1.0 - q
    return k2 * dt_s * d / (d * d + q * dt_s * (q * k2 * dt_s + k1 * d))


def _pi_at(z, kp: float, ki: float, dt_s: float):
    return kp + ki * dt_s * z / (z - 1.0)


@dataclass(frozen=True)
class Loops:
    """The three loop gains of the cascade, each broken at its own output with the loops inside
    closed: current (at the PWM), velocity (at i*), position (at v*)."""

    motor: SampledMotor
    current: CurrentGains
    cascade: CascadeGains | None = None

    def _current_closed(self, z):
        """(L_i, counts per mA of i*) at z."""
        dt = self.motor.dt_s
        h_i, h_c = self.motor.per_pwm(z)
        c_i = _pi_at(z, self.current.kip, self.current.kii, dt)
        l_i = c_i * h_i - self.current.kff * observer_at(z, dt) * h_c
        return l_i, h_c * c_i / (1.0 + l_i)

    def current_loop(self, z):
        return self._current_closed(z)[0]

    def velocity_loop(self, z, kvp: float | None = None, kvi: float | None = None):
        c = self.cascade
        kvp = c.kvp if kvp is None else kvp
        kvi = c.kvi if kvi is None else kvi
        dt = self.motor.dt_s
        return _pi_at(z, kvp, kvi, dt) * observer_at(z, dt) * self._current_closed(z)[1]

    def position_loop(self, z, kpp: float | None = None):
        c = self.cascade
        dt = self.motor.dt_s
        l_v = self.velocity_loop(z)
        t_c = self._current_closed(z)[1]
        return (c.kpp if kpp is None else kpp) * _pi_at(z, c.kvp, c.kvi, dt) * t_c / (1.0 + l_v)

    def margins(self) -> dict[str, sampled_margins.Margins]:
        dt = self.motor.dt_s
        out = {"current": sampled_margins.margins(self.current_loop, dt, 1.0)}
        if self.cascade is not None:
            out["velocity"] = sampled_margins.margins(self.velocity_loop, dt, 0.1)
            out["position"] = sampled_margins.margins(self.position_loop, dt, 0.1)
        return out


def _unit(w_rad_s: float, dt_s: float) -> complex:
    return complex(np.exp(1j * w_rad_s * dt_s))


def _velocity_pm_deg(loops: Loops, w: float) -> float:
    """The velocity loop's phase margin were it to cross over at w (zero at w/5): the PI's
    shape is fixed relative to w, so the phase at w is the gain's business no more."""
    z = _unit(w, loops.motor.dt_s)
    return math.degrees(np.angle(complex(loops.velocity_loop(z, 1.0, w / VEL_ZERO_DIVISOR)))) + 180


def velocity_crossover(loops: Loops, pm_deg: float, top_rad_s: float) -> float:
    """The highest crossover up to top_rad_s whose phase margin is pm_deg or more."""
    from scipy import optimize

    grid = np.geomspace(top_rad_s / 1000.0, top_rad_s, 200)
    pm = np.array([_velocity_pm_deg(loops, w) for w in grid])
    ok = np.flatnonzero(pm >= pm_deg)
    if ok.size == 0:
        raise ValueError(f"no velocity crossover up to {top_rad_s:.0f} rad/s has a {pm_deg:g} deg "
                         "phase margin")
    i = ok[-1]
    if i == grid.size - 1:
        return top_rad_s
    return optimize.brentq(lambda w: _velocity_pm_deg(loops, w) - pm_deg, grid[i], grid[i + 1])


def design_cascade(drive, current: CurrentGains, pm_deg: float = DEFAULT_VELOCITY_PM_DEG,
                   dt_s: float = TICK_S,
                   wc_vel_rad_s: float | None = None) -> CascadeGains:
    """Mode 5's velocity PI and position P on the closed current loop (module docstring), as
    the items hold them: the velocity crossover the highest with pm_deg of phase margin up to
    a third of min(current crossover, observer), unless wc_vel_rad_s gives it. ValueError where
    an item cannot hold a gain."""
    motor = SampledMotor(drive, dt_s)
    loops = Loops(motor, current)
    if wc_vel_rad_s is None:
        wc_i = sampled_margins.margins(loops.current_loop, dt_s, 1.0).wc_rad_s
        top = min(wc_i, OBSERVER_W_RAD_S) / VEL_CROSSOVER_DIVISOR
        wc_vel_rad_s = velocity_crossover(loops, pm_deg, top)
    z = _unit(wc_vel_rad_s, dt_s)
    kvp = 1.0 / abs(complex(loops.velocity_loop(z, kvp=1.0, kvi=wc_vel_rad_s / VEL_ZERO_DIVISOR)))
    kvi_max = ct.VELOCITY_I_GAIN.max * ct.VELOCITY_I_GAIN.scale * CBP_VEL_KI
    zero = min(wc_vel_rad_s / VEL_ZERO_DIVISOR, kvi_max / kvp)
    # the gain again with the zero chosen, so that |L_v| = 1 at wc
    kvp = 1.0 / abs(complex(loops.velocity_loop(z, kvp=1.0, kvi=zero)))
    inner = CascadeGains(0.0, kvp, min(kvp * zero, kvi_max)).quantised()
    loops = Loops(motor, current, CascadeGains(1.0, inner.kvp, inner.kvi))
    kpp = 1.0 / abs(complex(loops.position_loop(_unit(wc_vel_rad_s / POS_CROSSOVER_DIVISOR,
                                                          dt_s))))
    return CascadeGains(kpp, inner.kvp, inner.kvi).quantised()


def _round_half_away(x: float) -> int:
    return int(math.floor(abs(x) + 0.5)) * (1 if x >= 0 else -1)


def _floor_q(x: float, lsb_per_unit: float) -> float:
    """pid.c's products round down to the output's LSB (1/lsb_per_unit of its unit)."""
    return math.floor(x * lsb_per_unit) / lsb_per_unit


def _pi_step(state: list, kp: float, ki_t: float, e: float, lo: float, hi: float,
             to_clamp: bool, lsb_per_unit: float) -> float:
    """pid.c's PI: I += Ki T e unless that pushes a saturated output further out (conditional
    integration); to_clamp: then the integrator goes to the clamp (pid_update_to_clamp). Each
    product rounded down to the output's LSB, as pid_mul rounds it."""
    prop = _floor_q(kp * e, lsb_per_unit)
    di = _floor_q(ki_t * e, lsb_per_unit)
    u = prop + state[0] + di
    if (u > hi and e > 0) or (u < lo and e < 0):
        lim = hi if e > 0 else lo
        if to_clamp and di != 0.0 and min(max(prop + state[0], lo), hi) != lim:
            state[0] = min(max(lim - prop, lo), hi)
    else:
        state[0] = min(max(state[0] + di, lo), hi)
    return min(max(prop + state[0], lo), hi)


class Observer:
    """firmware/core/velocity.h's tracking loop on the count, with its cell (in real numbers)."""

    def __init__(self, count: int, dt_s: float) -> None:
        w = OBSERVER_W_RAD_S
        self.k1, self.k2, self.dt = 2.0 * OBSERVER_ZETA * w, w * w, dt_s
        self.x, self.v = float(count), 0.0

    def step(self, count: int) -> float:
        d = count - self.x
        e = d if d > 0 else d + 1.0 if d < -1 else 0.0
        self.x += (self.v + self.k1 * e) * self.dt
        self.v += self.k2 * e * self.dt
        return self.v


@dataclass(frozen=True)
class Run:
    """The loops run on the model: per tick k = 0..n the sensed current (mA, what Present
    Current reads at tick k), the count and the PWM applied at tick k."""

    t: np.ndarray
    current_mA: np.ndarray
    counts: np.ndarray
    pwm: np.ndarray


def simulate(drive, ticks: int, current: CurrentGains, *, goal_current_mA: float = 0.0,
             cascade: CascadeGains | None = None, goal_counts: int = 0,
             vel_limit_cps: float = math.inf, load_Nm: float = 0.0, pwm_limit: int = PWM_MAX,
             dt_s: float = TICK_S) -> Run:
    """The firmware's loops, tick by tick, on the sampled motor from rest at count 0: mode 0
    (Goal Current goal_current_mA) or, with cascade, mode 5 (Goal Position goal_counts, no
    profile, i* within +-|goal_current_mA|); load_Nm at the shaft throughout. The sense is the
    plant's current rounded to 1 mA, the count the floor of its position; Coulomb friction at
    the tick's level (SampledMotor.step)."""
    motor = SampledMotor(drive, dt_s)
    x = np.zeros(3)
    obs = Observer(0, dt_s)
    cur_i, vel_i = [0.0], [0.0]
    clamp = abs(goal_current_mA)
    out_i, out_c, out_u = [], [], []
    for _ in range(ticks + 1):
        count = math.floor(x[2] * motor.cpr)
        v = obs.step(count)
        sensed = _round_half_away(x[0] * 1000.0)
        ff = min(max(current.kff * v, -pwm_limit), pwm_limit)
        if cascade is None:
            i_sp = goal_current_mA
        else:
            v_sp = _floor_q(cascade.kpp * (goal_counts - count), LOOP_LSB)
            v_sp = min(max(v_sp, -vel_limit_cps), vel_limit_cps)
            i_sp = _pi_step(vel_i, cascade.kvp, cascade.kvi * dt_s, v_sp - v, -clamp, clamp,
                            to_clamp=False, lsb_per_unit=LOOP_LSB)
        u = ff + _pi_step(cur_i, current.kip, current.kii * dt_s, i_sp - sensed,
                          -pwm_limit - ff, pwm_limit - ff, to_clamp=True,
                          lsb_per_unit=PWM_LSB)
        pwm = min(max(_round_half_away(u), -pwm_limit), pwm_limit)
        out_i.append(sensed)
        out_c.append(count)
        out_u.append(pwm)
        x = motor.step(x, pwm * motor.volts_per_pwm, load_Nm)
    return Run(np.arange(ticks + 1) * dt_s, np.array(out_i, float), np.array(out_c, float),
               np.array(out_u, float))
