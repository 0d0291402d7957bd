"""The fit of runs too long to hold: their stacked rows are built block by block onto disk, and
compensation.fit's numerics read them back by blocks, so a fit over weeks of data holds a few
blocks and per-block sums, not the runs.

The stack equals the in-memory fit's (`compensation.fit._stack`) bit for bit: the model inputs'
low-passes are compensation.streamed_lowpass's, equal to `model_inputs`; the rows are made by the
same `stack_rows`. So the fit equals `fit()` on the same data (tests/test_streamed_fit.py).
"""

import tempfile
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from compensation.fit import Fit, _Stack, fit_stack, stack_rows, warm_column
from compensation.inputs import Processing, segments, valid_rows
from compensation.load import LoadWarning
from compensation.models import MODELS, Model
from compensation.row_file import RowFile, RowsFile
from compensation.streamed_inputs import FilteredInputs, survey


def fit_blocks(runs: list[Iterable[pd.DataFrame]], model: str = "4", processing: Processing = Processing()) -> Fit:
    """`compensation.fit` of runs each read as re-iterable row blocks (CsvBlocks, FrameBlocks):
    three passes over each run, then the fit's passes over the stack on disk."""
    spec = MODELS[model]
    with tempfile.TemporaryDirectory(prefix="gyrobench-fit-") as tmp, threadpool_limits(1, user_api="blas"):
        stack, files = stacked(runs, spec, processing, Path(tmp))
        try:
            return fit_stack(stack, spec, processing)
        finally:
            for f in files:
                f.close()


def stacked(runs: list[Iterable[pd.DataFrame]], model: Model, processing: Processing,
            workdir: Path) -> tuple[_Stack, list[RowFile | RowsFile]]:
    """The fit's stack of `runs` on disk under `workdir`, and its files (the caller closes them)."""
    warm_col = warm_column(model)
    fixed = RowsFile(workdir, len(model.terms), "fixed-")
    uptime, target = RowFile(workdir, "uptime-"), RowFile(workdir, "target-")
    offset = RowFile(workdir, "offset-") if processing.omega0 == "segment" else None
    files = [f for f in (fixed, uptime, target, offset) if f is not None]
    offsets: dict[tuple[int, int], int] = {}   # (run, segment) -> its offset column, by first appearance
    run_rows, spans, steps, bad = [], [], [], 0
    try:
        for run, blocks in enumerate(runs):
            shape = survey(blocks, processing)
            first = len(target)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LoadWarning)   # the survey said them once
                with FilteredInputs(blocks, processing, shape.dt_s, workdir) as inputs:
                    start = 0
                    for block in blocks:
                        mask = valid_rows(block)
                        rows, y, t = stack_rows(model, processing, inputs.of(block, start), block, mask, warm_col)
                        bad += int((~np.isfinite(rows).all(axis=1)).sum())
                        fixed.append(rows)
                        target.append(y)
                        uptime.append(t)
                        if offset is not None:
                            offset.append(_offset_index(offsets, run, segments(block)[mask]))
                        start += len(block)
            run_rows.append(slice(first, len(target)))
            spans.append(shape.span_s)
            steps.append(shape.dt_s)
        if bad:
            raise ValueError(f"{bad} valid rows have non-finite model inputs")
    except BaseException:
        for f in files:
            f.close()
        raise
    block_rows = max(1, int(round(processing.lowpass.cutoff_period_s / min(steps))))
    return _Stack(fixed=fixed, warm_col=warm_col, uptime_s=uptime, target=target, offset=offset,
                  offsets=len(offsets), block_rows=block_rows, run_rows=tuple(run_rows),
                  run_spans_s=tuple(spans)), files


def _offset_index(offsets: dict[tuple[int, int], int], run: int, seg: np.ndarray) -> np.ndarray:
    """Each row's per-segment offset column, numbering new (run, segment) pairs as they first appear."""
    labels, first, inverse = np.unique(seg, return_index=True, return_inverse=True)
    for label in labels[np.argsort(first, kind="stable")]:
        offsets.setdefault((run, int(label)), len(offsets))
    return np.array([offsets[(run, int(s))] for s in labels], dtype=np.float64)[inverse]
