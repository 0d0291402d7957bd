"""From a canonical frame to what the models need: filtered sensors, dT, gradT, Omega_0.

Temperatures are filtered over every row of a gap-free piece (they are not disturbed by table
moves or holds); the fit and the metrics then use the rows marked `valid` only.
"""

from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
import pandas as pd

from compensation.filters import LowPass, contiguous_pieces, sample_interval, time_derivative
from compensation.models import ModelInputs

TEMPERATURE_COLUMNS = ("t1_c", "t2_c", "housing_c")
LOGGER_PREFIX = "logger."   # a temperature logger channel's column: logger.<channel name>, degC
REQUIRED_COLUMNS = ("time_s", "rate_dph") + TEMPERATURE_COLUMNS
OPTIONAL_COLUMNS = ("omega0_dph", "segment", "valid")
NO_SEGMENT = -1


@dataclass(frozen=True)
class Processing:
    """How a frame is turned into model inputs; recorded in every calibration file."""

    lowpass: LowPass = LowPass()
    model1_sensor: str = "t1_c"                 # model (1)'s single temperature
    dt_pair: tuple[str, str] = ("t1_c", "t2_c")  # dT = first - second
    housing_sensor: str = "housing_c"           # T_K
    omega0: Literal["given", "segment"] = "given"  # omega0_dph column, or a mean per segment

    def __post_init__(self) -> None:
        for parameter, sensor in (("model1_sensor", self.model1_sensor), ("dt_pair", self.dt_pair[0]),
                                  ("dt_pair", self.dt_pair[1]), ("housing_sensor", self.housing_sensor)):
            if not is_temperature_column(sensor):
                raise ValueError(f"{parameter}: {sensor!r} is not a temperature column; "
                                 f"choose from {', '.join(TEMPERATURE_COLUMNS)} or a logger channel "
                                 f"({LOGGER_PREFIX}<name>)")

    def as_dict(self) -> dict:
        out = asdict(self)
        out["lowpass"] = self.lowpass.as_dict()
        out["dt_pair"] = list(self.dt_pair)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "Processing":
        lp = d["lowpass"]
        return cls(lowpass=LowPass(cutoff_period_s=float(lp["cutoff_period_s"]), order=int(lp["order"])),
                   model1_sensor=d["model1_sensor"], dt_pair=tuple(d["dt_pair"]),
                   housing_sensor=d["housing_sensor"], omega0=d["omega0"])


def is_temperature_column(name: str) -> bool:
    """One of the gyro's own sensors, or a temperature logger channel."""
    return name in TEMPERATURE_COLUMNS or (name.startswith(LOGGER_PREFIX) and len(name) > len(LOGGER_PREFIX))


def logger_columns(frame: pd.DataFrame) -> list[str]:
    """The frame's logger channel columns, in their order."""
    return [c for c in frame.columns if isinstance(c, str) and c.startswith(LOGGER_PREFIX)]


def measured_spans(time_s: np.ndarray, values: np.ndarray, dt_s: float | None = None) -> list[slice]:
    """Per gap-free piece (split at gaps and time resets), the rows from its first finite value to
    its last: nothing is extended beyond what was measured (a recording resumed after a kill starts
    with gyro samples before the first temperature reading). `dt_s`: the sample interval when known."""
    spans = []
    for piece in contiguous_pieces(time_s, dt_s or sample_interval(time_s)):
        known = np.flatnonzero(np.isfinite(values[piece]))
        if len(known):
            spans.append(slice(piece.start + int(known[0]), piece.start + int(known[-1]) + 1))
    return spans


def filtered(time_s: np.ndarray, values: np.ndarray, lowpass: LowPass, dt_s: float | None = None) -> np.ndarray:
    """Low-pass a signal span by span (`measured_spans`; NaN outside them); missing values inside a
    span are bridged linearly first (those rows stay out of fits by `valid_rows`)."""
    dt_s = dt_s or sample_interval(time_s)
    out = np.full(len(values), np.nan)
    for span in measured_spans(time_s, values, dt_s):
        out[span] = lowpass.apply(bridged(time_s[span], values[span]), dt_s)
    return out


def bridged(time_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """`values` with each missing (non-finite) value linearly interpolated in time between its known
    neighbours; the first and last values must be known. Each bridged value depends on those two
    neighbours only, so bridging a run on its own gives the same bits as bridging the whole span."""
    known = np.isfinite(values)
    if known.all():
        return values
    return np.interp(time_s, time_s[known], values[known])


def model_inputs(frame: pd.DataFrame, processing: Processing) -> ModelInputs:
    """Filtered model inputs for every row of `frame`."""
    lp = processing.lowpass
    used = (processing.model1_sensor, *processing.dt_pair, processing.housing_sensor)
    if missing := [name for name in dict.fromkeys(used) if name not in frame]:
        raise ValueError(f"{frame.attrs.get('name', 'the data')}: no temperature column "
                         f"{', '.join(missing)} (a logger channel the run did not record?)")
    time_s = frame["time_s"].to_numpy(dtype=np.float64)
    column = lambda name: frame[name].to_numpy(dtype=np.float64)  # noqa: E731
    first, second = processing.dt_pair
    dt_s = sample_interval(time_s)   # once: a median over every row
    dt_c = filtered(time_s, column(first) - column(second), lp, dt_s)
    grad = np.full_like(dt_c, np.nan)
    for span in measured_spans(time_s, dt_c, dt_s):
        grad[span] = time_derivative(dt_c[span], dt_s)
    return ModelInputs(temperature_c=filtered(time_s, column(processing.model1_sensor), lp, dt_s),
                       dt_c=dt_c, grad_c_per_s=grad,
                       housing_c=filtered(time_s, column(processing.housing_sensor), lp, dt_s),
                       uptime_s=time_s)


def valid_rows(frame: pd.DataFrame) -> np.ndarray:
    """Rows to fit and evaluate: marked valid (not on hold, table still) with finite data."""
    mask = np.logical_and.reduce([np.isfinite(frame[c].to_numpy(dtype=np.float64)) for c in REQUIRED_COLUMNS])
    if "valid" in frame:
        mask &= frame["valid"].to_numpy(dtype=bool)
    return mask


def segments(frame: pd.DataFrame) -> np.ndarray:
    """Integer segment label per row (NO_SEGMENT when the frame has none)."""
    if "segment" not in frame:
        return np.full(len(frame), NO_SEGMENT, dtype=np.int64)
    return frame["segment"].fillna(NO_SEGMENT).to_numpy(dtype=np.int64)


def window_of(frame: pd.DataFrame, excluded: tuple[str, ...] = ()) -> np.ndarray:
    """Per valid row (valid_rows): in a tagged segment whose label is not `excluded` (the spec's
    warm-up segments). The window every window-wide metric (drift_pp) is read over."""
    labels = frame.attrs.get("segment_labels", {})
    segment = segments(frame)[valid_rows(frame)]
    left_out = [int(n) for n, label in labels.items() if str(label) in excluded]
    return (segment >= 0) & ~np.isin(segment, left_out)


def omega0(frame: pd.DataFrame, processing: Processing, bias_tc_dph: np.ndarray) -> np.ndarray:
    """Omega_0 per row, deg/h: the frame's omega0_dph, or per segment the mean of rate - B_TC."""
    if processing.omega0 == "given":
        return omega0_of(frame, processing, {})
    rate = frame["rate_dph"].to_numpy(dtype=np.float64) - bias_tc_dph
    mask = valid_rows(frame)
    seg = segments(frame)
    return omega0_of(frame, processing, {int(label): rate[mask & (seg == label)].mean()
                                         for label in np.unique(seg[mask])})


def omega0_of(block: pd.DataFrame, processing: Processing, segment_means: dict[int, float]) -> np.ndarray:
    """Omega_0 per row of a frame or of a block of one: its omega0_dph, or its segment's mean of
    rate - B_TC from `segment_means` (NaN for a segment without valid rows); a run streamed block by
    block passes the means it summed over the whole run."""
    if processing.omega0 == "given":
        if "omega0_dph" not in block:
            raise ValueError("the data has no omega0_dph column (no table angles or reference rate); "
                             "use omega0 estimated per segment (--omega0 segment)")
        return block["omega0_dph"].to_numpy(dtype=np.float64)
    labels, row_label = np.unique(segments(block), return_inverse=True)
    return np.array([segment_means.get(int(s), np.nan) for s in labels], dtype=np.float64)[row_label]
