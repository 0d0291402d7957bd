"""`bench apply` on long CSVs: wall and CPU time and peak resident memory of its process, at one and
at two times benchmarks/long_csv.py's length, beside a process that only imports what it does. The
streamed apply's memory should not grow with the file (ADR 0015); the old in-memory path's did.

    .venv/bin/python benchmarks/bench_apply_long.py [--rows 2461125] [--dir /tmp/bench-apply]
      files are written into --dir once and kept (generating them is not timed)
"""

import argparse
import subprocess
import sys
import time
from pathlib import Path

from bench_report_long import BENCH, measured
from long_csv import ROWS

IMPORTS = [sys.executable, "-c", "import compensation, bench.commands.apply, bench.commands.fit"]


def _generated(path: Path, rows: int) -> Path:
    if not path.exists():
        subprocess.run([sys.executable, str(Path(__file__).with_name("long_csv.py")), str(path), str(rows)], check=True)
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=ROWS, help="rows of the shorter file (1 Hz)")
    parser.add_argument("--dir", type=Path, default=Path("/tmp/bench-apply"))
    args = parser.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    # each file written by a child: a parent that once held a big frame floors every later child's
    # ru_maxrss at its own peak (Linux keeps the peak across fork and exec)
    files = [_generated(args.dir / f"long-{n}.csv", n) for n in (args.rows, 2 * args.rows)]
    fitted_on = _generated(args.dir / "fit-200000.csv", 200_000)
    calibration = args.dir / "calibration.json"
    if not calibration.exists():
        result, *_ = measured([*BENCH, "fit", str(fitted_on), "--model", "4", "--out", str(calibration)])
        if result.returncode:
            print(result.stdout[-2000:], result.stderr[-2000:])
            return 1
    print(f"inputs ready in {time.perf_counter() - t0:.0f} s (not timed)")
    _, _, _, imports_mb = measured(IMPORTS)
    print(f"imports alone: peak RSS {imports_mb:.0f} MB")
    for path in files:
        rows = int(path.stem.split("-")[1])
        result, wall, cpu, peak_mb = measured([*BENCH, "apply", str(calibration), str(path),
                                               "--out", str(args.dir / "compensated.csv")])
        if result.returncode:
            print(result.stdout[-2000:], result.stderr[-2000:])
            return 1
        print(f"bench apply {path.name} ({rows:,} rows, {path.stat().st_size / 1e6:.0f} MB): {wall:.1f} s wall, "
              f"{cpu:.1f} s CPU, peak RSS {peak_mb:.0f} MB "
              f"({peak_mb - imports_mb:.0f} MB over the imports)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
