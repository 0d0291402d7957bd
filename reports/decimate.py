"""A long series thinned for a line plot by its extremes: per bin of consecutive rows (about one
pixel column of a figure), the bin's least and greatest value, so a spike or a step survives where
taking every n-th sample would drop it. A vector PDF then holds a few thousand points per line,
whatever the run's length.

Bins never cross a gap (a step over 1.5 sample intervals, or time going back): a NaN is put between
the pieces so no line is drawn across a table move or a hold.
"""

import numpy as np

from compensation.allan import SECONDS_PER_HOUR
from compensation.filters import contiguous_pieces, sample_interval

MAX_POINTS = 4000   # points per line of a figure, about


def min_max_trace(time_s: np.ndarray, values: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """(time, value) of at most about 2 x `bins` points: each bin's first time with the first of its
    two extremes, its last time with the other (least and greatest in the order they rise or fall
    across the bin); NaN values are ignored within a bin, a bin of NaN only stays NaN."""
    time_s, values = np.asarray(time_s, dtype=np.float64), np.asarray(values, dtype=np.float64)
    if len(time_s) < 2:
        return time_s, values
    pieces = contiguous_pieces(time_s, sample_interval(time_s))
    if len(time_s) <= 2 * bins:   # few enough to draw every sample
        breaks = [p.start for p in pieces[1:]]
        return np.insert(time_s, breaks, np.nan), np.insert(values, breaks, np.nan)
    rows = -(-len(time_s) // bins)   # rows per bin, rounded up
    starts = np.unique(np.concatenate([np.arange(p.start, p.stop, rows) for p in pieces]))
    stops = np.append(starts[1:], len(time_s))
    with np.errstate(invalid="ignore"):   # a bin of NaN only: its extremes stay NaN
        low, high = np.fmin.reduceat(values, starts), np.fmax.reduceat(values, starts)
    falling = values[starts] > values[stops - 1]
    first, second = np.where(falling, high, low), np.where(falling, low, high)
    t = np.column_stack([time_s[starts], time_s[stops - 1]]).ravel()
    v = np.column_stack([first, second]).ravel()
    # a NaN point after the last bin of every piece but the last
    ends = np.searchsorted(starts, [p.start for p in pieces[1:]]) * 2
    return np.insert(t, ends, np.nan), np.insert(v, ends, np.nan)


def hours_trace(time_s: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hours and values of at most about MAX_POINTS points, as a figure draws a series: each bin's
    extremes, NaN at gaps. Small enough to keep in place of the series it was made from."""
    t, v = min_max_trace(time_s, values, MAX_POINTS // 2)
    return t / SECONDS_PER_HOUR, v
