"""`compensation.load` of the long unit's fitted sweep, one recording and the same recording twice as
a resumed run's two files: peak memory, time and rows, each load in a fresh process.

The sweep is bench_report_long.py's (684 h at 1 Hz bins by default, 2,462,400 rows, written by the
real recorder with fixed seeds; not timed). Per row over the imports is the figure to watch: the
frame itself holds 82 B a row.

    .venv/bin/python benchmarks/bench_load_long.py [--sweep-hours 684] [--unit DIR]
      --unit DIR: write the unit there, or reuse the one already there
"""

import sys
import tempfile
from pathlib import Path

from bench_report_long import fitted_sweep, measured, unit_arguments, written_unit

LOAD = ("import sys; from pathlib import Path; from compensation.load import load_mcap; "
        "f = Path(sys.argv[1]); print(len(load_mcap([f] * int(sys.argv[2]))))")


def main() -> int:
    args = unit_arguments(__doc__).parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sweep = fitted_sweep(written_unit(args.unit or Path(tmp) / "unit", args.sweep_hours)[0])
        _, _, _, imports_mb = measured([sys.executable, "-c", "import compensation.load"])
        for files in (1, 2):
            result, wall, cpu, peak_mb = measured([sys.executable, "-c", LOAD, str(sweep / "recording.mcap"),
                                                   str(files)])
            if result.returncode != 0:
                print(result.stdout + result.stderr, file=sys.stderr)
                return 1
            rows = int(result.stdout.split()[-1])
            print(f"{files} file(s), {rows} rows: {wall:.1f} s wall, {cpu:.1f} s CPU, peak RSS {peak_mb:.0f} MB, "
                  f"{(peak_mb - imports_mb) * 2**20 / rows:.0f} B a row over the imports ({imports_mb:.0f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
