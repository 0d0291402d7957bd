"""float64 rows in a temporary file, written and read in place: what a run streamed block by block
keeps per row (filtered signals, B_TC, residuals, phase) lives on disk, not in the process.

os.pwrite / os.preadv rather than numpy.memmap: mapped pages count in the process's resident memory.
"""

import os
import tempfile
import weakref
from pathlib import Path

import numpy as np

CHUNK_ROWS = 1 << 16   # rows per chunk a caller reads or writes at a time (512 KiB of float64)
_ROW = np.dtype(np.float64).itemsize


class ScratchError(OSError):
    """The temporary folder refused rows kept on disk (full, or over a file size limit)."""


class RowFile:
    """A float64 column on disk; it slices like an array (rows [a, b)), so `phase_oadev` reads it."""

    def __init__(self, workdir: Path, prefix: str = "rows-") -> None:
        fd, path = tempfile.mkstemp(prefix=prefix, suffix=".f64", dir=workdir)
        self.path = Path(path)
        self._fd = fd
        self._remove = weakref.finalize(self, _remove, fd, self.path)
        self.rows = 0   # one past the last row written

    def write(self, row: int, x: np.ndarray) -> None:
        view = memoryview(np.ascontiguousarray(x, dtype=np.float64)).cast("B")
        self.rows = max(self.rows, row + len(x))
        offset = row * _ROW
        while len(view):
            try:
                done = os.pwrite(self._fd, view, offset)
            except OSError as e:
                raise ScratchError(e.errno, f"{self.path.parent}: cannot write the rows kept on disk "
                                            f"({e.strerror}); set TMPDIR to a folder with room") from e
            view, offset = view[done:], offset + done

    def append(self, x: np.ndarray) -> None:
        self.write(self.rows, x)

    def write_nan(self, row: int, count: int) -> None:
        for a in range(row, row + count, CHUNK_ROWS):
            self.write(a, np.full(min(CHUNK_ROWS, row + count - a), np.nan))

    def read(self, start: int, stop: int) -> np.ndarray:
        out = np.empty(stop - start)
        view = memoryview(out).cast("B")
        offset = start * _ROW
        while len(view):
            done = os.preadv(self._fd, [view], offset)
            if done == 0:
                raise EOFError(f"{self.path}: rows [{start}, {stop}) were never written")
            view, offset = view[done:], offset + done
        return out

    def __len__(self) -> int:
        return self.rows

    def __getitem__(self, rows: slice) -> np.ndarray:
        start, stop, _ = rows.indices(self.rows)
        return self.read(start, max(start, stop))

    def close(self) -> None:
        self._remove()


class RowsFile:
    """float64 rows of `columns` values, row-major in one RowFile: a design's columns on disk (a fit's
    stack built from streamed input), read back by row blocks ([a:b] is a (b - a, columns) array)."""

    def __init__(self, workdir: Path, columns: int, prefix: str = "rows-") -> None:
        self.columns = columns
        self._values = RowFile(workdir, prefix)

    @property
    def path(self) -> Path:
        return self._values.path

    @property
    def shape(self) -> tuple[int, int]:
        return len(self), self.columns

    def append(self, rows: np.ndarray) -> None:
        self.write(len(self), rows)

    def write(self, row: int, rows: np.ndarray) -> None:
        """`rows` from row `row` on, over what was there."""
        if rows.ndim != 2 or rows.shape[1] != self.columns:
            raise ValueError(f"{self.path}: rows of {self.columns} values expected, got shape {rows.shape}")
        self._values.write(row * self.columns, rows.ravel())

    def __len__(self) -> int:
        return len(self._values) // self.columns

    def __getitem__(self, rows: slice) -> np.ndarray:
        start, stop, _ = rows.indices(len(self))
        stop = max(start, stop)
        return self._values.read(start * self.columns, stop * self.columns).reshape(stop - start, self.columns)

    def close(self) -> None:
        self._values.close()


def _remove(fd: int, path: Path) -> None:
    os.close(fd)
    path.unlink(missing_ok=True)
