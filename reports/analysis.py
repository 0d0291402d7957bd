"""What the report shows, computed once through the compensation package's public functions.

No science lives here: B_TC, the residuals and their low-pass are computed once per run and
model, with the functions `compensation.evaluate` uses (`residuals`, `filtered`, `valid_rows`,
`residual_metrics`), and the metrics are read from those same curves. `processing` is the
specification's measurand (its filter, Omega_0 from the table geometry), never the calibration's:
the calibration only supplies B_TC. The window (valid rows of the segments the procedure tags,
less the spec's excluded ones) is
filtered apart from the excluded rows, as the judged drift is, so the plotted curve over the window
is the one the verdict was measured on. The only fits made here are the model comparison's, and the
report says they are refits on the sweep, not the calibration under test.
"""

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

import compensation as comp
from compensation.evaluate import Comparison, RunEvaluation, compensated, residuals
from compensation.filters import sample_interval
from compensation.fit import WarmupBoundWarning
from compensation.inputs import filtered, omega0, segments, valid_rows, window_of
from compensation.metrics import residual_metrics
from compensation.noise_model import NoiseFit, NoiseFitError, fit_noise
from compensation.schema import META_GYRO
from reports.decimate import hours_trace
from reports.runs import Run

MODEL_NAMES = ("1", "3", "4")


@dataclass(frozen=True, eq=False)
class Curves:
    """Residuals of one run on its valid rows (table still, not on hold), deg/h."""

    uptime_s: np.ndarray
    raw_dph: np.ndarray            # rate - Omega_0, unfiltered
    comp_dph: np.ndarray           # rate - Omega_0 - B_TC, unfiltered
    raw_lp_dph: np.ndarray         # the same low-pass filtered (the drift metric's signal)
    comp_lp_dph: np.ndarray
    segment: np.ndarray            # segment number of each row, -1 outside segments
    window: np.ndarray             # rows of the window: in a segment, not one the spec excludes
    rate_hz: float


@dataclass(frozen=True, eq=False)
class RunAnalysis:
    run: Run
    evaluation: RunEvaluation        # raw vs compensated, whole run and per segment
    curves: Curves
    omega0_by_segment: dict[str, float]   # segment label -> mean Omega_0, deg/h
    segment_starts_s: dict[str, float]    # segment label -> first uptime, s
    raw_adev: comp.AllanDeviation
    comp_adev: comp.AllanDeviation
    comp_noise: NoiseFit | NoiseFitError   # IEEE Std 952 model of comp_adev, or why it has none


@dataclass(frozen=True, eq=False)
class ModelComparison:
    """Models (1)(3)(4) refitted on the sweep run(s), each evaluated on every run."""

    fits: dict[str, comp.Fit]
    drift_by_run: dict[str, dict[str, float]]   # model -> run name -> compensated drift_pp, deg/h
    sweep_traces: dict[str, tuple[np.ndarray, np.ndarray]]   # model -> the first sweep's filtered compensated
                                                             # residual as its figure draws it (h, deg/h)
    failures: dict[str, str]                     # model -> why it could not be fitted


def analyse_run(run: Run, fit: comp.Fit | None, processing: comp.Processing,
                excluded: tuple[str, ...] = ()) -> RunAnalysis:
    """Metrics, residual curves, Allan deviations and Omega_0 of one run under `fit` (None: raw only);
    `excluded`: segment labels left out of the window (the spec's warm-up segments)."""
    frame = run.frame
    bias = fit.bias_tc(frame) if fit is not None else np.zeros(len(frame))
    curves = _curves(frame, processing, bias, excluded)
    comp_adev = comp.oadev(curves.comp_dph, curves.rate_hz)
    return RunAnalysis(run=run, evaluation=_evaluation(run.name, curves, _labels(frame), excluded), curves=curves,
                       omega0_by_segment=_omega0_by_segment(frame, processing, bias),
                       segment_starts_s=_segment_starts(frame),
                       raw_adev=comp.oadev(curves.raw_dph, curves.rate_hz),
                       comp_adev=comp_adev, comp_noise=_noise_fit(run, comp_adev, curves.rate_hz))


def _noise_fit(run: Run, adev: comp.AllanDeviation, rate_hz: float) -> NoiseFit | NoiseFitError:
    """The five-term noise model of the compensated residual's Allan deviation (pulse weight from the
    recording), or the reason it cannot be fitted."""
    weight = run.metadata.get(META_GYRO, {}).get("pulse_weight_arcsec")
    if weight is None:
        return NoiseFitError("the recording states no gyro pulse_weight_arcsec")
    try:
        return fit_noise([adev], 1.0 / rate_hz, float(weight))
    except NoiseFitError as e:
        return e


def _curves(frame: pd.DataFrame, processing: comp.Processing, bias: np.ndarray,
            excluded: tuple[str, ...]) -> Curves:
    raw, compensated = residuals(frame, processing, bias)
    mask = valid_rows(frame)
    time_s = frame["time_s"].to_numpy(dtype=np.float64)[mask]
    segment = segments(frame)[mask]
    window = window_of(frame, excluded)
    return Curves(uptime_s=time_s, raw_dph=raw[mask], comp_dph=compensated[mask],
                  raw_lp_dph=_filtered_apart(time_s, raw[mask], window, processing.lowpass),
                  comp_lp_dph=_filtered_apart(time_s, compensated[mask], window, processing.lowpass),
                  segment=segment, window=window, rate_hz=1.0 / sample_interval(time_s))


def _filtered_apart(time_s: np.ndarray, values: np.ndarray, window: np.ndarray, lowpass: comp.LowPass) -> np.ndarray:
    """The low-pass of the window's rows and of the other rows, each on its own: excluded data never
    leaks into the window's filtered values."""
    out = np.full(len(values), np.nan)
    for rows in (window, ~window):
        if rows.sum() > 1:
            out[rows] = filtered(time_s[rows], values[rows], lowpass)
    return out


def _evaluation(name: str, c: Curves, labels: dict[int, str], excluded: tuple[str, ...]) -> RunEvaluation:
    """Raw vs compensated metrics of the window and of each segment, read from the run's curves."""
    dt_s = 1.0 / c.rate_hz

    def compare(rows: np.ndarray, label: str) -> Comparison:
        return Comparison(label, residual_metrics(c.raw_dph[rows], c.raw_lp_dph[rows], dt_s),
                          residual_metrics(c.comp_dph[rows], c.comp_lp_dph[rows], dt_s))

    per_segment = tuple(compare(c.segment == s, labels.get(int(s), str(s)))
                        for s in dict.fromkeys(c.segment.tolist()) if s >= 0)
    left_out = [label for n, label in labels.items() if label in excluded and (c.segment == n).any()]
    return RunEvaluation(name, compare(c.window, "whole run" + "".join(f" less {s}" for s in left_out)),
                         per_segment)


def _labels(frame: pd.DataFrame) -> dict[int, str]:
    return {int(k): str(v) for k, v in frame.attrs.get("segment_labels", {}).items()}


def _omega0_by_segment(frame: pd.DataFrame, processing: comp.Processing, bias: np.ndarray) -> dict[str, float]:
    reference = omega0(frame, processing, bias)
    seg = segments(frame)
    mask = valid_rows(frame)
    return {label: float(np.nanmean(reference[(seg == n) & mask]))
            for n, label in _labels(frame).items() if ((seg == n) & mask).any()}


def _segment_starts(frame: pd.DataFrame) -> dict[str, float]:
    seg = segments(frame)
    time_s = frame["time_s"].to_numpy(dtype=np.float64)
    return {label: float(time_s[seg == n][0]) for n, label in _labels(frame).items() if (seg == n).any()}


def compare_models(sweeps: list[Run], analyses: tuple[RunAnalysis, ...], fit_processing: comp.Processing,
                   processing: comp.Processing) -> ModelComparison:
    """Refit (1)(3)(4) on the sweeps with `fit_processing` and evaluate every analysed run under the
    spec's `processing` (over the analysis' window; its raw side is the analysis'): what model (4)
    buys over (1) and (3). The calibration under test is never reused as a refit: its coefficients
    may have been edited."""
    fits, drift, traces, failures = {}, {}, {}, {}
    frames = [r.frame for r in sweeps]
    for model in MODEL_NAMES:
        try:
            with warnings.catch_warnings():
                # shown as the condition number and tau; these refits are information, not the calibration
                warnings.simplefilter("ignore", comp.CollinearityWarning)
                warnings.simplefilter("ignore", WarmupBoundWarning)
                fitted = comp.fit(frames, model, fit_processing)
        except ValueError as e:
            failures[model] = str(e)
            continue
        fits[model] = fitted
        drift[model] = {}
        for a in analyses:
            c = a.curves
            filtered_dph = _filtered_apart(c.uptime_s, compensated(a.run.frame, processing, fitted.bias_tc(a.run.frame))
                                           [valid_rows(a.run.frame)], c.window, processing.lowpass)
            # drift_pp_dph as the metrics table reads it: peak-to-peak of the filtered residual over the window
            drift[model][a.run.name] = float(np.ptp(filtered_dph[c.window])) if c.window.any() else math.nan
            if a.run is sweeps[0]:   # its trace, not the curve: a long run's is tens of MB
                traces[model] = hours_trace(c.uptime_s, filtered_dph)
    return ModelComparison(fits=fits, drift_by_run=drift, sweep_traces=traces, failures=failures)
