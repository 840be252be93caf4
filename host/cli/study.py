"""`hilbridge study NAME [OPTIONS]`: a study's batch run and its figures.

    hilbridge study teach [--wire [--realtime]] [--plain] [--report DIR] [--json]
    hilbridge study bees [--function F] [--iterations N] [--executor E] [--report DIR] [--json]
    hilbridge study energy [--gains table4|bees|FILE] [--wire F] [--report DIR] [--json]
    hilbridge study montecarlo (--robot R --joint N | --motor M) [--samples N] [--json]
    hilbridge study dualarm [--set 1|2|3] [--wire] [--duration S] [--report DIR] [--json]

STUDIES is the registry: a study is one entry (name: module, summary), its module imported only
when it runs. The module gives OPTIONS, a tuple of (flags, argparse keyword arguments) for its
own options, and run(**options) -> a result with `figures` (a JSON-able dict), `lines()` (the
text report), `write_report(directory) -> [paths]` (its plots) and `ok` (False: exit 1, e.g. a
goal missed). Every study also takes --report DIR and --json. run() gets keyword arguments,
never an argparse namespace. `hilbridge study NAME --help` lists a study's options.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import types
from dataclasses import dataclass
from pathlib import Path

from host.cli.command import Command, json_text


@dataclass(frozen=True)
class StudyInfo:
    module: str
    summary: str


STUDIES: dict[str, StudyInfo] = {
    "teach": StudyInfo("host.studies.teach", "seed 000's teach-by-hand scenario: reaction force "
                                             "and position error (Fig. 4-6)"),
    "bees": StudyInfo("host.cli.study_bees", "the Bees Algorithm on seed 001's problem beside "
                                             "differential evolution (Table 4, Fig. 5)"),
    "energy": StudyInfo("host.cli.study_energy", "the energy each trajectory function costs, the "
                                                 "model and the wire (Table 5, Fig. 7-8)"),
    "montecarlo": StudyInfo("host.cli.study_montecarlo", "a gain set's step over a spread of "
                                                         "perturbed plants (lockstep)"),
    "dualarm": StudyInfo("host.studies.dualarm.entry",
                         "seed 002's dual-arm writing task: relative impedance with TDE, realized "
                         "stiffness, RMS errors (Table III, Fig. 9-15)"),
}


def _one_line_error(self: argparse.ArgumentParser, message: str) -> None:
    print(f"{self.prog}: error: {message}", file=sys.stderr)
    sys.exit(2)


def study_parser(name: str) -> tuple[argparse.ArgumentParser, object]:
    """The parser of one study's options (its module's OPTIONS, --report, --json), and the
    module."""
    info = STUDIES[name]
    module = importlib.import_module(info.module)
    p = argparse.ArgumentParser(prog=f"hilbridge study {name}", description=info.summary)
    p.error = types.MethodType(_one_line_error, p)
    p.add_argument("--report", metavar="DIR", type=Path, help="write the study's plots into DIR")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    for flags, kwargs in module.OPTIONS:
        p.add_argument(*flags, **kwargs)
    return p, module


class Study(Command):
    description = __doc__ + "\nstudies:\n" + "\n".join(
        f"  {name:10s} {info.summary}" for name, info in STUDIES.items())
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("study", choices=list(STUDIES), metavar="STUDY",
                       help=f"one of {', '.join(STUDIES)}")
        p.add_argument("options", nargs=argparse.REMAINDER,
                       help="the study's options (hilbridge study STUDY --help)")

    def run(self, args) -> int:
        parser, module = study_parser(args.study)
        ns = vars(parser.parse_args(args.options))
        report, as_json = ns.pop("report"), ns.pop("json")
        result = module.run(**ns)
        paths = result.write_report(report) if report is not None else []
        figures = result.figures | ({"report": [str(p) for p in paths]} if paths else {})
        if as_json:
            print(json_text(figures))
        else:
            print("\n".join(result.lines()))
            for path in paths:
                print(f"wrote {path}")
        return 0 if result.ok else 1
