"""reports.decimate.hours_trace on a long run's series (the report calls it about 10 times a run), and
the same trace made by StreamedTrace from row blocks: time of each and whether they are equal.

2,460,000 rows at 1 Hz by default (the 684 h unit's sweep) with gaps, a time reset and NaN runs.

    .venv/bin/python benchmarks/bench_hours_trace.py [--rows 2460000] [--block 65536] [--repeat 15]
"""

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from compensation.filters import sample_interval  # noqa: E402
from reports.decimate import StreamedTrace, hours_trace  # noqa: E402


def series(rows: int) -> tuple[np.ndarray, np.ndarray]:
    """1 Hz, three 10 min gaps, a time reset, a random walk with NaN runs (fixed seed)."""
    rng = np.random.default_rng(1)
    time_s = np.arange(rows, dtype=float)
    for at in (rows // 6, rows * 4 // 9, rows * 7 // 9):
        time_s[at:] += 600.0
    time_s[rows * 8 // 9:] -= 5_000.0
    values = np.cumsum(rng.normal(size=rows)) * 1e-3
    values[rows // 3:rows // 3 + 5_000] = np.nan
    return time_s, values


def timed(make: Callable[[], tuple[np.ndarray, np.ndarray]], repeat: int) -> tuple[float, float]:
    """(best, median) wall time of `make`, ms, after one call to warm up."""
    make()
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        make()
        runs.append(time.perf_counter() - t0)
    return min(runs) * 1e3, statistics.median(runs) * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=2_460_000)
    parser.add_argument("--block", type=int, default=65_536, help="rows per streamed block")
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    time_s, values = series(args.rows)
    dt_s = sample_interval(time_s)

    def streamed() -> tuple[np.ndarray, np.ndarray]:
        trace = StreamedTrace(len(time_s), dt_s)
        for a in range(0, len(time_s), args.block):
            trace.add(time_s[a:a + args.block], values[a:a + args.block])
        return trace.hours()

    whole_best, whole_median = timed(lambda: hours_trace(time_s, values), args.repeat)
    streamed_best, streamed_median = timed(streamed, args.repeat)
    equal = all(np.array_equal(a, b, equal_nan=True) for a, b in zip(hours_trace(time_s, values), streamed(),
                                                                       strict=True))
    print(f"{args.rows:,} rows; best and median of {args.repeat}")
    print(f"  hours_trace, whole series:            {whole_best:6.1f} ms, {whole_median:6.1f} ms")
    print(f"  StreamedTrace, {args.block:,}-row blocks: {streamed_best:6.1f} ms, {streamed_median:6.1f} ms "
          f"(sample_interval not included)")
    print(f"  equal: {equal}")
    return 0 if equal else 1


if __name__ == "__main__":
    sys.exit(main())
