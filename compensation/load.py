"""Recordings (MCAP run folders and files) and CSV files -> the canonical DataFrame.

Canonical columns: time_s (s since the gyro was switched on), rate_dph (raw rate, Earth rate
included, deg/h), t1_c, t2_c, housing_c (degC); optional omega0_dph (reference rate, deg/h),
segment (integer label, -1 outside segments), valid (False on holds and table moves) and held (True
on holds and pauses); with the table's read-backs, outer_deg, inner_deg and outer_rate_dps (held).
`frame.attrs` carries name, sources (path and SHA-256 of every file), segment_labels and, from a
recording, metadata (its metadata records), chamber (the chamber air temperature profile) and
lost_spans (file, bytes, bench time ns and reason of every span of messages lost to damage or a
crash, including those a `bench recover` rewrite left out).

Gyro samples are streamed: pulse counts are summed into bins (1 Hz by default) a couple of million
samples at a time, so memory stays bounded whatever the recording's length; blocks of either
recording contract are read (compensation/sample_block.py). Files are read
by compensation.recording_reader: a damaged chunk costs that chunk only, and a file that ends
without a footer (a crash) is read up to its last whole chunk.
"""

import array
import hashlib
import json
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import orjson
import pandas as pd
import pyarrow as pa
import yaml
from mcap.records import Message, Metadata
from pyarrow import csv as pa_csv

from compensation import earth, sample_block
from compensation.inputs import LOGGER_PREFIX, NO_SEGMENT, REQUIRED_COLUMNS
from compensation.recording_reader import NotARecording, RecordingReader
from compensation.run_folder import recording_files  # re-exported: callers import it from here too
from compensation.sample_block import SampleBlock
from compensation.schema import META_BENCH, META_GYRO, META_RECOVERY, META_UNIT
from compensation.time_steps import ColumnSteps, TimeSteps

CANONICAL_COLUMNS = REQUIRED_COLUMNS + ("omega0_dph", "segment")
TABLE_MOVING_DPS = 0.01   # table axis rate above which the table counts as moving, deg/s
MOVE_MARGIN_S = 5.0       # bench s excluded on each side of a table move (settling)
MIN_EXPOSURE = 0.5        # a bin needs samples over at least half its length
# s of operating time: a switch-on period cut by the end of its recording (a kill) and switched on
# anew in the next one is left out of fits and metrics when shorter than this, the default low-pass
# cutoff period: its filtered temperatures and gradT would be edge transients only.
MIN_CUT_POWER_ON_S = 1800.0
GAP_FACTOR = 1.5          # a time step above 1.5 nominal steps is a gap
_FLUSH_SAMPLES = 1 << 18  # gyro samples buffered before binning (a flush makes ~10 int64 arrays of this size)
_CHUNK_ROWS = 4096        # message rows buffered as tuples before they become one float64 chunk
_FRAME_CHUNK_ROWS = 1 << 18   # bins whose table state is looked up at a time


class LoadError(ValueError):
    """Input that cannot be read as a recording or canonical CSV (message names file, row, column)."""


class LoadWarning(UserWarning):
    """Input that loads, with a caveat (gaps, empty cells, truncated file)."""


@dataclass(frozen=True, eq=False)
class ChamberProfile:
    """Chamber air temperature as recorded, on the frame's time axis: it starts before the gyro is
    switched on (negative times), which the frame's rows cannot show. Read-only and shared, never
    copied: pandas deep-copies attrs on every operation."""

    time_s: np.ndarray   # s since the switch-on in force at each sample (the first one before it)
    air_c: np.ndarray    # degC

    def __deepcopy__(self, memo: dict) -> "ChamberProfile":
        return self


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def parse_column_map(text: str | None) -> dict[str, str]:
    """`rate_dph=w,t1_c=temp_a` or a YAML file of canonical: source -> {canonical: source}."""
    if not text:
        return {}
    if text.endswith((".yaml", ".yml")):
        mapping = _read_map_file(Path(text))
        if not isinstance(mapping, dict):
            raise LoadError(f"{text}: a column map must be a mapping canonical_name: source_name")
        pairs = {str(k): str(v) for k, v in mapping.items()}
    else:
        pairs = {}
        for item in filter(None, (p.strip() for p in text.split(","))):
            canonical, sep, source = item.partition("=")
            if not sep or not canonical or not source:
                raise LoadError(f"--map item {item!r} is not canonical=source")
            pairs[canonical.strip()] = source.strip()
    unknown = set(pairs) - set(CANONICAL_COLUMNS)
    if unknown:
        raise LoadError(f"column map names unknown canonical column(s) {sorted(unknown)}; "
                        f"known: {', '.join(CANONICAL_COLUMNS)}")
    return pairs


def _read_map_file(path: Path) -> object:
    """The YAML column-map file's content; errors name the file (and the line of a syntax error)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise LoadError(f"{path}: cannot read the column map file: {getattr(e, 'strerror', None) or e}") from e
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = f":{mark.line + 1}" if mark else ""
        raise LoadError(f"{path}{line}: column map is not valid YAML: {e.problem or e.context}") from e
    except yaml.YAMLError as e:
        raise LoadError(f"{path}: column map is not valid YAML: {e}") from e


def load(source: str | Path, *, rate_hz: float = 1.0, column_map: dict[str, str] | None = None,
         ) -> pd.DataFrame:
    """Load a run folder, an .mcap file or a .csv file into the canonical frame."""
    recording = recording_of(source)
    if recording is None:
        return load_csv(source, column_map=column_map)
    files, name = recording
    return load_mcap(files, rate_hz=rate_hz, name=name)


def recording_of(source: str | Path) -> tuple[list[Path], str] | None:
    """The files and name of a run folder or an .mcap file; None for a .csv file; LoadError else."""
    path = Path(source)
    if path.is_dir():
        files = recording_files(path)
        if not files:
            raise LoadError(f"{path}: no recording.mcap or recording-NNN.mcap in this run folder")
        return files, path.name
    if not path.exists():
        raise LoadError(f"{path}: no such file or run folder")
    if path.suffix.lower() == ".mcap":
        return [path], path.stem
    if path.suffix.lower() == ".csv":
        return None
    raise LoadError(f"{path}: not a run folder, .mcap or .csv file")


# --- CSV ------------------------------------------------------------------------------------------

def load_csv(path: str | Path, column_map: dict[str, str] | None = None) -> pd.DataFrame:
    """Read a CSV with canonical (or mapped) columns; errors name the file, row and column.

    Only the canonical columns are read, straight to float64 by pyarrow's parser (threaded) while
    the file's SHA-256 is computed alongside; a file the fast parse refuses, or one with infinite
    cells, is read again as text column by column to name the offending cell. The checks are
    CsvChecks fed the whole frame as one block (compensation.csv_blocks feeds it many)."""
    path = Path(path)
    with ThreadPoolExecutor(max_workers=1) as pool:
        digest = pool.submit(sha256, path)   # hashing releases the GIL: it overlaps the parse
        used = csv_columns(path, column_map)
        frame = _read_frame(path, used)
        sources = [{"path": str(path), "sha256": digest.result()}]
    checks = CsvChecks(path, used, ColumnSteps())
    checks.check(frame)
    checks.finish(stacklevel=3)   # the caller of load
    frame.attrs.update(name=path.stem, sources=sources, segment_labels={})
    return frame


def csv_columns(path: Path, column_map: dict[str, str] | None) -> dict[str, str]:
    """The canonical columns the file has, each with its name in the file (mapped or not); refuses a
    file without every required column."""
    mapping = column_map or {}
    header = _header(path)
    source = {c: mapping.get(c, c) for c in CANONICAL_COLUMNS}
    missing = [f"{c}" + (f" (mapped from {source[c]!r})" if c in mapping else "")
               for c in REQUIRED_COLUMNS if source[c] not in header]
    if missing:
        raise LoadError(f"{path}: missing column(s) {', '.join(missing)}; the file has "
                        f"{', '.join(header)}; map names with --map canonical=source")
    return {c: source[c] for c in CANONICAL_COLUMNS if source[c] in header}


class CsvChecks:
    """load_csv's checks of a canonical CSV's rows, fed in file order in one block or many: the
    first bad row (empty time stamp, time not increasing, segment not an integer) is refused as
    soon as its block is seen, so any split of the file refuses the same row with the same text;
    empty cells and gaps are counted over all blocks and warned of by `finish`. `check` turns the
    segment column into integers (NO_SEGMENT for empty cells) in place. The time_s steps (s: the
    nominal step, the gaps) are kept by a TimeSteps, or for a whole frame given at once a ColumnSteps."""

    def __init__(self, path: Path, used: dict[str, str], steps: TimeSteps | ColumnSteps | None = None):
        self.path, self.used = path, used
        self.rows = 0                   # rows checked so far
        self.steps = TimeSteps() if steps is None else steps
        self._empty: dict[str, tuple[int, int]] = {}   # canonical column -> (empty cells, first row)
        self._last_time = np.nan        # the previous block's last time stamp, s

    def check(self, block: pd.DataFrame) -> None:
        """The next rows, float64 in the canonical columns of `used`."""
        start = self.rows
        time_s = block["time_s"].to_numpy()
        refusals = []   # (row, message) of each check's first bad row in this block; the first row wins
        for canonical, name in self.used.items():
            empty = np.isnan(block[canonical].to_numpy())
            if not empty.any():
                continue
            first = start + int(np.argmax(empty))
            if canonical == "time_s":
                refusals.append((first, f"{self.path}, row {first + 2}, column {name!r}: empty or NaN time stamp"))
            else:
                count, seen_first = self._empty.get(canonical, (0, first))
                self._empty[canonical] = (count + int(empty.sum()), seen_first)
        self.steps.add(time_s)
        back = self.steps.first_at_most(0.0)
        if back is not None:
            i = back[1] - start   # the block's row that does not follow the one before it
            before = time_s[i - 1] if i > 0 else self._last_time
            refusals.append((back[1], f"{self.path}, row {back[1] + 2}, column 'time_s': time {time_s[i]:g} s "
                                      f"does not follow {before:g} s (time must increase)"))
        if "segment" in block:
            seg = block["segment"].to_numpy()
            bad = np.isfinite(seg) & (seg != np.round(seg))
            if bad.any():
                i = int(np.argmax(bad))
                refusals.append((start + i, f"{self.path}, row {start + i + 2}, column {self.used['segment']!r}: "
                                            f"segment label {seg[i]} is not an integer"))
            block["segment"] = np.where(np.isfinite(seg), seg, NO_SEGMENT).astype(np.int64)
        if refusals:
            raise LoadError(min(refusals, key=lambda r: r[0])[1])   # min keeps the earlier check on a tie
        self.rows += len(block)
        if len(time_s):
            self._last_time = float(time_s[-1])

    def finish(self, stacklevel: int = 1) -> None:
        """Warn of the empty cells of each column and of the gaps in time_s, over all rows checked.
        `stacklevel` as warnings.warn's, 1 being the caller of finish."""
        for canonical, name in self.used.items():
            if canonical in self._empty:
                count, first = self._empty[canonical]
                warnings.warn(LoadWarning(f"{self.path}, column {name!r}: {count} empty or NaN cell(s), first "
                                          f"at row {first + 2}; those rows are left out of fits and metrics"),
                              stacklevel=stacklevel + 1)
        if self.steps.count:
            nominal = self.steps.median()
            gaps = self.steps.first_above(GAP_FACTOR * nominal)
            if gaps is not None:
                count, i = gaps
                step, before = self.steps.occurrence(i)
                warnings.warn(LoadWarning(
                    f"{self.path}: {count} gap(s) in time_s; first at row {i + 2}: {step:g} s "
                    f"after {before:g} s (nominal step {nominal:g} s); filters restart there"),
                    stacklevel=stacklevel + 1)


def _header(path: Path) -> list[str]:
    """Column names as pandas reads them (leading blanks dropped, duplicates numbered)."""
    try:
        return list(pd.read_csv(path, nrows=0, skipinitialspace=True).columns)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as e:
        raise LoadError(f"{path}: not readable as CSV: {str(e).strip()}") from e


def _read_frame(path: Path, used: dict[str, str]) -> pd.DataFrame:
    """The `used` columns (canonical name: name in the file) as float64 (NaN for empty and NaN
    cells), or, when a cell is not a finite number, the text path's LoadError naming it. pyarrow's
    table becomes the frame column by column, each freed as it goes (no second copy of the data)."""
    names = list(dict.fromkeys(used.values()))
    try:
        table = pa_csv.read_csv(path, convert_options=csv_convert_options(names))
    except pa.ArrowException:
        # a cell that is not a number, a ragged row, blanks in the header: the text path says which
        return pd.DataFrame(dict(zip(used, text_columns(path, list(used.values())), strict=True)))
    read = table.to_pandas(split_blocks=True, self_destruct=True)
    del table
    infinite = [name for name in names if np.isinf(read[name].to_numpy()).any()]
    if infinite:
        text_columns(path, infinite)   # raises, naming the first infinite cell
    if len(names) == len(used):
        read.columns = list(used)   # renamed in place
        return read
    return pd.DataFrame({c: read[name] for c, name in used.items()})   # one file column under two names


def csv_convert_options(names: list[str]) -> pa_csv.ConvertOptions:
    """pyarrow's parse of the columns `names` only, to float64, an empty cell null (NaN)."""
    return pa_csv.ConvertOptions(include_columns=names, column_types=dict.fromkeys(names, pa.float64()),
                                 null_values=[""])


def text_columns(path: Path, names: list[str]) -> list[np.ndarray]:
    """Columns read as text and converted cell by cell (slow): refuses the first bad cell by its place."""
    try:
        # every column, not usecols=names: pandas then refuses a row with more cells than the header
        # (a stray separator shifts its cells) instead of reading the row's first cells silently
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as e:
        raise LoadError(f"{path}: not readable as CSV: {str(e).strip()}") from e
    columns = []
    for name in names:
        text = raw[name].str.strip()
        values, not_a_number = text_numbers(text)
        _refuse_cells(path, name, text, not_a_number, "is not a number")
        _refuse_cells(path, name, text, np.isinf(values), "is not a finite number")
        columns.append(values)
    return columns


def text_numbers(text: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """A column's stripped cells as float64 and the mask of those that are not a number: an empty
    or NaN cell is a missing value (NaN); inf (written, or a number beyond float range) is a number
    the caller refuses."""
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    empty = ((text == "") | (text.str.lower() == "nan")).to_numpy()
    return values, np.isnan(values) & ~empty


def _refuse_cells(path: Path, name: str, text: pd.Series, bad_mask: np.ndarray, why: str) -> None:
    bad = np.flatnonzero(bad_mask)
    if len(bad):
        # row numbers are file lines: line 1 is the header
        raise LoadError(f"{path}, row {bad[0] + 2}, column {name!r}: {text.iloc[bad[0]]!r} {why}"
                        + (f" ({len(bad)} such cells)" if len(bad) > 1 else ""))


# --- MCAP -----------------------------------------------------------------------------------------

class PeriodBinner:
    """Sums gyro pulses and exposure time into fixed uptime bins for one power-on period, a few
    million samples at a time. A sample covers (end - dt, end] and counts in the bin k holding its
    end, (k*bin, (k+1)*bin]. Within a block the bin only grows with the sample, so a block is cut
    where its bin changes (a few cuts, found from the block's head by the same rule evaluated at the
    cut) and each run between cuts is summed by numpy's reduceat: no arithmetic per sample."""

    def __init__(self, bin_s: float):
        self.bin_s = bin_s
        self.base = 0   # the bin pulses[0] and exposure_s[0] sum (a subclass hands earlier ones on)
        self.pulses = np.zeros(0)
        self.exposure_s = np.zeros(0)
        self.block_t = array.array("d")      # bench time of each block's first sample, s
        self.block_uptime = array.array("d")  # uptime of each block's first sample, s
        self.end_uptime = -np.inf
        self.first_uptime: float | None = None   # s: the first block's first sample, uptime
        self.first_t: float | None = None        # and bench time
        self.clock_offset_s = np.nan   # bench time of the switch-on, s since epoch: known at end()
        self._parts: list[np.ndarray] = []   # pulse counts of the buffered blocks
        self._heads: list[tuple[float, float, int]] = []   # (uptime0, dt, n) per buffered block
        self._buffered = 0

    def add(self, t: float, uptime0: float, dt: float, pulses: np.ndarray) -> None:
        if not len(pulses):
            return
        self._head(t, uptime0)
        if self.first_uptime is None:
            self.first_uptime, self.first_t = uptime0, t
        self._heads.append((uptime0, dt, len(pulses)))
        self._parts.append(pulses)
        self._buffered += len(pulses)
        self.end_uptime = uptime0 + (len(pulses) - 1) * dt
        if self._buffered >= _FLUSH_SAMPLES:
            self.flush()

    def _head(self, t: float, uptime0: float) -> None:
        """Keep a block's first sample's bench time and uptime (s)."""
        self.block_t.append(t)
        self.block_uptime.append(uptime0)

    def _median_clock_offset(self) -> float:
        """bench t - uptime of the period's block heads, s: their median."""
        return float(np.nanmedian(np.asarray(self.block_t) - np.asarray(self.block_uptime)))

    def end(self) -> None:
        """The period is over (switched on again, or its file ended): no more blocks."""
        self.flush()
        self.clock_offset_s = self._median_clock_offset()

    def take_sums(self) -> tuple[np.ndarray, np.ndarray]:
        """(pulses, exposure s) per bin, handed over once: the binner keeps no reference, so the
        frame's columns are made while they are the only copy (a long run's bins are 16 B a row)."""
        self.flush()
        sums = self.pulses, self.exposure_s
        self.pulses = self.exposure_s = None
        return sums

    def _bin(self, uptime0: np.ndarray, dt: np.ndarray, i: np.ndarray) -> np.ndarray:
        """Bin of sample `i` of blocks starting at `uptime0` (the rule above; 1e-6 of a bin of slack)."""
        return np.maximum(np.ceil((uptime0 + i * dt) / self.bin_s - 1e-6).astype(np.int64) - 1, 0)

    def _cuts(self, u0: np.ndarray, dt: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Offsets in the buffer where a run of samples of one bin starts, sorted, unique."""
        starts = np.cumsum(n) - n
        first, last = self._bin(u0, dt, np.zeros_like(n)), self._bin(u0, dt, n - 1)
        changes = last - first
        block = np.repeat(np.arange(len(n)), changes)
        # the bins j a block enters after its first, and the first sample i of each: (u0 + i dt)/bin - 1e-6 > j
        j = np.repeat(first + 1 - (np.cumsum(changes) - changes), changes) + np.arange(changes.sum())
        u0, dt, n = u0[block], dt[block], n[block]
        i = np.clip(np.floor(((j + 1e-6) * self.bin_s - u0) / dt).astype(np.int64) + 1, 1, n - 1)
        for _ in range(2):   # the estimate's rounding: settle on the exact rule
            i = np.where((i > 1) & (self._bin(u0, dt, i - 1) >= j), i - 1, i)
            i = np.where((i < n - 1) & (self._bin(u0, dt, i) < j), i + 1, i)
        return _sorted_unique(np.concatenate([starts, starts[block] + i]))

    def flush(self) -> None:
        if not self._heads:
            return
        heads = np.array(self._heads)
        u0, dt, n = heads[:, 0], heads[:, 1], heads[:, 2].astype(np.int64)
        runs = self._cuts(u0, dt, n)
        block = np.searchsorted(np.cumsum(n) - n, runs, side="right") - 1
        k = self._bin(u0[block], dt[block], runs - (np.cumsum(n) - n)[block])
        sums = np.add.reduceat(np.concatenate(self._parts), runs, dtype=np.int64)
        exposure = np.diff(runs, append=self._buffered) * dt[block]
        k -= self.base
        size = int(k.max()) + 1
        if size > len(self.pulses):
            grow = max(size, 2 * len(self.pulses))
            self.pulses, self.exposure_s = _grown(self.pulses, grow), _grown(self.exposure_s, grow)
        lo = int(k.min())
        self.pulses[lo:size] += np.bincount(k - lo, weights=sums)
        self.exposure_s[lo:size] += np.bincount(k - lo, weights=exposure)
        self._parts, self._heads, self._buffered = [], [], 0


def _sorted_unique(offsets: np.ndarray) -> np.ndarray:
    """np.unique's result, by a sort: numpy 2.4's hashing unique took 30 times as long on a flush's
    millions of offsets."""
    offsets = np.sort(offsets)
    return offsets[np.concatenate(([True], offsets[1:] != offsets[:-1]))[:len(offsets)]]


def _grown(sums: np.ndarray, size: int) -> np.ndarray:
    """`sums` followed by zeros up to `size`: one new array (concatenating with zeros made two)."""
    grown = np.zeros(size)
    grown[:len(sums)] = sums
    return grown


class ReadingRows:
    """One topic's messages as rows of numbers, bench time first, kept in float64 chunks: a long
    run's hundreds of thousands of readings cost 8 B a number here, whereas as tuples they cost
    ~200 B a row and left the heap fragmented once freed."""

    def __init__(self, width: int):
        self.width = width
        self._chunks: list[np.ndarray] = []
        self._pending: list[tuple] = []   # the rows not yet in a chunk
        self._sorted_by: tuple[int | None] | None = None   # (keys,) the one chunk is sorted by

    def append(self, row: tuple) -> None:
        self._sorted_by = None
        self._pending.append(row)
        if len(self._pending) == _CHUNK_ROWS:
            self._chunks.append(self._pending_chunk())

    def _pending_chunk(self) -> np.ndarray:
        chunk = np.array(self._pending, dtype=np.float64).reshape(-1, self.width)
        self._pending = []
        return chunk

    def __len__(self) -> int:
        return sum(map(len, self._chunks)) + len(self._pending)

    def sort(self, keys: int | None = None) -> np.ndarray:
        """Sort the rows in place and return them, shape (rows, width), in the order sorted() gives
        their tuples: by bench time, ties by the next number and so on (lexsort's last key is its
        first; both sorts are stable and take -0.0 for 0.0, so they agree on every row without NaN);
        by the first `keys` numbers only, ties kept in arrival order, when given. Sorted once: the
        table is read by two steps of each file, and by the next file when it records none."""
        if self._sorted_by != (keys,):
            rows = np.concatenate([*self._chunks, self._pending_chunk()])
            self._chunks, self._sorted_by = [rows[np.lexsort(rows.T[:keys][::-1])]], (keys,)
        return self._chunks[0]


class FileTimeline:
    """What one recording file holds. Each file is a timeline of its own: segments, holds and moves
    open at its end (a kill) end there, and its samples, temperatures and table states are matched
    by bench time within it only, so a resumed run whose clock restarted behind the file before
    (recordings made before resumes kept bench time monotonic) still loads right."""

    def __init__(self, bin_s: float, readings: Callable[[int], ReadingRows] = ReadingRows,
                 binner: Callable[[float], PeriodBinner] = PeriodBinner):
        self.bin_s = bin_s
        self.readings = readings   # keeps a kind of reading of `width` numbers (append, len): ReadingRows here
        self.binner = binner       # bins a switch-on period's samples: PeriodBinner here
        self.epochs: list[PeriodBinner] = []
        self.temperatures = readings(4)   # bench time s, T1, T2, housing degC
        self.table = readings(5)          # bench time s, outer, inner deg, outer, inner rate deg/s
        self.events: list[tuple[float, str, str]] = []   # a few a segment: kept as tuples
        self.chamber = ReadingRows(2)        # bench time s, air degC
        self.logger: dict[str, ReadingRows] = {}   # channel -> (bench time s, degC) of its good readings

    def take_block(self, block: SampleBlock) -> None:
        epoch = self.epochs[-1] if self.epochs else None
        if epoch is None or block.uptime_s < epoch.end_uptime - 0.5 * block.dt_s:
            if epoch is not None:
                epoch.end()
            epoch = self.binner(self.bin_s)   # uptime went back: the gyro was switched on again
            self.epochs.append(epoch)
        epoch.add(block.t, block.uptime_s, block.dt_s, block.pulses)

    def end(self) -> None:
        """The file is read."""
        if self.epochs:
            self.epochs[-1].end()

    def take(self, topic: str, m: dict) -> None:
        if topic == "/gyro/temperature":
            self.temperatures.append((m["t"], m["t1_c"], m["t2_c"], m["housing_c"]))
        elif topic == "/table/state":
            self.table.append((m["t"], m["outer_deg"], m["inner_deg"], m["outer_rate_dps"],
                               m["inner_rate_dps"]))
        elif topic == "/bench/events":
            self.events.append((m["t"], m["kind"], m.get("segment") or m.get("label", "")))
        elif topic == "/chamber/state":
            self.chamber.append((m["t"], m["air_c"]))
        elif topic == "/logger/temperatures":
            for name, value in m["temperature_c"].items():   # a broken sensor reads null
                if name not in self.logger:   # in the order the channels first appear
                    self.logger[name] = self.readings(2)
                readings = self.logger[name]
                if value is not None:
                    readings.append((m["t"], value))


class _Recording:
    """Everything one pass over the MCAP files collects: a timeline per file, gyro samples binned."""

    def __init__(self, bin_s: float, readings: Callable[[int], ReadingRows] = ReadingRows,
                 binner: Callable[[float], PeriodBinner] = PeriodBinner):
        self.bin_s = bin_s
        self.readings, self.binner = readings, binner
        self.timelines: list[FileTimeline] = []
        self.metadata: dict[str, dict[str, str]] = {}
        self.lost_frames = 0
        self.lost: list[dict] = []   # spans of messages lost to damage or a crash, per file

    def next_file(self) -> None:
        self.timelines.append(FileTimeline(self.bin_s, self.readings, self.binner))

    def take_block(self, block: SampleBlock) -> None:
        self.lost_frames += block.lost
        self.timelines[-1].take_block(block)

    def take(self, topic: str, m: dict) -> None:
        self.timelines[-1].take(topic, m)


_TOPICS_READ = {"/gyro/temperature", "/table/state", "/bench/events", "/chamber/state",
                "/logger/temperatures"}   # JSON, besides samples
_SAMPLES = "/gyro/samples"


def _read_file(path: Path, rec: _Recording) -> None:
    """Take every message of the file's good chunks; damage is reported, never a reason to stop."""
    try:
        reader = RecordingReader(path)
    except NotARecording as e:
        raise LoadError(str(e)) from e
    except OSError as e:
        raise LoadError(f"{path}: cannot read the recording: {e.strerror or e}") from e
    messages = 0
    with reader:
        for record in reader.records(topics=_TOPICS_READ | {_SAMPLES}):
            if isinstance(record, Message):
                channel = reader.channels[record.channel_id]
                if channel.topic == _SAMPLES:
                    rec.take_block(_sample_block(path, channel.message_encoding, record))
                    messages += 1
                elif channel.topic in _TOPICS_READ:
                    rec.take(channel.topic, _json_message(record.data))
                    messages += 1
            elif isinstance(record, Metadata):
                rec.metadata.setdefault(record.name, dict(record.metadata))
    if not reader.metadata_trusted:
        raise LoadError(f"{path}: {'; '.join(d.describe() for d in reader.damage if d.lost == 'metadata')}; "
                        "use an intact copy of the recording")
    cut = [reader.cut] if reader.cut is not None and reader.cut.lost == "messages" else []
    rec.lost += [{"file": str(path), **d.as_dict()} for d in (*reader.lost_messages, *cut)]
    rec.lost += [{"file": str(path), **d} for d in _recovered_losses(rec.metadata.get(META_RECOVERY, {}))]
    for text in _damage_notes(path, reader, messages):
        warnings.warn(LoadWarning(text), stacklevel=5)


def _json_message(data: bytes) -> dict:
    """A JSON message as json.loads reads it, five times faster: orjson gives the same values for the
    recorder's messages (floats bit for bit) and refuses what it reads otherwise (NaN, Infinity, 1e400,
    lone surrogates: json.loads then reads them), except integers beyond 64 bits, which it reads as the
    float64 our columns make of them anyway."""
    try:
        return orjson.loads(data)
    except orjson.JSONDecodeError:
        return json.loads(data)


def _sample_block(path: Path, message_encoding: str, message: Message) -> SampleBlock:
    try:
        return sample_block.decode(message_encoding, message.data)
    except sample_block.BadBlock as e:
        raise LoadError(f"{path}: /gyro/samples message {message.sequence} (log time {message.log_time} ns): "
                        f"{e}") from e


def _damage_notes(path: Path, reader: RecordingReader, messages: int) -> list[str]:
    notes = []
    if reader.lost_messages:
        notes.append(f"{path}: {len(reader.lost_messages)} damaged span(s) skipped, the rest loaded: "
                     + "; ".join(d.describe() for d in reader.lost_messages)
                     + " (`bench recover` rewrites the file without them)")
    harmless = [d for d in reader.damage if d.lost in ("nothing", "attachment")]
    if harmless:
        notes.append(f"{path}: damaged, no message lost: " + "; ".join(d.describe() for d in harmless))
    if reader.named_by_contract:
        notes.append(f"{path}: the definitions of {', '.join(reader.named_by_contract)} were in a damaged chunk; "
                     "named by the recording contract (compensation/schema.py)")
    if reader.unattributed:
        notes.append(f"{path}: {reader.unattributed} message(s) of good chunks are on channels defined only in a "
                     "damaged chunk; left out")
    if reader.cut is not None:
        notes.append(f"{path}: the file ends early ({reader.cut.describe()}); loaded the {messages} messages "
                     "before that point (a crashed recording; `bench recover` rewrites it)")
    return notes


def _recovered_losses(recovery: dict[str, str]) -> list[dict]:
    """The spans `bench recover` left out of a file it rewrote (its metadata record says which)."""
    try:
        lost = json.loads(recovery.get("lost", "[]"))
    except ValueError:
        return []
    return [d for d in lost if isinstance(d, dict)] if isinstance(lost, list) else []


def load_mcap(files: list[Path], *, rate_hz: float = 1.0, name: str = "") -> pd.DataFrame:
    """Join recording segments into one canonical frame with `rate_hz` bins."""
    rec = read_recording(files, rate_hz)
    weight_arcsec, site, cut = pulse_weight(rec, files), recording_site(rec, files[0]), cut_power_ons(rec, files)
    parts, labels, table_before = [], {}, None
    for tl in rec.timelines:
        if tl.epochs:
            bins = timeline_bins(tl, weight_arcsec, cut, labels)
            parts.append(frame_rows(bins, slice(None), timeline_readings(tl, tl.table or table_before), site))
            del bins   # its bench times: not held while the next file's bins are made
        table_before = tl.table or table_before   # the table stays where it was while nothing records
    frame = joined_frame(parts)
    warn_lost_frames(rec, files)
    frame.attrs.update(recording_attrs(rec, files, name, labels))
    return frame


def read_recording(files: Sequence[Path], rate_hz: float, readings: Callable[[int], ReadingRows] = ReadingRows,
                   binner: Callable[[float], PeriodBinner] = PeriodBinner) -> "_Recording":
    """One pass over the files, refused as load_mcap refuses them; the readings kept (`ReadingRows`, the
    default) or by what `readings` makes of each kind of them, each switch-on period binned by `binner`."""
    if not 0 < rate_hz < float("inf"):
        raise ValueError(f"rate_hz (the canonical frame's rate, Hz) must be a positive number, got {rate_hz}")
    rec = _Recording(1.0 / rate_hz, readings, binner)
    for path in files:
        rec.next_file()
        _read_file(Path(path), rec)
        rec.timelines[-1].end()
    if not any(tl.epochs for tl in rec.timelines):
        raise LoadError(f"{', '.join(map(str, files))}: no /gyro/samples messages")
    if not any(tl.temperatures for tl in rec.timelines):
        raise LoadError(f"{files[0]}: no /gyro/temperature messages; the models need T1, T2 and housing")
    return rec


def warn_lost_frames(rec: "_Recording", files: Sequence[Path]) -> None:
    if rec.lost_frames:
        warnings.warn(LoadWarning(f"{files[0]}: {rec.lost_frames} gyro frame(s) were lost in recording; "
                                  "rates are averaged over the samples present"), stacklevel=3)


def pulse_weight(rec: "_Recording", files: Sequence[Path]) -> float:
    """arcsec a gyro pulse, from the recording's metadata."""
    try:
        return float(rec.metadata[META_GYRO]["pulse_weight_arcsec"])
    except (KeyError, ValueError) as e:
        raise LoadError(f"{files[0]}: metadata record '{META_GYRO}' lacks a numeric "
                        "pulse_weight_arcsec") from e


def recording_attrs(rec: "_Recording", files: Sequence[Path], name: str, labels: dict[int, str]) -> dict:
    """The frame's attrs (see the module docstring)."""
    return dict(name=name or Path(files[0]).stem, segment_labels=labels,
                sources=[{"path": str(p), "sha256": sha256(Path(p))} for p in files],
                unit=rec.metadata.get(META_UNIT, {}).get("serial_cli", ""),
                metadata=rec.metadata, chamber=_chamber_profile(rec), lost_spans=rec.lost)


def cut_power_ons(rec: _Recording, files: list[Path]) -> set[int]:
    """ids of the short switch-on periods (MIN_CUT_POWER_ON_S) that end their recording and that the
    next recording with gyro samples restarts, from uptime 0: a kill during the switch-on, and the
    resume switched on again."""
    with_samples = [(tl, path) for tl, path in zip(rec.timelines, files, strict=True) if tl.epochs]
    cut = set()
    for (tl, path), (following, _) in zip(with_samples, with_samples[1:], strict=False):
        last, first = tl.epochs[-1], following.epochs[0]
        span_s = last.end_uptime - last.first_uptime
        if first.first_uptime < last.end_uptime and span_s < MIN_CUT_POWER_ON_S:
            cut.add(id(last))
            warnings.warn(LoadWarning(f"{path}: the last {span_s:.0f} s of gyro operation, a switch-on cut by "
                                      "the end of this recording and done again in the next, are left out of "
                                      "fits and metrics (too short to filter)"), stacklevel=4)
    return cut


@dataclass(frozen=True)
class TimelineBins:
    """One file's bins as its gyro samples and events give them, before its readings are matched."""

    time_s: np.ndarray     # bin centre, s since the switch-on
    rate_dph: np.ndarray
    bench_t: np.ndarray    # bench s of the bin centre
    left_out: np.ndarray   # bool: in a switch-on cut short by a kill (MIN_CUT_POWER_ON_S)
    moves: list[tuple[float, float]]   # bench s, widened by the settle margin
    holds: list[tuple[float, float]]   # bench s: holds and pauses
    segments: list[tuple[float, float, int]]   # bench s from, to, segment number
    bin_s: float


@dataclass(frozen=True)
class Readings:
    """A file's readings (or the window of them a block needs), sorted as ReadingRows.sort sorts them."""

    temperatures: np.ndarray   # (bench s, T1, T2, housing degC)
    table: np.ndarray          # the file's own read-backs: motion
    held_table: np.ndarray | None   # the read-backs held at each bin (the file's, or the one before's)
    logger: dict[str, np.ndarray]   # channel -> (bench s, degC), in order of first appearance


def timeline_readings(tl: FileTimeline, held_table: "ReadingRows | None") -> Readings:
    return Readings(tl.temperatures.sort(), tl.table.sort(), held_table.sort() if held_table else None,
                    {name: rows.sort(keys=1) for name, rows in tl.logger.items()})


def timeline_bins(tl: FileTimeline, weight_arcsec: float, cut: set[int], labels: dict[int, str]) -> TimelineBins:
    """One file's bins; its segments are numbered on from those in `labels`, which it extends."""
    epochs = [_epoch_columns(e, weight_arcsec) for e in tl.epochs]
    time_s, rate, bench_t = (_joined(column) for column in zip(*epochs, strict=True))
    left_out = _joined([np.full(len(c[0]), id(e) in cut) for c, e in zip(epochs, tl.epochs, strict=True)])
    del epochs   # the periods' arrays: copied into the joined ones when there are several
    return TimelineBins(time_s, rate, bench_t, left_out, *timeline_spans(tl, labels), tl.bin_s)


def timeline_spans(tl: FileTimeline, labels: dict[int, str]) -> tuple[list, list, list]:
    """One file's moves, holds and segments (TimelineBins'), its segments numbered on from `labels`."""
    # Moves are known exactly from the runner's events (move_start .. orientation); the read-backs catch
    # motion the events do not announce. Both widened by the settle margin.
    reach = 0.5 * tl.bin_s + MOVE_MARGIN_S
    moves = [(a - reach, b + reach) for a, b in _intervals(tl.events, ("move_start",), ("orientation",))]
    return moves, _intervals(tl.events, ("hold", "pause"), ("resume",)), _segment_spans(tl.events, labels)


def frame_rows(bins: TimelineBins, rows: slice, readings: Readings, site: tuple[float, float] | None
               ) -> pd.DataFrame:
    """The canonical frame's `rows` of one file (index from 0): the readings must hold those the rows
    meet (each bin's neighbours in time, and the table's within the settle margin)."""
    bench_t = bins.bench_t[rows]
    frame = pd.DataFrame({"time_s": bins.time_s[rows], "rate_dph": bins.rate_dph[rows]},
                         copy=not (rows == slice(None)))   # a block is the caller's to change
    _add_temperatures(frame, bench_t, readings.temperatures)
    _add_logger(frame, bench_t, readings.logger)
    if site is not None and readings.held_table is not None:
        _add_omega0(frame, bench_t, readings.held_table, site)
    moving = _table_moving(bench_t, readings.table, bins.bin_s) | _in_intervals(bench_t, bins.moves)
    held = _in_intervals(bench_t, bins.holds)
    frame["segment"] = _segment_column(bench_t, bins.segments)
    frame["held"] = held   # a hold or pause: not valid whether the table stands or turns
    finite = np.logical_and.reduce([np.isfinite(frame[c].to_numpy()) for c in REQUIRED_COLUMNS])
    frame["valid"] = ~moving & ~held & ~bins.left_out[rows] & finite
    return frame


def joined_frame(parts: list[pd.DataFrame]) -> pd.DataFrame:
    """The files' rows end to end, as pd.concat(parts, ignore_index=True) joins them (columns in order
    of first appearance; a column a file lacks, a logger channel or the table's, NaN there), made
    column by column, each file's column let go once joined: a resumed run's frame is never held twice."""
    if len(parts) == 1:
        return parts[0]
    names = list(dict.fromkeys(name for part in parts for name in part.columns))
    return pd.DataFrame({name: _joined([part.pop(name).to_numpy() if name in part.columns else
                                        np.full(len(part), np.nan) for part in parts]) for name in names},
                        copy=False)


def _joined(pieces: Sequence[np.ndarray]) -> np.ndarray:
    """The pieces end to end; one piece (a file with one switch-on) as it is, not copied."""
    return pieces[0] if len(pieces) == 1 else np.concatenate(pieces)


def recording_site(rec: _Recording, path: Path) -> tuple[float, float] | None:
    """(latitude, fixture tilt) in deg for Omega_0; None (with a warning) when the data cannot give it."""
    bench = rec.metadata.get(META_BENCH, {})
    if (not any(tl.table for tl in rec.timelines) or "site_latitude_deg" not in bench
            or "fixture_tilt_deg" not in bench):
        warnings.warn(LoadWarning(f"{path}: no table angles or no site latitude / fixture tilt in "
                                  f"metadata '{META_BENCH}'; Omega_0 must be estimated per segment"),
                      stacklevel=3)
        return None
    return float(bench["site_latitude_deg"]), float(bench["fixture_tilt_deg"])


def _chamber_profile(rec: _Recording) -> ChamberProfile:
    """Chamber samples moved from bench time to the uptime of the power-on period they fall in, file by
    file; a file without gyro samples (killed before the switch-on) takes the next file's periods."""
    times, airs = [], []
    for i, tl in enumerate(rec.timelines):
        if not tl.chamber:
            continue
        ref = next((t for t in rec.timelines[i:] if t.epochs), None) or \
            next(t for t in reversed(rec.timelines[:i]) if t.epochs)
        c = tl.chamber.sort()
        starts = np.array([e.first_t for e in ref.epochs])           # bench s
        offsets = np.array([e.clock_offset_s for e in ref.epochs])   # bench s at uptime 0
        epoch = np.maximum(np.searchsorted(starts, c[:, 0], side="right") - 1, 0)
        times.append(c[:, 0] - offsets[epoch])
        airs.append(c[:, 1])
    time_s = np.concatenate(times) if times else np.zeros(0)
    air_c = np.concatenate(airs) if airs else np.zeros(0)
    time_s.flags.writeable = air_c.flags.writeable = False
    return ChamberProfile(time_s=time_s, air_c=air_c)


def kept_bins(pulses: np.ndarray, exposure_s: np.ndarray, first_bin: int, bin_s: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of the bins summed from bin `first_bin` on, those with samples over MIN_EXPOSURE of their
    length: centre uptime s (since switch-on), pulses, exposure s (rounded: sums of dt carry float
    dust). Every bin's sums are let go before the kept bins' times are made."""
    keep = np.flatnonzero(exposure_s >= MIN_EXPOSURE * bin_s)
    exposure_s = np.round(exposure_s[keep], 9)
    pulses = pulses[keep]
    return (keep + first_bin + 0.5) * bin_s, pulses, exposure_s


def bin_rate_dph(pulses: np.ndarray, exposure_s: np.ndarray, weight_arcsec: float) -> np.ndarray:
    """pulses * arcsec / s of exposure = arcsec/s, which is deg/h."""
    return pulses * weight_arcsec / exposure_s


def _epoch_columns(epoch: PeriodBinner, weight_arcsec: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """time_s, rate_dph and bench time (s) of the power-on period's bins with enough exposure."""
    uptime, pulses, exposure_s = kept_bins(*epoch.take_sums(), epoch.base, epoch.bin_s)
    rate = bin_rate_dph(pulses, exposure_s, weight_arcsec)
    del pulses, exposure_s
    order = np.argsort(epoch.block_uptime)
    bench_t = np.interp(uptime, np.asarray(epoch.block_uptime)[order], np.asarray(epoch.block_t)[order],
                        left=np.nan, right=np.nan)
    # bins before the first block's sample or after the last: extrapolate with the same offset
    outside = np.flatnonzero(~np.isfinite(bench_t))
    bench_t[outside] = uptime[outside] + epoch.clock_offset_s
    return uptime, rate, bench_t


def _add_temperatures(frame: pd.DataFrame, bench_t: np.ndarray, tt: np.ndarray) -> None:
    """Sensor readings interpolated at each bin (NaN where the file has none around it)."""
    for i, column in enumerate(("t1_c", "t2_c", "housing_c"), start=1):
        frame[column] = (np.interp(bench_t, tt[:, 0], tt[:, i], left=np.nan, right=np.nan) if len(tt)
                         else np.full(len(bench_t), np.nan))


def _add_logger(frame: pd.DataFrame, bench_t: np.ndarray, channels: dict[str, np.ndarray]) -> None:
    """Each logger channel as a column logger.<name>, interpolated at each bin; before its first and
    after its last reading in the file the nearest is held (the logger is polled with the chamber,
    through the whole recording, but its first poll may come a poll interval after the first gyro
    sample). A broken sensor's readings (null) are bridged from its good neighbours, and the run held
    while it was broken (bench.engine.holds.LoggerSensorBroken), so those rows are not valid."""
    for name, tt in channels.items():   # in the order the channels first appear; sorted by time only,
        # as the readings came: a tie keeps its order
        frame[f"{LOGGER_PREFIX}{name}"] = (np.interp(bench_t, tt[:, 0], tt[:, 1]) if len(tt)
                                           else np.full(len(bench_t), np.nan))


def _add_omega0(frame: pd.DataFrame, bench_t: np.ndarray, tb: np.ndarray, site: tuple[float, float]) -> None:
    """Each bin's table read-back (held until the next) and the Earth rate it sees, worked out once
    per read-back and picked per bin: elementwise, so the same numbers, and a run polled less often
    than it is binned (the 684 h benchmark unit: every 10 s) makes a fraction of the temporaries."""
    i = np.clip(count_at_or_below(tb[:, 0], bench_t) - 1, 0, len(tb) - 1)
    frame["outer_deg"], frame["inner_deg"] = tb[i, 1], tb[i, 2]   # read-back, for Omega_0's budget
    frame["outer_rate_dps"] = tb[i, 3]   # read-back, held: a rate plateau's input (scale factor)
    frame["omega0_dph"] = earth.earth_rate_projection(tb[:, 1], tb[:, 2], *site)[i]


def _table_moving(bench_t: np.ndarray, tb: np.ndarray, bin_s: float) -> np.ndarray:
    """Bins whose span, widened by the settle margin, meets a table read-back showing motion
    (a read-back holds until the next one). By row chunks: five index arrays a row otherwise."""
    moving = np.zeros(len(bench_t), dtype=bool)
    if not len(tb):
        return moving
    turning = np.maximum(np.abs(tb[:, 3]), np.abs(tb[:, 4])) > TABLE_MOVING_DPS
    seen = np.concatenate(([0], np.cumsum(turning)))        # moving read-backs before index i
    reach = 0.5 * bin_s + MOVE_MARGIN_S
    for a in range(0, len(bench_t), _FRAME_CHUNK_ROWS):
        t = bench_t[a:a + _FRAME_CHUNK_ROWS]
        first = np.maximum(count_at_or_below(tb[:, 0], t - reach) - 1, 0)
        last = count_at_or_below(tb[:, 0], t + reach)
        moving[a:a + len(t)] = seen[last] - seen[first] > 0
    return moving


def count_at_or_below(edges: np.ndarray, x: np.ndarray) -> np.ndarray:
    """np.searchsorted(edges, x, side="right") of sorted `edges`: how many are <= each x. When x is
    in order too, as a file's bins are, by one search per edge within x's range rather than one per
    x: the same integers, a fraction of the searches (each bin is looked up against the table's
    read-backs, for Omega_0 and the table's motion, on every pass over a run)."""
    if len(x) < 2 or not (x[1:] >= x[:-1]).all():   # out of order, or NaN: row by row
        return np.searchsorted(edges, x, side="right")
    below = int(np.searchsorted(edges, x[0], side="right"))   # counted for every x
    inner = edges[below:np.searchsorted(edges, x[-1], side="right")]
    return below + np.cumsum(np.bincount(np.searchsorted(x, inner, side="left"), minlength=len(x)))


def _intervals(events: list, opens: tuple[str, ...], closes: tuple[str, ...]) -> list[tuple[float, float]]:
    """Spans from an opening event to its closing one, within one file: a span the run never closed
    (killed during a hold or a move) lasts to the file's end."""
    spans, start = [], None
    for t, kind, _ in sorted(events):
        if kind in opens and start is None:
            start = t
        elif kind in closes and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, np.inf))
    return spans


def _in_intervals(bench_t: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(len(bench_t), dtype=bool)
    for a, b in spans:
        mask |= (bench_t >= a) & (bench_t <= b)
    return mask


def _segment_spans(events: list, labels: dict[int, str]) -> list[tuple[float, float, int]]:
    """One file's segments from its segment_start/segment_end events paired by name, numbered on from
    `labels` (extended); a later span wins where spans overlap. A segment a kill cut keeps its data up
    to the file's end."""
    open_at: dict[str, float] = {}
    spans = []
    for t, kind, label in sorted(events):
        if kind == "segment_start":
            open_at[label] = t
        elif kind == "segment_end" and label in open_at:
            spans.append((open_at.pop(label), t, label))
    spans += [(t, np.inf, label) for label, t in open_at.items()]
    numbered = []
    for a, b, label in sorted(spans):
        numbered.append((a, b, len(labels)))
        labels[len(labels)] = label
    return numbered


def _segment_column(bench_t: np.ndarray, spans: list[tuple[float, float, int]]) -> np.ndarray:
    """Integer segment per bin (NO_SEGMENT outside the spans)."""
    seg = np.full(len(bench_t), NO_SEGMENT, dtype=np.int64)
    for a, b, number in spans:
        seg[(bench_t >= a) & (bench_t < b)] = number
    return seg
