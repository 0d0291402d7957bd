"""A recording (run folder or .mcap files) read as consecutive blocks of the canonical frame, so
`bench apply` does not hold a long run's frame: the load_mcap frame, block by block, bit for bit.

A first pass (at construction) reads the files as load_mcap does, with its refusals and warnings,
and keeps only the bins of the gyro samples (time_s, rate, bench time, cut flag: 25 B a row) and
the events; the temperatures, table read-backs and logger readings, as many rows as the frame on a
run polled at 1 Hz, are only counted and checked for bench-time order. Each iteration then reads
those readings again as a stream, file by file, holding the window a block's rows meet (ADR 0032).

A file whose readings or bins do not come in bench-time order (recordings made before resumes kept
the bench clock monotonic), or that records no table read-back while an earlier file did, cannot be
matched through a moving window: such a recording is loaded whole (load_mcap) and served in blocks.
"""

import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from mcap.records import Message

from compensation.load import (
    MOVE_MARGIN_S,
    TOPICS_READ,
    FileTimeline,
    ReadingRows,
    Readings,
    ReadingTally,
    TimelineBins,
    cut_power_ons,
    frame_rows,
    joined_frame,
    json_message,
    load_mcap,
    pulse_weight,
    read_recording,
    recording_attrs,
    recording_site,
    timeline_bins,
    timeline_readings,
    warn_lost_frames,
)
from compensation.recording_reader import RecordingReader
from compensation.streamed_inputs import BLOCK_ROWS

_READINGS = TOPICS_READ - {"/bench/events", "/chamber/state"}   # what the stream reads again


@dataclass(frozen=True)
class _Part:
    """One file with gyro samples: its bins and how many readings of each kind the first pass saw."""

    path: Path
    bins: TimelineBins
    counts: dict[str, int]   # "temperatures", "table", "logger.<channel>" -> readings in the file
    channels: list[str]      # logger channels in order of first appearance


class RecordingBlocks:
    """The rows of a recording as DataFrames of `rows` rows at most (a block never spans two files),
    each as load_mcap's frame has them: columns (their union over the files, NaN where a file lacks
    one), dtypes, index and attrs. Iterated anew, the readings are read anew. Refusals and warnings
    come once, from the first pass, when the object is made."""

    def __init__(self, files: Sequence[Path], *, rate_hz: float = 1.0, name: str = "", rows: int = BLOCK_ROWS):
        if rows < 1:
            raise ValueError(f"rows must be at least 1, not {rows}")
        self.rows = rows
        files = [Path(f) for f in files]
        rec = read_recording(files, rate_hz, ReadingTally)
        weight_arcsec = pulse_weight(rec, files)
        self._site = recording_site(rec, files[0])   # warned of before the cut switch-ons, as load_mcap does
        cut = cut_power_ons(rec, files)
        labels: dict[int, str] = {}
        self._parts: list[_Part] = []
        streamable, table_before = True, False
        for tl, path in zip(rec.timelines, files, strict=True):
            if tl.epochs:
                bins = timeline_bins(tl, weight_arcsec, cut, labels)
                counts = {"temperatures": tl.temperatures.count, "table": tl.table.count,
                          **{f"logger.{n}": r.count for n, r in tl.logger.items()}}
                tallies = [tl.temperatures, tl.table, *tl.logger.values()]
                streamable &= (all(t.in_order for t in tallies) and bool(np.isfinite(bins.bench_t).all())
                               and (bool(tl.table) or not table_before))
                self._parts.append(_Part(path, bins, counts, list(tl.logger)))
            table_before |= bool(tl.table)
        warn_lost_frames(rec, files)
        self._attrs = recording_attrs(rec, files, name, labels)
        self.name = self._attrs["name"]
        del rec   # the first pass's binners and tallies
        self._frame = None if streamable else _quiet_load(files, rate_hz, name)
        self.streamed = streamable
        self._starts = np.cumsum([0, *(len(p.bins.bench_t) for p in self._parts)])
        self.columns = list(joined_frame([self._empty_rows(p) for p in self._parts]).columns
                            if self._frame is None else self._frame.columns)

    def __len__(self) -> int:
        return int(self._starts[-1])

    def __iter__(self) -> Iterator[pd.DataFrame]:
        if self._frame is not None:
            for start in range(0, len(self._frame), self.rows):
                yield self._frame.iloc[start:start + self.rows]
            return
        for part, offset in zip(self._parts, self._starts, strict=False):
            yield from self._part_blocks(part, int(offset))

    def _part_blocks(self, part: _Part, offset: int) -> Iterator[pd.DataFrame]:
        bench_t, n = part.bins.bench_t, len(part.bins.bench_t)
        reach = 0.5 * part.bins.bin_s + MOVE_MARGIN_S   # the table's motion is looked for this far
        starts = range(0, n, self.rows)
        # the earliest bench time of the bins from each block on: what the stream may let go of
        lowest = np.minimum.accumulate([bench_t[a:a + self.rows].min() for a in starts][::-1])[::-1]
        with _ReadingStream(part) as stream:
            for k, a in enumerate(starts):
                b = min(a + self.rows, n)
                stream.read_past(float(bench_t[a:b].max()) + reach)
                block = frame_rows(part.bins, slice(a, b), stream.readings(), self._site)
                block.index = pd.RangeIndex(offset + a, offset + b)
                if list(block.columns) != self.columns:
                    block = block.reindex(columns=self.columns)
                block.attrs.update(self._attrs)
                yield block
                if k + 1 < len(lowest):
                    stream.keep_from(float(lowest[k + 1]) - reach)

    def _empty_rows(self, part: _Part) -> pd.DataFrame:
        """No row of a file, with its columns: the union's order is that of load_mcap's join."""
        none = np.zeros((0, 5))
        readings = Readings(none, none, none if part.counts["table"] else None,
                            {c: np.zeros((0, 2)) for c in part.channels})
        return frame_rows(part.bins, slice(0, 0), readings, self._site)


def _quiet_load(files: list[Path], rate_hz: float, name: str) -> pd.DataFrame:
    """load_mcap's frame, its warnings already given by the first pass."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_mcap(files, rate_hz=rate_hz, name=name)


class _ReadingStream:
    """A file's temperatures, table read-backs and logger readings read in file (= bench-time) order
    into a window: `read_past(t)` reads until every kind has a whole tie of readings after t (or has
    given all its readings), `keep_from(t)` lets go of those no bin at t or later needs."""

    def __init__(self, part: _Part):
        self._counts = part.counts
        self._channels = part.channels
        self._reader = RecordingReader(part.path)
        self._records = self._reader.records(topics=_READINGS)
        self._timeline = FileTimeline(part.bins.bin_s, ReadingRows)
        self._got = dict.fromkeys(part.counts, 0)   # readings read so far, of each kind

    def __enter__(self) -> "_ReadingStream":
        return self

    def __exit__(self, *exc: object) -> None:
        self._records.close()
        self._reader.close()

    def _windows(self) -> dict[str, tuple[ReadingRows, int | None]]:
        """Each kind's window and the sort keys load_mcap sorts its readings by."""
        tl = self._timeline
        return {"temperatures": (tl.temperatures, None), "table": (tl.table, None),
                **{f"logger.{n}": (r, 1) for n, r in tl.logger.items()}}

    def read_past(self, t: float) -> None:
        windows = self._windows()
        beyond: dict[str, float] = {}   # kind -> the first bench time after t read
        pending = set()
        for kind, count in self._counts.items():
            if self._got[kind] >= count:
                continue   # all read
            times = windows[kind][0].sort(windows[kind][1])[:, 0] if kind in windows else np.zeros(0)
            after = int(np.searchsorted(times, t, side="right"))
            if after < len(times) and times[-1] > times[after]:
                continue   # the tie after t is whole: a later reading came after it
            if after < len(times):
                beyond[kind] = float(times[after])
            pending.add(kind)
        while pending:
            record = next(self._records, None)
            if record is None:
                return
            if not isinstance(record, Message):
                continue
            topic = self._reader.channels[record.channel_id].topic
            message = json_message(record.data)
            self._timeline.take(topic, message)
            for kind, time in _kinds_of(topic, message):
                self._got[kind] += 1
                if kind in pending and (self._got[kind] >= self._counts[kind]
                                        or (time > t and time > beyond.setdefault(kind, time))):
                    pending.discard(kind)

    def readings(self) -> Readings:
        tl = self._timeline
        readings = timeline_readings(tl, tl.table)
        empty = np.zeros((0, 2))
        return Readings(readings.temperatures, readings.table, readings.held_table,
                        {c: readings.logger.get(c, empty) for c in self._channels})

    def keep_from(self, t: float) -> None:
        for rows, keys in self._windows().values():
            if len(rows):
                rows.keep_from(t, keys)


def _kinds_of(topic: str, message: dict) -> list[tuple[str, float]]:
    """The kinds of reading a message gives, with its bench time (a broken logger sensor gives none)."""
    if topic == "/gyro/temperature":
        return [("temperatures", message["t"])]
    if topic == "/table/state":
        return [("table", message["t"])]
    if topic == "/logger/temperatures":
        return [(f"logger.{n}", message["t"]) for n, v in message["temperature_c"].items() if v is not None]
    return []
