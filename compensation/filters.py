"""Low-pass filtering of the quantized rate and of the temperatures, and gradT.

The gyro's 1 s rate is quantized to one pulse (about 1 deg/h), so both the drift metric and the
model inputs are read through a low-pass filter. We use a zero-phase Butterworth (scipy
`sosfiltfilt`: forward and backward, so the filtered trend is not delayed against temperature).
The ends are padded by odd reflection about a straight line fitted to the last cutoff period of
data: a linear trend passes unchanged up to the last sample (so neither drift nor gradT is
flattened at the ends), and the padding is not pinned to one noisy quantized sample.
"""

import functools
from dataclasses import dataclass

import numpy as np
from scipy import signal

# Each end is padded by this many end-value windows (or the piece's length - 1, if shorter), rows.
PAD_WINDOWS = 3


@dataclass(frozen=True)
class LowPass:
    """Zero-phase Butterworth low-pass; `cutoff_period_s` is the -6 dB period (filtfilt), s."""

    # s: one 4+4 dwell (30 min). Shorter windows leave ARW plus bias-instability wander
    # (~0.03 deg/h pp at 600 s) in the drift figure; linear trends pass unchanged (end padding).
    cutoff_period_s: float = 1800.0
    order: int = 2

    def __post_init__(self) -> None:
        if not 0 < self.cutoff_period_s < float("inf"):
            raise ValueError(f"low-pass cutoff_period_s must be a positive number of seconds, "
                             f"got {self.cutoff_period_s}")
        if self.order < 1:
            raise ValueError(f"low-pass order must be 1 or more, got {self.order}")

    def describe(self) -> str:
        return (f"zero-phase Butterworth low-pass, order {self.order} (applied forward and backward), "
                f"cutoff period {self.cutoff_period_s:g} s")

    def as_dict(self) -> dict:
        return {"kind": "butterworth_zero_phase", "order": self.order,
                "cutoff_period_s": self.cutoff_period_s, "description": self.describe()}

    def sections(self, dt_s: float) -> np.ndarray | None:
        """The filter's second-order sections at sample interval `dt_s`; None when the cutoff is at or
        above Nyquist (the filter then passes the signal through)."""
        nyquist_hz = 0.5 / dt_s
        cutoff_hz = 1.0 / self.cutoff_period_s
        if cutoff_hz >= nyquist_hz:
            return None
        return _butterworth(self.order, cutoff_hz / nyquist_hz)

    def window_rows(self, dt_s: float) -> int:
        """Rows in one cutoff period: the end-value fit's window (at most a piece's length)."""
        return int(np.ceil(self.cutoff_period_s / dt_s))

    def apply(self, x: np.ndarray, dt_s: float) -> np.ndarray:
        """Filter one uniformly sampled, gap-free piece; pieces too short to filter get their mean."""
        x = np.asarray(x, dtype=np.float64)
        sos = self.sections(dt_s)
        if sos is None:
            return x.copy()
        window = min(self.window_rows(dt_s), len(x))
        if len(x) < shortest_filtered(sos):
            return np.full_like(x, x.mean() if len(x) else np.nan)
        pad = min(len(x) - 1, PAD_WINDOWS * window)
        padded = np.concatenate([head_padding(x[:pad + 1], window), x, tail_padding(x[-pad - 1:], window)])
        return signal.sosfiltfilt(sos, padded, padtype=None)[pad:pad + len(x)]


def shortest_filtered(sos: np.ndarray) -> int:
    """Rows a piece needs to be filtered (scipy's filtfilt length rule); shorter ones get their mean."""
    return 3 * (2 * len(sos) + 1)


def head_padding(first: np.ndarray, window: int) -> np.ndarray:
    """The rows put before a piece whose first pad + 1 rows are `first`: rows 1..pad odd-reflected
    (in reverse order) about the end value of a line fitted to the first `window` rows."""
    return 2 * _end_value(first[:window][::-1]) - first[:0:-1]


def tail_padding(last: np.ndarray, window: int) -> np.ndarray:
    """The rows put after a piece whose last pad + 1 rows are `last`: the rows before its last one
    odd-reflected (in reverse order) about the end value of a line fitted to the last `window` rows."""
    return 2 * _end_value(last[-window:]) - last[-2::-1]


@functools.lru_cache(maxsize=64)
def _butterworth(order: int, cutoff: float) -> np.ndarray:
    """Second-order sections of the low-pass (cutoff as a fraction of Nyquist), designed once: the
    acceptance Monte Carlo filters thousands of pieces with the same filter."""
    return signal.butter(order, cutoff, output="sos")


def _end_value(x: np.ndarray) -> float:
    """Value at x[-1] of the least-squares line through x (robust to that sample's own noise)."""
    n = len(x)
    if n < 2:
        return float(x[-1])
    k = np.arange(n, dtype=np.float64) - (n - 1) / 2.0   # centred: slope and mean are independent
    slope = float(k @ x) / float(k @ k)
    return float(x.mean() + slope * (n - 1) / 2.0)


def time_derivative(x: np.ndarray, dt_s: float) -> np.ndarray:
    """d/dt of a filtered piece (central differences), in x's unit per second."""
    if len(x) < 2:
        return np.zeros_like(x)
    return np.gradient(x, dt_s)


def contiguous_pieces(time_s: np.ndarray, dt_s: float) -> list[slice]:
    """Slices of gap-free, increasing time: a new piece at every gap > 1.5 dt or time reset."""
    if len(time_s) == 0:
        return []
    breaks = np.flatnonzero(piece_breaks(np.diff(time_s), dt_s)) + 1
    edges = np.concatenate(([0], breaks, [len(time_s)]))
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def piece_breaks(step_s: np.ndarray, dt_s: float) -> np.ndarray:
    """Per time step (s): does a new piece start after it (a gap > 1.5 dt, or time not increasing)?"""
    return (step_s > 1.5 * dt_s) | (step_s <= 0)


def sample_interval(time_s: np.ndarray) -> float:
    """The frame's nominal sample interval, s (median step)."""
    step = np.diff(time_s)
    step = step[step > 0]
    if len(step) == 0:
        raise ValueError("need at least two increasing time stamps to know the sample interval")
    return float(np.median(step))
