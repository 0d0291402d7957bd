"""`bench datasheet RUN...`: the unit's data sheet (IEEE Std 647) from its characterization runs.

Every run whose procedure declares `characterization:` in its header (scale factor, noise model,
bias temperature sensitivity, warm-up, turn-on repeatability, thermal model) is analysed with the
other runs of its tag; each parameter is printed with its expanded uncertainty U (k = 2), the unit
type's limit where config/unit_types.yaml specifies one, its conformity by the spec's decision rule,
and how and from which runs it was measured. The same table is a section of `bench report`.
"""

import argparse
import json
import sys
from pathlib import Path

from bench.exit_codes import ExitCode


def add_parser(sub) -> None:
    p = sub.add_parser("datasheet", help="the unit's IEEE 647 data sheet from its characterization runs",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run folders of one unit")
    p.add_argument("--unit-types", type=Path, help="unit types and limits (default: the shipped unit_types.yaml)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the data sheet as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from reports.acceptance import ReportInputError, read_inputs
    from reports.datasheet import data_sheet

    try:
        inputs = read_inputs(args.runs, None, args.unit_types)
    except ReportInputError as e:
        print(f"bench datasheet: {e}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    runs = list(inputs.runs)
    if not any(r.characterization for r in runs):
        print("bench datasheet: no run's procedure declares a characterization (procedure header "
              "`characterization: [...]`, e.g. procedures/scale_factor.yaml)", file=sys.stderr)
        return ExitCode.BAD_INPUT
    sheet = data_sheet(runs, inputs.unit_type)
    print(f"data sheet of {inputs.unit_type.name} serial {inputs.serial} ({len(sheet.rows)} parameters)")
    print_sheet(sheet)
    for note in sheet.notes:
        print(f"not measured: {note}", file=sys.stderr)
    if args.json is not None:
        record = {"serial": inputs.serial, "unit_type": inputs.unit_type.name,
                  "parameters": [r.as_dict() for r in sheet.rows],
                  "notes": list(sheet.notes)}
        try:
            args.json.write_text(json.dumps(record, indent=2) + "\n")
        except OSError as e:
            print(f"bench datasheet: cannot write {args.json}: {e}", file=sys.stderr)
            return ExitCode.ERROR
        print(f"wrote {args.json}")
    return ExitCode.OK if sheet.rows else ExitCode.INCOMPLETE


def print_sheet(sheet) -> None:
    from rich.console import Console
    from rich.table import Table

    from reports.datasheet import u_text, value_text

    table = Table()
    for column in ("parameter", "value", "U (k=2)", "unit", "limit", "conformity", "method"):
        table.add_column(column, justify="right" if column in ("value", "U (k=2)") else "left")
    for r in sheet.rows:
        p = r.parameter
        table.add_row(p.name, value_text(p), u_text(p), p.unit, r.limit.describe() if r.limit else "-",
                      r.conformity_text, p.method)
    Console().print(table)
