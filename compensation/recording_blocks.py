"""A recording (run folder or .mcap files) read as consecutive blocks of the canonical frame, so
`bench apply` does not hold a long run's frame: load_mcap's frame, block by block, bit for bit.

One pass (at construction) reads the files as load_mcap does, with its refusals and warnings, and
writes what the frame is made of to temporary files (compensation.row_file): each file's bins of
the gyro samples (time_s, rate, bench time, cut flag) and its temperatures, table read-backs and
logger readings, as they came. A block is then made from its rows of bins and the readings its rows
meet, read back from disk and sorted as load_mcap sorts them (ADR 0032): nothing per row stays in
memory between blocks, and iterating again reads the files on disk, not the recording.

The readings are matched by bench time through windows, so they must have come in bench-time order
within each file, as the runner writes them, and every bin must have a bench time. A recording that
breaks either (none the runner wrote) is loaded whole by load_mcap and served in blocks from memory.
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
    FileTimeline,
    Readings,
    TimelineBins,
    cut_power_ons,
    frame_rows,
    joined_frame,
    load_mcap,
    pulse_weight,
    read_recording,
    recording_attrs,
    recording_site,
    timeline_bins,
    warn_lost_frames,
)
from compensation.row_file import RowsFile
from compensation.streamed_inputs import BLOCK_ROWS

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


@dataclass(frozen=True)
class _Part:
    """One file with gyro samples: its bins (on disk) and its readings."""

    bins: RowsFile    # time_s, rate_dph, bench_t, left_out
    spans: TimelineBins   # its events' spans (the arrays empty)
    temperatures: DiskReadings
    table: DiskReadings
    held_table: DiskReadings | None   # its own read-backs, or those of the file before it
    logger: dict[str, DiskReadings]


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
        rec = read_recording(files, rate_hz, partial(DiskReadings, workdir=workdir))
        weight_arcsec = pulse_weight(rec, files)
        self._site = recording_site(rec, files[0])   # warned of before the cut switch-ons, as load_mcap does
        cut = cut_power_ons(rec, files)
        labels: dict[int, str] = {}
        self._parts: list[_Part] = []
        self._readings = [r for tl in rec.timelines for r in (tl.temperatures, tl.table, *tl.logger.values())]
        for r in self._readings:
            r.flush()
        table_before, timed = None, True
        for tl in rec.timelines:
            if tl.epochs:
                bins = timeline_bins(tl, weight_arcsec, cut, labels)
                timed &= bool(np.isfinite(bins.bench_t).all())
                self._parts.append(_part(tl, bins, tl.table or table_before, workdir))
            table_before = tl.table or table_before   # the table stays where it was while nothing records
        warn_lost_frames(rec, files)
        self._attrs = recording_attrs(rec, files, name, labels)
        self.name = self._attrs["name"]
        self.streamed = timed and all(r.in_order for r in self._readings)
        self._frame = None if self.streamed else _quiet_load(files, rate_hz, name)
        self._starts = np.cumsum([0, *(len(p.bins) for p in self._parts)])
        self.columns = list(joined_frame([self._rows_of(p, 0, 0) for p in self._parts]).columns
                            if self._frame is None else self._frame.columns)

    def __len__(self) -> int:
        return int(self._starts[-1])

    def __iter__(self) -> Iterator[pd.DataFrame]:
        if self._frame is not None:
            for start in range(0, len(self._frame), self.rows):
                yield self._frame.iloc[start:start + self.rows]
            return
        for part, offset in zip(self._parts, self._starts, strict=False):
            for a in range(0, len(part.bins), self.rows):
                block = self._rows_of(part, a, min(a + self.rows, len(part.bins)))
                block.index = pd.RangeIndex(offset + a, offset + a + len(block))
                if list(block.columns) != self.columns:
                    block = block.reindex(columns=self.columns)
                block.attrs.update(self._attrs)
                yield block

    def _rows_of(self, part: _Part, a: int, b: int) -> pd.DataFrame:
        """Rows [a, b) of one file, from its bins and the windows of its readings they meet."""
        time_s, rate, bench_t, left_out = part.bins[a:b].T
        bins = TimelineBins(time_s, rate, bench_t, left_out.astype(bool), part.spans.moves, part.spans.holds,
                            part.spans.segments, part.spans.bin_s)
        reach = 0.5 * part.spans.bin_s + MOVE_MARGIN_S   # the table's motion is looked for this far
        first, last = (float(bench_t.min()) - reach, float(bench_t.max()) + reach) if b > a else (0.0, -1.0)

        def window(readings: DiskReadings, keys: int | None = None) -> np.ndarray:
            return readings.window(first, last, keys) if readings and b > a else np.zeros((0, readings.width))

        readings = Readings(window(part.temperatures), window(part.table),
                            window(part.held_table) if part.held_table else None,
                            {name: window(r, keys=1) for name, r in part.logger.items()})
        return frame_rows(bins, slice(None), readings, self._site)

    def close(self) -> None:
        for part in self._parts:
            part.bins.close()
        for r in self._readings:
            r.close()


def _part(tl: FileTimeline, bins: TimelineBins, held_table: DiskReadings | None, workdir: Path) -> _Part:
    """One file's bins written to disk beside its readings."""
    on_disk = RowsFile(workdir, 4, prefix="bins-")
    columns = (bins.time_s, bins.rate_dph, bins.bench_t, bins.left_out)
    for a in range(0, len(bins.time_s), BLOCK_ROWS):
        on_disk.append(np.column_stack([c[a:a + BLOCK_ROWS] for c in columns]).astype(np.float64))
    none = np.zeros(0)
    spans = TimelineBins(none, none, none, none.astype(bool), bins.moves, bins.holds, bins.segments, bins.bin_s)
    return _Part(on_disk, spans, tl.temperatures, tl.table, held_table, dict(tl.logger))


def _quiet_load(files: list[Path], rate_hz: float, name: str) -> pd.DataFrame:
    """load_mcap's frame, its warnings already given by the first pass."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_mcap(files, rate_hz=rate_hz, name=name)
