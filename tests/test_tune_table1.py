"""Seed 004's Table 1 (coefficient matching to a second-order prototype, which the seed calls
Z-N): its numbers recomputed exactly, the rule as `hilbridge tune --methods coefficient-match`,
and what its gains do on the seed's motor, predicted and on the emulated firmware."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest
from test_tune_cli import tune

from host.cli import main
from host.tuning import coefficient_match as cm
from host.tuning import metrics, report, seed
from host.tuning.plant import drive_scale
from motor_models.presets import get_drive


def test_table1_is_reproduced_exactly_from_its_printed_inputs():
    t1 = cm.table1()
    kp, ki, kd = t1.plant.recomputed
    assert (kp, ki) == (1, Fraction("0.080775"))  # Ki = Kp w / (2 zeta), exact
    assert kd == Fraction(1) / (2 * Fraction("0.16155"))  # Kd = Kp / (2 zeta w)
    assert t1.plant.cut == (1, Fraction("0.080775"), Fraction("3.09501"))
    assert t1.plant.holds == (True, True, True)
    kp, ki, kd = t1.limits.recomputed
    assert ki == Fraction("0.05") * Fraction("0.16155") / 2 == Fraction("0.00403875")
    assert kd == Fraction("0.386") / (2 * Fraction("0.16155"))
    # the printed limits-row Kd (1.19671) does not follow from the table's w: 1.19467 cut
    assert t1.limits.cut[2] == Fraction("1.19467") and t1.limits.holds == (True, True, False)
    lo, hi = t1.alpha_for_printed_kd
    for alpha in (lo, (lo + hi) / 2):
        assert cm.cut(alpha / (2 * Fraction("0.16155")), 5) == Fraction("1.19671")
    assert cm.cut(hi / (2 * Fraction("0.16155")), 5) == Fraction("1.19672")
    assert round(t1.slip_kd, 5) == 1.19671 and cm.cut(Fraction(t1.slip_kd), 5) != Fraction(
        "1.19671")  # the sqrt(0.02601) reading holds only when rounded
    assert round(t1.wn_unrounded, 5) == 0.16155  # w = sqrt(K), K = 0.0261


@pytest.mark.parametrize("zeta", [1.0, 0.5, 2.0])
def test_the_matched_pid_has_its_zeros_at_the_prototypes_poles(zeta):
    w = 3.7
    pid = cm.design(2.5, w, zeta)
    num = np.array([pid.kd, pid.kp, pid.ki])  # C(s) = (Kd s^2 + Kp s + Ki) / s
    assert num / pid.kd == pytest.approx([1.0, 2 * zeta * w, w * w], rel=1e-12)


def test_design_refuses_what_has_no_prototype():
    for args in ((1.0, 0.0, 1.0), (1.0, 1.0, -1.0), (0.0, 1.0, 1.0), (1.0, math.nan, 1.0)):
        with pytest.raises(ValueError, match="coefficient-match: .* must be > 0"):
            cm.design(*args)


def test_the_method_runs_in_the_cli_on_the_emulator():
    proc = tune("--motor", "seed004", "--methods", "coefficient-match", "--emulate", "--json")
    assert proc.returncode == 0, proc.stderr
    (m,) = json.loads(proc.stdout)["methods"]
    drive = get_drive("seed004")
    c, w = drive_scale(drive), math.sqrt(drive.motor.Kt_Nm_per_A)
    # the seed's choice: Kp = 1 V/rad, w = sqrt(K), zeta = 1, in the firmware's PWM/count
    assert (m["kp"] * c, m["ki"] * c, m["kd"] * c) == pytest.approx((1.0, w / 2, 1 / (2 * w)),
                                                                    rel=1e-12)
    assert m["table"] == {"POSITION_P_GAIN": 14, "POSITION_I_GAIN": 0, "POSITION_D_GAIN": 5737}
    assert m["stable"] is False and m["saturated"] is True
    assert abs(m["measured_steady_state_error"]) > 100  # it never gets near the goal


def test_the_method_takes_its_prototype_from_the_command_line(capsys):
    """In process (the subprocess path is tested above)."""
    tf = ("--tf", "1.5e9", "1 2.679e4 4.427e6 0", "--methods", "coefficient-match")
    assert main(["tune", *tf, "--match-kp", "0.5", "--match-wn", "40", "--match-zeta", "0.8",
                 "--json"]) == 0
    (m,) = json.loads(capsys.readouterr().out)["methods"]
    assert (m["kp"], m["ki"], m["kd"]) == pytest.approx((0.5, 0.5 * 40 / 1.6, 0.5 / 64),
                                                        rel=1e-12)
    for argv, status, needle in (
        (tf, 1, "tune: error: coefficient-match: give the prototype's w (match_wn_rad_s"),
        (("--motor", "seed004", "--methods", "coefficient-match", "--match-wn", "0"), 2,
         "tune: error: --match-wn must be > 0"),
    ):
        assert main(["tune", *argv]) == status
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err


def test_a_runaway_step_has_no_rise_figures_but_keeps_the_others():
    t = np.linspace(0.0, 1.0, 101)
    m = metrics.step_metrics(t, -50.0 * t, 200.0, u=np.full(101, 885.0))
    assert math.isnan(m.rise_s) and math.isnan(m.overshoot_pct) and math.isnan(m.settling_s)
    assert m.peak == pytest.approx(-50.0) and m.saturated_frac == 1.0
    assert m.steady_state_error == pytest.approx(200.0 + 50.0 * np.mean(t[-10:]))


@pytest.fixture(scope="module")
def found():
    from host.cli.emulators import lockstep_emulator

    return seed.reproduce(emulator=lockstep_emulator)


def test_table1_gains_on_the_seed_motor_predicted_and_emulated(found):
    runs = {r.name: r for r in found.runs}
    for name in ("table 1 plant", "table 1 limits"):
        run = runs[name]
        assert run.lost == ["Ki"]  # below the Position I Gain's step of 1/16
        assert not run.check.stable
        for r in (run.predicted, run.measured):
            tail = r.y[-r.y.size // 10:]
            assert abs(np.mean(tail) - found.step_counts) > 100  # runs away, far off the goal
            assert np.mean(np.abs(r.u[-r.u.size // 10:]) >= 885) > 0.9  # at the PWM limit


def test_the_report_says_it(found):
    text = "\n\n".join(report.seed_text(found))
    table1 = text[text.index("**Table 1 (section IV.i)"):text.index("**Ziegler-Nichols")]
    for fragment in ("coefficient matching, not Ziegler-Nichols", "Ki 0.080775: = printed",
                     "Kd 3.0950170 (cut: 3.09501): = printed 3.09501",
                     "Ki 0.00403875: = printed 0.00403875",
                     "printed 1.19671, does NOT follow", "0.386657..0.386660",
                     "sqrt(0.02601)"):
        assert fragment in table1, fragment
    runs = text[text.index("**Table 1's gains on the seed's motor**"):]
    assert runs.count("UNSTABLE") == 2 and runs.count("rounds Ki to 0") == 2
    assert "the same Kp with Kd = 0 is stable" in runs
    assert "- table 1 plant: SI Kp 1 V/rad, Ki 0.08077" in text
