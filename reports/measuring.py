"""The judged values of one verification run, each with its uncertainty budget, and the Earth-rate
self-check of its setup.

Every requirement in the run's scope becomes one metric per place (a segment, or the window) over
the compensated residual of compensation.measurands.RunResidual, built with the spec's measurand
(filter, Omega_0 from the table geometry) and the calibration's B_TC. All of a run's metrics are
measured in one batch, so they share the Monte Carlo noise records and the perturbed residuals.
The same metrics are read on the raw residual (rate - Omega_0) for the improvement on the page.
"""

import math
from dataclasses import dataclass

import numpy as np

import compensation as comp
from compensation.inputs import window_of
from compensation.measurands import Measurement, Metric, RunResidual
from compensation.schema import META_BENCH, META_GYRO
from compensation.self_check import AZIMUTH_POSITIONS, ROLL_POSITIONS, SelfCheck, earth_rate_self_check
from reports.analysis import RunAnalysis
from reports.unit_types import PER_SEGMENT, RequirementSpec, UnitType

Place = tuple[str, str]   # (requirement name, segment label or "" for the window)


@dataclass(frozen=True, eq=False)
class RunMeasurements:
    run: str
    values: dict[Place, Measurement]   # compensated, with budgets
    raw: dict[Place, float]            # the same metric on rate - Omega_0, deg/h
    self_check: SelfCheck | None       # orientation runs measuring every 4+4 position; None otherwise


def places(spec: RequirementSpec) -> list[str]:
    """Where a requirement yields a judged value: each of its segments, or once ("") for the others."""
    return list(spec.segments) if spec.metric in PER_SEGMENT else [""]


def measure_run(a: RunAnalysis, fit: comp.Fit, unit_type: UnitType) -> RunMeasurements:
    """Every judged value of the run's scopes, with its budget; the self-check on a 4+4 run."""
    run, m = a.run, unit_type.measurand
    bench, gyro = run.metadata.get(META_BENCH, {}), run.metadata.get(META_GYRO, {})
    rr = RunResidual(run.frame, fit, m.processing, float(bench["site_latitude_deg"]),
                     float(bench["fixture_tilt_deg"]), float(gyro["pulse_weight_arcsec"]), run.setup)
    rows = _segment_rows(a, rr)
    window = window_of(run.frame, a.excluded)
    metrics: dict[Place, Metric] = {}
    for spec in unit_type.requirements:
        if spec.scope in run.acceptance:
            for place in places(spec):
                metrics[(spec.name, place)] = _metric(rr, spec, place, rows, window, m.stability_window_s)
    measured = rr.measure_all(metrics)
    check = None
    if "orientation" in run.acceptance and all(p in rows for p in AZIMUTH_POSITIONS + ROLL_POSITIONS):
        # dwell means of rate - B_TC with Omega_0 kept: the Earth rate the axis truly saw
        positions = AZIMUTH_POSITIONS + ROLL_POSITIONS
        levels = {p: float(np.mean(rr.residual[rows[p]] + rr.omega0[rows[p]])) for p in positions}
        times = {p: float(np.mean(rr.time_s[rows[p]])) for p in positions}
        check = earth_rate_self_check(levels, rr.latitude_deg, rr.tilt_deg, m.self_check_tolerance, times)
    return RunMeasurements(run.name, measured, {p: metric(rr.raw) for p, metric in metrics.items()}, check)


def _segment_rows(a: RunAnalysis, rr: RunResidual) -> dict[str, np.ndarray]:
    """Valid rows of each segment label that has any (a segment split by a resume counts all its pieces)."""
    out: dict[str, np.ndarray] = {}
    for number, label in a.run.segment_labels.items():
        out[label] = out.get(label, np.zeros(len(rr.residual), bool)) | rr.rows_of(number)
    return {label: rows for label, rows in out.items() if rows.any()}


def _metric(rr: RunResidual, spec: RequirementSpec, place: str, rows: dict[str, np.ndarray],
            window: np.ndarray, stability_window_s: float) -> Metric:
    """The metric of one requirement at one place; NaN where its segments hold no valid data."""
    if spec.metric == "drift_pp":
        return rr.drift_pp(window)
    if spec.metric == "level_spread":
        if not all(s in rows for s in spec.segments):
            return _unmeasured
        return rr.spread([rows[s] for s in spec.segments])
    if place not in rows:
        return _unmeasured
    if spec.metric == "level":
        return rr.level(rows[place])
    return rr.stability(rows[place], stability_window_s)


def _unmeasured(_residual: np.ndarray) -> float:
    return math.nan
