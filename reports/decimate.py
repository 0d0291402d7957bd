"""A long series thinned for a line plot by its extremes: per bin of consecutive rows (about one
pixel column of a figure), the bin's least and greatest value, so a spike or a step survives where
taking every n-th sample would drop it. A vector PDF then holds a few thousand points per line,
whatever the run's length.

Bins never cross a gap (a step over 1.5 sample intervals, or time going back): a NaN is put between
the pieces so no line is drawn across a table move or a hold. The series may arrive block by block
(StreamedTrace), so a run's residual need not be held whole to be drawn.
"""

import numpy as np

from compensation.allan import SECONDS_PER_HOUR
from compensation.filters import piece_breaks, sample_interval

MAX_POINTS = 4000   # points per line of a figure, about


class StreamedTrace:
    """min_max_trace of a series added block by block in row order, the same whatever the blocks.
    Holds the finished bins' points and the bin still filling, summarised as its first row, its two
    extremes and its last row: of the order of `bins` values, never the series."""

    def __init__(self, rows: int, dt_s: float, bins: int = MAX_POINTS // 2) -> None:
        """`rows` and `dt_s` (sample_interval of the whole series, s) are those of the whole series:
        they fix the rows per bin and the gaps before the first block is seen."""
        self.rows, self.dt_s = rows, dt_s
        self.every_sample = rows < 2 or rows <= 2 * bins   # few enough to draw every sample
        self.bin_rows = 0 if self.every_sample else -(-rows // bins)   # rows per bin, rounded up
        self.added = 0
        self.last_time_s = np.nan   # the previous block's last time, so a gap between blocks is seen
        self.piece_start = 0        # row where the gap-free piece being added began
        self.points: list[tuple[np.ndarray, np.ndarray]] = []   # (time, value) of finished bins, or samples
        self.open_time_s, self.open_values = np.empty(0), np.empty(0)
        self.open_after_gap = False

    @classmethod
    def of_series(cls, time_s: np.ndarray, values: np.ndarray, bins: int = MAX_POINTS // 2) -> "StreamedTrace":
        """A whole series held in memory, added as one block."""
        time_s, values = np.asarray(time_s, dtype=np.float64), np.asarray(values, dtype=np.float64)
        dt_s = sample_interval(time_s) if len(time_s) > 1 else np.nan   # one row has no gap to find
        trace = cls(len(time_s), dt_s, bins)
        trace.add(time_s, values)
        return trace

    def add(self, time_s: np.ndarray, values: np.ndarray) -> None:
        """The next rows of the series (s, and the value drawn)."""
        t, v = np.asarray(time_s, dtype=np.float64), np.asarray(values, dtype=np.float64)
        if self.added + len(t) > self.rows:
            raise ValueError(f"{self.added + len(t)} rows added to a trace of {self.rows}")
        if len(t) == 0:
            return
        after_gap = np.flatnonzero(piece_breaks(np.diff(t), self.dt_s)) + 1
        if piece_breaks(t[0] - self.last_time_s, self.dt_s):   # a gap between the blocks
            after_gap = np.insert(after_gap, 0, 0)
        first_row, self.added, self.last_time_s = self.added, self.added + len(t), t[-1]
        if self.every_sample:
            self.points.append((np.insert(t, after_gap, np.nan), np.insert(v, after_gap, np.nan)))
            return
        # bins start at each piece's start and every bin_rows rows within it, the open piece's counted
        # from where it began in an earlier block
        firsts = np.concatenate([[(self.piece_start - first_row) % self.bin_rows], after_gap])
        stops = [*after_gap, len(t)]
        starts = np.concatenate([np.arange(a, b, self.bin_rows) for a, b in zip(firsts, stops, strict=True)])
        starts_after_gap = np.isin(starts, after_gap)
        if len(after_gap):
            self.piece_start = first_row + int(after_gap[-1])
        if len(self.open_time_s):   # the open bin's rows first: this block goes on with it unless starts[0] is 0
            carried = len(self.open_time_s)
            t, v = np.concatenate([self.open_time_s, t]), np.concatenate([self.open_values, v])
            starts = np.insert(starts + carried, 0, 0)
            starts_after_gap = np.insert(starts_after_gap, 0, self.open_after_gap)
        last = starts[-1]
        if last:
            self.points.append(_bin_points(t[:last], v[:last], starts[:-1], starts_after_gap[:-1]))
        (low,), (high,) = _extremes(v, starts[-1:])
        self.open_time_s = np.array([t[last], t[-1], t[-1], t[-1]])   # the middle two times are not drawn
        self.open_values = np.array([v[last], low, high, v[-1]])
        self.open_after_gap = bool(starts_after_gap[-1])

    def trace(self) -> tuple[np.ndarray, np.ndarray]:
        """(time, value) as min_max_trace gives them for the whole series."""
        if self.added != self.rows:
            raise ValueError(f"{self.added} rows added to a trace of {self.rows}")
        points = list(self.points)
        if len(self.open_time_s):
            points.append(_bin_points(self.open_time_s, self.open_values, np.array([0]),
                                      np.array([self.open_after_gap])))
        if not points:
            return np.empty(0), np.empty(0)
        return np.concatenate([p[0] for p in points]), np.concatenate([p[1] for p in points])

    def hours(self) -> tuple[np.ndarray, np.ndarray]:
        """(hours, value) as hours_trace gives them."""
        t, v = self.trace()
        return t / SECONDS_PER_HOUR, v


def _bin_points(time_s: np.ndarray, values: np.ndarray, starts: np.ndarray,
                after_gap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two points per bin of rows starts[i]:starts[i + 1] (the last to the end): its first time with
    the first of its two extremes, its last time with the other; a NaN point before a bin after a gap."""
    stops = np.append(starts[1:], len(time_s))
    low, high = _extremes(values, starts)
    falling = values[starts] > values[stops - 1]
    first, second = np.where(falling, high, low), np.where(falling, low, high)
    t = np.column_stack([time_s[starts], time_s[stops - 1]]).ravel()
    v = np.column_stack([first, second]).ravel()
    breaks = np.flatnonzero(after_gap) * 2
    return np.insert(t, breaks, np.nan), np.insert(v, breaks, np.nan)


def _extremes(values: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least and greatest value of each bin of rows from each start, NaN ignored."""
    with np.errstate(invalid="ignore"):   # a bin of NaN only: its extremes stay NaN
        return np.fmin.reduceat(values, starts), np.fmax.reduceat(values, starts)


def min_max_trace(time_s: np.ndarray, values: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """(time, value) of at most about 2 x `bins` points: each bin's first time with the first of its
    two extremes, its last time with the other (least and greatest in the order they rise or fall
    across the bin); NaN values are ignored within a bin, a bin of NaN only stays NaN."""
    return StreamedTrace.of_series(time_s, values, bins).trace()


def hours_trace(time_s: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hours and values of at most about MAX_POINTS points, as a figure draws a series: each bin's
    extremes, NaN at gaps. Small enough to keep in place of the series it was made from."""
    return StreamedTrace.of_series(time_s, values).hours()
