"""inputs.filtered() against StreamedLowPass on a long signal: time, peak memory and equality.

A 1 Hz signal of 2,500,000 rows by default (about 29 days: the size of a long sweep's CSV) with
gaps, a time reset and NaN runs, written once to raw float64 files. Each filter then runs in a
fresh child process: filtered() (with model_inputs' gradT, per measured span) on the whole signal
in memory, and StreamedLowPass fed the file block by block, its result and derivative read back
block by block. Each child writes its filtered values and derivative to a file, compared here bit
for bit. The figures: each child's filter time, its CPU time and its own peak RSS (os.wait4), beside
a child that only imports what they import (the parent stays small: see measured()).

    .venv/bin/python benchmarks/bench_streamed_lowpass.py [--rows 2500000] [--block 65536] [--cutoff 1800]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DT_S = 1.0


def write_signal(folder: Path, rows: int) -> None:
    """time.f64 and values.f64: 1 Hz with 0.1 % jitter, 5 gaps, a time reset, NaN runs (fixed seed)."""
    rng = np.random.default_rng(7)
    time_s = np.arange(rows) * DT_S + rng.uniform(-0.001, 0.001, rows)
    for at in rng.integers(0, rows, 5):
        time_s[at:] += 600.0                                  # gaps of 10 min
    time_s[rows // 3:] -= time_s[rows // 3] - 100.0           # a time reset (a restarted recording)
    values = np.round(np.cumsum(rng.normal(0, 0.002, rows)) + 3 * np.sin(np.arange(rows) / 40_000), 3)
    values[:17] = np.nan                                      # before the first reading
    for at, length in zip(rng.integers(0, rows, 40), rng.integers(1, 200, 40), strict=True):
        values[at:at + length] = np.nan
    values[rows // 2:rows // 2 + 20_000] = np.nan             # 5.6 h without the sensor
    values[-50:] = np.nan
    time_s.tofile(folder / "time.f64")
    values.tofile(folder / "values.f64")


def run_filtered(folder: Path, cutoff_s: float) -> None:
    """filtered() and model_inputs' gradT on the whole signal, in memory."""
    from compensation.filters import LowPass, time_derivative
    from compensation.inputs import filtered, measured_spans

    t0 = time.perf_counter()
    time_s = np.fromfile(folder / "time.f64")
    values = np.fromfile(folder / "values.f64")
    t1 = time.perf_counter()
    out = filtered(time_s, values, LowPass(cutoff_s), DT_S)
    grad = np.full_like(out, np.nan)
    for span in measured_spans(time_s, out, DT_S):
        grad[span] = time_derivative(out[span], DT_S)
    t2 = time.perf_counter()
    out.tofile(folder / "filtered.out")
    grad.tofile(folder / "filtered.grad")
    print(f"{t2 - t1:.3f} {t1 - t0:.3f}")


def run_streamed(folder: Path, cutoff_s: float, block: int) -> None:
    """StreamedLowPass fed the file's rows block by block; result and derivative read back by blocks."""
    from compensation.filters import LowPass
    from compensation.streamed_lowpass import StreamedLowPass

    rows = (folder / "time.f64").stat().st_size // 8
    t0 = time.perf_counter()
    stream = StreamedLowPass(LowPass(cutoff_s), DT_S, folder)
    with open(folder / "time.f64", "rb") as tf, open(folder / "values.f64", "rb") as vf:
        for a in range(0, rows, block):
            count = min(block, rows - a)
            stream.feed(np.fromfile(tf, count=count), np.fromfile(vf, count=count))
    with stream.finish() as result, open(folder / "streamed.out", "wb") as out, \
            open(folder / "streamed.grad", "wb") as grad:
        for a in range(0, rows, block):
            b = min(rows, a + block)
            result.read(a, b).tofile(out)
            result.derivative(a, b).tofile(grad)
    print(f"{time.perf_counter() - t0:.3f} 0")


def measured(command: list[str]) -> tuple[str, float, float]:
    """(stdout, CPU s, peak RSS MB) of one child, from its own resource usage (os.wait4). A child
    spawned by subprocess (vfork + exec) starts its ru_maxrss at the parent's peak RSS, so the parent
    stays small: it writes nothing big itself (the signal is written by a child too)."""
    with tempfile.TemporaryFile("w+") as out:
        child = subprocess.Popen(command, stdout=out, text=True, cwd=ROOT)
        _, status, usage = os.wait4(child.pid, 0)
        if os.waitstatus_to_exitcode(status):
            raise SystemExit(f"{' '.join(command)} failed")
        out.seek(0)
        return out.read(), usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024   # KiB on Linux


def same_bits(a: Path, b: Path, block: int = 1 << 20) -> tuple[bool, float]:
    """(bit-equal, largest relative difference) of two float64 files, read by blocks."""
    equal, worst = a.stat().st_size == b.stat().st_size, 0.0
    with open(a, "rb") as fa, open(b, "rb") as fb:
        while len(x := np.fromfile(fa, count=block)):
            y = np.fromfile(fb, count=block)
            equal &= x.tobytes() == y.tobytes()
            both = np.isfinite(x) & np.isfinite(y)
            equal &= bool((np.isnan(x) == np.isnan(y)).all())
            scale = np.maximum(np.abs(x[both]), np.abs(y[both]))
            if both.any():
                worst = max(worst, float(np.max(np.abs(x[both] - y[both]) / np.where(scale > 0, scale, 1))))
    return equal, worst


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=2_500_000)
    parser.add_argument("--block", type=int, default=65_536, help="rows per streamed block")
    parser.add_argument("--cutoff", type=float, default=1800.0, help="low-pass cutoff period, s")
    parser.add_argument("--child", choices=("write", "imports", "filtered", "streamed"), help=argparse.SUPPRESS)
    parser.add_argument("--folder", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child == "write":
        write_signal(args.folder, args.rows)
        return 0
    if args.child == "imports":
        import compensation.inputs  # noqa: F401
        import compensation.streamed_lowpass  # noqa: F401
        return 0
    if args.child == "filtered":
        run_filtered(args.folder, args.cutoff)
        return 0
    if args.child == "streamed":
        run_streamed(args.folder, args.cutoff, args.block)
        return 0
    me = [sys.executable, str(Path(__file__).resolve()), "--cutoff", str(args.cutoff), "--block", str(args.block)]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        measured(me + ["--child", "write", "--folder", tmp, "--rows", str(args.rows)])
        _, _, imports_mb = measured(me + ["--child", "imports"])
        full, full_cpu, full_mb = measured(me + ["--child", "filtered", "--folder", tmp])
        streamed, stream_cpu, stream_mb = measured(me + ["--child", "streamed", "--folder", tmp])
        equal, worst = same_bits(folder / "filtered.out", folder / "streamed.out")
        grad_equal, grad_worst = same_bits(folder / "filtered.grad", folder / "streamed.grad")
    full_s, load_s = map(float, full.split())
    stream_s = float(streamed.split()[0])
    print(f"{args.rows:,} rows at 1 Hz, {args.cutoff:g} s low-pass; streamed in {args.block:,}-row blocks")
    print(f"  filtered() + gradT, in memory: {full_s:6.2f} s (+ {load_s:.2f} s loading), CPU {full_cpu:5.1f} s, "
          f"peak RSS {full_mb:5.0f} MB")
    print(f"  StreamedLowPass, fed + read:   {stream_s:6.2f} s,                CPU {stream_cpu:5.1f} s, "
          f"peak RSS {stream_mb:5.0f} MB")
    print(f"  the imports alone: peak RSS {imports_mb:.0f} MB")
    print(f"  filtered values bit-equal: {equal} (largest relative difference {worst:.3g}); "
          f"gradT bit-equal: {grad_equal} ({grad_worst:.3g})")
    return 0 if equal and grad_equal else 1


if __name__ == "__main__":
    sys.exit(main())
