"""`hilbridge study bees|energy` (host/cli/study_bees.py, study_energy.py): the Bees study's table,
JSON, CSV and convergence plot; seed 001's goals judged against Table 4; the energy study's table
beside Table 5, its power plots, one case over the wire against the emulated firmware in Current
mode beside the model's run, an unstable gain set reported by name with the others complete."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from host import cli
from host.cli import study_bees
from host.studies import seed001
from host.studies.bees import OptimiseResult


def study(argv: list[str]) -> int:
    return cli.main(["study", *argv])


def test_bees_study_prints_json_writes_csv_and_the_convergence_plot(tmp_path, capsys):
    status = study(["bees", "--function", "sphere", "--dim", "2", "--iterations", "25",
                    "--executor", "serial", "--json", "--csv", str(tmp_path / "b.csv"),
                    "--report", str(tmp_path / "rep")])
    assert status == 0
    out = json.loads(capsys.readouterr().out)
    budget = 10 + 25 * 40
    assert out["budget"] == budget
    runs = out["problems"]["sphere"]["optimisers"]
    assert list(runs) == ["bees", "differential_evolution", "bees_algorithm"]
    for name, r in runs.items():
        if name == "bees_algorithm" and r.get("error"):
            continue  # the reference package is not installed (the bench/dev extra)
        assert 0 < r["evaluations"] <= budget and r["best_objective"] < 1e-3, name
        assert r["wall_s"] > 0 and len(r["best_x"]) == 2
    with open(tmp_path / "b.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["optimiser"] for r in rows] == list(runs)
    assert float(rows[0]["best_objective"]) == pytest.approx(runs["bees"]["best_objective"])
    assert (tmp_path / "rep" / "convergence.png").read_bytes()[:4] == b"\x89PNG"
    history = (tmp_path / "rep" / "convergence.csv").read_text().splitlines()
    assert history[0] == "problem,optimiser,evaluations,best_objective" and len(history) > 20


def test_bees_study_refuses_an_unknown_trajectory_function_by_name(capsys):
    assert study(["bees", "--trajectory", "sinusoidal,square"]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert "square" in err and "step, sinusoidal, sigmoid" in err and "Traceback" not in err


def _result(name, f):
    return OptimiseResult(name, np.array([250.0, 40.0, 10.0]), f, 100, 1.0, [(100, f)])


def _seed_study(objectives: dict[str, float]) -> study_bees.BeesStudy:
    entries = [study_bees.Entry(seed001.seed001_problem(f), [_result("bees", v)], f, 1.0, 0.5)
               for f, v in objectives.items()]
    return study_bees.BeesStudy("seed001", 1, 50, 0, "serial", entries, 1.0)


def test_seed001_goals_are_table4s_objectives_and_its_ranking():
    """Table 4: step 17.06 > sigmoid 1.49 > sinusoidal 1.15 after 1000 iterations."""
    met = _seed_study({"step": 9.0, "sinusoidal": 0.1, "sigmoid": 0.5})
    assert met.ok and met.figures["goals_met"]
    assert met.figures["ranking"] == ["step", "sigmoid", "sinusoidal"] == seed001.SEED_RANKING
    worse = _seed_study({"step": 18.0, "sinusoidal": 0.1, "sigmoid": 0.5})
    assert not worse.ok and worse.goals() == {"step_objective_no_worse": False,
                                              "sinusoidal_objective_no_worse": True,
                                              "sigmoid_objective_no_worse": True,
                                              "same_ranking": True}
    swapped = _seed_study({"step": 9.0, "sinusoidal": 0.5, "sigmoid": 0.1})
    assert not swapped.ok and swapped.goals()["same_ranking"] is False
    assert any("goals:" in line and "same_ranking NO" in line for line in swapped.lines())


def test_energy_study_table_plots_and_a_case_over_the_wire(tmp_path, capsys):
    """Table 4's gains on the 12-point path, the model alone for each function; the sinusoidal
    function's first segment also on the emulated firmware in Current mode over the wire: its
    tracking and energies within 15 % of the model's run of the same segment (measured: the
    objective 2 %, mechanical 0.4 %, electrical 5 %; the firmware's current loop and the
    arm's sag while the axes enter Current mode are what the model does not have)."""
    status = study(["energy", "--wire", "sinusoidal", "--wire-segments", "1", "--executor",
                    "serial", "--json", "--csv", str(tmp_path / "e.csv"),
                    "--report", str(tmp_path / "rep")])
    assert status == 0
    out = json.loads(capsys.readouterr().out)
    table = out["functions"]
    assert list(table) == ["step", "sinusoidal", "sigmoid"]
    for f, d in table.items():
        assert {"objective", "k", "b", "i", "energy_mech_j", "energy_elec_j",
                "saving_pct"} <= set(d)
        assert (d["k"], d["b"], d["i"]) == tuple(seed001.TABLE4[f][g] for g in "kbi")
        assert d["energy_mech_j"] > 0 and d["energy_elec_j"] > 0
    assert table["step"]["saving_pct"] == 0.0
    # the step costs most, as in Table 5
    assert out["ranking_mech"][0] == out["ranking_elec"][0] == "step"
    assert 0 < table["sinusoidal"]["saving_pct"] < 100
    wire, model = out["wire"], out["wire"]["model"]
    assert wire["source"] == "wire" and wire["duration_s"] == pytest.approx(4.0, abs=0.01)
    assert wire["late"] == 0 and wire["input_voltage_v"] == [48.0, 48.0, 48.0]
    for key in ("objective", "energy_mech_j", "energy_elec_j"):
        assert wire[key] == pytest.approx(model[key], rel=0.15), key
    with open(tmp_path / "e.csv") as f:
        assert [r["function"] for r in csv.DictReader(f)] == list(table)
    for name in ("power.png", "power_f2_f3.png", "wire_power.png"):
        assert (tmp_path / "rep" / name).read_bytes()[:4] == b"\x89PNG"


def test_energy_study_reports_an_unstable_gain_set_and_runs_the_others(tmp_path, capsys):
    """Gains from a Bees study's --json; the sigmoid's integral gain makes the loop swing out
    of the joint ranges: that function is reported with its gains, the other two complete."""
    problems = {f"seed001-{f}": {"optimisers": {"bees": {"best_x": x}}} for f, x in (
        ("step", [248.7, 38.41, 2.68]), ("sinusoidal", [245.37, 44.91, 19.44]),
        ("sigmoid", [25.0, 0.0, 300.0]))}
    gains = tmp_path / "bees.json"
    gains.write_text(json.dumps({"study": "bees", "problems": problems}))
    assert study(["energy", "--gains", str(gains), "--executor", "serial"]) == cli.EXIT_REFUSED
    out = capsys.readouterr().out
    assert "sinusoidal" in out and "step" in out
    (line,) = [x for x in out.splitlines() if x.startswith("error: sigmoid")]
    assert "unstable" in line and "k = 25, b = 0, i = 300" in line


def test_energy_study_refuses_a_gains_file_that_is_not_a_bees_result(tmp_path, capsys):
    bad = tmp_path / "x.json"
    bad.write_text("[1, 2]")
    assert study(["energy", "--gains", str(bad)]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert "not the --json of `hilbridge study bees`" in err and "Traceback" not in err
