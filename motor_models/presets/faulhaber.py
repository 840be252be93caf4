"""Faulhaber presets: the seed 004 motor (2342L024CR + IE2-512) and the 1331 T ... SR series.

Values are converted to SI here, next to the datasheet figure they come from.

Friction on Faulhaber datasheets: "friction torque" M_R is the torque lost at no-load speed; it
equals the no-load current times the torque constant (1331 T 024 SR: 0.0055 A * 21.8 mNm/A =
0.120 mNm, as printed). The datasheets do not split it into viscous and Coulomb parts, so it is
modelled as Coulomb friction (tau_c = M_R, b = 0): then the no-load speed U/Ke - M_R*R/(Kt*Ke)
reproduces the printed one (10399 vs 10400 rpm, 9880 vs 9900 rpm).
"""

from __future__ import annotations

from motor_models.dc_motor import (
    DCMotor,
    Drive,
    Encoder,
    g_cm2_to_kg_m2,
    mV_per_rpm_to_V_s_per_rad,
)
from motor_models.presets.preset import Preset
from motor_models.thermal import ThermalParams

SEED004_SOURCE = ("../shared/seeds/004_ed5c1e99e9a74ec1.txt, section III (motor table; "
                  "IE2-512 encoder in 'Motor Encoder')")
# Not in the seed, and the 2342 CR datasheet's thermal lines were not found (as its M_R): the 1331
# SR's figures below (6 / 25 K/W, 5 / 190 s) scaled to the 2342's can -- Rth with the inverse of its
# surface (23 x 42 mm against 13 x 31 mm: 2.4x), the time constants with its mass against its
# surface (~1.5x) -- and Faulhaber's +125 deg C for the winding of a CR (graphite) motor.
SEED004_THERMAL = ThermalParams(
    Rth1_K_per_W=2.5, Rth2_K_per_W=10.5, tau_w1_s=8.0, tau_w2_s=290.0, T_winding_max_C=125.0,
    source="estimated from the Faulhaber 1331 T ... SR datasheet (see faulhaber.py)",
    estimated=True,
)
SEED004 = Preset(
    name="seed004",
    aliases=("faulhaber-2342l024cr", "2342l024cr"),
    drive=Drive(
        motor=DCMotor(
            name="Faulhaber 2342L024CR",
            R_ohm=7.1,                                       # 7.1 ohm
            L_H=265e-6,                                      # 265 uH
            Kt_Nm_per_A=26.1e-3,                             # 26.1 mNm/A
            Ke_V_s_per_rad=mV_per_rpm_to_V_s_per_rad(2.73),  # 2.73 mV/min^-1 = 0.026070 V*s/rad
            J_kg_m2=g_cm2_to_kg_m2(5.8),                     # 5.8 g*cm^2
            b_Nm_s_per_rad=0.0,                              # not in the seed (see `missing`)
            tau_c_Nm=0.0,                                    # not in the seed (see `missing`)
            V_supply_V=24.0,                                 # nominal voltage 24 V
            source=SEED004_SOURCE,
            thermal=SEED004_THERMAL,
        ),
        encoder=Encoder(lines_per_rev=512, name="Faulhaber IE2-512", source=SEED004_SOURCE),
    ),
    description="seed 004 arm motor: Faulhaber 2342L024CR (24 V, 7.1 ohm, 26.1 mNm/A) + IE2-512",
    source=SEED004_SOURCE,
    # the 2342 CR datasheet's M_R, I_0 and thermal figures were not found
    missing=("b_Nm_s_per_rad", "tau_c_Nm", "thermal"),
)

FAULHABER_1331_SR_SOURCE = (
    "Faulhaber datasheet 'DC-Micromotors 3,2 mNm, Series 1331 ... SR' (text at "
    "https://paperzz.com/doc/7782699/3-2-mnm-dc-micromotors), column {col}")


def _faulhaber_1331_sr(winding: str, U: float, R: float, n0: float, I0: float, kE: float,
                       kM: float, L_uH: float, J_gcm2: float) -> Preset:
    source = FAULHABER_1331_SR_SOURCE.format(col=f"1331 T {winding} SR")
    name = f"faulhaber-1331t{winding}sr"
    return Preset(
        name=name,
        aliases=(f"1331t{winding}sr",),
        drive=Drive(
            motor=DCMotor(
                name=f"Faulhaber 1331 T {winding} SR",
                R_ohm=R,
                L_H=L_uH * 1e-6,
                Kt_Nm_per_A=kM * 1e-3,
                Ke_V_s_per_rad=mV_per_rpm_to_V_s_per_rad(kE),
                J_kg_m2=g_cm2_to_kg_m2(J_gcm2),
                b_Nm_s_per_rad=0.0,       # M_R modelled as Coulomb (module docstring)
                tau_c_Nm=0.12e-3,         # friction torque M_R = 0.12 mNm (all three windings)
                V_supply_V=U,
                source=source,
                # lines 18-20: Rth1 / Rth2 6 / 25 K/W, tau_w1 / tau_w2 5 / 190 s, rotor +125 C
                thermal=ThermalParams(Rth1_K_per_W=6.0, Rth2_K_per_W=25.0, tau_w1_s=5.0,
                                      tau_w2_s=190.0, T_winding_max_C=125.0, source=source),
            ),
            # The datasheet lists IE2-50 ... IE2-400 for this motor; the finest one is used.
            encoder=Encoder(lines_per_rev=400, name="Faulhaber IE2-400", source=source),
        ),
        description=f"Faulhaber 1331 T {winding} SR ({U:g} V, {R:g} ohm, {kM:g} mNm/A) + IE2-400",
        source=source,
        no_load_speed_rpm=n0,
        no_load_current_A=I0,
    )


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        SEED004,
        _faulhaber_1331_sr("024", U=24.0, R=52.9, n0=10400.0, I0=0.0055, kE=2.28, kM=21.8,
                           L_uH=1100.0, J_gcm2=0.63),
        _faulhaber_1331_sr("012", U=12.0, R=13.7, n0=9900.0, I0=0.0105, kE=1.20, kM=11.4,
                           L_uH=310.0, J_gcm2=0.67),
    )
}
