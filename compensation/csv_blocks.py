"""A canonical CSV read as consecutive blocks of rows, memory bounded whatever the file's length, with
load_csv's checks and messages: `bench apply` streams files of millions of rows.

The blocks are parsed by pyarrow's streaming CSV reader, the parser load_csv uses, so their values
are load_csv's bit for bit (pandas' chunked reader parses floats its own way, single-threaded); it
reads only the canonical columns, and reads them from a Python file object, so the SHA-256 of the
first iteration comes from the bytes parsed (no second read). A file pyarrow refuses (blanks in the
header, a short row, a bad cell) is read on as text, chunk by chunk; a bad cell is named by
load.text_columns over the whole file (the only whole-file read, on error), as load_csv names it.
"""

import hashlib
from collections.abc import Iterator
from contextlib import closing
from pathlib import Path
from typing import BinaryIO

import numpy as np
import pandas as pd
import pyarrow as pa
from pyarrow import csv as pa_csv

from compensation.load import (
    CsvChecks,
    LoadError,
    csv_columns,
    csv_convert_options,
    text_columns,
    text_numbers,
)
from compensation.time_steps import TimeSteps

PARSE_BLOCK_BYTES = 1 << 20   # bytes pyarrow parses at a time (about 12,000 rows at 1 Hz); its reader holds
# some 60 times this (190 MB over the imports at 4 MiB, 67 MB at 1 MiB), and parses no faster with more


class CsvBlocks:
    """The rows of a canonical (or mapped) CSV as DataFrames of `rows` rows each (the last fewer),
    each as load_csv's frame would have them: canonical columns, float64 (segment int64), index the
    0-based data row (file line = row + 2), attrs name / sources / segment_labels. Iterated anew,
    the file is read anew. The checks are load_csv's (CsvChecks): a bad row is refused at its block
    with load_csv's message, and the warnings (empty cells, gaps) come once, at the end of each full
    iteration, counted over the whole file.

    `sources` (path and SHA-256) is known once the file has been read to its end: it is [] in the
    blocks of the first iteration, filled after it. `steps` (time_s steps: the nominal step) is set
    by each full iteration."""

    def __init__(self, path: str | Path, column_map: dict[str, str] | None = None, rows: int = 1 << 18):
        if rows < 1:
            raise ValueError(f"rows must be at least 1, not {rows}")
        self.path = Path(path)
        self.column_map = dict(column_map or {})
        self.rows = rows
        self.name = self.path.stem
        self.sources: list[dict] = []
        self.steps: TimeSteps | None = None
        self._columns: list[str] | None = None

    @property
    def columns(self) -> list[str]:
        """The canonical columns the file has (its header read once; LoadError if one is missing)."""
        if self._columns is None:
            self._columns = list(csv_columns(self.path, self.column_map))
        return self._columns

    def __iter__(self) -> Iterator[pd.DataFrame]:
        used = csv_columns(self.path, self.column_map)
        self._columns = list(used)
        checks = CsvChecks(self.path, used)
        with (_HashedFile(self.path) if not self.sources else open(self.path, "rb") as file,
              closing(self._parsed(file, used)) as blocks):   # the parser stops before its file closes
            for block in blocks:
                try:
                    checks.check(block)
                except LoadError:
                    # load_csv parses the whole file before its checks: a bad cell further on is the error
                    for _ in blocks:
                        pass
                    raise
                block.attrs.update(name=self.name, sources=list(self.sources), segment_labels={})
                yield block
            if not self.sources:
                self.sources = [{"path": str(self.path), "sha256": file.hexdigest()}]
        checks.finish(stacklevel=2)
        self.steps = checks.steps

    def _parsed(self, file: "_HashedFile | BinaryIO", used: dict[str, str]) -> Iterator[pd.DataFrame]:
        """The file's rows in blocks, float64 in the canonical columns, not yet checked."""
        names = list(dict.fromkeys(used.values()))
        done = 0
        reader = None
        try:
            reader = pa_csv.open_csv(file, read_options=pa_csv.ReadOptions(block_size=PARSE_BLOCK_BYTES),
                                     convert_options=csv_convert_options(names))
            for table in _row_tables(reader, self.rows):
                columns = {name: table.column(name).to_numpy() for name in names}
                if any(np.isinf(values).any() for values in columns.values()):
                    text_columns(self.path, list(used.values()))   # raises, naming the first infinite cell
                yield _frame(columns, used, done)
                done += table.num_rows
        except pa.ArrowException:
            yield from self._text_blocks(used, done)
        finally:
            if reader is not None:
                reader.close()

    def _text_blocks(self, used: dict[str, str], start: int) -> Iterator[pd.DataFrame]:
        """The rows from `start` on, read as text chunk by chunk and converted cell by cell (slow)."""
        names = list(dict.fromkeys(used.values()))
        row = 0
        try:
            with pd.read_csv(self.path, dtype=str, keep_default_na=False,   # all columns: as text_columns
                             skipinitialspace=True, chunksize=self.rows) as chunks:   # closed on a refusal too
                for chunk in chunks:
                    skip = max(start - row, 0)   # rows pyarrow gave (whole chunks: its blocks are `rows` long)
                    first, row = row + skip, row + len(chunk)
                    if row <= start:
                        continue
                    columns = {}
                    for name in names:
                        values, not_a_number = text_numbers(chunk[name].iloc[skip:].str.strip())
                        if not_a_number.any() or np.isinf(values).any():
                            text_columns(self.path, list(used.values()))   # raises, naming the first bad cell
                        columns[name] = values
                    yield _frame(columns, used, first)
        except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as e:
            text_columns(self.path, list(used.values()))   # raises load_csv's message for the whole file
            raise LoadError(f"{self.path}: not readable as CSV: {str(e).strip()}") from e


def _row_tables(batches: pa_csv.CSVStreamingReader, rows: int) -> Iterator[pa.Table]:
    """pyarrow's record batches (cut by bytes) regrouped into tables of `rows` rows, the last fewer."""
    pending: list[pa.RecordBatch] = []
    count = 0
    for batch in batches:
        pending.append(batch)
        count += batch.num_rows
        while count >= rows:
            table = pa.Table.from_batches(pending)
            yield table.slice(0, rows)
            rest = table.slice(rows)
            pending, count = rest.to_batches(), rest.num_rows
    if count:
        yield pa.Table.from_batches(pending)


def _frame(columns: dict[str, np.ndarray], used: dict[str, str], start: int) -> pd.DataFrame:
    """A block under the canonical names (a file column mapped twice appears twice), index its rows;
    the arrays become its columns as they are (not copied into one 2-D block)."""
    n = len(next(iter(columns.values())))
    return pd.DataFrame({c: columns[name] for c, name in used.items()}, index=pd.RangeIndex(start, start + n),
                        copy=False)


class _HashedFile:
    """The file for the parser to read, the SHA-256 of its bytes computed as they are read."""

    def __init__(self, path: Path):
        self._file = open(path, "rb")   # closed by __exit__
        self._digest = hashlib.sha256()

    def read(self, size: int = -1) -> bytes:
        data = self._file.read(size)
        self._digest.update(data)   # releases the GIL on large reads
        return data

    def readable(self) -> bool:
        return True

    @property
    def closed(self) -> bool:
        return self._file.closed

    def close(self) -> None:
        self._file.close()

    def hexdigest(self) -> str:
        """The whole file's digest: what the parse left unread (after a fallback to text) is read now."""
        while self.read(1 << 20):
            pass
        return self._digest.hexdigest()

    def __enter__(self) -> "_HashedFile":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
