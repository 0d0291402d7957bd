"""The fit's stack: every valid row of the runs fitted together, as the columns of the model's
terms (F(t)'s left for the warm-up search), the target and the uptime, with each run's extent.

It is built block by block onto disk: each run is read three times (its survey, its model inputs'
low-passes, its rows), so a run of weeks is never held, and compensation.fit reads the stack back by
row blocks. The low-passes are compensation.streamed_lowpass's, bit for bit `model_inputs`' over the
whole run, so the stack is the one a whole frame gives (tests/test_streamed_fit.py).
"""

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd

from compensation.inputs import Processing, omega0, segments, valid_rows
from compensation.load import LoadWarning
from compensation.models import Model, ModelInputs
from compensation.row_file import RowFile, RowsFile
from compensation.streamed_inputs import FilteredInputs, survey


class Rows(Protocol):
    """Rows that slice like an array, [a:b] giving an ndarray: a numpy array, or a column or rows on
    disk (compensation.row_file.RowFile, RowsFile), so a stack never has to be whole in memory."""

    def __len__(self) -> int: ...

    def __getitem__(self, rows: slice) -> np.ndarray: ...


Column = Rows   # one float64 value per row


@dataclass(frozen=True)
class Stack:
    """Per-run design pieces stacked once; only the F(t) column changes during the tau search. Every
    pass of the fit reads them by row blocks, so they may live on disk."""

    fixed: Rows              # rows x len(model.terms): every term's column, F(t)'s left zero
    warm_col: int | None
    uptime_s: Column         # not clipped at 0 (F(t) clips it)
    target: Column
    offset: Column | None    # omega0 "segment": per row the index (float64) of its (run, segment) offset,
                             # 0 .. offsets - 1 in order of first appearance; else None
    offsets: int             # number of per-segment offset columns (0 when offset is None)
    block_rows: int          # rows per block of the robust covariance (one low-pass cutoff period)
    run_rows: tuple[slice, ...]      # each run's rows, in order
    run_spans_s: tuple[float, ...]   # each run's time span (ptp of time_s over all its rows), s


def warm_column(model: Model) -> int | None:
    """Index of F(t)'s term in `model`, whose column the warm-up search fills; None without one."""
    names = [t.regressor for t in model.terms]
    return names.index("F(t)") if "F(t)" in names else None


def stack_rows(model: Model, processing: Processing, inputs: ModelInputs, frame: pd.DataFrame, mask: np.ndarray,
               warm_col: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stack's rows of `frame` (a run, or a block of one with its model `inputs`) on its `mask`:
    every term's column but F(t)'s (left zero; K0's too when the offsets are per segment), the target
    (rate - Omega_0 given, or the rate when Omega_0 is estimated per segment), the uptime."""
    rows = np.zeros((int(mask.sum()), len(model.terms)))
    for j, term in enumerate(model.terms):
        if j != warm_col and not (processing.omega0 == "segment" and term.regressor == "1"):
            rows[:, j] = term.feature(inputs, None)[mask]
    rate = frame["rate_dph"].to_numpy(dtype=np.float64)[mask]
    if processing.omega0 == "given":
        rate = rate - omega0(frame, processing, np.zeros(len(frame)))[mask]
    return rows, rate, inputs.uptime_s[mask]


def stacked(runs: list[Iterable[pd.DataFrame]], model: Model, processing: Processing,
            workdir: Path) -> tuple[Stack, list[RowFile | RowsFile]]:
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
            if iter(blocks) is blocks:   # a generator would be used up by the survey, its rows never stacked
                raise TypeError("a run given as row blocks must be re-iterable (CsvBlocks, FrameBlocks), "
                                "not a one-shot iterator")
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
    return Stack(fixed=fixed, warm_col=warm_col, uptime_s=uptime, target=target, offset=offset,
                  offsets=len(offsets), block_rows=block_rows, run_rows=tuple(run_rows),
                  run_spans_s=tuple(spans)), files


def _offset_index(offsets: dict[tuple[int, int], int], run: int, seg: np.ndarray) -> np.ndarray:
    """Each row's per-segment offset column, numbering new (run, segment) pairs as they first appear."""
    labels, first, inverse = np.unique(seg, return_index=True, return_inverse=True)
    for label in labels[np.argsort(first, kind="stable")]:
        offsets.setdefault((run, int(label)), len(offsets))
    return np.array([offsets[(run, int(s))] for s in labels], dtype=np.float64)[inverse]
