"""Acceptance metrics of a rate residual (DESIGN.md), all in deg/h unless named otherwise.

- drift_pp_dph: peak-to-peak of the low-pass-filtered residual over the window (the paper's usage);
- bias_stability_100s_dph: 1-sigma of consecutive 100 s averages (IEEE Std 647 style);
- arw_dpsh: angle random walk, the -1/2 line of the Allan deviation read at tau = 1 s, deg/sqrt(h);
- bias_instability_dph: flat minimum of the Allan deviation / 0.664.
"""

from dataclasses import asdict, dataclass

import numpy as np

from compensation.allan import FLICKER_FACTOR, SECONDS_PER_HOUR, AllanDeviation, oadev

AVERAGING_S = 100.0          # window of the bias-stability averages, s
ARW_SLOPE_BAND = (-0.75, -0.25)  # log-log slopes counted as the white-rate (-1/2) region
MAX_TAU_FRACTION = 1 / 8     # Allan values beyond duration/8 rest on too few pairs to trust


@dataclass(frozen=True)
class ResidualMetrics:
    drift_pp_dph: float
    bias_stability_100s_dph: float
    arw_dpsh: float
    bias_instability_dph: float
    duration_s: float

    def as_dict(self) -> dict:
        return asdict(self)


NO_METRICS = ResidualMetrics(float("nan"), float("nan"), float("nan"), float("nan"), 0.0)   # an empty window


def angle_random_walk(ad: AllanDeviation) -> float:
    """ARW in deg/sqrt(h) from the -1/2 slope region; NaN if the curve shows none."""
    if len(ad.adev) < 2:
        return float("nan")
    slopes = np.diff(np.log(ad.adev)) / np.diff(np.log(ad.taus_s))
    on_line = (slopes > ARW_SLOPE_BAND[0]) & (slopes < ARW_SLOPE_BAND[1])
    if not on_line.any():
        return float("nan")
    pts = np.zeros(len(ad.adev), dtype=bool)
    pts[:-1] |= on_line
    pts[1:] |= on_line
    # sigma(tau) = N / sqrt(tau): N in deg/h*sqrt(s), divided by sqrt(3600 s/h) -> deg/sqrt(h)
    n_dph_sqrt_s = np.exp(np.median(np.log(ad.adev[pts] * np.sqrt(ad.taus_s[pts]))))
    return float(n_dph_sqrt_s / np.sqrt(SECONDS_PER_HOUR))


def bias_instability(ad: AllanDeviation, duration_s: float) -> float:
    """Flat minimum of the Allan deviation over trustworthy taus, / 0.664, deg/h."""
    if len(ad.taus_s) == 0:
        return float("nan")
    usable = ad.taus_s <= max(duration_s * MAX_TAU_FRACTION, ad.taus_s[0])
    return float(ad.adev[usable].min() / FLICKER_FACTOR)


def bias_stability(residual: np.ndarray, dt_s: float, window_s: float = AVERAGING_S) -> float:
    """1-sigma of consecutive non-overlapping window averages, deg/h."""
    per = averaging_rows(dt_s, window_s)
    n = len(residual) // per
    return stability_of_means(residual[: n * per].reshape(n, per).mean(axis=1))


def averaging_rows(dt_s: float, window_s: float = AVERAGING_S) -> int:
    """Rows per bias-stability average."""
    return int(round(window_s / dt_s))


def stability_of_means(means: np.ndarray) -> float:
    """1-sigma of the window averages; NaN with fewer than two."""
    return float(means.std(ddof=1)) if len(means) >= 2 else float("nan")


def residual_metrics(residual: np.ndarray, filtered: np.ndarray, dt_s: float) -> ResidualMetrics:
    """Metrics of one window: `residual` unfiltered, `filtered` its low-pass (same rows)."""
    if len(residual) == 0:
        return NO_METRICS
    return window_metrics(float(np.ptp(filtered)), bias_stability(residual, dt_s),
                          oadev(residual, 1.0 / dt_s), len(residual) * dt_s)


def window_metrics(drift_pp_dph: float, stability_dph: float, ad: AllanDeviation,
                   duration_s: float) -> ResidualMetrics:
    """A window's metrics from its parts (a whole residual's, or a streamed run's accumulated ones)."""
    return ResidualMetrics(drift_pp_dph=drift_pp_dph, bias_stability_100s_dph=stability_dph,
                           arw_dpsh=angle_random_walk(ad), bias_instability_dph=bias_instability(ad, duration_s),
                           duration_s=float(duration_s))


def improvement(raw: ResidualMetrics, compensated: ResidualMetrics) -> float:
    """Improvement factor: raw drift / compensated drift."""
    if compensated.drift_pp_dph > 0:
        return raw.drift_pp_dph / compensated.drift_pp_dph
    return float("inf")

