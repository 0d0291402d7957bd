"""inputs.filtered()'s zero-phase low-pass, fed block by block in bounded memory (streamed `bench apply`).

filtered() bridges the gaps of each measured span, pads its ends (filters.head_padding/tail_padding)
and runs scipy's sosfiltfilt(padtype=None): sosfilt forward from zi * the first padded value, then
sosfilt over the reversed forward output from zi * its last value. Both passes are recursions carried
from sample to sample by the filter state, so they are cut into blocks here without changing a bit:
the forward pass runs as rows arrive (state carried from block to block) and writes its output to a
file at the rows' places; when the span ends its tail padding is filtered, and the backward pass reads
the forward output back in reverse blocks and writes the filtered values over it.

Memory: the block being fed, the span's first rows until they are enough to pad its head, a ring of
its last pad + 1 rows for the tail (pad = 3 windows), a chunk of CHUNK_ROWS (reverse pass, bridging)
and one (start, stop) per span. The times of a missing-value run wait for its next known value in the
file, at the run's own rows. A span too short to be padded by full windows is filtered in memory by
LowPass.apply itself. Values go through the file with os.pread/os.pwrite, not np.memmap (mapped pages
count in the process's resident memory).
"""

from pathlib import Path

import numpy as np
from scipy import signal

from compensation.filters import (
    PAD_WINDOWS,
    LowPass,
    head_padding,
    piece_breaks,
    shortest_filtered,
    tail_padding,
    time_derivative,
)
from compensation.inputs import bridged
from compensation.row_file import CHUNK_ROWS, RowFile


class StreamedLowPass:
    """filtered(time_s, values, lowpass, dt_s) of one signal fed in order, block by block."""

    def __init__(self, lowpass: LowPass, dt_s: float, workdir: Path) -> None:
        self._lowpass, self._dt_s = lowpass, dt_s
        self._file = RowFile(Path(workdir), "lowpass-")
        self._rows = 0                       # rows fed so far
        self._last_time: float | None = None
        self._span: _Span | None = None      # the current piece's measured span, from its first known value
        self._known: tuple[float, float] = (np.nan, np.nan)   # its last known (time s, value)
        self._gap_rows = 0                   # missing values after it, awaiting the next known one
        self._spans: list[tuple[int, int]] = []
        self._finished = False

    def feed(self, time_s: np.ndarray, values: np.ndarray) -> None:
        """The next rows: times (s) continuing the previous block's, and the signal's values (NaN missing)."""
        if self._finished:
            raise RuntimeError("feed() after finish()")
        time_s = np.asarray(time_s, dtype=np.float64).ravel()
        values = np.asarray(values, dtype=np.float64).ravel()
        if len(time_s) != len(values):
            raise ValueError(f"{len(time_s)} time stamps for {len(values)} values")
        if len(time_s) == 0:
            return
        # rows that start a new piece: contiguous_pieces' rule, on the step across blocks too
        if self._last_time is None:
            breaks = np.flatnonzero(piece_breaks(np.diff(time_s), self._dt_s)) + 1
            new_piece = True
        else:
            breaks = np.flatnonzero(piece_breaks(np.diff(time_s, prepend=self._last_time), self._dt_s))
            new_piece = len(breaks) > 0 and breaks[0] == 0
            breaks = breaks[1:] if new_piece else breaks
        self._last_time = float(time_s[-1])
        edges = [0, *breaks.tolist(), len(time_s)]
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            if i > 0 or new_piece:
                self._end_piece()
            self._add(time_s[a:b], values[a:b])

    def finish(self) -> "FilteredSignal":
        """End the signal: its last span is filtered; the filtered values are read from the result."""
        if self._finished:
            raise RuntimeError("finish() called twice")
        self._end_piece()
        self._finished = True
        return FilteredSignal(self._file, self._rows, self._spans, self._dt_s)

    def close(self) -> None:
        """Drop an unfinished signal and its file (a finished one's file belongs to its FilteredSignal)."""
        if not self._finished:
            self._finished = True
            self._file.close()

    def __enter__(self) -> "StreamedLowPass":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _add(self, time_s: np.ndarray, values: np.ndarray) -> None:
        """Rows of the current piece."""
        row = self._rows
        self._rows += len(values)
        known = np.flatnonzero(np.isfinite(values))
        if self._span is None:   # before the piece's first known value: outside any span
            lead = int(known[0]) if len(known) else len(values)
            self._file.write_nan(row, lead)
            if lead == len(values):
                return
            self._span = _Span(self._lowpass, self._dt_s, self._file, row + lead)
            time_s, values, known, row = time_s[lead:], values[lead:], known - lead, row + lead
        if len(known) == 0:
            self._await(row, time_s)
            return
        first, last = int(known[0]), int(known[-1]) + 1
        if first:
            self._await(row, time_s[:first])
        if self._gap_rows:   # the run since the last known value ends at this one
            self._bridge_gap(float(time_s[first]), float(values[first]))
        self._span.push(bridged(time_s[first:last], values[first:last]))
        self._known = (float(time_s[last - 1]), float(values[last - 1]))
        self._await(row + last, time_s[last:])

    def _await(self, row: int, time_s: np.ndarray) -> None:
        """Missing values after the span's last known one: their times wait in the file at their rows
        (free until the run is bridged), so a long run costs no memory."""
        self._file.write(row, time_s)
        self._gap_rows += len(time_s)

    def _bridge_gap(self, time_s: float, value: float) -> None:
        """Bridge the waiting run up to the known value at `time_s`, by chunks: each bridged value
        depends on the run's two known ends only."""
        row = self._span.start + self._span.rows
        for a in range(row, row + self._gap_rows, CHUNK_ROWS):
            t = self._file.read(a, min(a + CHUNK_ROWS, row + self._gap_rows))
            x = np.full(len(t) + 2, np.nan)
            x[0], x[-1] = self._known[1], value
            self._span.push(bridged(np.concatenate(([self._known[0]], t, [time_s])), x)[1:-1])
        self._gap_rows = 0

    def _end_piece(self) -> None:
        """The piece ended: missing values after its last known one stay NaN; its span is filtered."""
        if self._span is None:
            return
        stop = self._span.start + self._span.rows
        self._file.write_nan(stop, self._gap_rows)
        self._span.finish()
        self._spans.append((self._span.start, stop))
        self._span, self._gap_rows = None, 0


class FilteredSignal:
    """The filtered values of a streamed signal, in a file under the workdir (removed by close())."""

    def __init__(self, file: RowFile, rows: int, spans: list[tuple[int, int]], dt_s: float) -> None:
        self.rows = rows
        self._file, self._dt_s = file, dt_s
        self._starts = np.array([s for s, _ in spans], dtype=np.int64)
        self._stops = np.array([s for _, s in spans], dtype=np.int64)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Filtered values of rows [start, stop) (NaN outside the measured spans)."""
        self._check(start, stop)
        return self._file.read(start, stop)

    def derivative(self, start: int, stop: int) -> np.ndarray:
        """d/dt of the filtered values of rows [start, stop), per measured span as model_inputs' gradT
        (central differences inside a span, one-sided at its ends), unit per second; NaN outside spans."""
        self._check(start, stop)
        out = np.full(stop - start, np.nan)
        first = int(np.searchsorted(self._stops, start, side="right"))
        last = int(np.searchsorted(self._starts, stop, side="left"))
        for s0, s1 in zip(self._starts[first:last], self._stops[first:last], strict=True):
            a, b = max(int(s0), start), min(int(s1), stop)
            # one row more each side where the span goes on: np.gradient is local, so the rows
            # inside get exactly the differences of the whole span
            lo, hi = max(int(s0), a - 1), min(int(s1), b + 1)
            out[a - start:b - start] = time_derivative(self._file.read(lo, hi), self._dt_s)[a - lo:b - lo]
        return out

    def close(self) -> None:
        """Remove the file."""
        self._file.close()

    def __enter__(self) -> "FilteredSignal":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check(self, start: int, stop: int) -> None:
        if not 0 <= start <= stop <= self.rows:
            raise IndexError(f"rows [{start}, {stop}) outside the signal's {self.rows} rows")


class _Span:
    """One measured span's low-pass: its gap-free (bridged) values pushed in order, then finish()."""

    def __init__(self, lowpass: LowPass, dt_s: float, file: RowFile, start: int) -> None:
        self.start, self.rows = start, 0
        self._lowpass, self._dt_s, self._file = lowpass, dt_s, file
        self._sos = lowpass.sections(dt_s)
        if self._sos is None:   # cutoff at or above Nyquist: filtered() passes the values through
            self._buffered: list[np.ndarray] | None = None
            return
        self._window = lowpass.window_rows(dt_s)
        self._pad = PAD_WINDOWS * self._window
        # from this length on, LowPass.apply pads by full windows (and does not take the mean)
        self._stream_from = max(self._pad + 1, shortest_filtered(self._sos))
        self._buffered = []
        self._buffered_rows = 0
        self._zi = signal.sosfilt_zi(self._sos)   # the state of a unit step, as sosfiltfilt uses it
        self._state: np.ndarray | None = None
        self._last = _Ring(self._pad + 1)

    def push(self, x: np.ndarray) -> None:
        """The span's next values (missing ones bridged)."""
        if len(x) == 0:
            return
        if self._sos is None:
            self._file.write(self.start + self.rows, x)
        elif self._buffered is not None:
            self._buffered.append(np.array(x))   # a copy: x may be a view of the caller's block
            self._buffered_rows += len(x)
            if self._buffered_rows >= self._stream_from:
                first = np.concatenate(self._buffered)
                self._buffered = None
                head = head_padding(first[:self._pad + 1], self._window)
                _, self._state = signal.sosfilt(self._sos, head, zi=self._zi * head[:1])
                self._forward(self.start, first)
        else:
            self._forward(self.start + self.rows, x)
        self.rows += len(x)

    def finish(self) -> None:
        """The span ended: a short one is filtered in memory, a long one gets its tail and backward pass."""
        if self._sos is None:
            return
        if self._buffered is not None:
            self._file.write(self.start, self._lowpass.apply(np.concatenate(self._buffered), self._dt_s))
            return
        tail, _ = signal.sosfilt(self._sos, tail_padding(self._last.values(), self._window), zi=self._state)
        _, state = signal.sosfilt(self._sos, tail[::-1], zi=self._zi * tail[-1:])
        stop = self.start + self.rows
        while stop > self.start:
            a = max(self.start, stop - CHUNK_ROWS)
            y, state = signal.sosfilt(self._sos, self._file.read(a, stop)[::-1], zi=state)
            self._file.write(a, y[::-1])
            stop = a

    def _forward(self, row: int, x: np.ndarray) -> None:
        y, self._state = signal.sosfilt(self._sos, x, zi=self._state)
        self._file.write(row, y)
        self._last.add(x)


class _Ring:
    """The last `size` values pushed."""

    def __init__(self, size: int) -> None:
        self._buf = np.empty(size)
        self._pos, self._count = 0, 0

    def add(self, x: np.ndarray) -> None:
        size = len(self._buf)
        if len(x) >= size:
            self._buf[:] = x[-size:]
            self._pos, self._count = 0, size
            return
        end = self._pos + len(x)
        if end <= size:
            self._buf[self._pos:end] = x
        else:
            split = size - self._pos
            self._buf[self._pos:] = x[:split]
            self._buf[:end - size] = x[split:]
        self._pos = end % size
        self._count = min(size, self._count + len(x))

    def values(self) -> np.ndarray:
        """Oldest first, as one contiguous array."""
        if self._count < len(self._buf):
            return self._buf[:self._count].copy()
        return np.concatenate((self._buf[self._pos:], self._buf[:self._pos]))
