"""`bench report RUN_DIR... [--calibration calibration.json] [--out report.pdf]`: the unit's PDF
acceptance report. Exit 0 PASS, 1 FAIL, 3 INCOMPLETE or CONDITIONAL (a person must sign), 2 bad input,
6 a failure while generating (never a silent PASS: OpenHTF's flaw of showing PASS when writing results
failed)."""

import argparse
import math
import sys
from pathlib import Path

from bench.exit_codes import ExitCode, of_verdict


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report", help="write the unit's PDF acceptance report",
        description="Judge the unit's runs (thermal sweep, 4+4 orientation) under a calibration against "
                    "the unit type's limits (config/unit_types.yaml) and write one PDF. Exit status: "
                    "0 PASS, 1 FAIL, 3 INCOMPLETE (an input is missing) or CONDITIONAL PASS/FAIL (within "
                    "the expanded uncertainty of a limit: a person decides and signs), 2 bad input, "
                    "6 failure while generating.")
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR", help="the unit's run folders")
    parser.add_argument("--calibration", type=Path, default=None,
                        help="calibration file from `bench fit` (without it the verdict is INCOMPLETE)")
    parser.add_argument("--out", type=Path, default=Path("report.pdf"), help="PDF to write (default report.pdf)")
    parser.add_argument("--unit-types", type=Path, default=None,
                        help="acceptance limits (default config/unit_types.yaml)")
    parser.add_argument("--operator", default="", help="name printed as 'tested by'")
    parser.add_argument("--station", default=None, help="station name (default: the one recorded)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from compensation.row_file import ScratchError
    from reports.acceptance import ReportInputError, write_report
    from reports.summary import write_summary
    try:
        outcome = write_report(args.runs, args.calibration, args.out, unit_types=args.unit_types,
                               operator=args.operator, station=args.station)
    except ReportInputError as bad:
        print(f"error: {bad}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except ScratchError as failure:   # the runs' rows wait in TMPDIR while they are analysed
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    try:
        summary = write_summary(outcome)
    except OSError as failure:
        print(f"error: the report's summary could not be written ({failure})", file=sys.stderr)
        return ExitCode.ERROR
    for r in outcome.results:
        print(f"  {r.verdict:16s} {r.name}: {_measured(r.measured, r.unit, r.expanded_uncertainty)} "
              f"(limit {r.limit:g} {r.unit})")
    for item in outcome.missing:
        print(f"  missing: {item}")
    print(f"{outcome.verdict}: wrote {outcome.path} ({outcome.pages} pages, report {outcome.report_id}) "
          f"and {summary.name}")
    return of_verdict(outcome.verdict)


def _measured(value: float, unit: str, expanded: float) -> str:
    """A measured value as the PDF shows it, with its U where known: a dash when it was not measured."""
    from reports.numbers import DASH
    if not math.isfinite(value):
        return DASH
    return f"{value:.4f}" + (f" +- {expanded:.4f}" if math.isfinite(expanded) else "") + f" {unit}"
