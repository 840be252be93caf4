"""The Monte Carlo study (host.studies.montecarlo, `hilbridge study montecarlo`, `hilbridge tune
--robust`): tolerances parsed and refused by name, factors drawn inside their bands, a sample at
zero tolerance is the very step `tune --emulate` measures, a spread is the same on every
executor for a seed, failed samples listed, the robust pick holding where a barely stable design
does not."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from host import cli
from host.cli.emulators import lockstep_emulator
from host.errors import HilbridgeError, UsageError
from host.studies import montecarlo as mc
from host.tuning import methods, session


def study(argv: list[str]) -> int:
    """`hilbridge study ARGV`."""
    return cli.main(["study", *argv])


def test_tolerances_are_parsed_and_a_bad_one_refused_by_name():
    assert mc.parse_tolerance(None) == {"motor": 0.10, "load": 0.20, "friction": 0.50}
    assert mc.parse_tolerance("motor=5%, friction=30") == {"motor": 0.05, "load": 0.0,
                                                           "friction": 0.30}
    for text, words in (("gear=5%", "NAME one of motor, load, friction"),
                        ("motor=ten%", "not a percentage"), ("load=100%", "in \\[0, 100\\) %"),
                        ("motor", "NAME=PERCENT")):
        with pytest.raises(UsageError, match=words):
            mc.parse_tolerance(text)


def test_factors_stay_in_their_bands_and_a_group_left_out_stays_nominal():
    f = mc.draw_factors({"motor": 0.1, "load": 0.0, "friction": 0.5}, 400,
                        np.random.default_rng(1))
    a = np.array([[getattr(x, n) for n in mc.FACTORS] for x in f])
    assert np.all(np.abs(a[:, :3] - 1) <= 0.1) and np.all(a[:, 3] == 1.0)
    assert np.all(np.abs(a[:, 4:] - 1) <= 0.5) and a[:, 4:].min() < 0.6  # the band is used
    again = mc.draw_factors({"motor": 0.1, "load": 0.0, "friction": 0.5}, 400,
                            np.random.default_rng(1))
    assert again == f


def test_a_perturbed_drive_scales_the_reflected_inertia_and_kt_with_ke():
    drive = session.plant_source(motor="maxon-re65-48v-tp050-110").drive
    p = mc.perturbed(drive, mc.Factors(k=1.1, J=0.8, b=1.5))
    assert p.J_total_kg_m2 == pytest.approx(0.8 * drive.J_total_kg_m2)
    assert p.motor.Kt_Nm_per_A / drive.motor.Kt_Nm_per_A == pytest.approx(1.1)
    assert p.motor.Ke_V_s_per_rad / drive.motor.Ke_V_s_per_rad == pytest.approx(1.1)
    assert p.motor.R_ohm == drive.motor.R_ohm
    assert p.motor.b_Nm_s_per_rad == pytest.approx(1.5 * drive.motor.b_Nm_s_per_rad)


@pytest.fixture(scope="module")
def seed004_margin():
    src = session.plant_source(motor="seed004")
    (design,) = methods.run(src.g, ["margin"])
    return src, design


def test_at_zero_tolerance_every_sample_is_the_step_tune_emulate_measures(seed004_margin):
    src, design = seed004_margin
    s = mc.spread(src.drive, design.pid, samples=2, tolerance=mc.parse_tolerance("motor=0%"),
                  t_end_s=float(design.response.t[-1]), emulator=lockstep_emulator,
                  executor="serial")
    (measured,) = session.tune(src, ["margin"], emulator=lockstep_emulator).results
    m = measured.measured_step
    for r in [*s.results, s.nominal]:
        assert (r.rise_s, r.overshoot_pct, r.settling_s) == (m.rise_s, m.overshoot_pct,
                                                             m.settling_s)
        assert np.array_equal(r.y, measured.measured.y) and r.stable and r.settled


def test_a_seeded_spread_is_the_same_serially_and_on_the_pool(seed004_margin, tmp_path):
    src, design = seed004_margin
    runs = [mc.spread(src.drive, design.pid, samples=6, tolerance=mc.parse_tolerance(None),
                      t_end_s=float(design.response.t[-1]), emulator=lockstep_emulator,
                      seed=3, executor=ex) for ex in ("serial", "local:2")]
    files = [mc.write_csv(s, tmp_path / f"{i}.csv").read_text() for i, s in enumerate(runs)]
    assert files[0] == files[1]
    pm = runs[0].values("pm_deg")
    assert pm.min() < design.loop.pm_deg - 1 < design.loop.pm_deg + 1 < pm.max()  # a spread
    p = runs[0].percentiles()
    assert p["pm_deg"]["p5"] <= p["pm_deg"]["p50"] <= p["pm_deg"]["p95"]


def test_cli_json_csv_and_report(tmp_path, capsys):
    status = study(["montecarlo", "--robot", "hilbridge-3axis", "--joint", "shoulder",
                    "--samples", "4", "--executor", "local:2", "--json",
                    "--csv", str(tmp_path / "s.csv"), "--report", str(tmp_path / "rep")])
    assert status == 0
    out = json.loads(capsys.readouterr().out)
    assert out["samples"] == 4 and out["failed"] == 0 and out["plant"].endswith("shoulder")
    for metric in ("rise_s", "overshoot_pct", "settling_s", "pm_deg"):
        assert set(out[metric]) >= {"p5", "p50", "p95"}
        assert out[metric]["p5"] <= out[metric]["p50"] <= out[metric]["p95"]
    assert out["stable_fraction"] == 1.0
    with open(tmp_path / "s.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["index"] for r in rows] == ["0", "1", "2", "3"] and rows[0]["error"] == ""
    for name in ("steps.png", "histograms.png"):
        assert (tmp_path / "rep" / name).read_bytes()[:4] == b"\x89PNG"
    assert "| rise_s |" in (tmp_path / "rep" / "samples.csv").parent.joinpath(
        "montecarlo.md").read_text()


def _refusing_slow_motors(drives):
    """The lockstep emulator, refusing boards whose motor resistance is above the preset's."""
    if drives[0].motor.R_ohm > session.plant_source(motor="seed004").drive.motor.R_ohm:
        raise HilbridgeError("this board refuses a motor above its nominal R")
    return lockstep_emulator(drives)


def test_cli_lists_the_samples_that_failed_with_their_error_and_exits_1(monkeypatch, capsys):
    monkeypatch.setattr("host.cli.emulators.lockstep_emulator", _refusing_slow_motors)
    status = study(["montecarlo", "--motor", "seed004", "--samples", "6", "--tolerance",
                    "motor=10%", "--seed", "1", "--executor", "serial", "--json"])
    assert status == 1
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    failed = [f["index"] for f in out["failures"]]
    assert 0 < out["failed"] == len(failed) < 6 and out["ran"] == 6 - len(failed)
    assert {f["error"] for f in out["failures"]} == {
        "HilbridgeError: this board refuses a motor above its nominal R"}


def test_cli_reports_a_step_the_firmware_refuses_on_every_sample(capsys):
    # 1e9 counts is beyond the axis' position limits: each board refuses the goal
    assert study(["montecarlo", "--motor", "seed004", "--step", "1e9", "--samples", "2",
                  "--executor", "serial"]) == cli.EXIT_REFUSED
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out if line.startswith("error:")] == ["error"] * 3
    assert all("DataLimitError: ID 1 refused WRITE" in line for line in out
               if line.startswith("error:"))
    assert "the nominal drive" in out[-1]


def test_cli_refuses_a_robot_without_its_joint():
    assert study(["montecarlo", "--robot", "hilbridge-3axis"]) == cli.EXIT_USAGE


def test_tune_robust_picks_the_design_that_holds_and_states_its_worst_case(capsys):
    status = cli.main(["tune", "--motor", "seed004", "--methods", "zn-closed,margin",
                       "--robust", "--samples", "3", "--executor", "serial", "--json"])
    assert status == 0
    robust = json.loads(capsys.readouterr().out)["robust"]
    assert robust["samples"] == 3 and robust["pick"] == "margin"
    assert not robust["methods"]["zn-closed"]["holds"]  # a few degrees of phase margin
    assert robust["methods"]["zn-closed"]["pm_deg"] < mc.MIN_PM_DEG
    worst = robust["worst"]
    assert worst["unstable"] == worst["unsettled"] == worst["failed"] == 0
    assert worst["pm_deg"] >= mc.MIN_PM_DEG and worst["settling_s"] > 0


def test_tune_robust_needs_a_drive(capsys):
    status = cli.main(["tune", "--tf", "1.5e9", "1 2.68e4 4.43e6 0", "--robust"])
    assert status == cli.EXIT_USAGE
    assert "--robust needs a motor preset or a robot joint" in capsys.readouterr().err
