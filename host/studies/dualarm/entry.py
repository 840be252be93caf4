"""`hilbridge study dualarm [--set 1|2|3] [--wire] [--duration S] [--report DIR] [--json]`:
seed 002's writing task with impedance set #1-#3 of Table II, model only or over the wire
(two emulated 6-axis boards in Current mode), the whole 66 s task or its first S seconds.

The study protocol of host/cli/study.py: OPTIONS (flags, argparse keyword arguments) and
run(**options) -> DualArmStudy with `figures` (JSON-able), `lines()`, `write_report(dir)` and
`ok` (False when a goal that the run can judge is missed; a segment that ends before the first
steady interval judges no stiffness).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from host.studies.dualarm.controller import IMPEDANCE_SETS
from host.studies.dualarm.study import PAPER, DualArmResult, run_dualarm
from host.studies.dualarm.task import DURATION_S

STIFFNESS_GOAL_PCT = 0.5      # issue 17: every realized stiffness within 0.5 % of desired


def duration_s(text: str) -> float:
    """--duration: seconds of the task from its start, (0, 66]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not 0 < value <= DURATION_S:
        raise argparse.ArgumentTypeError(
            f"{value:g} s is outside the task's (0, {DURATION_S:g}] s")
    return value


OPTIONS = (
    (("--set",), {"dest": "set_no", "type": int, "choices": sorted(IMPEDANCE_SETS), "default": 1,
                  "help": "impedance set of seed 002 Table II (default 1: K_Z 600 N/m)"}),
    (("--wire",), {"action": "store_true",
                   "help": "drive two emulated 6-axis boards in Current mode through their wires "
                           "(lockstep) instead of the model-only plant"}),
    (("--duration",), {"dest": "duration_s", "type": duration_s, "default": None,
                       "metavar": "S", "help": "run the task's first S seconds (default: all "
                                               f"{DURATION_S:g} s)"}),
)


def goals(res: DualArmResult) -> dict[str, bool | None]:
    """Issue 17's goals that this run can judge (None: not judged, e.g. no steady interval or
    no contact in a short segment): realized stiffness within 0.5 %, RMS errors per axis and
    the impedance error no worse than the paper's."""
    rms_paper = PAPER["rms_error_m"] + PAPER["rms_error_deg"]
    ours = tuple(res.rms_error_m) + tuple(res.rms_error_deg)
    k_pct = res.stiffness_error_pct
    return {
        "stiffness_within_0.5_pct": None if k_pct != k_pct else abs(k_pct) <= STIFFNESS_GOAL_PCT,
        "rms_errors_within_paper": all(o <= p for o, p in zip(ours, rms_paper, strict=True)),
        "impedance_error_within_paper":
            res.impedance_error_rms_n <= PAPER["impedance_error_rms_n"][res.set_no],
    }


@dataclass
class DualArmStudy:
    """One run's result in the study protocol."""

    result: DualArmResult

    @property
    def figures(self) -> dict:
        return self.result.summary() | {"goals": goals(self.result)}

    @property
    def ok(self) -> bool:
        return all(v is not False for v in goals(self.result).values())

    def lines(self) -> list[str]:
        from host.studies.dualarm.report import summary_markdown

        r = self.result
        where = "over the wire (two emulated boards)" if r.wire else "model only"
        out = [f"dual-arm relative impedance (seed 002), set #{r.set_no}, {where}, "
               f"0-{r.duration_s:g} s", "", summary_markdown([r]), ""]
        out += [f"goal {name}: {'-' if v is None else 'met' if v else 'MISSED'}"
                for name, v in goals(r).items()]
        return out

    def write_report(self, directory) -> list:
        from host.studies.dualarm.report import write_report

        return write_report([self.result], directory)


def run(*, set_no: int = 1, wire: bool = False, duration_s: float | None = None) -> DualArmStudy:
    return DualArmStudy(run_dualarm(set_no, duration_s, wire=wire))


__all__ = ["OPTIONS", "DualArmStudy", "goals", "run"]
