"""`apply` and `evaluate_run` of one run read block by block: memory bounded whatever its length.

A run too long to hold (weeks at 1 Hz, days at 10 Hz) is read in row blocks, four times over:
1. its time steps (the nominal step of all rows and of the valid rows, as `sample_interval` takes
   them; a CSV's checks run here, so bad input is refused before anything is written);
2. the temperatures, into zero-phase low-passes kept on disk (compensation.streamed_lowpass);
3. B_TC per row onto disk, and the per-segment sums an Omega_0 estimated per segment needs;
4. the output rows, written as they are made, and the residuals into the metric windows.
The results equal the in-memory `apply` and `evaluate_run` (tests/test_streamed_apply.py): B_TC bit
for bit unless a block leaves a one-row remainder of models.EVAL_ROWS (a one-row product rounds
apart, ~4e-16 deg/h; the default blocks are multiples), a per-segment Omega_0 to rounding, metrics
to 1e-9 (the phase's mean is summed blockwise).
"""

import tempfile
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from compensation.apply import compensated_table
from compensation.evaluate import Comparison, RunEvaluation
from compensation.fit import Fit
from compensation.inputs import Processing, segments, valid_rows
from compensation.load import LoadWarning
from compensation.row_file import RowFile
from compensation.streamed_inputs import BLOCK_ROWS, FilteredInputs, RunShape, column, nominal_step, survey
from compensation.streamed_lowpass import StreamedLowPass
from compensation.streamed_window import StreamedWindow


def apply_streamed(fit: Fit, blocks: Iterable[pd.DataFrame], write: Callable[[pd.DataFrame], None],
                   name: str) -> RunEvaluation:
    """Write the compensated rows of the run `blocks` yields (re-iterable) through `write`, block by
    block, and return the run's raw vs compensated metrics."""
    processing = fit.processing
    with tempfile.TemporaryDirectory(prefix="gyrobench-apply-") as tmp:
        workdir = Path(tmp)
        shape = survey(blocks, processing)
        nominal_step(shape.valid_dt_s)   # the residuals' filters need it: refused before a row is written
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LoadWarning)   # the survey said them once
            bias_tc = RowFile(workdir, "bias_tc-")
            with FilteredInputs(blocks, processing, shape.dt_s, workdir) as inputs:
                sums = _bias_tc(blocks, fit, inputs, bias_tc)
            try:
                return _write_and_measure(blocks, processing, shape, bias_tc, sums, write, workdir, name)
            finally:
                bias_tc.close()


def _bias_tc(blocks: Iterable[pd.DataFrame], fit: Fit, inputs: FilteredInputs,
             bias_tc: RowFile) -> dict[str, dict[int, list[float]]]:
    """B_TC of every row into `bias_tc`; with Omega_0 estimated per segment, per segment label the
    [sum, count] of the valid rows' rate and rate - B_TC (empty when Omega_0 is given)."""
    sums: dict[str, dict[int, list[float]]] = {"raw": {}, "compensated": {}}
    per_segment = fit.processing.omega0 == "segment"
    start = 0
    for block in blocks:
        bias = fit.bias_tc_of(inputs.of(block, start))
        bias_tc.append(bias)
        start += len(block)
        if not per_segment:
            continue
        rate, mask, seg = column(block, "rate_dph"), valid_rows(block), segments(block)
        for side, values in (("raw", rate), ("compensated", rate - bias)):
            for label in np.unique(seg[mask]):
                use = mask & (seg == label)
                total = sums[side].setdefault(int(label), [0.0, 0])
                total[0] += float(values[use].sum())
                total[1] += int(use.sum())
    return sums


def _reference(block: pd.DataFrame, processing: Processing, side_sums: dict[int, list[float]]) -> np.ndarray:
    """Omega_0 per row (compensation.inputs.omega0), from the column or the per-segment means."""
    if processing.omega0 == "given":
        if "omega0_dph" not in block:
            raise ValueError("the data has no omega0_dph column (no table angles or reference rate); "
                             "use omega0 estimated per segment (--omega0 segment)")
        return column(block, "omega0_dph")
    means = {label: total / count for label, (total, count) in side_sums.items() if count}
    labels, row_label = np.unique(segments(block), return_inverse=True)
    return np.array([means.get(int(s), np.nan) for s in labels], dtype=np.float64)[row_label]


class _Side:
    """One residual (raw or compensated) of a run: its low-pass over the valid rows and its windows."""

    def __init__(self, key: str, shape: RunShape, processing: Processing, workdir: Path):
        self._key, self._workdir, self._dt_s = key, workdir, shape.valid_dt_s
        self.lowpass = StreamedLowPass(processing.lowpass, shape.valid_dt_s, workdir)
        self.windows: dict[int | None, StreamedWindow] = {None: self._window()}

    def _window(self) -> StreamedWindow:
        return StreamedWindow(self._workdir, self._dt_s)

    def add(self, time_s: np.ndarray, residual: np.ndarray, seg: np.ndarray) -> None:
        self.lowpass.feed(time_s, residual)
        self.windows[None].add(residual)
        for label in dict.fromkeys(seg.tolist()):
            if label >= 0:
                if label not in self.windows:
                    self.windows[label] = self._window()
                self.windows[label].add(residual[seg == label])

    def add_filtered(self, runs: list[tuple[int, int, int]]) -> None:
        """The filtered residual into each window: `runs` are (start, stop, segment) of valid rows."""
        filtered = self.lowpass.finish()
        try:
            for start, stop, label in runs:
                for a in range(start, stop, BLOCK_ROWS):
                    values = filtered.read(a, min(a + BLOCK_ROWS, stop))
                    self.windows[None].add_filtered(values)
                    if label >= 0:
                        self.windows[label].add_filtered(values)
        finally:
            filtered.close()


def _write_and_measure(blocks: Iterable[pd.DataFrame], processing: Processing, shape: RunShape, bias_tc: RowFile,
                       sums: dict, write: Callable[[pd.DataFrame], None], workdir: Path, name: str) -> RunEvaluation:
    sides = {key: _Side(key, shape, processing, workdir) for key in ("raw", "compensated")}
    runs: list[tuple[int, int, int]] = []   # valid rows by segment, run-length coded
    start = valid_start = 0
    for block in blocks:
        stop = start + len(block)
        bias = bias_tc[start:stop]
        reference = _reference(block, processing, sums["compensated"])
        write(compensated_table(block, reference, bias))
        rate, mask, seg = column(block, "rate_dph"), valid_rows(block), segments(block)
        raw = rate - _reference(block, processing, sums["raw"])
        residuals = {"raw": raw[mask], "compensated": (rate - reference - bias)[mask]}
        time_s, seg = column(block, "time_s")[mask], seg[mask]
        for key, side in sides.items():
            side.add(time_s, residuals[key], seg)
        _extend_runs(runs, valid_start, seg)
        start, valid_start = stop, valid_start + len(seg)
    for side in sides.values():
        side.add_filtered(runs)
    metrics = {key: {label: w.metrics() for label, w in side.windows.items()} for key, side in sides.items()}

    def compare(label: int | None, title: str) -> Comparison:
        return Comparison(title, metrics["raw"][label], metrics["compensated"][label])

    per_segment = tuple(compare(s, str(shape.labels.get(int(s), s))) for s in sides["raw"].windows if s is not None)
    return RunEvaluation(name, compare(None, "whole run"), per_segment)


def _extend_runs(runs: list[tuple[int, int, int]], offset: int, seg: np.ndarray) -> None:
    """Append the valid rows' segment labels (starting at valid row `offset`) as runs of one label."""
    if len(seg) == 0:
        return
    edges = np.concatenate(([0], np.flatnonzero(seg[1:] != seg[:-1]) + 1, [len(seg)]))
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        label = int(seg[a])
        if runs and runs[-1][2] == label and runs[-1][1] == offset + a:
            runs[-1] = (runs[-1][0], offset + int(b), label)
        else:
            runs.append((offset + int(a), offset + int(b), label))
