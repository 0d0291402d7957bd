"""What the report shows, computed once through the compensation package's public functions.

No science lives here: B_TC, the residuals, their low-pass and metrics are computed once per run
and model by `compensation.streamed_residuals.RunResiduals`, which reads the run by row blocks and
keeps the residuals on disk: what stays in memory is the metrics and each curve's trace as its
figure draws it, whatever the run's length. `processing` is the specification's measurand (its
filter, Omega_0 from the table geometry), never the calibration's: the calibration only supplies
B_TC. The window (valid rows of the segments the procedure tags, less the spec's excluded ones) is
filtered apart from the excluded rows, as the judged drift is, so the plotted curve over the window
is the one the verdict was measured on. The only fits made here are the model comparison's, and the
report says they are refits on the sweep, not the calibration under test.
"""

import warnings
from dataclasses import dataclass

import numpy as np

import compensation as comp
from compensation.evaluate import RunEvaluation
from compensation.fit import WarmupBoundWarning
from compensation.noise_model import NoiseFit, NoiseFitError, fit_noise
from compensation.schema import META_GYRO
from compensation.streamed_residuals import RunResiduals
from compensation.streamed_window import PeakToPeak
from reports.decimate import StreamedTrace
from reports.runs import Run
from reports.temperatures import RunTemperatures, run_temperatures

MODEL_NAMES = ("1", "3", "4")


@dataclass(frozen=True, eq=False)
class Traces:
    """A run's low-pass residuals over its valid rows, as its figures draw them (hours, deg/h; at most
    about reports.decimate.MAX_POINTS points each): what the report keeps of the curves."""

    raw: tuple[np.ndarray, np.ndarray]           # rate - Omega_0
    compensated: tuple[np.ndarray, np.ndarray]   # rate - Omega_0 - B_TC


@dataclass(frozen=True, eq=False)
class RunAnalysis:
    run: Run
    excluded: tuple[str, ...]            # segment labels left out of the window
    evaluation: RunEvaluation            # raw vs compensated, the window and per segment
    traces: Traces
    rate_hz: float                       # of the valid rows (their nominal step)
    valid_s_by_segment: dict[str, float]  # segment label -> valid seconds loaded
    valid_span_s: tuple[float, float]    # first and last uptime of the valid rows, s (NaN: none)
    omega0_by_segment: dict[str, float]   # segment label -> mean Omega_0, deg/h
    segment_starts_s: dict[str, float]    # segment label -> first uptime, s
    raw_adev: comp.AllanDeviation
    comp_adev: comp.AllanDeviation
    comp_noise: NoiseFit | NoiseFitError   # IEEE Std 952 model of comp_adev, or why it has none
    temperatures: RunTemperatures          # the sensors' traces and the temperatures the valid rows reached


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
    """Metrics, traces, Allan deviations and Omega_0 of one run under `fit` (None: raw only), read by
    row blocks with its residuals on disk; `excluded`: segment labels left out of the window (the
    spec's warm-up segments)."""
    with RunResiduals(run.blocks, fit, processing, excluded, name=run.name) as r:
        raw, compensated = (StreamedTrace(r.valid_rows, r.dt_s) for _ in range(2))
        for rows in r.filtered():
            raw.add(rows.time_s, rows.raw)
            compensated.add(rows.time_s, rows.compensated)
        comp_adev = r.allan("compensated")
        return RunAnalysis(run=run, excluded=excluded, evaluation=r.evaluation,
                           traces=Traces(raw.hours(), compensated.hours()), rate_hz=r.rate_hz,
                           valid_s_by_segment=r.valid_s_by_segment, valid_span_s=r.valid_span_s,
                           omega0_by_segment=r.omega0_by_segment, segment_starts_s=r.segment_starts_s,
                           raw_adev=r.allan("raw"), comp_adev=comp_adev,
                           comp_noise=_noise_fit(run, comp_adev, r.rate_hz),
                           temperatures=run_temperatures(run.blocks, r.row_dt_s))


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


def compare_models(sweeps: list[Run], analyses: tuple[RunAnalysis, ...], fit_processing: comp.Processing,
                   processing: comp.Processing) -> ModelComparison:
    """Refit (1)(3)(4) on the sweeps with `fit_processing` and evaluate every analysed run under the
    spec's `processing` (over the analysis' window; its raw side is the analysis'): what model (4)
    buys over (1) and (3). The calibration under test is never reused as a refit: its coefficients
    may have been edited."""
    fits, drift, traces, failures = {}, {}, {}, {}
    for model in MODEL_NAMES:
        try:
            with warnings.catch_warnings():
                # shown as the condition number and tau; these refits are information, not the calibration
                warnings.simplefilter("ignore", comp.CollinearityWarning)
                warnings.simplefilter("ignore", WarmupBoundWarning)
                fitted = comp.fit([r.blocks for r in sweeps], model, fit_processing)
        except ValueError as e:
            failures[model] = str(e)
            continue
        fits[model] = fitted
        drift[model] = {}
        for a in analyses:
            trace = a.run is sweeps[0]
            drift[model][a.run.name], traced = _window_drift(a, fitted, processing, trace)
            if trace:
                traces[model] = traced
    return ModelComparison(fits=fits, drift_by_run=drift, sweep_traces=traces, failures=failures)


def _window_drift(a: RunAnalysis, fit: comp.Fit, processing: comp.Processing,
                  trace: bool) -> tuple[float, tuple[np.ndarray, np.ndarray] | None]:
    """drift_pp_dph as the metrics table reads it (peak-to-peak of the filtered compensated residual
    over the window; NaN without one) of the analysed run under `fit`, and its trace if asked."""
    drift = PeakToPeak()
    with RunResiduals(a.run.blocks, fit, processing, a.excluded, measured=False) as r:
        traced = StreamedTrace(r.valid_rows, r.dt_s) if trace else None
        for block in r.filtered():
            if block.in_window:
                drift.add(block.compensated)
            if traced is not None:
                traced.add(block.time_s, block.compensated)
    return drift.value, (traced.hours() if traced is not None else None)
