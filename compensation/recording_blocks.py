"""A recording (run folder or .mcap files) read as consecutive blocks of the canonical frame, so
`bench apply` does not hold a long run's frame: load_mcap's frame, block by block, bit for bit.

One pass (at construction) reads the files as load_mcap does, with its refusals and warnings, and
writes what the frame is made of to temporary files (compensation.row_file) as it reads: each
switch-on period's bins of the gyro samples, handed on by a StreamedBinner as soon as no later
sample can fall in them, and each file's temperatures, table read-backs and logger readings as they
came. A block is then made from its rows of bins and the readings its rows meet, read back from disk
and sorted as load_mcap sorts them (ADR 0032). What is held stays bounded whatever the recording's
length (the open bins, a window of block heads, the readings' last chunk, the events and the
chamber profile); iterating again reads the files on disk, not the recording.

Bins and readings are matched by time through windows, so the gyro blocks of a switch-on must come in
uptime order and the readings in bench-time order within each file, as the runner writes them. A
recording that breaks either (none the runner wrote) is loaded whole by load_mcap instead, with its
warnings, and served in blocks from memory.
"""

import tempfile
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from compensation.load import (
    MOVE_MARGIN_S,
    PeriodBinner,
    Readings,
    TimelineBins,
    bin_rate_dph,
    cut_power_ons,
    frame_rows,
    joined_frame,
    kept_bins,
    load_mcap,
    pulse_weight,
    read_recording,
    recording_attrs,
    recording_site,
    timeline_spans,
    warn_lost_frames,
)
from compensation.row_file import RowFile, RowsFile
from compensation.streamed_inputs import BLOCK_ROWS, FrameBlocks

_CHUNK_ROWS = 4096   # readings buffered as tuples before they are written as one float64 chunk


class DiskReadings:
    """One kind of reading of one file (bench time first), written to disk in arrival order: whether
    they came in bench-time order is noted, and a window of them is read back by bench time."""

    def __init__(self, width: int, *, workdir: Path):
        self.width = width
        self._rows = RowsFile(workdir, width, prefix="readings-")
        self._pending: list[tuple] = []
        self.count = 0
        self.in_order = True
        self._last_t = -np.inf

    def append(self, row: tuple) -> None:
        self.count += 1
        self.in_order = self.in_order and row[0] >= self._last_t   # NaN is out of order
        self._last_t = row[0]
        self._pending.append(row)
        if len(self._pending) == _CHUNK_ROWS:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            self._rows.append(np.array(self._pending, dtype=np.float64).reshape(-1, self.width))
            self._pending = []

    def __len__(self) -> int:
        return self.count

    def window(self, first_t: float, last_t: float, keys: int | None = None) -> np.ndarray:
        """The readings bins from `first_t` to `last_t` meet, sorted as ReadingRows.sort(keys) sorts
        all of them: from the last reading at or before first_t to the first after last_t, each with
        the readings tied with it in time, so the sort orders every tie as the whole sort does."""
        n = len(self._rows)
        before = self._search(first_t, "right") - 1
        lo = 0 if before < 0 else self._search(self._time(before), "left")
        after = self._search(last_t, "right")
        hi = n if after >= n else self._search(self._time(after), "right")
        rows = self._rows[lo:hi]
        return rows[np.lexsort(rows.T[:keys][::-1])]

    def _time(self, i: int) -> float:
        return float(self._rows[i:i + 1][0, 0])

    def _search(self, t: float, side: str) -> int:
        """np.searchsorted of the bench times on disk (in order), a row read a step."""
        lo, hi = 0, len(self._rows)
        while lo < hi:
            mid = (lo + hi) // 2
            if self._time(mid) < t or (side == "right" and self._time(mid) == t):
                lo = mid + 1
            else:
                hi = mid
        return lo

    def close(self) -> None:
        self._rows.close()


class NotStreamable(Exception):
    """The recording breaks an order a stream relies on: it is loaded whole instead."""


class StreamedBinner(PeriodBinner):
    """A switch-on period's bins handed on to a file as soon as no later sample can fall in them, the
    sums held only for the bins still open (PeriodBinner holds every bin until the period ends): after
    each flush, the bins before the last block's first sample are done, and those whose centre lies
    before that block's head get their bench time from the heads around them. The bins outside the
    period's heads take its median clock offset at its end: the one bin before the first head is
    written then, over the NaN it was written with, and the bins after the last head are written
    last. The sums, flushes and arithmetic are PeriodBinner's, so the bins are load_mcap's bit for bit.
    Blocks must come in uptime order (NotStreamable otherwise) and carry a bench time."""

    def __init__(self, bin_s: float, *, workdir: Path):
        super().__init__(bin_s)
        self.bins = RowsFile(workdir, 4, prefix="bins-")   # bin centre uptime s, pulses, exposure s, bench t s
        self._clock = RowFile(workdir, prefix="clock-")   # bench t - uptime of every block head, s
        self._heads_u: list[float] = []   # the heads the open bins may need: uptime s
        self._heads_t: list[float] = []   # and bench t s
        self._pending_clock: list[float] = []
        self._leading: list[int] = []   # rows written before the period's clock offset was known

    def add(self, t: float, uptime0: float, dt: float, pulses: np.ndarray) -> None:
        if len(pulses) and not dt > 0:
            raise NotStreamable(f"a gyro block at uptime {uptime0} s with a sample interval of {dt} s")
        super().add(t, uptime0, dt, pulses)

    def _head(self, t: float, uptime0: float) -> None:
        if self._heads_u and not uptime0 > self._heads_u[-1] or not np.isfinite(t):
            raise NotStreamable(f"a gyro block at uptime {uptime0} s (bench time {t}) out of order")
        self._heads_u.append(uptime0)
        self._heads_t.append(t)
        self._pending_clock.append(t - uptime0)
        if len(self._pending_clock) == _CHUNK_ROWS:
            self._clock.append(np.array(self._pending_clock))
            self._pending_clock = []

    def flush(self) -> None:
        super().flush()
        if self._heads_u:
            # the bins before the last head's: no later sample falls in them, and each ends, so its
            # centre lies, before that head
            done = int(self._bin(np.array(self._heads_u[-1:]), np.ones(1), np.zeros(1, np.int64))[0])
            self._hand_on(done, final=False)

    def _median_clock_offset(self) -> float:
        """From the heads' file: one read of 8 B a block, at the period's end."""
        self._clock.append(np.array(self._pending_clock))
        self._pending_clock = []
        offset = float(np.nanmedian(self._clock[:]))
        self._clock.close()
        return offset

    def end(self) -> None:
        super().end()
        self._hand_on(self.base + len(self.pulses), final=True)
        for row in self._leading:
            uptime, pulses, exposure_s, _ = self.bins[row:row + 1][0]
            self.bins.write(row, np.array([[uptime, pulses, exposure_s, uptime + self.clock_offset_s]]))
        self._heads_u = self._heads_t = []

    def _hand_on(self, done: int, final: bool) -> None:
        """Write the bins from self.base up to `done` (excluded); `final`: the period's last ones."""
        count = max(done - self.base, 0)
        uptime, pulses, exposure_s = kept_bins(self.pulses[:count], self.exposure_s[:count], self.base, self.bin_s)
        bench_t = np.interp(uptime, self._heads_u, self._heads_t, left=np.nan, right=np.nan)
        outside = ~np.isfinite(bench_t)
        if not final:   # the bin before the first head: its offset comes at the end
            self._leading += (len(self.bins) + np.flatnonzero(outside)).tolist()
        else:
            bench_t[outside] = uptime[outside] + self.clock_offset_s
        self.bins.append(np.column_stack((uptime, pulses, exposure_s, bench_t)))
        self.pulses, self.exposure_s = self.pulses[count:].copy(), self.exposure_s[count:].copy()
        self.base += count
        # the heads the bins still open need: from the last at or before the next bin's centre
        first = max(int(np.searchsorted(self._heads_u, (self.base + 0.5) * self.bin_s, side="right")) - 1, 0)
        del self._heads_u[:first], self._heads_t[:first]

    def close(self) -> None:
        self.bins.close()
        self._clock.close()


@dataclass(frozen=True)
class _Part:
    """One file with gyro samples: its switch-on periods' bins on disk, and its readings."""

    periods: list[tuple[RowsFile, bool]]   # bins, and whether the period is left out (cut by a kill)
    spans: tuple[list, list, list]   # moves, holds, segments (TimelineBins')
    bin_s: float
    temperatures: DiskReadings
    table: DiskReadings
    held_table: DiskReadings | None   # its own read-backs, or those of the file before it
    logger: dict[str, DiskReadings]

    def __len__(self) -> int:
        return sum(len(bins) for bins, _ in self.periods)

    def bins(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows [a, b) of the periods' bins end to end, and their left-out flags."""
        rows, flags, start = [], [], 0
        for bins, left_out in self.periods:
            lo, hi = max(a - start, 0), min(b - start, len(bins))
            if lo < hi:
                rows.append(bins[lo:hi])
                flags.append(np.full(hi - lo, left_out))
            start += len(bins)
        return (np.concatenate(rows), np.concatenate(flags)) if rows else (np.zeros((0, 4)), np.zeros(0, bool))


class RecordingBlocks:
    """The rows of a recording as DataFrames of `rows` rows at most (a block never spans two files),
    each as load_mcap's frame has them: columns (their union over the files, NaN where a file lacks
    one), dtypes, index and attrs. Refusals and warnings come once, when the object is made; its
    temporary files (in `workdir`, the temporary folder by default) go with it, or with close()."""

    def __init__(self, files: Sequence[Path], *, rate_hz: float = 1.0, name: str = "", rows: int = BLOCK_ROWS,
                 workdir: Path | None = None):
        if rows < 1:
            raise ValueError(f"rows must be at least 1, not {rows}")
        self.rows = rows
        files = [Path(f) for f in files]
        workdir = Path(workdir or tempfile.gettempdir())
        self._parts: list[_Part] = []
        self._readings: list[DiskReadings] = []
        self._frame = None
        caught: list[warnings.WarningMessage] = []
        try:
            with warnings.catch_warnings(record=True) as caught:   # given on, unless load_mcap gives them
                warnings.simplefilter("always")
                try:
                    self._read(files, rate_hz, name, workdir)
                    self.streamed = all(r.in_order for r in self._readings)
                except NotStreamable:
                    self.streamed = False
        except BaseException:   # a refusal: with the warnings load_mcap gives before it
            self.close()
            _warn_again(caught)
            raise
        if self.streamed:
            _warn_again(caught)
        else:
            self.close()
            self._parts, self._readings, self._periods = [], [], []
            self._frame = load_mcap(files, rate_hz=rate_hz, name=name)   # its own warnings
            self._attrs = dict(self._frame.attrs)
        self.name = self._attrs["name"]
        self._starts = np.cumsum([0, *(len(p) for p in self._parts)])
        self.columns = list(joined_frame([self._rows_of(p, 0, 0) for p in self._parts]).columns
                            if self._frame is None else self._frame.columns)

    def _read(self, files: list[Path], rate_hz: float, name: str, workdir: Path) -> None:
        rec = read_recording(files, rate_hz, partial(DiskReadings, workdir=workdir),
                             partial(StreamedBinner, workdir=workdir))
        self._readings = [r for tl in rec.timelines for r in (tl.temperatures, tl.table, *tl.logger.values())]
        for r in self._readings:
            r.flush()
        self._periods = [e for tl in rec.timelines for e in tl.epochs]
        self._weight_arcsec = pulse_weight(rec, files)
        self._site = recording_site(rec, files[0])   # warned of before the cut switch-ons, as load_mcap does
        cut = cut_power_ons(rec, files)
        labels: dict[int, str] = {}
        table_before = None
        for tl in rec.timelines:
            if tl.epochs:
                self._parts.append(_Part([(e.bins, id(e) in cut) for e in tl.epochs], timeline_spans(tl, labels),
                                         tl.bin_s, tl.temperatures, tl.table, tl.table or table_before,
                                         dict(tl.logger)))
            table_before = tl.table or table_before   # the table stays where it was while nothing records
        warn_lost_frames(rec, files)
        self._attrs = recording_attrs(rec, files, name, labels)

    def __len__(self) -> int:
        return int(self._starts[-1])

    @property
    def attrs(self) -> dict:
        """The frame's attrs (name, sources, segment labels, metadata, chamber profile, lost spans)."""
        return self._attrs

    def frame(self) -> pd.DataFrame:
        """The whole frame, as load_mcap gives it, for what needs every row at once: made file by file
        from the temporary files, the recording not read again."""
        if self._frame is not None:
            return self._frame
        frame = joined_frame([self._rows_of(part, 0, len(part)) for part in self._parts])
        frame.attrs.update(self._attrs)
        return frame

    def __iter__(self) -> Iterator[pd.DataFrame]:
        if self._frame is not None:
            yield from FrameBlocks(self._frame, self.rows)
            return
        for part, offset in zip(self._parts, self._starts, strict=False):
            for a in range(0, len(part), self.rows):
                block = self._rows_of(part, a, min(a + self.rows, len(part)))
                block.index = pd.RangeIndex(offset + a, offset + a + len(block))
                if list(block.columns) != self.columns:
                    block = block.reindex(columns=self.columns)
                block.attrs.update(self._attrs)
                yield block

    def _rows_of(self, part: _Part, a: int, b: int) -> pd.DataFrame:
        """Rows [a, b) of one file, from its bins and the windows of its readings they meet."""
        rows, left_out = part.bins(a, b)
        uptime, pulses, exposure_s, bench_t = rows.T
        bins = TimelineBins(uptime, bin_rate_dph(pulses, exposure_s, self._weight_arcsec), bench_t, left_out,
                            *part.spans, part.bin_s)
        reach = 0.5 * part.bin_s + MOVE_MARGIN_S   # the table's motion is looked for this far
        first, last = (float(bench_t.min()) - reach, float(bench_t.max()) + reach) if b > a else (0.0, -1.0)

        def window(readings: DiskReadings, keys: int | None = None) -> np.ndarray:
            return readings.window(first, last, keys) if readings and b > a else np.zeros((0, readings.width))

        readings = Readings(window(part.temperatures), window(part.table),
                            window(part.held_table) if part.held_table else None,
                            {name: window(r, keys=1) for name, r in part.logger.items()})
        return frame_rows(bins, slice(None), readings, self._site)

    def close(self) -> None:
        for period in getattr(self, "_periods", []):
            period.close()
        for r in self._readings:
            r.close()


def _warn_again(caught: list[warnings.WarningMessage]) -> None:
    for w in caught:
        warnings.warn(w.message, stacklevel=3)   # where RecordingBlocks was made
