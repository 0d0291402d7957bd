"""`bench history UNIT`: a unit's nights, coefficients and verdicts over time, with what moved.

With `--store postgresql://...` the lab's shared store answers instead (bench/commands/lab_history.py):
a unit on every station, every unit of a type, nights per station, verdicts by week, a coefficient's trend.
"""

import argparse
import sys
from pathlib import Path

from bench.exit_codes import ExitCode
from bench.nightly.history import DATASHEET_PREFIX


def add_parser(sub) -> None:
    p = sub.add_parser("history", help="a unit's calibrations and verdicts over time (CSV export)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("unit", nargs="?", help="serial number, e.g. RL16-0042 (optional with --store)")
    p.add_argument("--csv", type=Path, metavar="FILE", help="also write the timeline as CSV")
    p.add_argument("--config", type=Path, help="nightly config naming the database and the thresholds "
                                               "(default: config/nightly.yaml)")
    p.add_argument("--db", type=Path, help="history database (default: from the nightly config)")
    from bench.commands import lab_history
    lab_history.add_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    if args.store:
        from bench.commands import lab_history
        return lab_history.run(args)
    if args.unit is None:
        print("bench history: name a unit (e.g. RL16-0042), or ask the lab's store with --store URL",
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    from bench.nightly import history as H
    from bench.nightly.config import load_nightly_config

    loaded = load_nightly_config(args.config)
    db = args.db or loaded.database
    if not db.exists():
        print(f"bench history: no history database at {db}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    import sqlite3
    try:
        with H.History(db) as history:
            nights = history.nights(args.unit)
            known = history.units()
    except sqlite3.DatabaseError as exc:
        print(f"bench history: {db} is not a gyrobench history database ({exc})", file=sys.stderr)
        return ExitCode.BAD_INPUT
    if not nights:   # an unknown serial is a question the user must correct, like a wrong file name
        print(f"bench history: no nights of unit {args.unit} in {db}"
              + (f"; known units: {', '.join(known)}" if known else ""), file=sys.stderr)
        return ExitCode.BAD_INPUT
    rows = H.timeline(nights, H.changes(nights, loaded.config.history.thresholds()))
    print(f"unit {args.unit} ({nights[0].unit_type}): {len(nights)} night(s) in {db}")
    print("\n".join(format_timeline(rows)))
    if args.csv:
        H.write_csv(rows, args.csv)
        print(f"wrote {args.csv}")
    return ExitCode.OK


def format_timeline(rows: list[dict]) -> list[str]:
    """A fixed-width table: one line per night, flags and messages indented below it."""
    coef = [k for k in rows[0] if "[" in k and "stderr" not in k and not k.startswith(DATASHEET_PREFIX)]
    sheet = [k for k in rows[0] if k.startswith(DATASHEET_PREFIX) and " U [" not in k]
    head = ["started (UTC)", "verdict", "model", "promoted", "raw drift [deg/h]", "comp drift [deg/h]", *coef]
    body = [[r["started_utc"], r["verdict"], r["model"], r["promoted"], _num(r["raw_drift_dph"]),
             _num(r["comp_drift_dph"]), *(_num(r[k]) for k in coef)] for r in rows]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body, strict=True)]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(head, widths, strict=True)).rstrip()]
    for r, cells in zip(rows, body, strict=True):
        lines.append("  ".join(str(x).ljust(w) for x, w in zip(cells, widths, strict=True)).rstrip())
        lines.append(f"    runs: {r['runs'] or '-'}; {r['message']}")
        measured = [_sheet_value(r, k) for k in sheet if r[k] is not None]
        if measured:
            lines.append(f"    data sheet: {'; '.join(measured)}")
        if r["flags"]:
            lines.append(f"    MOVED: {r['flags']}")
    return lines


def _sheet_value(row: dict, column: str) -> str:
    """`key value ± U unit` of a data-sheet column ("datasheet KEY [unit]")."""
    key, unit = column.removeprefix(DATASHEET_PREFIX).rsplit(" [", 1)
    u = row[f"{DATASHEET_PREFIX}{key} U [{unit}"]
    return f"{key} {_num(row[column])}" + (f" ± {_num(u)}" if u is not None else "") + f" {unit.rstrip(']')}"


def _num(value) -> str:
    return "-" if value is None else f"{value:.4g}"
