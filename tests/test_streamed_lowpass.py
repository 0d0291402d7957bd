"""StreamedLowPass: filtered()'s low-pass and model_inputs' gradT, fed block by block, bit for bit."""

import tracemalloc

import numpy as np
import pandas as pd
import pytest

from compensation.filters import LowPass, sample_interval
from compensation.inputs import Processing, filtered, measured_spans, model_inputs
from compensation.streamed_lowpass import StreamedLowPass


def streamed(time_s, values, lowpass, dt_s, workdir, blocks):
    """Feed the signal in blocks of the given sizes (cycled); the FilteredSignal."""
    stream = StreamedLowPass(lowpass, dt_s, workdir)
    row, sizes = 0, iter(blocks * (len(time_s) + 1))
    while row < len(time_s):
        size = next(sizes)
        stream.feed(time_s[row:row + size], values[row:row + size])
        row += size
    return stream.finish()


def gradient_of_model_inputs(time_s, values, lowpass):
    """model_inputs' gradT of `values` as dT (t1_c = values, t2_c = 0), and its dT."""
    frame = pd.DataFrame({"time_s": time_s, "rate_dph": 0.0, "t1_c": values, "t2_c": 0.0, "housing_c": 20.0})
    got = model_inputs(frame, Processing(lowpass=lowpass))
    return got.dt_c, got.grad_c_per_s


def assert_same_bits(got, want):
    assert got.shape == want.shape
    if got.tobytes() != want.tobytes():
        differ = np.flatnonzero(got.view(np.int64) != want.view(np.int64))
        pytest.fail(f"{len(differ)} rows differ, first {differ[:5]}: {got[differ[:5]]} != {want[differ[:5]]}")


def bench_signal(seed, dt_s, window_rows):
    """Pieces with everything a recording has: leading and trailing NaNs, NaN runs in a span shorter
    and longer than the padding (3 windows), a gap, a time reset, short spans, an all-NaN piece;
    time stamps with 1 % jitter, a quantized random walk plus a sine as values."""
    rng = np.random.default_rng(seed)
    w = window_rows
    lengths = [7 * w + 301, w // 2 + 3, 4 * w + 17, 1, 2, 40, 3 * w, 3 * w + 1, 5 * w + 9]
    times, values = [], []
    start = 1000.0
    for i, n in enumerate(lengths):
        t = start + dt_s * (np.arange(n) + rng.uniform(-0.01, 0.01, n))
        x = np.round(np.cumsum(rng.normal(0, 0.02, n)) + np.sin(np.arange(n) * dt_s / 900.0), 3) + 25.0
        if i == 0:
            x[:5] = np.nan                      # leading NaNs of a piece
            x[w:w + 3] = np.nan                 # a short run inside the span
            x[2 * w:5 * w + 50] = np.nan        # a run longer than the padding
            x[-7:] = np.nan                     # trailing NaNs of a piece
        if i == 1:
            x[w // 4] = np.nan
        if i == 2:
            x[-(w // 2):] = np.nan              # the signal's padding comes from the rows before them
            x[w:w + w // 3] = np.nan
        if i == 5:
            x[:] = np.nan                       # a piece with nothing measured
        times.append(t)
        values.append(x)
        # next piece: after a gap (10 steps), a time reset (back to 0) or a tiny gap (2 steps)
        start = [t[-1] + 10 * dt_s, 0.0, t[-1] + 2 * dt_s][i % 3]
    return np.concatenate(times), np.concatenate(values)


CASES = [  # (dt s, cutoff period s, block sizes)
    (1.0, 1800.0, [1]), (1.0, 1800.0, [7]), (1.0, 1800.0, [1000]), (1.0, 1800.0, "mix"),
    (1.0, 60.0, [1]), (1.0, 60.0, [7]), (1.0, 60.0, [1000]), (1.0, 60.0, "mix"),
    (0.1, 60.0, [1]), (0.1, 60.0, [7]), (0.1, 60.0, [1000]), (0.1, 60.0, "mix"),
    (0.1, 1800.0, [1000]), (0.1, 1800.0, [65536]), (0.1, 1800.0, "mix"),   # 400,000 rows: no 1-row blocks
]


@pytest.mark.parametrize(("dt_s", "cutoff_s", "blocks"), CASES)
def test_streamed_equals_filtered_and_model_inputs_gradient_bit_for_bit(dt_s, cutoff_s, blocks, tmp_path):
    lowpass = LowPass(cutoff_period_s=cutoff_s)
    time_s, values = bench_signal(11, dt_s, int(np.ceil(cutoff_s / dt_s)))
    dt = sample_interval(time_s)   # as model_inputs takes it: the median step
    if blocks == "mix":
        blocks = np.random.default_rng(3).choice([1, 2, 7, 999, 1000, 4321, 25_000], 400).tolist()
    with streamed(time_s, values, lowpass, dt, tmp_path, blocks) as result:
        dt_c, grad = gradient_of_model_inputs(time_s, values, lowpass)
        assert result.rows == len(time_s)
        assert_same_bits(result.read(0, len(time_s)), filtered(time_s, values, lowpass, dt))
        assert_same_bits(result.read(0, len(time_s)), dt_c)
        assert_same_bits(result.derivative(0, len(time_s)), grad)


@pytest.mark.parametrize("seed", range(12))
def test_random_signals_in_random_splits_are_bit_for_bit(seed, tmp_path):
    rng = np.random.default_rng(100 + seed)
    dt = float(rng.choice([0.1, 1.0]))
    n = int(rng.integers(1, 30_000))
    time_s = np.cumsum(dt * (1 + rng.uniform(-0.02, 0.02, n)))
    for _ in range(rng.integers(0, 6)):   # gaps and time resets
        time_s[rng.integers(0, n):] += rng.choice([-5000.0, 3 * dt, 1000.0])
    values = np.cumsum(rng.normal(0, 1, n))
    for _ in range(rng.integers(0, 8)):
        at = rng.integers(0, n)
        values[at:at + rng.integers(1, 6000)] = np.nan
    lowpass = LowPass(cutoff_period_s=float(rng.choice([60.0, 300.0, 1800.0])), order=int(rng.integers(1, 5)))
    blocks = rng.integers(0, 3000, 50).tolist() + [0, 1]   # 0-row blocks included
    stream = StreamedLowPass(lowpass, dt, tmp_path)
    row = 0
    for size in blocks * (n // max(1, sum(blocks)) + 2):
        stream.feed(time_s[row:row + size], values[row:row + size])
        row += size
        if row >= n:
            break
    with stream.finish() as result:
        want = filtered(time_s, values, lowpass, dt)
        assert_same_bits(result.read(0, n), want)
        grad = np.full(n, np.nan)
        for span in measured_spans(time_s, want, dt):
            grad[span] = np.gradient(want[span], dt) if span.stop - span.start > 1 else 0.0
        assert_same_bits(result.derivative(0, n), grad)


def test_spans_around_the_padding_length_and_the_filter_length_rule(tmp_path):
    """Spans of 1 row up to past 3 windows + 1 rows (where streaming starts), and an order-4 filter whose
    length rule (15 rows, else the mean) is longer than its padding (window 3 rows: 10 rows)."""
    for lowpass, dt in ((LowPass(60.0), 1.0), (LowPass(2.5, order=4), 1.0)):
        window = lowpass.window_rows(dt)
        lengths = list(range(1, 3 * window + 12)) + [3 * window + 1] * 3
        time_s = np.concatenate([k * 10_000.0 + np.arange(n) * dt for k, n in enumerate(lengths)])
        values = np.random.default_rng(8).normal(20, 1, len(time_s))
        for blocks in ([1], [5], [10_000]):
            with streamed(time_s, values, lowpass, dt, tmp_path, blocks) as result:
                assert_same_bits(result.read(0, len(time_s)), filtered(time_s, values, lowpass, dt))


def test_nan_runs_inside_a_span_are_bridged_and_outside_it_stay_nan(tmp_path):
    lowpass, dt = LowPass(60.0), 1.0
    time_s = np.arange(2000.0)
    values = 20.0 + 0.001 * time_s   # a line passes the filter (end padding about a fitted line)
    values[:30] = np.nan
    values[400:403] = np.nan         # shorter than the padding (180 rows)
    values[700:1300] = np.nan        # longer
    values[-25:] = np.nan
    with streamed(time_s, values, lowpass, dt, tmp_path, [64]) as result:
        got = result.read(0, 2000)
        assert np.isnan(got[:30]).all() and np.isnan(got[-25:]).all()
        assert np.isfinite(got[30:-25]).all()
        np.testing.assert_allclose(got[30:-25], 20.0 + 0.001 * time_s[30:-25], rtol=0, atol=1e-7)
        assert_same_bits(got, filtered(time_s, values, lowpass, dt))


def test_a_cutoff_above_nyquist_passes_the_bridged_values_through(tmp_path):
    lowpass, dt = LowPass(cutoff_period_s=1.5), 1.0   # shorter than 2 samples
    time_s = np.concatenate([np.arange(500.0), np.arange(300.0)])   # a time reset
    values = np.random.default_rng(2).normal(size=800)
    values[[0, 10, 11, 12, 499, 650]] = np.nan
    with streamed(time_s, values, lowpass, dt, tmp_path, [3]) as result:
        got = result.read(0, 800)
        assert_same_bits(got, filtered(time_s, values, lowpass, dt))
        assert got[5] == values[5] and np.isnan(got[0]) and np.isnan(got[499])
        assert got[11] == pytest.approx((values[9] * 2 + values[13] * 2) / 4)


def test_read_and_derivative_of_sub_ranges_are_those_of_the_whole(tmp_path):
    lowpass = LowPass(60.0)
    time_s, values = bench_signal(4, 1.0, 60)
    n = len(time_s)
    with streamed(time_s, values, lowpass, 1.0, tmp_path, [777]) as result:
        whole, slope = result.read(0, n), result.derivative(0, n)
        rng = np.random.default_rng(6)
        ranges = [(0, 0), (0, 1), (n - 1, n), (5, 6), (59, 62), (n, n)]
        ranges += [tuple(sorted(rng.integers(0, n + 1, 2))) for _ in range(200)]
        for start, stop in ranges:
            assert_same_bits(result.read(start, stop), whole[start:stop])
            assert_same_bits(result.derivative(start, stop), slope[start:stop])
        with pytest.raises(IndexError):
            result.read(0, n + 1)


def test_a_block_reused_by_the_caller_after_feed_changes_nothing(tmp_path):
    time_s = np.arange(3000.0)
    values = np.sin(time_s / 100.0)
    stream = StreamedLowPass(LowPass(60.0), 1.0, tmp_path)
    t, x = np.empty(50), np.empty(50)   # one buffer, refilled block after block (as a file reader does)
    for a in range(0, 3000, 50):
        t[:], x[:] = time_s[a:a + 50], values[a:a + 50]
        stream.feed(t, x)
    with stream.finish() as result:
        assert_same_bits(result.read(0, 3000), filtered(time_s, values, LowPass(60.0), 1.0))


def test_an_empty_signal_has_no_rows(tmp_path):
    stream = StreamedLowPass(LowPass(), 1.0, tmp_path)
    stream.feed(np.zeros(0), np.zeros(0))
    with stream.finish() as result:
        assert result.rows == 0
        assert len(result.read(0, 0)) == 0 and len(result.derivative(0, 0)) == 0
    assert len(filtered(np.zeros(0), np.zeros(0), LowPass(), 1.0)) == 0


def test_close_removes_the_files_in_the_workdir(tmp_path):
    time_s = np.arange(10_000.0)
    result = streamed(time_s, np.sin(time_s), LowPass(60.0), 1.0, tmp_path, [1000])
    assert len(list(tmp_path.iterdir())) == 1
    result.close()
    assert list(tmp_path.iterdir()) == []
    abandoned = StreamedLowPass(LowPass(60.0), 1.0, tmp_path)
    abandoned.feed(time_s, np.sin(time_s))
    abandoned.close()
    assert list(tmp_path.iterdir()) == []


def test_a_nan_run_longer_than_a_bridging_chunk_is_bridged_bit_for_bit(tmp_path):
    time_s = np.arange(200_000.0)
    values = np.cos(time_s / 3000.0)
    values[20_000:170_000] = np.nan   # 150,000 rows: bridged in 65,536-row chunks
    values[-70_000:-1] = np.nan       # a trailing run left NaN, then one known value ends it
    for blocks in ([1000], [100_000], [33, 150_001]):
        with streamed(time_s, values, LowPass(60.0), 1.0, tmp_path, blocks) as result:
            assert_same_bits(result.read(0, len(time_s)), filtered(time_s, values, LowPass(60.0), 1.0))


def test_memory_does_not_grow_with_the_signal_length(tmp_path):
    """Peak traced allocations while streaming 300,000 and 1,200,000 rows (1 Hz, 1800 s low-pass,
    10,000-row blocks, NaN runs of a quarter of the signal inside a span and at its end): the same,
    and far below the signal's own size."""
    def peak(n):
        time_s = np.arange(float(n))
        block = 10_000
        stream = StreamedLowPass(LowPass(1800.0), 1.0, tmp_path)
        tracemalloc.start()
        for a in range(0, n, block):
            t = time_s[a:a + block]
            x = np.sin(t / 5000.0)
            x[((t > n / 4) & (t < n / 2)) | (t > 3 * n / 4)] = np.nan
            stream.feed(t, x)
        stream.finish().close()
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top
    short, long = peak(300_000), peak(1_200_000)
    # one 65,536-row chunk's copies (the reverse pass, the bridging) dominate; the long signal is 9.6 MB
    assert long < 1.1 * short + 100_000
    assert long < 4_000_000
