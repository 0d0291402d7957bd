"""Plot thinning by extremes (reports/decimate.py): long series keep their peaks and gaps, and a
series added block by block gives the trace of the whole series."""

import numpy as np
import pytest

from compensation.filters import contiguous_pieces, sample_interval
from reports.decimate import StreamedTrace, hours_trace, min_max_trace


def test_a_one_sample_spike_survives_the_thinning() -> None:
    t = np.arange(1_000_000, dtype=float)
    v = np.zeros(len(t))
    v[123_457] = 5.0
    v[765_433] = -3.0
    tt, vv = min_max_trace(t, v, 1000)
    assert len(tt) <= 2000
    assert np.nanmax(vv) == 5.0 and np.nanmin(vv) == -3.0


def test_the_points_follow_the_series_in_time_order_rising_and_falling() -> None:
    t = np.arange(100_000, dtype=float)
    v = np.sin(t / 10_000.0)
    tt, vv = min_max_trace(t, v, 500)
    assert np.all(np.diff(tt) >= 0)
    np.testing.assert_allclose(vv, np.sin(tt / 10_000.0), atol=1e-3)   # each extreme at its bin's edge


def test_no_line_crosses_a_gap() -> None:
    t = np.concatenate([np.arange(0.0, 50_000.0), np.arange(60_000.0, 110_000.0)])
    tt, vv = min_max_trace(t, np.ones(len(t)), 100)
    breaks = np.flatnonzero(np.isnan(tt))
    assert len(breaks) == 1 and tt[breaks[0] - 1] == 49_999.0 and tt[breaks[0] + 1] == 60_000.0
    assert np.isnan(vv[breaks[0]])


def test_a_short_series_is_drawn_sample_by_sample() -> None:
    t = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    tt, vv = min_max_trace(t, t * 2, 100)
    np.testing.assert_array_equal(tt, [0.0, 1.0, 2.0, np.nan, 10.0, 11.0])


def test_nan_values_inside_a_bin_are_ignored() -> None:
    t = np.arange(10_000, dtype=float)
    v = np.ones(len(t))
    v[::7] = np.nan
    _, vv = min_max_trace(t, v, 100)
    assert np.all(vv == 1.0)


def pre_streaming_min_max_trace(time_s: np.ndarray, values: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """The pre-streaming reference: min_max_trace as it was before StreamedTrace (commit 81b88d9), whole series
    at once, kept verbatim so the streamed trace is checked against the algorithm it replaced."""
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


BINS = 100          # 600 rows per bin of the long series
GAP, RESET, REPEAT = 20_000, 41_000, 50_000   # rows of the long series after a gap, time going back, a repeated time
BIN_EDGE = GAP + 600                          # the second bin of the piece after the gap
ONE_ROW = [1_200, 1_201, RESET, RESET + 1]    # block boundaries making 1-row blocks (a bin's first row, a reset)


def long_series() -> tuple[np.ndarray, np.ndarray]:
    """60 000 rows at 0.1 s: a 30 s gap, time going back 1000 s, a repeated time; a random walk with
    NaN runs: a whole bin of NaN, a run across a bin edge, NaN at a bin's first row."""
    rng = np.random.default_rng(11)
    t = np.arange(60_000) * 0.1
    t[GAP:] += 30.0
    t[RESET:] -= 1000.0
    t[REPEAT:] -= 0.1
    v = np.cumsum(rng.normal(size=len(t)))
    v[1_800:2_400] = np.nan          # exactly the bin 1 800..2 399
    v[BIN_EDGE - 50:BIN_EDGE + 650] = np.nan   # the whole bin from BIN_EDGE and the ends of its neighbours
    v[3_000] = np.nan                # a bin's first row: the rising/falling test compares a NaN
    return t, v


def short_series() -> tuple[np.ndarray, np.ndarray]:
    """150 rows (under 2 x BINS, drawn sample by sample) with a gap and time going back."""
    t = np.arange(150) * 1.0
    t[60:] += 10.0
    t[110:] -= 100.0
    return t, np.sin(t)


SERIES = {"long, gaps, a reset, NaN runs": long_series, "short": short_series,
          "2 rows": lambda: (np.array([0.0, 1.0]), np.array([3.0, -1.0])),
          "1 row": lambda: (np.array([5.0]), np.array([2.0]))}


def streamed(time_s: np.ndarray, values: np.ndarray, bins: int, boundaries: list[int]) -> StreamedTrace:
    """The series added in the blocks between `boundaries` (rows), as a caller that knows its length and
    sample interval from a first pass."""
    trace = StreamedTrace(len(time_s), sample_interval(time_s) if len(time_s) > 1 else 1.0, bins)
    for t, v in zip(np.split(time_s, boundaries), np.split(values, boundaries), strict=True):
        trace.add(t, v)
    return trace


def random_boundaries(rows: int, seed: int) -> list[int]:
    """About 30 block boundaries at random rows, some blocks of 1 row."""
    rng = np.random.default_rng(seed)
    cuts = rng.integers(1, max(rows, 2), size=30)
    return sorted({int(c) for c in np.concatenate([cuts, cuts[:5] + 1]) if 0 < c < rows})


def assert_same_trace(got: tuple[np.ndarray, np.ndarray], want: tuple[np.ndarray, np.ndarray]) -> None:
    for g, w in zip(got, want, strict=True):
        assert g.dtype == np.float64
        assert np.array_equal(g, w, equal_nan=True)


@pytest.mark.parametrize("series", SERIES.values(), ids=SERIES.keys())
def test_min_max_trace_gives_what_it_gave_before_streaming(series) -> None:
    t, v = series()
    assert_same_trace(min_max_trace(t, v, BINS), pre_streaming_min_max_trace(t, v, BINS))


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("series", SERIES.values(), ids=SERIES.keys())
def test_a_trace_added_in_random_blocks_is_the_whole_series_trace(series, seed: int) -> None:
    t, v = series()
    got = streamed(t, v, BINS, random_boundaries(len(t), seed)).trace()
    assert_same_trace(got, pre_streaming_min_max_trace(t, v, BINS))


def test_a_block_boundary_at_a_gap_a_reset_or_a_bin_edge_changes_nothing() -> None:
    t, v = long_series()
    got = streamed(t, v, BINS, sorted([600, GAP, BIN_EDGE, REPEAT, *ONE_ROW])).trace()
    assert_same_trace(got, pre_streaming_min_max_trace(t, v, BINS))


def around_the_gap_and_the_reset() -> tuple[np.ndarray, np.ndarray]:
    """4 500 rows of the long series, short enough to add row by row: its gap, its reset, NaN runs."""
    t, v = long_series()
    rows = np.r_[GAP - 1_500:GAP + 1_500, RESET - 1_000:RESET + 500]
    return t[rows], v[rows]


ROW_BY_ROW = {**SERIES, "long, gaps, a reset, NaN runs": around_the_gap_and_the_reset}


@pytest.mark.parametrize("series", ROW_BY_ROW.values(), ids=ROW_BY_ROW.keys())
def test_a_trace_added_row_by_row_is_the_whole_series_trace(series) -> None:
    t, v = series()
    got = streamed(t, v, 300, list(range(1, len(t)))).trace()   # 15 rows per bin of the 4 500
    assert_same_trace(got, pre_streaming_min_max_trace(t, v, 300))


def test_the_hours_are_those_of_hours_trace() -> None:
    t, v = long_series()
    trace = streamed(t, v, 2000, random_boundaries(len(t), 6))   # hours_trace's bins: MAX_POINTS // 2
    assert_same_trace(trace.hours(), hours_trace(t, v))


def test_more_rows_than_announced_are_refused() -> None:
    trace = StreamedTrace(3, 1.0)
    trace.add(np.arange(3.0), np.zeros(3))
    with pytest.raises(ValueError, match="4 rows added to a trace of 3"):
        trace.add(np.array([3.0]), np.zeros(1))


def test_no_trace_before_all_announced_rows_are_added() -> None:
    trace = StreamedTrace(5, 1.0)
    trace.add(np.arange(3.0), np.zeros(3))
    with pytest.raises(ValueError, match="3 rows added to a trace of 5"):
        trace.trace()
