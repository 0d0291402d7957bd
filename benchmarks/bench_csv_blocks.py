"""Peak memory of reading a long canonical CSV whole (load_csv) and in blocks (CsvBlocks), each in a
child process of its own, its peak RSS from its own resource usage (os.wait4); the imports alone
for reference. Wall and CPU time of each too (the blocks are only counted, as a consumer would
touch them).

    .venv/bin/python benchmarks/bench_csv_blocks.py [FILE.csv] [--rows N]   (default: long_csv.py's file)
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from long_csv import write_long_csv

CHILDREN = {
    "imports only": "import compensation.csv_blocks",
    "load_csv": "from compensation.load import load_csv; print(len(load_csv(PATH)))",
    "CsvBlocks, 1st pass (hashing)": "from compensation.csv_blocks import CsvBlocks; "
                                     "print(sum(len(b) for b in CsvBlocks(PATH, rows=ROWS)))",
    "CsvBlocks, 2 passes": "from compensation.csv_blocks import CsvBlocks; s = CsvBlocks(PATH, rows=ROWS); "
                           "print(sum(len(b) for b in s), sum(len(b) for b in s))",
}


def measured(code: str) -> tuple[str, float, float, float]:
    """(stdout, wall s, CPU s, peak RSS MiB) of one child running `code`."""
    wall = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    out = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise SystemExit(f"child failed ({child.returncode}): {code}")
    return out.strip(), time.perf_counter() - wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main(path: Path, rows: int) -> None:
    print(f"{path.name}: {path.stat().st_size / 1e6:.0f} MB; blocks of {rows} rows")
    for name, code in CHILDREN.items():
        out, wall, cpu, peak = measured(f"import warnings; warnings.simplefilter('ignore'); PATH = {str(path)!r}; "
                                        f"ROWS = {rows}; {code}")
        print(f"{name:30s} peak RSS {peak:7.0f} MiB, {wall:5.2f} s wall, {cpu:5.2f} s CPU  {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("file", nargs="?", type=Path)
    parser.add_argument("--rows", type=int, default=1 << 18)
    args = parser.parse_args()
    if args.file:
        main(args.file, args.rows)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(write_long_csv(Path(tmp) / "long.csv"), args.rows)
