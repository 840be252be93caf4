"""Coefficient matching to a second-order prototype: seed 004's Table 1, which the seed calls
"gain calculations using Z-N method" (../shared/seeds/004_ed5c1e99e9a74ec1.txt, section IV.i).
It is not Ziegler-Nichols: no experiment, no ultimate gain, no reaction curve.

The rule. The PID written over one denominator,

    G1 = Kp + Ki/s + Kd s = Kd (s^2 + (Kp/Kd) s + Ki/Kd) / s,

has its numerator matched to the denominator of the prototype G2 = w^2 / (s^2 + 2 zeta w s + w^2):

    w^2 = Ki/Kd,  2 zeta w = Kp/Kd   =>   Kd = Kp / (2 zeta w),  Ki = Kd w^2 = Kp w / (2 zeta).

So it places the PID's two zeros at the prototype's poles; nothing of the plant enters but the
choice of w. The seed takes Kp = 1 and w = 0.16155 "by the DC motor equation": sqrt(0.0261), the
numerator K of its theta/V = K / (s[(Js + b)(Ls + R) + K^2]), i.e. the torque constant 26.1 mNm/A
read as rad^2/s^2 (dimensionally meaningless); Table 1's first row has zeta = 1 (printed as the
"PLANT epsilon & w" column's 1), a double zero at s = -w.

Table 1, reconstructed (TABLE1_* below; table1() does the arithmetic in exact rationals):

    row      Kp  Ki                             Kd
    plant    1   Kp w / (2 zeta) = 0.080775     Kp / (2 zeta w) = 3.0950170 -> 3.09501
    limits   1   eps w / (2 zeta) = 0.00403875  alpha / (2 zeta w) = 1.1946766 (printed 1.19671)

with zeta = 1, eps = 0.05, alpha = 0.386. Both Ki are exact. The seed's digits are cut, not
rounded: 3.0950170 is printed 3.09501 (rounding gives 3.09502). The printed Ki of the limits row,
"eps w / (2 eps)", holds with the limit eps = 0.05 on top and the plant row's zeta = 1 below (eps
times the first row's Ki). Its Kd does not follow from the table's inputs: alpha / (2 w) =
1.19467 (cut), 0.17 % below the printed 1.19671. Two readings give the printed digits: an alpha
of 0.386657..0.386660 (printed 0.386, cut like the rest; Table1.alpha_for_printed_kd), or
w = sqrt(0.02601) = 0.161276 (0.0261 read as 0.02601) with alpha / (2 w) = 1.1967051 rounded, not
cut. Either is our reconstruction; the seed says neither, nor what eps and alpha limit.

As a method of `hilbridge tune` (methods.py "coefficient-match"): Kp, w and zeta are given, or
take the seed's choice on a motor plant (seed_choice): Kp = 1 V/rad, w = sqrt(K), zeta = 1,
converted to the firmware's units like any gain on theta/V (host.tuning.plant.loop_scale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from host.tuning.gains import PID

# Table 1 as printed: its inputs and its two rows (Kp, Ki, Kd)
TABLE1_KP = "1"
TABLE1_WN = "0.16155"  # rad/s: sqrt(0.0261) = 0.161555 rounded
TABLE1_ZETA = "1"
TABLE1_EPS = "0.05"
TABLE1_ALPHA = "0.386"
TABLE1_PRINTED = {"plant": (1.0, 0.080775, 3.09501), "limits": (1.0, 0.00403875, 1.19671)}
TABLE1_DECIMALS = {"plant": (0, 6, 5), "limits": (0, 8, 5)}  # the digits printed
SEED_K = 0.0261  # the numerator K the seed takes w^2 from (section III)
SLIP_K = 0.02601  # the K of the second reading of the printed limits-row Kd (module docstring)


def match(kp, wn, zeta):
    """(Ki, Kd) of the PID whose zeros are the prototype's poles: Ki = Kp w / (2 zeta), Kd = Kp /
    (2 zeta w). Exact for Fraction arguments."""
    return kp * wn / (2 * zeta), kp / (2 * zeta * wn)


def limits(wn, eps, alpha, zeta):
    """(Ki, Kd) of Table 1's "tuning limits" row: Ki = eps w / (2 zeta), Kd = alpha / (2 zeta w)."""
    return eps * wn / (2 * zeta), alpha / (2 * zeta * wn)


def design(kp: float, wn_rad_s: float, zeta: float = 1.0) -> PID:
    """The matched PID (parallel form, in the units of kp); ValueError for a non-positive w,
    zeta or Kp."""
    for name, value in (("Kp", kp), ("w", wn_rad_s), ("zeta", zeta)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"coefficient-match: {name} must be > 0, not {value:g}")
    ki, kd = match(kp, wn_rad_s, zeta)
    return PID(kp, ki, kd, f"prototype zeta={zeta:g}, w={wn_rad_s:.5g} rad/s (seed 004 table 1)")


def seed_wn(drive) -> float:
    """The seed's w for a motor: sqrt(K), K the numerator of theta/V (motor_models.lti), its
    torque constant."""
    return math.sqrt(drive.motor.Kt_Nm_per_A)


def seed_choice(drive) -> tuple[float, float]:
    """(Kp, w) the seed takes on `drive`: Kp = 1 V/rad in the firmware's PWM/count, w = sqrt(K)."""
    from host.tuning.plant import drive_scale

    return 1.0 / drive_scale(drive), seed_wn(drive)


def cut(x, decimals: int):
    """x with its digits after `decimals` dropped (the seed's way of printing; exact for a
    Fraction)."""
    scale = 10 ** decimals
    return Fraction(math.floor(Fraction(x) * scale), scale)


@dataclass(frozen=True)
class Row:
    """One row of Table 1: as printed, recomputed (exact rationals) and the recomputed gains cut
    to the digits printed."""

    name: str
    printed: tuple[float, float, float]
    recomputed: tuple[Fraction, Fraction, Fraction]
    decimals: tuple[int, int, int]

    @property
    def cut(self) -> tuple[Fraction, Fraction, Fraction]:
        return tuple(cut(v, d) for v, d in zip(self.recomputed, self.decimals, strict=True))

    @property
    def holds(self) -> tuple[bool, bool, bool]:
        """Each gain recomputed, cut to the digits printed, is the printed decimal."""
        return tuple(c == Fraction(str(p)) for c, p in zip(self.cut, self.printed, strict=True))

    def pid(self) -> PID:
        """The printed gains (what the seed would have run), SI on theta/V."""
        return PID(*self.printed, method=f"seed 004 table 1, {self.name} row")


@dataclass(frozen=True)
class Table1:
    plant: Row
    limits: Row
    alpha_for_printed_kd: tuple[Fraction, Fraction]  # [lo, hi): alpha whose Kd cuts to 1.19671
    slip_kd: float  # alpha / (2 zeta sqrt(SLIP_K)): the other reading of the printed Kd
    wn_unrounded: float  # sqrt(SEED_K), which the table gives as 0.16155

    @property
    def rows(self) -> tuple[Row, Row]:
        return self.plant, self.limits


def table1() -> Table1:
    """Table 1 recomputed from its printed inputs in Fractions of the printed decimals: Ki of
    both rows exact; Kd (1/(2 w) is not a terminating decimal) compared at its printed digits."""
    kp, wn, zeta, eps, alpha = (Fraction(x) for x in (TABLE1_KP, TABLE1_WN, TABLE1_ZETA,
                                                      TABLE1_EPS, TABLE1_ALPHA))
    ki, kd = match(kp, wn, zeta)
    ki_lim, kd_lim = limits(wn, eps, alpha, zeta)
    printed_kd = Fraction(str(TABLE1_PRINTED["limits"][2]))
    step = Fraction(1, 10 ** TABLE1_DECIMALS["limits"][2])
    return Table1(
        Row("plant", TABLE1_PRINTED["plant"], (kp, ki, kd), TABLE1_DECIMALS["plant"]),
        Row("limits", TABLE1_PRINTED["limits"], (kp, ki_lim, kd_lim), TABLE1_DECIMALS["limits"]),
        alpha_for_printed_kd=(printed_kd * 2 * zeta * wn, (printed_kd + step) * 2 * zeta * wn),
        slip_kd=float(alpha) / (2 * float(zeta) * math.sqrt(SLIP_K)),
        wn_unrounded=math.sqrt(SEED_K),
    )
