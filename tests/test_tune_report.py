"""`hilbridge tune --report DIR`: the report's files, its table, its figures, the seed section."""

import re

import pytest

from host.tuning import methods, report
from host.tuning.plant import from_preset


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    g = from_preset("seed004")
    rec = {}

    class Recording(methods.ModelExperiments):
        def open_loop_step(self, pwm, t_end):
            t, y = super().open_loop_step(pwm, t_end)
            rec["open_loop"] = (pwm, t, y)
            return t, y

        def relay(self, d, eps=0.0):
            rec["relay"] = super().relay(d, eps)
            return rec["relay"]

    spec = methods.TuneSpec()
    results = methods.run(g, spec=spec, experiments=Recording(g, methods.FirmwareLoop()))
    ctx = report.Context(g, "seed004", "model only", spec, 200.0, results, **rec)
    return out, report.write(out, ctx)


def test_report_files_exist_with_the_table_and_every_figure(written):
    out, paths = written
    assert [p.name for p in paths] == ["report.md", "report.html"]
    md = (out / "report.md").read_text()
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert set(figures) >= {
        "steps.png",
        "effort.png",
        "bode.png",
        "poles.png",
        "experiments.png",
        "seed004.png",
    }
    for name in figures:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| method | rule | Kp |" in md
    for m in methods.METHODS:
        assert re.search(rf"^\| {m} \| ", md, re.M), m
        assert f"**{m}.**" in md  # the paragraph on what it trades


def test_html_is_self_contained(written):
    out, _ = written
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 6
    assert "<table>" in html and 'src="steps.png"' not in html


def test_seed_section_states_its_numbers_and_where_they_do_not_hold(written):
    out, _ = written
    md = (out / "report.md").read_text()
    seed = md[md.index("## Seed 004 reproduced") :]
    for number in ("Kp 2.9739, Ki 0.6465, Kd 3.4200", "Kp 2.5600, Ki 0.8533, Kd 1.9200"):
        assert number in seed
    assert "K = 1" in seed
    assert "0.00184303" in seed and "unstable" in seed  # the pole example's right-half-plane pole
    assert "UNSTABLE" in seed  # the ZN gains on the real motor at 1 kHz
    assert "cannot be written to the control" in seed
    # table 1: coefficient matching, its limits-row Kd flagged, its gains run on the seed motor
    assert "**Table 1 (section IV.i): coefficient matching, not Ziegler-Nichols.**" in seed
    assert "printed 1.19671, does NOT follow" in seed and "- table 1 limits: SI Kp 1" in seed
