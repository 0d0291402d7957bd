"""A run's residuals under a fit, read block by block and kept on disk: what the report's analysis
and `bench apply` measure of a run, in memory bounded whatever its length.

The raw (rate - Omega_0) and compensated (rate - Omega_0 - B_TC) residuals of the valid rows are
low-passed in groups filtered apart (the report: the window and the rows outside it, so excluded
data never leaks into the window; `bench apply`: all valid rows as one), and measured in windows:
every valid row (its Allan deviation), the window, and each segment. The results equal the
in-memory functions' on the whole run (compensation.evaluate, inputs.filtered, allan.oadev):
filtered values bit for bit where Omega_0 is given (a per-segment Omega_0 is a blockwise mean, equal
to rounding), Allan deviations and metrics to rounding (tests/test_streamed_residuals.py).
"""

import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from compensation.allan import AllanDeviation
from compensation.apply import compensated_table
from compensation.evaluate import Comparison, RunEvaluation
from compensation.filters import LowPass
from compensation.fit import Fit
from compensation.inputs import Processing, omega0_of, segments, valid_rows
from compensation.load import LoadWarning
from compensation.row_file import RowFile
from compensation.streamed_inputs import BLOCK_ROWS, FilteredInputs, RowSurvey, column, nominal_step
from compensation.streamed_lowpass import FilteredSignal, StreamedLowPass
from compensation.streamed_window import StreamedWindow
from compensation.time_steps import TimeSteps

SIDES = ("raw", "compensated")
EVERY, WINDOW = "every", "window"   # windows besides the segments' (keys of Residual.windows)
OUTSIDE_GROUP, WINDOW_GROUP = 0, 1  # valid rows filtered apart: outside the window, and in it


BiasOf = Callable[[pd.DataFrame, int], np.ndarray]   # B_TC of a block of the run's rows from a row, deg/h


def bias_of(fit: Fit | None, inputs: FilteredInputs | None) -> BiasOf:
    """B_TC of any block from the run's filtered model inputs (zero without a fit): computed where it
    is used rather than kept, as it costs about what reading it back would."""
    if fit is None:
        return lambda block, start: np.zeros(len(block))
    return lambda block, start: fit.bias_tc_of(inputs.of(block, start))


def segment_means(blocks: Iterable[pd.DataFrame], bias: BiasOf) -> dict[str, dict[int, float]]:
    """Per side the segment means of the valid rows' rate and rate - B_TC that `omega0_of` reads when
    Omega_0 is estimated per segment."""
    sums: dict[str, dict[int, list[float]]] = {side: {} for side in SIDES}
    start = 0
    for block in blocks:
        b = bias(block, start)
        start += len(block)
        rate, mask, seg = column(block, "rate_dph"), valid_rows(block), segments(block)
        for side, values in zip(SIDES, (rate, rate - b), strict=True):
            _sum_by_segment(sums[side], values[mask], seg[mask])
    return {side: {label: total / count for label, (total, count) in by_segment.items()}
            for side, by_segment in sums.items()}


def _sum_by_segment(totals: dict[int, list[float]], values: np.ndarray, seg: np.ndarray) -> None:
    """Add `values` to the [sum, count] of their segment numbers `seg`."""
    for label in np.unique(seg):
        use = seg == label
        total = totals.setdefault(int(label), [0.0, 0])
        total[0] += float(values[use].sum())
        total[1] += int(use.sum())


class Residual:
    """One residual (raw or compensated) of a run's valid rows: a low-pass per group of rows filtered
    apart, and its metric windows (EVERY valid row, the WINDOW when asked, each segment)."""

    def __init__(self, lowpass: LowPass, group_dt_s: dict[int, float], dt_s: float, workdir: Path,
                 measured: bool, whole: bool):
        """`whole`: the window is every valid row (one window serves both)."""
        self._workdir, self._dt_s, self._measured, self._whole = workdir, dt_s, measured, whole
        self._lowpasses = {g: StreamedLowPass(lowpass, step, workdir) for g, step in group_dt_s.items()}
        self.windows: dict = {}
        if measured:
            self.windows[WINDOW] = self._window()
            self.windows[EVERY] = self.windows[WINDOW] if whole else self._window()
        self.signals: dict[int, FilteredSignal] = {}

    def _window(self) -> StreamedWindow:
        return StreamedWindow(self._workdir, self._dt_s)

    def add(self, time_s: np.ndarray, residual: np.ndarray, seg: np.ndarray, group: np.ndarray) -> None:
        """The next valid rows: their residual, segment number and group (which low-pass; the window's
        rows are group WINDOW_GROUP)."""
        for g, lowpass in self._lowpasses.items():
            rows = group == g
            lowpass.feed(time_s[rows], residual[rows])
        if not self._measured:
            return
        if not self._whole:
            self.windows[EVERY].add(residual)
        self.windows[WINDOW].add(residual[group == WINDOW_GROUP])
        for label in _in_order(seg):
            if label >= 0:
                if label not in self.windows:
                    self.windows[label] = self._window()
                self.windows[label].add(residual[seg == label])

    def finish(self) -> None:
        """Close the low-passes: their filtered values become readable (`signals`)."""
        self.signals = {g: lowpass.finish() for g, lowpass in self._lowpasses.items()}

    def add_filtered(self, rows: "FilteredRows", values: np.ndarray) -> None:
        """Filtered values of the next valid rows of one segment into the windows (drift peak-to-peak)."""
        if rows.in_window:
            self.windows[WINDOW].add_filtered(values)
        if rows.segment >= 0:
            self.windows[rows.segment].add_filtered(values)

    def close(self) -> None:
        for lowpass in self._lowpasses.values():
            lowpass.close()
        for signal in self.signals.values():
            signal.close()
        for window in self.windows.values():
            window.close()


@dataclass(frozen=True)
class FilteredRows:
    """Consecutive valid rows of one segment of a run with both residuals low-passed, deg/h."""

    time_s: np.ndarray
    raw: np.ndarray | None   # None: not measured (RunResiduals(measured=False))
    compensated: np.ndarray
    segment: int        # their segment number (NO_SEGMENT: outside segments)
    in_window: bool


class RunResiduals:
    """One run's residuals under `fit` (None: raw only), on disk while open: the window's, each
    segment's and every valid row's metrics, Omega_0 and coverage per segment, and the filtered rows
    read back in blocks (`filtered()`) for figures.

    `blocks`: the run's row blocks, re-iterable (read three times, two without a fit, one more when
    Omega_0 is estimated per segment). `excluded`:
    segment labels left out of the window (the report), filtered apart from it; None: the window is
    every valid row, in or out of a segment (`bench apply`'s whole run). `write`: given each block's
    output rows (compensation.apply.compensated_table) as they are made. `measured=False`: the
    compensated residual's filtered rows only, no metric windows and no raw side (`raw` is None in
    `filtered()`: the report's model comparison reads a drift and a trace)."""

    def __init__(self, blocks: Iterable[pd.DataFrame], fit: Fit | None, processing: Processing,
                 excluded: tuple[str, ...] | None = (), *, name: str = "", measured: bool = True,
                 write: Callable[[pd.DataFrame], None] | None = None):
        self.name = name
        self._tmp = tempfile.TemporaryDirectory(prefix="gyrobench-residuals-")
        workdir = Path(self._tmp.name)
        self._files: list = []
        try:
            shape = _Survey(blocks, excluded, fit.processing if fit is not None else None)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LoadWarning)   # the survey's pass said them once
                self._measure(blocks, fit, processing, shape, workdir, measured, write)
        except BaseException:
            self.close()
            raise

    def _measure(self, blocks, fit, processing, shape, workdir, measured, write) -> None:
        self.labels, self.valid_rows = shape.labels, shape.valid.rows
        self.dt_s = nominal_step(shape.valid.median(positive_only=True))
        self.row_dt_s = shape.every.shape().dt_s   # of every row, valid or not
        self.rate_hz = 1.0 / self.dt_s
        self.segment_starts_s = shape.starts_by_label()
        self.valid_s_by_segment = shape.valid_s_by_label(self.rate_hz)
        self.valid_span_s = shape.valid_span_s
        inputs = (self._file(FilteredInputs(blocks, fit.processing, self.row_dt_s, workdir))
                  if fit is not None else None)
        bias = bias_of(fit, inputs)
        means = (segment_means(blocks, bias) if processing.omega0 == "segment"
                 else {side: {} for side in SIDES})
        group_dt = {g: nominal_step(steps.median(positive_only=True))
                    for g, steps in shape.groups.items() if steps.rows > 1}
        self._sides = {side: self._file(Residual(processing.lowpass, group_dt, self.dt_s, workdir, measured,
                                                 whole=shape.whole)) for side in (SIDES if measured else SIDES[1:])}
        self._time = self._file(RowFile(workdir, "time-"))
        self._runs: list[list[int]] = []   # [valid row, group, group row, rows, segment] of consecutive rows
        self._group_rows = {OUTSIDE_GROUP: 0, WINDOW_GROUP: 0}
        omega0 = _residual_pass(blocks, processing, bias, means, shape, self, write)
        if inputs is not None:
            inputs.close()   # read by now: their files need not wait for close()
        # NaN where a segment's valid rows have no Omega_0 (as nanmean of none)
        self.omega0_by_segment = {label: omega0[n][0] / omega0[n][1] if n in omega0 else np.nan
                                  for n, label in self.labels.items() if shape.valid_counts.get(n)}
        for side in self._sides.values():
            side.finish()
        self.evaluation = self._evaluation(shape) if measured else None

    def _file(self, f):
        self._files.append(f)
        return f

    def add(self, time_s: np.ndarray, residuals: dict[str, np.ndarray], seg: np.ndarray, group: np.ndarray) -> None:
        """The next valid rows (from the residual pass)."""
        for side, residual in self._sides.items():
            residual.add(time_s, residuals[side], seg, group)
        valid_row = len(self._time)
        self._time.append(time_s)
        if not len(seg):
            return
        edges = np.concatenate(([0], np.flatnonzero((seg[1:] != seg[:-1]) | (group[1:] != group[:-1])) + 1,
                                [len(seg)]))
        for a, b in zip(edges[:-1].tolist(), edges[1:].tolist(), strict=True):
            g, label = int(group[a]), int(seg[a])
            last = self._runs[-1] if self._runs else None
            if last is not None and last[1] == g and last[4] == label:
                last[3] += b - a
            else:
                self._runs.append([valid_row + a, g, self._group_rows[g], b - a, label])
            self._group_rows[g] += b - a

    def filtered(self, rows: int | None = None) -> Iterator[FilteredRows]:
        """The valid rows in order, both residuals low-passed (each group on its own), in blocks of at
        most `rows` (BLOCK_ROWS), each within one segment."""
        rows = rows or BLOCK_ROWS
        signals = {side: residual.signals for side, residual in self._sides.items()}
        for start, group, group_start, count, label in self._runs:
            for a in range(0, count, rows):
                n = min(rows, count - a)
                values = {side: (signal[group].read(group_start + a, group_start + a + n)
                                 if group in signal else np.full(n, np.nan)) for side, signal in signals.items()}
                yield FilteredRows(self._time.read(start + a, start + a + n), values.get("raw"), values["compensated"],
                                   label, group == WINDOW_GROUP)

    def allan(self, side: str) -> AllanDeviation:
        """The overlapping Allan deviation of every valid row's residual (`side`: raw or compensated)."""
        return self._allan[side]

    def _evaluation(self, shape: "_Survey") -> RunEvaluation:
        for rows in self.filtered():
            for side, values in (("raw", rows.raw), ("compensated", rows.compensated)):
                self._sides[side].add_filtered(rows, values)
        metrics: dict[str, dict] = {}
        for side in SIDES:
            windows = self._sides[side].windows
            metrics[side] = {key: w.metrics() for key, w in windows.items() if key != EVERY}
        self._allan = {side: self._sides[side].windows[EVERY].allan() for side in SIDES}

        def compare(key, title: str) -> Comparison:
            return Comparison(title, metrics["raw"][key], metrics["compensated"][key])

        numbers = [key for key in self._sides["raw"].windows if key not in (EVERY, WINDOW)]
        per_segment = tuple(compare(s, self.labels.get(int(s), str(s))) for s in numbers)
        left_out = [label for n, label in self.labels.items() if n in shape.left_out and shape.valid_counts.get(n)]
        whole = compare(WINDOW, "whole run" + "".join(f" less {s}" for s in left_out))
        return RunEvaluation(self.name, whole, per_segment)

    def close(self) -> None:
        for f in self._files:
            f.close()
        self._tmp.cleanup()

    def __enter__(self) -> "RunResiduals":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _residual_pass(blocks: Iterable[pd.DataFrame], processing: Processing, bias_of: BiasOf, means: dict,
                   shape: "_Survey", out: RunResiduals,
                   write: Callable[[pd.DataFrame], None] | None) -> dict[int, list[float]]:
    """Both residuals of every valid row into `out`, every row's output to `write`; returns per
    segment number the [sum, count] of the compensated side's finite Omega_0 over its valid rows."""
    omega0: dict[int, list[float]] = {}
    start = 0
    for block in blocks:
        bias = bias_of(block, start)
        start += len(block)
        rate, mask, seg = column(block, "rate_dph"), valid_rows(block), segments(block)
        comp_reference = omega0_of(block, processing, means["compensated"])
        if write is not None:
            write(compensated_table(block, comp_reference, bias))
        residuals = {"raw": (rate - omega0_of(block, processing, means["raw"]))[mask],
                     "compensated": (rate - comp_reference - bias)[mask]}
        seg, comp_reference = seg[mask], comp_reference[mask]
        known = np.isfinite(comp_reference)
        _sum_by_segment(omega0, comp_reference[known], seg[known])
        group = np.where(shape.in_window(seg), WINDOW_GROUP, OUTSIDE_GROUP)
        out.add(column(block, "time_s")[mask], residuals, seg, group)
    return omega0


def _in_order(seg: np.ndarray) -> list[int]:
    """The segment numbers of `seg` in the order they first appear."""
    labels, first = np.unique(seg, return_index=True)
    return labels[np.argsort(first)].tolist()


class _Survey:
    """The first pass: the time steps of every row and of the valid rows (all, and per group filtered
    apart), each segment's first time stamp and valid rows, the valid rows' time span and the run's
    segment names; the temperatures the fit needs (`inputs`) are checked here, before any file."""

    def __init__(self, blocks: Iterable[pd.DataFrame], excluded: tuple[str, ...] | None,
                 inputs: Processing | None):
        self.whole = excluded is None
        self.every, self.valid = RowSurvey(inputs), TimeSteps()
        self.groups = {OUTSIDE_GROUP: TimeSteps(), WINDOW_GROUP: TimeSteps()}
        self.labels: dict[int, str] = {}
        self._starts: dict[int, float] = {}
        self.valid_counts: dict[int, int] = {}
        first, last = np.inf, -np.inf
        self.left_out = np.zeros(0, dtype=np.int64)
        for number, block in enumerate(blocks):
            time_s = self.every.add(block)
            if number == 0:
                self.labels = {int(k): str(v) for k, v in block.attrs.get("segment_labels", {}).items()}
                self.left_out = np.array([n for n, label in self.labels.items() if label in (excluded or ())],
                                         dtype=np.int64)
            seg, mask = segments(block), valid_rows(block)
            for label in np.unique(seg):
                if label not in self._starts:
                    self._starts[int(label)] = float(time_s[np.argmax(seg == label)])
            valid_time, valid_seg = time_s[mask], seg[mask]
            self.valid.add(valid_time)
            in_window = self.in_window(valid_seg)
            self.groups[WINDOW_GROUP].add(valid_time[in_window])
            self.groups[OUTSIDE_GROUP].add(valid_time[~in_window])
            labels, counts = np.unique(valid_seg, return_counts=True)
            for label, count in zip(labels.tolist(), counts.tolist(), strict=True):
                self.valid_counts[label] = self.valid_counts.get(label, 0) + count
            if len(valid_time):
                first, last = min(first, float(valid_time.min())), max(last, float(valid_time.max()))
        self.valid_span_s = (first, last) if np.isfinite(first) else (np.nan, np.nan)

    def in_window(self, seg: np.ndarray) -> np.ndarray:
        """Per valid row of segment numbers `seg`: in the window."""
        if self.whole:
            return np.ones(len(seg), dtype=bool)
        return (seg >= 0) & ~np.isin(seg, self.left_out)

    def starts_by_label(self) -> dict[str, float]:
        """Segment label -> first time stamp (the last segment of a label where a resume split it)."""
        return {label: self._starts[n] for n, label in self.labels.items() if n in self._starts}

    def valid_s_by_label(self, rate_hz: float) -> dict[str, float]:
        """Segment label -> valid seconds (every piece of a segment a resume split)."""
        out: dict[str, float] = {}
        for n, label in self.labels.items():
            out[label] = out.get(label, 0.0) + self.valid_counts.get(n, 0) / rate_hz
        return out
