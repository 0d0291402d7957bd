"""The judged quantities of one verification run, each with its uncertainty budget (GUM).

A measurand is a function of the compensated residual r = rate - Omega_0 - B_TC over the run's
valid rows; the unit type's specification fixes it (`processing`: the metric's filter; window;
metric), the calibration only supplies B_TC (computed with the calibration's own processing). Its budget:
- noise: Monte Carlo of the unit's own noise model (fitted to this residual) added to the
  residual's smooth part, through the same metric (uncertainty.monte_carlo_noise);
- coefficients: J C J^T, J the metric's sensitivity to each coefficient (finite differences of
  one standard error), C the calibration's covariance;
- temperature sensors: each sensor offset by its standard uncertainty, B_TC recomputed;
- Omega_0: site latitude, fixture tilt and table azimuth offset by their standard uncertainties.
"""

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import pandas as pd

from compensation import earth
from compensation.filters import sample_interval
from compensation.fit import Fit
from compensation.inputs import Processing, filtered, model_inputs, segments, valid_rows
from compensation.metrics import bias_stability
from compensation.noise import NoiseModel, residual_noise_model
from compensation.schema import SETUP_UNCERTAINTY_KEYS
from compensation.uncertainty import Budget, Component, monte_carlo_noise_batch

Metric = Callable[[np.ndarray], float]


@dataclass(frozen=True)
class SetupUncertainty:
    """Standard uncertainties of what Omega_0 and B_TC are computed from (bench config).

    The temperature term is each sensor's reproducibility between the runs the calibration was
    fitted on and the run judged: an offset common to both is absorbed by the fit and cancels, so
    it is a shift since the calibration, not the sensor's absolute accuracy, that moves B_TC."""
    latitude_deg: float = 0.005     # site latitude (about 500 m)
    tilt_deg: float = 0.02          # fixture tilt of the sensitive axis (machined fixture)
    azimuth_deg: float = 0.02       # table zero from north (surveyed or gyrocompassed)
    temperature_c: float = 0.1      # each temperature sensor's reading, since the calibration's runs

    @classmethod
    def from_bench_metadata(cls, bench: dict[str, str]) -> tuple["SetupUncertainty", tuple[str, ...]]:
        """The uncertainties a recording's bench metadata states (SETUP_UNCERTAINTY_KEYS), the defaults
        above for the rest; also the fields that were recorded. ValueError names a key that is no
        non-negative number."""
        recorded = {}
        for field, key in SETUP_UNCERTAINTY_KEYS.items():
            if key in bench:
                try:
                    value = float(bench[key])
                except ValueError:
                    value = math.nan
                if not (math.isfinite(value) and value >= 0):
                    raise ValueError(f"bench metadata {key} {bench[key]!r} is not a non-negative number")
                recorded[field] = value
        return cls(**recorded), tuple(recorded)


@dataclass(frozen=True)
class Measurement:
    name: str
    value: float          # deg/h
    budget: Budget

    @property
    def expanded(self) -> float:
        return self.budget.expanded


class RunResidual:
    """One run's compensated residual, and what its budgets need, computed once. With no fit, B_TC = 0:
    the raw residual rate - Omega_0 under the same measurand (a before/after comparison's raw drift)."""

    def __init__(self, frame: pd.DataFrame, fit: Fit | None, processing: Processing, latitude_deg: float,
                 tilt_deg: float, pulse_weight_arcsec: float, setup: SetupUncertainty = SetupUncertainty(),
                 noise: NoiseModel | None = None):
        """`noise`: the unit's noise model when known from elsewhere, else fitted to this residual."""
        if "omega0_dph" not in frame:
            raise ValueError("acceptance needs Omega_0 from the table geometry (no omega0_dph in the data)")
        self.frame, self.fit, self.processing, self.setup = frame, fit, processing, setup
        self.latitude_deg, self.tilt_deg = latitude_deg, tilt_deg
        self.valid = valid_rows(frame)
        self.time_s = frame["time_s"].to_numpy(dtype=np.float64)[self.valid]
        self.dt_s = sample_interval(self.time_s)
        self.segments = segments(frame)[self.valid]
        self._rate = frame["rate_dph"].to_numpy(dtype=np.float64)[self.valid]
        self.omega0 = frame["omega0_dph"].to_numpy(dtype=np.float64)[self.valid]
        self._bias = self._bias_tc(frame)
        self.residual = self._rate - self.omega0 - self._bias
        self.smooth = filtered(self.time_s, self.residual, processing.lowpass)
        dwells = [self.segments == label for label in np.unique(self.segments) if label >= 0]
        self.noise: NoiseModel = noise or residual_noise_model(self.residual, self.dt_s, pulse_weight_arcsec, dwells)

    def _bias_tc(self, frame: pd.DataFrame) -> np.ndarray:
        """B_TC as the calibration defines it (its own sensor filter) on the valid rows; 0 without one.
        B_TC, not the design: a long run's design would be six times its residual in memory."""
        if self.fit is None:
            return np.zeros(int(self.valid.sum()))
        return self.fit.bias_tc(frame)[self.valid]

    # --- metrics over the residual's valid rows ---------------------------------------------

    def drift_pp(self, rows: np.ndarray | None = None) -> Metric:
        """Peak-to-peak of the low-pass-filtered residual over `rows` (default: all valid rows); NaN
        under two rows, which have no sample interval to filter by (a run cut as it entered its window)."""
        rows = np.ones(len(self.residual), bool) if rows is None else rows
        t, lowpass = self.time_s[rows], self.processing.lowpass
        return lambda r: float(np.ptp(filtered(t, r[rows], lowpass))) if rows.sum() > 1 else math.nan

    def level(self, rows: np.ndarray) -> Metric:
        """Mean of the residual over `rows`: a dwell's compensated bias level."""
        return lambda r: float(r[rows].mean()) if rows.any() else math.nan

    def stability(self, rows: np.ndarray, window_s: float = 100.0) -> Metric:
        """1-sigma of consecutive `window_s` means of the residual over `rows` (IEEE 647 style)."""
        return lambda r: bias_stability(r[rows], self.dt_s, window_s)

    def spread(self, rows_by_level: list[np.ndarray]) -> Metric:
        """Largest minus smallest of several dwell levels."""
        def metric(r: np.ndarray) -> float:
            levels = [r[rows].mean() for rows in rows_by_level if rows.any()]
            return float(max(levels) - min(levels)) if len(levels) == len(rows_by_level) else math.nan
        return metric

    def rows_of(self, label: int) -> np.ndarray:
        return self.segments == label

    @property
    def raw(self) -> np.ndarray:
        """rate - Omega_0 on the valid rows: the residual before B_TC (the improvement's raw side)."""
        return self._rate - self.omega0

    # --- the measurement and its budget -----------------------------------------------------

    def measure(self, name: str, metric: Metric, seed: int = 0) -> Measurement:
        return self.measure_all({name: metric}, seed)[name]

    def measure_all(self, metrics: dict[str, Metric], seed: int = 0) -> dict[str, Measurement]:
        """Several metrics of this residual with their budgets, sharing the Monte Carlo noise records
        and the perturbed residuals (what costs time), so a run's judged values are computed at once.
        Each perturbed residual is made once, read by every metric, and let go: a long run holds one
        at a time."""
        values = {name: metric(self.residual) for name, metric in metrics.items()}
        finite = {name: metrics[name] for name, value in values.items() if math.isfinite(value)}
        noise = dict(zip(finite, monte_carlo_noise_batch(
            [lambda x, m=metric: m(self.smooth + x) for metric in finite.values()], self.noise,
            len(self.residual), self.dt_s, seed=seed), strict=True))
        cov, steps = self._coefficient_covariance()
        moved = _changes(finite, values, self._coefficient_moves(steps))
        shifted = _changes(finite, values, self._temperature_residuals())
        omega0 = _changes(finite, values, self._omega0_residuals())
        out = {}
        for name, value in values.items():
            if name not in finite:
                out[name] = Measurement(name, value, Budget((), math.nan))
                continue
            floor, u_noise = noise[name]
            changes = iter(moved[name])   # one per coefficient of non-zero step, in order
            jacobian = np.array([next(changes) / step if step > 0 else 0.0 for step in steps])
            u_coefficients = float(np.sqrt(max(jacobian @ cov @ jacobian, 0.0)))
            components = (Component("noise of the unit (ARW, bias instability, quantization)", u_noise,
                                    "Monte Carlo of the noise model fitted to this residual (GUM S1)"),
                          Component("calibration coefficients", u_coefficients,
                                    "J C J^T, covariance from the calibration file"),
                          Component("temperature sensors", _rss(shifted[name]),
                                    f"each sensor shifted by {self.setup.temperature_c:g} degC since the "
                                    "calibration (type B)"),
                          Component("Omega_0 (latitude, tilt, azimuth)", _rss(omega0[name]), self._omega0_method))
            out[name] = Measurement(name, value, Budget(components, floor - finite[name](self.smooth)))
        return out

    def _coefficient_covariance(self) -> tuple[np.ndarray, np.ndarray]:
        """The calibration's covariance and one standard error per coefficient (J's finite-difference
        steps); empty without a fit."""
        if self.fit is None:
            return np.zeros((0, 0)), np.zeros(0)
        cov = self.fit.covariance
        if cov is None:
            cov = np.diag([c.stderr ** 2 for c in self.fit.coefficients])
        return cov, np.sqrt(np.clip(np.diag(cov), 0.0, None))

    def _coefficient_moves(self, steps: np.ndarray) -> Iterator[np.ndarray]:
        """The residual with each coefficient of non-zero step moved by its step, one at a time."""
        if self.fit is None:
            return
        inputs = model_inputs(self.frame, self.fit.processing)
        for term, step in zip(self.fit.model.terms, steps, strict=True):
            if step > 0:
                yield self.residual - term.feature(inputs, self.fit.warmup)[self.valid] * step

    def _temperature_residuals(self) -> Iterator[np.ndarray]:
        """The residual with each temperature sensor the calibration uses offset by its standard uncertainty
        (none without a fit: the raw residual reads no sensor)."""
        if self.fit is None:
            return
        p = self.fit.processing
        for sensor in dict.fromkeys((p.model1_sensor, *p.dt_pair, p.housing_sensor)):
            shifted = self.frame.assign(**{sensor: self.frame[sensor] + self.setup.temperature_c})
            yield self._rate - self.omega0 - self._bias_tc(shifted)

    def _omega0_residuals(self) -> Iterator[np.ndarray]:
        """The residual with Omega_0 recomputed from each geometry input offset by its standard uncertainty."""
        if "outer_deg" not in self.frame:
            return   # no table read-back: Omega_0 given as a column, its uncertainty not known here
        outer = self.frame["outer_deg"].to_numpy(dtype=np.float64)[self.valid]
        inner = self.frame["inner_deg"].to_numpy(dtype=np.float64)[self.valid]
        s = self.setup
        for d_outer, d_lat, d_tilt in ((s.azimuth_deg, 0.0, 0.0), (0.0, s.latitude_deg, 0.0), (0.0, 0.0, s.tilt_deg)):
            yield self._rate - earth.earth_rate_projection(outer + d_outer, inner, self.latitude_deg + d_lat,
                                                           self.tilt_deg + d_tilt) - self._bias

    @property
    def _omega0_method(self) -> str:
        s = self.setup
        if "outer_deg" not in self.frame:
            return "not evaluated: the data has no table read-back angles"
        return (f"u(lat) {s.latitude_deg:g} deg, u(tilt) {s.tilt_deg:g} deg, "
                f"u(azimuth) {s.azimuth_deg:g} deg (type B)")


def _changes(metrics: dict[str, Metric], base: dict[str, float],
             residuals: Iterable[np.ndarray]) -> dict[str, list[float]]:
    """Each metric's change from its `base` value over each of `residuals` (made one at a time)."""
    out: dict[str, list[float]] = {name: [] for name in metrics}
    for residual in residuals:
        for name, metric in metrics.items():
            out[name].append(metric(residual) - base[name])
    return out


def _rss(changes: list[float]) -> float:
    """Root sum of squares of a metric's changes over independently perturbed residuals."""
    return math.sqrt(sum(change ** 2 for change in changes))
