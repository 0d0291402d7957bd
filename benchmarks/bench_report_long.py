"""`bench report` on a long unit: peak memory and time of its process.

The unit is as benchmarks/bench_report.py writes it, but with a long fitted sweep: by default 684 h
of operating time at the loader's 1 Hz bins (2,462,400 rows, the size of benchmarks/long_csv.py's
file), a verification sweep (4 h by default; as long as the fitted one to measure a long judged run)
and a 4+4 run, written by the real recorder with fixed seeds (not timed; minutes). `bench report`
then runs in a fresh process; the figures are its wall and CPU time and its peak resident memory,
beside the peak of a process that only imports what it does.

    .venv/bin/python benchmarks/bench_report_long.py [--sweep-hours 684] [--verification-hours 4] [--unit DIR]
      --unit DIR: write the unit there, or reuse the one already there (written with the same hours)
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BENCH = [sys.executable, "-c", "import sys; from bench.cli import main; sys.exit(main())"]


def write_unit(unit: Path, sweep_hours: float, verification_hours: float = 4.0) -> tuple[list[Path], Path]:
    """The unit's run folders and calibration under `unit` (kept when already written)."""
    runs_dir, calibration = unit / "runs", unit / "calibration.json"
    if not calibration.exists():
        from tests.support.recorded_runs import write_calibration_from, write_orientation, write_sweep

        t0 = time.perf_counter()
        fitted = write_sweep(runs_dir, hours=sweep_hours, sample_rate_hz=1.0, seed=3, stamp="20261212T120000Z")
        write_sweep(runs_dir, hours=verification_hours, sample_rate_hz=1.0)
        write_orientation(runs_dir, sample_rate_hz=1.0)
        write_calibration_from(fitted, calibration)
        print(f"wrote the unit in {time.perf_counter() - t0:.0f} s (not timed)")
    return sorted(p for p in runs_dir.glob("*/*") if p.is_dir()), calibration


def measured(command: list[str]) -> tuple[subprocess.CompletedProcess, float, float, float]:
    """(result, wall s, CPU s, peak RSS MB) of one child process, from that child's own resource
    usage (os.wait4): RUSAGE_CHILDREN's peak is the largest of every child so far, so a unit written
    in this run would stand in for the imports' and the report's peak."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        child = subprocess.Popen(command, stdout=out, stderr=err, text=True, cwd=ROOT)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - t0
        child.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        result = subprocess.CompletedProcess(command, child.returncode, out.read(), err.read())
    return result, wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024   # ru_maxrss: KiB on Linux


def unit_arguments(description: str) -> argparse.ArgumentParser:
    """The command line of a benchmark on the long unit: --sweep-hours and --unit."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sweep-hours", type=float, default=684.0, help="fitted sweep's operating time, h")
    parser.add_argument("--unit", type=Path, default=None, help="folder to write the unit to, or reuse")
    return parser


def written_unit(unit: Path, sweep_hours: float, verification_hours: float = 4.0) -> tuple[list[Path], Path]:
    """write_unit's, the unit written by a child: Linux keeps a process's peak RSS across fork and
    exec, so a parent that held the unit's frames would floor every later child's ru_maxrss at that peak."""
    subprocess.run([sys.executable, __file__, "--unit", str(unit), "--sweep-hours", str(sweep_hours),
                    "--verification-hours", str(verification_hours), "--write-only"], check=True)
    return write_unit(unit, sweep_hours, verification_hours)


def fitted_sweep(runs: list[Path]) -> Path:
    """The run folder of the unit's fitted sweep (its stamp is the earliest)."""
    return min(run for run in runs if run.name.endswith("_thermal_sweep"))


def main() -> int:
    parser = unit_arguments(__doc__)
    parser.add_argument("--verification-hours", type=float, default=4.0,
                        help="the judged verification sweep's operating time, h")
    parser.add_argument("--write-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.write_only:
        write_unit(args.unit, args.sweep_hours, args.verification_hours)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        runs, calibration = written_unit(args.unit or Path(tmp) / "unit", args.sweep_hours,
                                         args.verification_hours)
        _, _, _, imports_mb = measured([sys.executable, "-c", "import bench.cli, reports.acceptance, "
                                        "reports.sections, compensation"])
        out = Path(tmp) / "report.pdf"
        result, wall, cpu, peak_mb = measured(BENCH + ["report", *map(str, runs), "--calibration",
                                                       str(calibration), "--out", str(out)])
    if result.returncode not in (0, 1, 3):
        print(result.stdout + result.stderr, file=sys.stderr)
        return 1
    print(result.stdout.strip().splitlines()[-1])
    print(f"bench report, {len(runs)} runs (fitted sweep {args.sweep_hours:g} h, verification sweep "
          f"{args.verification_hours:g} h, at 1 Hz): {wall:.1f} s wall, "
          f"{cpu:.1f} s CPU, peak RSS {peak_mb:.0f} MB (the imports alone: {imports_mb:.0f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
