"""motor_models: presets, unit conversions, the seed 004 transfer function (slipped and SI), the LTI
model against the nonlinear stiff-solver reference, and the stick-slip friction of the reference."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest

import motor_models as mm
from motor_models import lti
from motor_models.dc_motor import STATES, motor_output


def frictionless(drive: mm.Drive) -> mm.Drive:
    motor = dataclasses.replace(drive.motor, b_Nm_s_per_rad=0.0, tau_c_Nm=0.0)
    return dataclasses.replace(drive, motor=motor)


def sig(x: float, digits: int) -> float:
    """x rounded to `digits` significant figures (the precision the seed prints)."""
    return float(f"{x:.{digits - 1}e}")


# --- presets --------------------------------------------------------------------------------------

@pytest.mark.parametrize("key", ["seed004", "SEED004", " faulhaber-2342L024CR ", "2342l024cr"])
def test_seed004_resolves_by_name_and_alias_case_insensitive(key):
    assert mm.get_preset(key) is mm.PRESETS["seed004"]
    assert mm.get_drive(key) is mm.PRESETS["seed004"].drive


def test_every_name_and_alias_resolves_to_its_preset():
    for preset in mm.list_presets():
        for key in (preset.name, *preset.aliases):
            assert mm.get_preset(key.upper()) is preset


def test_list_presets_starts_with_seed004():
    presets = mm.list_presets()
    assert presets[0].name == "seed004"
    assert len(presets) >= 3 and all(p.source for p in presets)


def test_unknown_preset_is_one_line_error_listing_valid_names():
    with pytest.raises(ValueError) as err:
        mm.get_drive("maxon-nonexistent")
    msg = str(err.value)
    assert "\n" not in msg and "maxon-nonexistent" in msg
    for preset in mm.list_presets():
        assert preset.name in msg and all(a in msg for a in preset.aliases)


def test_seed004_values_in_si():
    preset = mm.get_preset("seed004")
    m, enc = preset.drive.motor, preset.drive.encoder
    assert (m.R_ohm, m.L_H, m.Kt_Nm_per_A, m.V_supply_V) == (7.1, 265e-6, 26.1e-3, 24.0)
    assert m.Ke_V_s_per_rad == pytest.approx(0.0260696, rel=1e-5)
    assert m.J_kg_m2 == pytest.approx(5.8e-7, rel=1e-12)
    assert enc.lines_per_rev == 512 and enc.counts_per_rev == 2048
    # The seed gives no friction and the 2342 CR datasheet values were not found: zero, and said so.
    assert (m.b_Nm_s_per_rad, m.tau_c_Nm) == (0.0, 0.0)
    # nor its thermal lines: the thermal model is an estimate from the 1331 SR's, marked so
    assert set(preset.missing) == {"b_Nm_s_per_rad", "tau_c_Nm", "thermal"}
    assert m.thermal.estimated and not mm.get_drive("faulhaber-1331t012sr").motor.thermal.estimated


def test_motor_rejects_unphysical_values():
    m = mm.get_drive("seed004").motor
    with pytest.raises(ValueError, match="R_ohm"):
        dataclasses.replace(m, R_ohm=-1.0)
    with pytest.raises(ValueError, match="tau_c_Nm"):
        dataclasses.replace(m, tau_c_Nm=float("nan"))


# --- units ----------------------------------------------------------------------------------------

def test_unit_conversions():
    assert mm.rpm_to_rad_s(60.0) == pytest.approx(2 * math.pi)
    assert mm.rad_s_to_rpm(mm.rpm_to_rad_s(8790.0)) == pytest.approx(8790.0)
    assert mm.mV_per_rpm_to_V_s_per_rad(2.73) == pytest.approx(2.73e-3 * 60 / (2 * math.pi))
    assert mm.rpm_per_V_to_V_s_per_rad(1000.0 / 2.73) == pytest.approx(
        mm.mV_per_rpm_to_V_s_per_rad(2.73))
    assert mm.g_cm2_to_kg_m2(5.8) == pytest.approx(5.8e-7)


@pytest.mark.parametrize("preset", mm.list_presets(), ids=lambda p: p.name)
def test_torque_and_back_emf_constants_agree_in_si(preset):
    # In SI Kt [N*m/A] and Ke [V*s/rad] are the same constant; datasheets print each to 3 figures
    # (1.20 mV/rpm and 11.4 mNm/A are each +-0.4 %), so they agree to 1 %.
    m = preset.drive.motor
    assert m.Ke_V_s_per_rad == pytest.approx(m.Kt_Nm_per_A, rel=1e-2)


def test_hbridge_voltage_is_duty_times_supply_clipped():
    assert mm.hbridge_voltage(0.5, 24.0) == 12.0
    assert mm.hbridge_voltage(-1.7, 24.0) == -24.0
    with pytest.raises(ValueError):
        mm.hbridge_voltage(float("nan"), 24.0)


# --- the seed's transfer function -----------------------------------------------------------------

def test_seed_printed_coefficients_reproduced_from_its_slipped_inputs():
    tf = lti.seed004_printed_tf()
    num, den = tf.num[0][0], tf.den[0][0]
    assert sig(num[0], 3) == lti.SEED004_PRINTED_NUM[0]
    printed = lti.SEED004_PRINTED_DEN
    assert [sig(den[0], 4), sig(den[1], 4), sig(den[2], 5), den[3]] == list(printed)


def test_si_coefficients_of_seed004():
    d = mm.get_drive("seed004")
    den = lti.motor_tf_theta_v(d).den[0][0]
    np.testing.assert_allclose(den, [1.537e-10, 4.118e-6, 6.80416e-4, 0.0], rtol=1e-5)
    assert lti.motor_tf_theta_v(d).num[0][0] == pytest.approx([0.0261])
    assert d.motor.tau_e_s == pytest.approx(37.32e-6, rel=1e-3)   # L/R
    assert d.tau_m_s == pytest.approx(6.052e-3, rel=1e-3)         # R*J/(Kt*Ke)
    poles = np.sort(lti.motor_tf_omega_v(d).poles().real)
    np.testing.assert_allclose(poles, [-26626.19, -166.2615], rtol=1e-5)
    # The printed s^2 coefficient is exactly 100x the SI one: the J slip (5.8e-5 for 5.8e-7).
    assert lti.seed004_printed_tf().den[0][0][0] / den[0] == pytest.approx(100.0)


def test_pole_placement_plant_is_the_slipped_denominator_normalised():
    den = lti.seed004_printed_tf().den[0][0][:3]
    monic = den / den[0]
    np.testing.assert_allclose(monic, lti.SEED004_POLE_PLACEMENT_DEN, rtol=3e-4)
    roots = np.sort(np.roots(lti.SEED004_POLE_PLACEMENT_DEN))
    # The printed roots, to the 1e-6 their 7-figure coefficients support.
    np.testing.assert_allclose(roots, [-26785.487325, -48.742675], rtol=1e-6)


# --- DC gain and no-load speed --------------------------------------------------------------------

@pytest.mark.parametrize("preset", mm.list_presets(), ids=lambda p: p.name)
def test_dc_gain_is_kt_over_bR_plus_kt_ke(preset):
    d = preset.drive
    m = d.motor
    expected = m.Kt_Nm_per_A / (m.b_Nm_s_per_rad * m.R_ohm + m.Kt_Nm_per_A * m.Ke_V_s_per_rad)
    assert lti.dc_gain_omega_v(d) == pytest.approx(expected)
    assert control.dcgain(lti.motor_tf_omega_v(d)) == pytest.approx(expected)


def test_seed004_dc_gain_is_the_speed_constant():
    # b = 0: omega/V = 1/Ke, i.e. k_n = 1/(2.73 mV/rpm) = 366.3 rpm/V, 8791 rpm at 24 V.
    d = mm.get_drive("seed004")
    assert mm.rad_s_to_rpm(lti.dc_gain_omega_v(d) * 24.0) == pytest.approx(24.0 / 2.73e-3, rel=1e-9)


@pytest.mark.parametrize("preset", [p for p in mm.list_presets() if p.no_load_speed_rpm],
                         ids=lambda p: p.name)
def test_no_load_speed_against_datasheet(preset):
    d, U = preset.drive, preset.drive.motor.V_supply_V
    # maxon's catalogue no-load speed sits 1.5 % below its own speed constant x voltage (3670 vs
    # 77.8 rpm/V x 48 V = 3734 rpm, more than friction explains): its rows agree to 2 %, not 0.5.
    rel = 0.02 if preset.name.startswith("maxon-") else 5e-3
    # The LTI model has no Coulomb friction: it overestimates the no-load speed by M_R*R/(Kt*Ke).
    m = d.motor
    n_lti = mm.rad_s_to_rpm(lti.dc_gain_omega_v(d) * U)
    friction_rpm = mm.rad_s_to_rpm(m.tau_c_Nm * m.R_ohm / (m.Kt_Nm_per_A * m.Ke_V_s_per_rad))
    assert n_lti == pytest.approx(preset.no_load_speed_rpm + friction_rpm, rel=rel)
    assert n_lti > preset.no_load_speed_rpm
    # The nonlinear model with the datasheet friction torque: speed and current within 0.5 %.
    t, i, w, _ = mm.simulate_reference(d, 1.0, 20 * d.tau_m_s)  # settled to e^-20
    assert mm.rad_s_to_rpm(w[-1]) == pytest.approx(preset.no_load_speed_rpm, rel=rel)
    assert mm.rad_s_to_rpm(d.steady_speed_rad_s(U)) == pytest.approx(mm.rad_s_to_rpm(w[-1]),
                                                                      rel=1e-6)
    assert i[-1] == pytest.approx(preset.no_load_current_A, rel=5e-3)


# --- LTI against the nonlinear reference ----------------------------------------------------------

@pytest.mark.parametrize("name", ["seed004", "faulhaber-1331t024sr"])
def test_lti_step_matches_reference_without_friction(name):
    d = frictionless(mm.get_drive(name))
    duty, V = 0.5, 0.5 * d.motor.V_supply_V
    t = np.linspace(0.0, 5 * d.tau_m_s, 501)
    _, i, w, th = mm.simulate_reference(d, duty, t[-1], t_eval=t)
    resp = control.forced_response(mm.motor_ss(d, STATES), t, V * np.ones_like(t))
    for k, ref in enumerate((i, w, th)):
        scale = np.max(np.abs(ref))
        np.testing.assert_allclose(resp.outputs[k], ref, rtol=0, atol=1e-6 * scale)
    # theta/V is omega/V integrated: the final angle is the area under the speed.
    assert th[-1] == pytest.approx(np.trapezoid(w, t), rel=1e-4)


def test_lti_uses_reflected_inertia():
    base = mm.get_drive("seed004")
    geared = dataclasses.replace(base, gearbox=mm.Gearbox(ratio=10.0, efficiency=0.8),
                                 load_J_kg_m2=4e-5)
    assert geared.J_total_kg_m2 == pytest.approx(5.8e-7 + 4e-5 / (0.8 * 100.0))
    den = lti.motor_tf_omega_v(geared).den[0][0]
    assert den[0] == pytest.approx(geared.J_total_kg_m2 * base.motor.L_H)
    assert geared.load_torque_at_motor_Nm(0.8) == pytest.approx(0.1)


def test_motor_ss_rejects_unknown_outputs():
    with pytest.raises(ValueError, match="outputs"):
        mm.motor_ss(mm.get_drive("seed004"), ["speed"])


# --- nonlinear dynamics and friction --------------------------------------------------------------

def test_motor_update_is_eq_1_to_4():
    d = mm.get_drive("faulhaber-1331t012sr")
    p = mm.motor_params(d)
    m = d.motor
    x, u = [0.1, 200.0, 3.0], [6.0, 1e-4]
    dx = mm.motor_update(0.0, x, u, p)
    assert dx[0] == pytest.approx((6.0 - m.R_ohm * 0.1 - m.Ke_V_s_per_rad * 200.0) / m.L_H)
    tau_f = m.tau_c_Nm * math.tanh(200.0 / p["omega_c_rad_s"])
    assert dx[1] == pytest.approx((m.Kt_Nm_per_A * 0.1 - tau_f - 1e-4) / d.J_total_kg_m2)
    assert dx[2] == 200.0
    np.testing.assert_array_equal(motor_output(0.0, x, u, p), x)


def test_nlsys_matches_stick_slip_reference_while_turning():
    # The regularised friction equals tau_c*sign(omega) once |omega| >> omega_c (1 rad/s).
    d = mm.get_drive("faulhaber-1331t024sr")
    t = np.linspace(0.0, 10 * d.tau_m_s, 401)
    _, i, w, _ = mm.simulate_reference(d, 1.0, t[-1], t_eval=t)
    sys = mm.motor_nlsys(d)
    u = np.vstack([24.0 * np.ones_like(t), np.zeros_like(t)])
    resp = control.input_output_response(sys, t, u, solve_ivp_method="Radau",
                                         solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    assert resp.outputs[1][-1] == pytest.approx(w[-1], rel=1e-4)
    assert resp.outputs[0][-1] == pytest.approx(i[-1], rel=1e-3)


def test_reference_breaks_away_when_motor_torque_exceeds_coulomb_friction():
    d = mm.get_drive("faulhaber-1331t024sr")
    m = d.motor
    duty = 0.05  # 1.2 V: the stall torque Kt*V/R = 0.49 mNm exceeds tau_c = 0.12 mNm
    V = duty * m.V_supply_V
    # At rest the current rises as V/R (1 - exp(-t R/L)); the shaft sticks until Kt*i = tau_c.
    t_break = -m.tau_e_s * math.log(1.0 - m.tau_c_Nm * m.R_ohm / (m.Kt_Nm_per_A * V))
    t = np.array([0.5 * t_break, 0.999 * t_break, 1.001 * t_break, 3 * t_break])
    t_end = 20 * d.tau_m_s
    _, i, w, th = mm.simulate_reference(d, duty, t_end, t_eval=np.append(t, t_end))
    assert w[0] == 0.0 and w[1] == 0.0 and th[1] == 0.0
    assert i[1] == pytest.approx(V / m.R_ohm * (1 - math.exp(-0.999 * t_break / m.tau_e_s)))
    assert w[2] > 0.0 and w[3] > w[2]
    assert w[-1] == pytest.approx(d.steady_speed_rad_s(V), rel=1e-6)


def test_reference_sticks_below_breakaway_and_under_holding_load():
    d = mm.get_drive("faulhaber-1331t024sr")
    m = d.motor
    weak = 0.5 * m.tau_c_Nm * m.R_ohm / m.Kt_Nm_per_A / m.V_supply_V  # stall torque = tau_c / 2
    _, _, w, th = mm.simulate_reference(d, weak, 5 * d.tau_m_s)
    assert np.all(w == 0.0) and np.all(th == 0.0)
    # A load smaller than the friction does not back-drive a motor at rest.
    _, _, w, _ = mm.simulate_reference(d, 0.0, 5 * d.tau_m_s, tau_load_Nm=0.9 * m.tau_c_Nm)
    assert np.all(w == 0.0)


def test_reference_coasts_down_and_stops():
    # Spinning, then the bridge shorted (duty 0): back-EMF braking plus friction stop the shaft, and
    # it stays stopped (no chattering across omega = 0).
    d = mm.get_drive("faulhaber-1331t024sr")
    w0 = d.steady_speed_rad_s(24.0)
    i0 = d.motor.tau_c_Nm / d.motor.Kt_Nm_per_A
    t, _, w, th = mm.simulate_reference(d, 0.0, 20 * d.tau_m_s, x0=(i0, w0, 0.0))
    assert np.all(w >= 0.0) and w[-1] == 0.0
    assert th[-1] == pytest.approx(th[-2]) and th[-1] > 0.0


def test_reference_rejects_bad_arguments():
    d = mm.get_drive("seed004")
    with pytest.raises(ValueError):
        mm.simulate_reference(d, 1.0, 0.0)
    with pytest.raises(ValueError):
        mm.simulate_reference(d, 1.0, 0.01, t_eval=np.array([0.0, 0.02]))
