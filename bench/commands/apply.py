"""`bench apply calibration.json FILE_OR_RUN... --out compensated.csv`: the compensated rate per sample."""

import argparse
import csv
import sys
from pathlib import Path

from bench.commands.fit import add_data_options, print_segments, reported_warnings
from bench.exit_codes import ExitCode


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "apply", help="apply a calibration file and write the compensated rate",
        description="Write time_s, rate_dph, omega0_dph, bias_tc_dph and rate_comp_dph "
                    "(= rate - Omega_0 - B_TC, deg/h) per sample, so anyone can check the result; "
                    "then, when the data has them, segment (number, -1 outside segments), "
                    "segment_name (the procedure's segment name, empty outside segments), valid "
                    "(False on holds and table moves) and, with several inputs, run. Inputs are read "
                    "block by block, checked before a row is written: a recording's samples are "
                    "binned and its readings kept in the temporary folder (TMPDIR) meanwhile.")
    parser.add_argument("calibration", type=Path, help="calibration.json written by bench fit")
    parser.add_argument("inputs", nargs="+", type=Path, metavar="FILE_OR_RUN")
    parser.add_argument("--out", type=Path, default=Path("compensated.csv"),
                        help="CSV to write (default: compensated.csv)")
    add_data_options(parser)
    parser.set_defaults(func=run)


WRITE_ROWS = 1 << 15       # rows formatted at a time into the output CSV
CSV_BLOCK_ROWS = 1 << 18   # rows per block read from an input CSV (bounds the memory of a long one)


class CompensatedCsv:
    """The output CSV, written block by block as the runs stream (a long run's text is never held):
    columns are the union of the runs' (segment in some only), as a concatenation would align them.
    Written beside the target and renamed over it when complete, so a refused input leaves no half file.
    The text is what pandas' to_csv(index=False, float_format="%.6f") writes, formatted here column by
    column (pandas formats each value through several Python calls: most of a long apply's time)."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = path
        self.partial = path.with_name(path.name + ".partial")
        self._columns = columns
        self._out = open(self.partial, "w", newline="")
        self._csv = csv.writer(self._out, lineterminator="\n")
        self._csv.writerow(columns)
        self.rows = 0

    def writer(self, run: str | None):
        """A `write(block)` for one run's blocks (`run`: its name in the run column, with several runs)."""
        def write(block) -> None:
            if run is not None:
                block = block.assign(run=run)
            block = block.reindex(columns=self._columns)
            for start in range(0, len(block), WRITE_ROWS):   # the rows' text: ~0.5 kB a row while held
                rows = block.iloc[start:start + WRITE_ROWS]
                self._csv.writerows(zip(*(_cells(rows[c]) for c in self._columns), strict=True))
            self.rows += len(block)
        return write

    def commit(self) -> None:
        self._out.close()
        self.partial.replace(self.path)

    def discard(self) -> None:
        self._out.close()
        self.partial.unlink(missing_ok=True)


def _cells(column) -> list[str]:
    """A column's CSV text: floats to 6 decimals, missing values empty."""
    import numpy as np
    import pandas as pd
    if isinstance(column.dtype, pd.CategoricalDtype):
        names = [str(c) for c in column.cat.categories]
        return [names[code] if code >= 0 else "" for code in column.cat.codes.tolist()]
    values = column.to_numpy()
    if values.dtype.kind == "f":
        text = ["%.6f" % v for v in values.tolist()]   # noqa: UP031 (pandas float_format's own %-format)
        for row in np.flatnonzero(np.isnan(values)).tolist():
            text[row] = ""
        return text
    return ["" if v is None else str(v) for v in values.tolist()]


def output_columns(sources: list, several: bool) -> list[str]:
    """The CSV's columns: apply's, then segment/segment_name/valid when any run has them, then run."""
    from compensation.apply import OUTPUT_COLUMNS
    present = {c for source in sources for c in source.columns}
    extra = [c for c, needs in (("segment", "segment"), ("segment_name", "segment"), ("valid", "valid"))
             if needs in present]
    return [*OUTPUT_COLUMNS, *extra, *(["run"] if several else [])]


def open_source(path: Path, args: argparse.Namespace, mapping: dict):
    """A CSV or a recording, read from disk block by block (checked, and a recording's samples
    binned, before the first row is written)."""
    from compensation.csv_blocks import CsvBlocks
    from compensation.load import recording_of
    from compensation.recording_blocks import RecordingBlocks
    recording = recording_of(path)
    if recording is None:
        return CsvBlocks(path, column_map=mapping, rows=CSV_BLOCK_ROWS)
    files, name = recording
    return RecordingBlocks(files, rate_hz=args.rate_hz, name=name)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import compensation as comp
    from compensation.row_file import ScratchError
    from compensation.streamed_apply import apply_streamed

    try:
        fitted = comp.read_calibration(args.calibration)
        processing = fitted.processing
        if args.lowpass_s:
            processing = dataclasses.replace(processing, lowpass=comp.LowPass(args.lowpass_s))
        if args.omega0:
            processing = dataclasses.replace(processing, omega0=args.omega0)
        fitted = dataclasses.replace(fitted, processing=processing)
        with reported_warnings():
            mapping = comp.parse_column_map(args.map)
            sources = [open_source(p, args, mapping) for p in args.inputs]
    except (comp.LoadError, ValueError, KeyError) as failure:
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except ScratchError as failure:   # a recording's bins and readings go to TMPDIR while it is read
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    several = len(sources) > 1
    try:
        out = CompensatedCsv(args.out, output_columns(sources, several))
    except OSError as failure:
        print(f"error: cannot write {args.out}: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    try:
        with reported_warnings():
            runs = []
            for i, source in enumerate(sources):
                name = source.name or str(i)
                runs.append(apply_streamed(fitted, source, out.writer(name if several else None), name))
        out.commit()
    except (comp.LoadError, ValueError, KeyError) as failure:
        out.discard()
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except ScratchError as failure:
        out.discard()
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    except OSError as failure:
        out.discard()
        print(f"error: cannot write {args.out}: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    except BaseException:   # Ctrl-C in a long apply, or a bug: no half file left beside the target
        out.discard()
        raise
    print(processing.lowpass.describe())
    print_segments(f"model ({fitted.model.name}) applied", comp.Evaluation(tuple(runs)))
    print(f"wrote {args.out} ({out.rows} rows)")
    return ExitCode.OK
