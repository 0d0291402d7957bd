"""The time steps of a sample stream seen block by block: the nominal step (median) and the gaps.

Streamed data cannot keep every step to take a median, but regularly sampled data has few distinct
steps (a 1 Hz CSV written to the microsecond has a handful), so each distinct step is kept once with
its count and first row: the median and the gap count are then exactly those of the whole column.
Time stamps with free jitter keep 32 bytes per distinct step (step, count, first row, the time
before it): memory then grows with the file, if below the data's own size (a reviewer: 36 MB held
for 4 M full-precision jittered stamps); stamps rounded to the microsecond stay at about 0.1 MB.
"""

import numpy as np


class TimeSteps:
    """Distinct steps of consecutive time stamps fed in order, with counts and first rows."""

    def __init__(self) -> None:
        self._steps = np.zeros(0)
        self._counts = np.zeros(0, dtype=np.int64)
        self._first = np.zeros(0, dtype=np.int64)   # index of the row that ends the step's first occurrence
        self._before = np.zeros(0)   # time stamp before the step's first occurrence (s)
        self._last_time: float | None = None
        self.rows = 0

    def add(self, time_s: np.ndarray) -> None:
        """The next rows' time stamps (s), continuing the previous block's."""
        time_s = np.asarray(time_s, dtype=np.float64)
        if len(time_s) == 0:
            return
        head = time_s if self._last_time is None else np.concatenate(([self._last_time], time_s))
        offset = self.rows + (1 if self._last_time is None else 0)
        self._last_time = float(time_s[-1])
        self.rows += len(time_s)
        step = np.diff(head)
        if len(step) == 0:
            return
        values, first, counts = np.unique(step, return_index=True, return_counts=True)
        merged = np.concatenate((self._steps, values))
        order = np.argsort(merged, kind="stable")   # earlier blocks first among equal steps
        merged = merged[order]
        rows = np.concatenate((self._first, first + offset))[order]
        before = np.concatenate((self._before, head[first]))[order]
        tally = np.concatenate((self._counts, counts))[order]
        starts = np.flatnonzero(np.concatenate(([True], merged[1:] != merged[:-1])))
        self._steps = merged[starts]
        # among equal steps the earlier block's entry comes first: its row is the first occurrence
        self._first = rows[starts]
        self._before = before[starts]
        self._counts = np.add.reduceat(tally, starts)

    @property
    def count(self) -> int:
        """Steps seen (rows - 1)."""
        return int(self._counts.sum())

    def median(self, positive_only: bool = False) -> float:
        """The median step, as numpy.median of the whole column of steps would give it; NaN when none."""
        keep = self._steps > 0 if positive_only else np.ones(len(self._steps), dtype=bool)
        steps, counts = self._steps[keep], self._counts[keep]
        n = int(counts.sum())
        if n == 0:
            return float("nan")
        cumulative = np.cumsum(counts)
        low = steps[np.searchsorted(cumulative, (n - 1) // 2, side="right")]
        high = steps[np.searchsorted(cumulative, n // 2, side="right")]
        return float(low) if n % 2 else float((low + high) / 2.0)

    def first_at_most(self, limit: float) -> tuple[int, int] | None:
        """(count, first row) of the steps <= limit (time not increasing); None when there is none."""
        return self._where(self._steps <= limit)

    def first_above(self, limit: float) -> tuple[int, int] | None:
        """(count, first row) of the steps > limit (gaps); None when there is none."""
        return self._where(self._steps > limit)

    def occurrence(self, row: int) -> tuple[float, float]:
        """(step, time stamp before it) in s of the step first seen ending at `row`, a row that
        first_above or first_at_most gave: the figures a message about that row quotes."""
        k = int(np.flatnonzero(self._first == row)[0])
        return float(self._steps[k]), float(self._before[k])

    def _where(self, mask: np.ndarray) -> tuple[int, int] | None:
        if not mask.any():
            return None
        return int(self._counts[mask].sum()), int(self._first[mask].min())


class ColumnSteps:
    """TimeSteps' answers from a time column held whole and given in one block: numpy's median and
    masks, no sort. For load_csv, which holds the column anyway: with jittered time stamps every
    step is distinct, and TimeSteps' sorts cost 0.7 s on 2.5 M rows against 0.04 s here."""

    def __init__(self) -> None:
        self._time = np.zeros(0)
        self._step = np.zeros(0)
        self.rows = 0

    def add(self, time_s: np.ndarray) -> None:
        """The whole column's time stamps (s), once."""
        if self.rows:
            raise ValueError("ColumnSteps takes the whole time column in one block")
        self._time = np.asarray(time_s, dtype=np.float64)
        self._step = np.diff(self._time)
        self.rows = len(self._time)

    @property
    def count(self) -> int:
        return len(self._step)

    def median(self) -> float:
        return float(np.median(self._step)) if len(self._step) else float("nan")

    def first_at_most(self, limit: float) -> tuple[int, int] | None:
        return self._where(self._step <= limit)

    def first_above(self, limit: float) -> tuple[int, int] | None:
        return self._where(self._step > limit)

    def occurrence(self, row: int) -> tuple[float, float]:
        return float(self._step[row - 1]), float(self._time[row - 1])

    def _where(self, mask: np.ndarray) -> tuple[int, int] | None:
        rows = np.flatnonzero(mask)
        return (len(rows), int(rows[0]) + 1) if len(rows) else None
