"""A window's residual metrics (compensation.metrics) accumulated block by block, in bounded memory.

The window's residual goes to a file as it comes; the overlapping Allan deviation is then computed
from its phase written beside it and read back block by block (the same octave taus and sums as
`oadev` of the whole residual), the 100 s averages are kept (one value per 100 s of data) and the
filtered residual's peak-to-peak is a running minimum and maximum. Only the phase's mean removal
differs from the in-memory path (a blockwise sum instead of numpy's pairwise one): a rounding-level
difference in the Allan values.
"""

from pathlib import Path

import numpy as np

from compensation.allan import AllanDeviation, phase_oadev
from compensation.metrics import NO_METRICS, ResidualMetrics, averaging_rows, stability_of_means, window_metrics
from compensation.row_file import CHUNK_ROWS, RowFile


class PeakToPeak:
    """np.ptp of values given block by block: a NaN among them makes it NaN, as np.ptp; NaN for none."""

    def __init__(self) -> None:
        self._low, self._high, self.rows = np.inf, -np.inf, 0

    def add(self, values: np.ndarray) -> None:
        if len(values):
            self._low = np.minimum(self._low, values.min())
            self._high = np.maximum(self._high, values.max())
            self.rows += len(values)

    @property
    def value(self) -> float:
        return float(self._high - self._low) if self.rows else float("nan")


class StreamedWindow:
    """One window (a whole run or a segment) of one residual (raw or compensated)."""

    def __init__(self, workdir: Path, dt_s: float):
        self._workdir = workdir
        self._residual = RowFile(workdir, "residual-")
        self._dt_s = dt_s
        self._per = averaging_rows(dt_s)
        self._pending = np.zeros(0)     # rows of an unfinished 100 s average
        self._means: list[np.ndarray] = []
        self._total = 0.0
        self.drift = PeakToPeak()
        self._allan: AllanDeviation | None = None

    def add(self, residual: np.ndarray) -> None:
        """The window's next residual rows (deg/h, unfiltered)."""
        self._residual.append(residual)
        self._total += float(residual.sum())
        rows = np.concatenate((self._pending, residual))
        n = len(rows) // self._per
        self._means.append(rows[: n * self._per].reshape(n, self._per).mean(axis=1))
        self._pending = rows[n * self._per:]

    def add_filtered(self, filtered: np.ndarray) -> None:
        """The window's next low-pass-filtered residual rows (for the drift's peak-to-peak)."""
        self.drift.add(filtered)

    def metrics(self) -> ResidualMetrics:
        """The window's metrics, as residual_metrics gives them for the whole residual at once."""
        rows = len(self._residual)
        if rows == 0:
            return NO_METRICS
        return window_metrics(self.drift.value, stability_of_means(np.concatenate(self._means)),
                              self.allan(), rows * self._dt_s)

    def allan(self) -> AllanDeviation:
        """The overlapping Allan deviation of the window's residual, as `oadev` of it whole, made once:
        the residual's file is removed after."""
        if self._allan is None:
            try:
                phase = self._phase()
                try:
                    self._allan = phase_oadev(phase, 1.0 / self._dt_s)
                finally:
                    phase.close()
            finally:
                self._residual.close()
        return self._allan

    def close(self) -> None:
        """Remove the residual's file (a window measured or given up)."""
        self._residual.close()

    def _phase(self) -> RowFile:
        """x[0] = 0, x[k] = sum(y[:k] - mean): the residual integrated, read and written in chunks."""
        rows = len(self._residual)
        mean = self._total / rows
        phase = RowFile(self._workdir, "phase-")
        phase.append(np.zeros(1))
        carry = 0.0
        for start in range(0, rows, CHUNK_ROWS):
            x = np.cumsum(np.concatenate(([carry], self._residual.read(start, min(start + CHUNK_ROWS, rows)) - mean)))
            phase.append(x[1:])
            carry = float(x[-1])
        return phase
