"""The fit's memory when its stack is on disk: model (4) on long_csv.py's 2,461,125 rows (1 Hz,
28.5 days, model4_run seed 0), `fit_stack` on the stack's columns in files (RowsFile, RowFile), beside
the same stack in memory and today's whole path (`compensation.fit` on the frame).

    .venv/bin/python benchmarks/bench_fit_blocks.py [rows]

Each figure comes from its own child process (peak RSS by os.wait4's ru_maxrss): a child's peak is
floored by its parent's, so this parent imports nothing heavy and the data are built in another child
(written as raw float64 files, copied into the disk stack block by block).
"""

import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROWS = 2_461_125
COPY_ROWS = 1 << 16   # rows per block copied from the built files into the disk stack


def main(rows: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        build = child("build", workdir, str(rows))
        print(f"{rows} rows, stack of {build['columns']} columns built in {build['wall_s']:.1f} s "
              f"(peak {build['peak_mib']:.0f} MiB, in its own process)")
        for mode, what in (("disk", "fit_stack, stack on disk"), ("memory", "fit_stack, stack in memory"),
                           ("frame", "compensation.fit on the frame")):
            run = child(mode, workdir, str(rows))
            before, peak = run["rss_before_mib"], run["peak_mib"]
            print(f"{what:32s} {run['wall_s']:6.2f} s wall; peak RSS {peak:5.0f} MiB, {before:5.0f} MiB before "
                  f"the fit (+{peak - before:.0f} MiB); {run['warmup']}, K1 {run['k1']:.9f}")


def child(mode: str, workdir: Path, rows: str) -> dict:
    """Run this file as `mode` in a fresh process: its printed result, with its peak RSS (MiB)."""
    process = subprocess.Popen([sys.executable, __file__, mode, str(workdir), rows], stdout=subprocess.PIPE)
    out = process.stdout.read()
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode:
        raise SystemExit(f"{mode} child failed with exit code {process.returncode}")
    return {**json.loads(out), "peak_mib": usage.ru_maxrss / 1024}   # ru_maxrss in KiB on Linux


def rss_mib() -> float:
    """This process's resident set now, MiB."""
    line = next(x for x in Path("/proc/self/status").read_text().splitlines() if x.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


def frame_of(rows: int):
    from compensation.synthetic import model4_run
    return model4_run(seed=0, duration_s=float(rows), quantized=False)   # long_csv.py's data


def build(workdir: Path, rows: int) -> dict:
    """The stack of the frame's model (4) fit, as raw float64 files and its shape in stack.json."""

    import compensation as comp
    from compensation.stack import stacked
    from compensation.streamed_inputs import FrameBlocks
    start = time.perf_counter()
    stack, files = stacked([FrameBlocks(frame_of(rows))], comp.MODELS["4"], comp.Processing(), workdir)
    stack.fixed[:].tofile(workdir / "fixed.f64")
    stack.uptime_s[:].tofile(workdir / "uptime_s.f64")
    stack.target[:].tofile(workdir / "target.f64")
    for f in files:
        f.close()
    (workdir / "stack.json").write_text(json.dumps({
        "columns": stack.fixed.shape[1], "warm_col": stack.warm_col, "block_rows": stack.block_rows,
        "run_rows": [[r.start, r.stop] for r in stack.run_rows], "run_spans_s": stack.run_spans_s}))
    return {"columns": stack.fixed.shape[1], "wall_s": time.perf_counter() - start}


def stack_of(workdir: Path, on_disk: bool):
    """The built stack, its columns in RowsFile / RowFile (copied by blocks) or numpy arrays."""
    import numpy as np

    from compensation.row_file import RowFile, RowsFile
    from compensation.stack import Stack
    shape = json.loads((workdir / "stack.json").read_text())
    columns = shape["columns"]

    def load(name: str, width: int):
        path = workdir / f"{name}.f64"
        if not on_disk:
            values = np.fromfile(path)
            return values.reshape(-1, width) if width > 1 else values
        rows_file = RowsFile(workdir, width) if width > 1 else RowFile(workdir)
        with open(path, "rb") as f:
            while len(block := np.fromfile(f, count=COPY_ROWS * width)):
                rows_file.append(block.reshape(-1, width) if width > 1 else block)
        return rows_file

    return Stack(load("fixed", columns), shape["warm_col"], load("uptime_s", 1), load("target", 1),
                 None, 0, shape["block_rows"], tuple(slice(a, b) for a, b in shape["run_rows"]),
                 tuple(shape["run_spans_s"]))


def fitted(mode: str, workdir: Path, rows: int) -> dict:
    """Wall time of the fit in this process (the frame's path includes its stacking) and its result."""
    import compensation as comp
    fit_module = importlib.import_module("compensation.fit")
    data = frame_of(rows) if mode == "frame" else stack_of(workdir, on_disk=mode == "disk")
    before = rss_mib()
    start = time.perf_counter()
    result = (comp.fit(data, "4") if mode == "frame"
              else fit_module.fit_stack(data, comp.MODELS["4"], comp.Processing()))
    return {"wall_s": time.perf_counter() - start, "rss_before_mib": before,
            "warmup": f"{result.warmup.form} tau {result.warmup.tau_s:.3f} s", "k1": result.coefficients[0].value}


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("build", "disk", "memory", "frame"):
        import warnings
        warnings.simplefilter("ignore")   # the long run's CollinearityWarning, as bench_fit.py shows it
        mode, workdir, rows = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
        print(json.dumps(build(workdir, rows) if mode == "build" else fitted(mode, workdir, rows)))
    else:
        main(int(float(sys.argv[1])) if len(sys.argv) > 1 else ROWS)
