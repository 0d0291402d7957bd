"""What every streamed pass over a run needs first, read block by block: its shape (nominal time
step, time span) and its model inputs' low-passes, kept on disk.

Shared by the streamed residuals (compensation.streamed_residuals: `bench apply`, the report's
analysis) and the fit's stack (compensation.stack): all must see the same inputs as the in-memory
`model_inputs`.
"""

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from compensation.inputs import Processing
from compensation.models import ModelInputs
from compensation.streamed_lowpass import FilteredSignal, StreamedLowPass
from compensation.time_steps import TimeSteps

BLOCK_ROWS = 1 << 18   # rows per block of a run held in memory


class FrameBlocks:
    """A run already in memory (a loaded recording) seen as row blocks, like a CsvBlocks."""

    def __init__(self, frame: pd.DataFrame, rows: int = BLOCK_ROWS):
        self._frame = frame
        self._rows = rows
        self.columns = list(frame.columns)
        self.name = str(frame.attrs.get("name", ""))

    def __len__(self) -> int:
        return len(self._frame)

    @property
    def attrs(self) -> dict:
        return self._frame.attrs

    def frame(self) -> pd.DataFrame:
        return self._frame

    def __iter__(self) -> Iterator[pd.DataFrame]:
        for start in range(0, len(self._frame), self._rows):
            yield self._frame.iloc[start:start + self._rows]


@dataclass(frozen=True)
class RunShape:
    dt_s: float          # nominal step of all rows (the temperatures' filters)
    span_s: float        # time span of all rows (ptp of time_s)


class RowSurvey:
    """Every row's time steps and time span, taken block by block; each block is checked for the
    temperature columns `processing` makes model inputs of (None: no model inputs)."""

    def __init__(self, processing: Processing | None):
        self._processing = processing
        self.steps = TimeSteps()
        self._first_s, self._last_s = np.inf, -np.inf

    def add(self, block: pd.DataFrame) -> np.ndarray:
        """The next block; returns its time stamps."""
        if self._processing is not None:
            check_temperatures(block, self._processing)
        time_s = column(block, "time_s")
        self.steps.add(time_s)
        if np.isfinite(time_s).any():
            self._first_s = min(self._first_s, float(np.nanmin(time_s)))
            self._last_s = max(self._last_s, float(np.nanmax(time_s)))
        return time_s

    def shape(self) -> RunShape:
        return RunShape(nominal_step(self.steps.median(positive_only=True)), self._last_s - self._first_s)


def survey(blocks: Iterable[pd.DataFrame], processing: Processing) -> RunShape:
    """One pass over the run: its time steps and span; a missing temperature column (or, for a CSV, a
    bad cell) is refused here, before anything is computed or written."""
    rows = RowSurvey(processing)
    for block in blocks:
        rows.add(block)
    return rows.shape()


def check_temperatures(block: pd.DataFrame, processing: Processing) -> None:
    """Refuse a run without a temperature column the model inputs are made of."""
    used = (processing.model1_sensor, *processing.dt_pair, processing.housing_sensor)
    if missing := [c for c in dict.fromkeys(used) if c not in block]:
        raise ValueError(f"{block.attrs.get('name', 'the data')}: no temperature column "
                         f"{', '.join(missing)} (a logger channel the run did not record?)")


def nominal_step(dt_s: float) -> float:
    """A nominal sample interval, s (compensation.filters.sample_interval's median of the steps), or
    why there is none."""
    if not np.isfinite(dt_s):
        raise ValueError("need at least two increasing time stamps to know the sample interval")
    return dt_s


class FilteredInputs:
    """The low-passed dT, model (1) temperature and T_K of every row of a run, on disk, and the
    model inputs of any block of its rows from them (equal to `model_inputs` over the whole run)."""

    def __init__(self, blocks: Iterable[pd.DataFrame], processing: Processing, dt_s: float, workdir: Path):
        first, second = processing.dt_pair
        signals = {"dt": lambda b: column(b, first) - column(b, second),
                   "temperature": lambda b: column(b, processing.model1_sensor),
                   "housing": lambda b: column(b, processing.housing_sensor)}
        filters = {key: StreamedLowPass(processing.lowpass, dt_s, workdir) for key in signals}
        try:
            for block in blocks:
                time_s = column(block, "time_s")
                for key, values in signals.items():
                    filters[key].feed(time_s, values(block))
        except BaseException:   # a bad cell or Ctrl-C in this pass: no file left open behind it
            for f in filters.values():
                f.close()
            raise
        self._signals: dict[str, FilteredSignal] = {key: f.finish() for key, f in filters.items()}

    def of(self, block: pd.DataFrame, start: int) -> ModelInputs:
        """Model inputs of `block`, the run's rows from `start`."""
        stop, s = start + len(block), self._signals
        return ModelInputs(temperature_c=s["temperature"].read(start, stop), dt_c=s["dt"].read(start, stop),
                           grad_c_per_s=s["dt"].derivative(start, stop), housing_c=s["housing"].read(start, stop),
                           uptime_s=column(block, "time_s"))

    def close(self) -> None:
        for signal in self._signals.values():
            signal.close()

    def __enter__(self) -> "FilteredInputs":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def column(block: pd.DataFrame, name: str) -> np.ndarray:
    return block[name].to_numpy(dtype=np.float64)
