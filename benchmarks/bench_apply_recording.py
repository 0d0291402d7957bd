"""`bench apply` on the long unit's fitted sweep, one recording and the same recording twice as a
resumed run's two files: wall and CPU time and peak resident memory of its process, beside a process
that only imports what it does. A recording is read by blocks (compensation.recording_blocks, ADR
0032), its bins and readings written to the temporary folder as it is read, where the loaded frame
held 82 B a row.

The sweep is bench_report_long.py's (684 h at 1 Hz bins by default, 2,462,400 rows, written by the
real recorder with fixed seeds; not timed), applied with the unit's own calibration.

    .venv/bin/python benchmarks/bench_apply_recording.py [--sweep-hours 684] [--unit DIR]
      --unit DIR: write the unit there, or reuse the one already there
"""

import os
import sys
import tempfile
from pathlib import Path

from bench_report_long import BENCH, fitted_sweep, measured, unit_arguments, written_unit

IMPORTS = [sys.executable, "-c", "import compensation, bench.commands.apply, bench.commands.fit"]


def main() -> int:
    args = unit_arguments(__doc__).parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        runs, calibration = written_unit(args.unit or Path(tmp) / "unit", args.sweep_hours)
        sweep = fitted_sweep(runs)
        resumed = Path(tmp) / "resumed"
        resumed.mkdir()
        for name in ("recording.mcap", "recording-001.mcap"):
            os.symlink(sweep / "recording.mcap", resumed / name)
        _, _, _, imports_mb = measured(IMPORTS)
        print(f"imports alone: peak RSS {imports_mb:.0f} MB")
        for run, files in ((sweep, 1), (resumed, 2)):
            result, wall, cpu, peak_mb = measured([*BENCH, "apply", str(calibration), str(run),
                                                   "--out", str(Path(tmp) / "compensated.csv")])
            if result.returncode:
                print(result.stdout[-2000:], result.stderr[-2000:], file=sys.stderr)
                return 1
            rows = sum(1 for _ in open(Path(tmp) / "compensated.csv")) - 1
            print(f"bench apply, {files} file(s), {rows:,} rows: {wall:.1f} s wall, {cpu:.1f} s CPU, "
                  f"peak RSS {peak_mb:.0f} MB ({(peak_mb - imports_mb) * 2**20 / rows:.0f} B a row over the imports)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
