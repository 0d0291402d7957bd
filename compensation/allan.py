"""Overlapping Allan deviation of a rate signal, and the noise terms read from it.

Rate samples are "frequency" data in Allan terms (IEEE Std 952/1554). The deviation at tau = m*tau0
is the RMS difference of consecutive m-sample window means over all overlapping window pairs
(NIST SP 1065 eq. 11), computed from one cumulative sum with in-place differences, so 1e7 samples
take a fraction of a second. Results agree with allantools `oadev(data_type='freq')`.
"""

from dataclasses import dataclass

import numpy as np

# Bias instability is the flat minimum of the Allan deviation divided by this factor (IEEE 952,
# flicker floor: sigma_min = sqrt(2 ln 2 / pi) * B = 0.664 B).
FLICKER_FACTOR = 0.664
SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class AllanDeviation:
    taus_s: np.ndarray       # averaging times, s
    adev: np.ndarray         # Allan deviation at each tau, in the rate's unit (deg/h)
    pairs: np.ndarray        # number of overlapping window pairs behind each value


def octave_factors(n_samples: int) -> np.ndarray:
    """Averaging factors 1, 2, 4, ... that leave at least two window pairs (allantools' octave list)."""
    if n_samples < 3:
        return np.zeros(0, dtype=np.int64)
    factors = 2 ** np.arange(int(np.floor(np.log2(n_samples + 1))) + 1)
    return factors[n_samples + 1 - 2 * factors > 1]


def oadev(rate: np.ndarray, rate_hz: float = 1.0, factors: np.ndarray | None = None) -> AllanDeviation:
    """Overlapping Allan deviation of uniformly sampled `rate` (any unit), octave taus by default."""
    y = np.asarray(rate, dtype=np.float64)
    # Phase (integrated rate, mean removed for precision), with a leading zero: x[k] = sum(y[:k]).
    phase = np.empty(len(y) + 1)
    phase[0] = 0.0
    np.cumsum(y - y.mean(), out=phase[1:])
    return phase_oadev(phase, rate_hz, factors)


def phase_oadev(phase, rate_hz: float = 1.0, factors: np.ndarray | None = None) -> AllanDeviation:
    """Overlapping Allan deviation from the phase x[0..n] of n rate samples: `phase` is an array or
    anything that slices like one (a streamed run's phase read back from disk block by block)."""
    if factors is None:
        factors = octave_factors(len(phase) - 1)
    devs = np.array([_second_difference_power(phase, int(m)) for m in factors])
    pairs = len(phase) - 2 * np.asarray(factors, dtype=np.int64)
    devs = np.sqrt(devs / (2.0 * pairs)) / factors
    return AllanDeviation(taus_s=np.asarray(factors, dtype=np.float64) / rate_hz,
                          adev=devs, pairs=pairs)


_BLOCK = 1 << 15  # samples per pass: three work blocks stay in L2 cache, so memory is read ~once


def _second_difference_power(phase, m: int) -> float:
    """Sum over k of (x[k+2m] - 2 x[k+m] + x[k])^2, computed block by block in cache."""
    n = len(phase) - 2 * m
    ahead = np.empty(_BLOCK)
    behind = np.empty(_BLOCK)
    total = 0.0
    for start in range(0, n, _BLOCK):
        stop = min(start + _BLOCK, n)
        a, b = ahead[: stop - start], behind[: stop - start]
        np.subtract(phase[start + 2 * m: stop + 2 * m], phase[start + m: stop + m], out=a)
        np.subtract(phase[start + m: stop + m], phase[start:stop], out=b)
        np.subtract(a, b, out=a)
        total += float(np.dot(a, a))
    return total
