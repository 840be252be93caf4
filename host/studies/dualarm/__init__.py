"""Dual-arm relative impedance control with time-delay estimation (seed 002, issue 17), model
only or over the wire: run_dualarm(set_no, wire=...) -> DualArmResult, write_report(results,
out_dir); `hilbridge study dualarm` is entry.py. docs/dualarm.md."""

from host.studies.dualarm.report import run_sets, write_report
from host.studies.dualarm.study import DualArmResult, run_dualarm

__all__ = ["DualArmResult", "run_dualarm", "run_sets", "write_report"]
