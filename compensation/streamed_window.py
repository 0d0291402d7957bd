"""A window's residual metrics (compensation.metrics) accumulated block by block, in bounded memory.

The window's residual goes to a file as it comes; the overlapping Allan deviation is then computed
from its phase written beside it and read back block by block (the same octave taus and sums as
`oadev` of the whole residual), the 100 s averages are kept (one value per 100 s of data) and the
filtered residual's peak-to-peak is a running minimum and maximum. Only the phase's mean removal
differs from the in-memory path (a blockwise sum instead of numpy's pairwise one): a rounding-level
difference in the Allan values.
"""

import os
from pathlib import Path

import numpy as np

from compensation.allan import phase_oadev
from compensation.metrics import NO_METRICS, ResidualMetrics, averaging_rows, stability_of_means, window_metrics

_BYTES = np.dtype(np.float64).itemsize
_READ_ROWS = 1 << 18   # rows per read when the residual is integrated to phase


class DiskArray:
    """A float64 file that slices like an array (os.pread: no mapped pages resident in memory)."""

    def __init__(self, path: Path, rows: int):
        self._fd = os.open(path, os.O_RDONLY)
        self._rows = rows

    def __len__(self) -> int:
        return self._rows

    def __getitem__(self, rows: slice) -> np.ndarray:
        start, stop, _ = rows.indices(self._rows)
        data = os.pread(self._fd, max(stop - start, 0) * _BYTES, start * _BYTES)
        return np.frombuffer(data, dtype=np.float64)

    def close(self) -> None:
        os.close(self._fd)


class StreamedWindow:
    """One window (a whole run or a segment) of one residual (raw or compensated)."""

    def __init__(self, path: Path, dt_s: float):
        self._path = path
        self._file = open(path, "wb")
        self._dt_s = dt_s
        self._per = averaging_rows(dt_s)
        self._pending = np.zeros(0)     # rows of an unfinished 100 s average
        self._means: list[np.ndarray] = []
        self._rows = 0
        self._total = 0.0
        self._low = np.inf
        self._high = -np.inf

    def add(self, residual: np.ndarray) -> None:
        """The window's next residual rows (deg/h, unfiltered)."""
        residual.astype(np.float64, copy=False).tofile(self._file)
        self._rows += len(residual)
        self._total += float(residual.sum())
        rows = np.concatenate((self._pending, residual))
        n = len(rows) // self._per
        self._means.append(rows[: n * self._per].reshape(n, self._per).mean(axis=1))
        self._pending = rows[n * self._per:]

    def add_filtered(self, filtered: np.ndarray) -> None:
        """The window's next low-pass-filtered residual rows (for the drift's peak-to-peak)."""
        if len(filtered):
            self._low = np.minimum(self._low, filtered.min())
            self._high = np.maximum(self._high, filtered.max())

    def metrics(self) -> ResidualMetrics:
        """The window's metrics, as residual_metrics gives them for the whole residual at once."""
        self._file.close()
        if self._rows == 0:
            return NO_METRICS
        phase_path = self._path.with_suffix(".phase")
        self._write_phase(phase_path)
        phase = DiskArray(phase_path, self._rows + 1)
        try:
            ad = phase_oadev(phase, 1.0 / self._dt_s)
        finally:
            phase.close()
            phase_path.unlink()
            self._path.unlink()
        return window_metrics(float(self._high - self._low), stability_of_means(np.concatenate(self._means)),
                              ad, self._rows * self._dt_s)

    def _write_phase(self, path: Path) -> None:
        """x[0] = 0, x[k] = sum(y[:k] - mean): the residual integrated, read and written in blocks."""
        mean = self._total / self._rows
        residual = DiskArray(self._path, self._rows)
        try:
            with open(path, "wb") as out:
                np.zeros(1).tofile(out)
                carry = 0.0
                for start in range(0, self._rows, _READ_ROWS):
                    x = np.cumsum(np.concatenate(([carry], residual[start:start + _READ_ROWS] - mean)))[1:]
                    x.tofile(out)
                    carry = float(x[-1])
        finally:
            residual.close()
