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

import functools
import math
from collections.abc import Callable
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
        self._design = self._design_of(frame)
        self._k = np.array([c.value for c in fit.coefficients] if fit is not None else [])
        self.residual = self._rate - self.omega0 - self._design @ self._k
        self.smooth = filtered(self.time_s, self.residual, processing.lowpass)
        dwells = [self.segments == label for label in np.unique(self.segments) if label >= 0]
        self.noise: NoiseModel = noise or residual_noise_model(self.residual, self.dt_s, pulse_weight_arcsec, dwells)

    def _design_of(self, frame: pd.DataFrame) -> np.ndarray:
        """B_TC's design as the calibration defines it (its own sensor filter), on the valid rows."""
        if self.fit is None:
            return np.zeros((int(self.valid.sum()), 0))
        return self.fit.model.design(model_inputs(frame, self.fit.processing), self.fit.warmup)[self.valid]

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
        and the perturbed residuals (what costs time), so a run's judged values are computed at once."""
        values = {name: metric(self.residual) for name, metric in metrics.items()}
        finite = [name for name, value in values.items() if math.isfinite(value)]
        noise = dict(zip(finite, monte_carlo_noise_batch(
            [lambda x, m=metrics[name]: m(self.smooth + x) for name in finite], self.noise,
            len(self.residual), self.dt_s, seed=seed), strict=True))
        out = {}
        for name, metric in metrics.items():
            value = values[name]
            if name not in noise:
                out[name] = Measurement(name, value, Budget((), math.nan))
                continue
            floor, u_noise = noise[name]
            components = (Component("noise of the unit (ARW, bias instability, quantization)", u_noise,
                                    "Monte Carlo of the noise model fitted to this residual (GUM S1)"),
                          Component("calibration coefficients", self._u_coefficients(metric, value),
                                    "J C J^T, covariance from the calibration file"),
                          Component("temperature sensors", _rss(metric, value, self._temperature_residuals),
                                    f"each sensor shifted by {self.setup.temperature_c:g} degC since the "
                                    "calibration (type B)"),
                          Component("Omega_0 (latitude, tilt, azimuth)",
                                    _rss(metric, value, self._omega0_residuals), self._omega0_method))
            out[name] = Measurement(name, value, Budget(components, floor - metric(self.smooth)))
        return out

    @functools.cached_property
    def _coefficient_steps(self) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """The covariance, one standard error per coefficient, and the residual with each coefficient
        moved by its step: the finite differences of J."""
        if self.fit is None:
            return np.zeros((0, 0)), np.zeros(0), []
        cov = self.fit.covariance
        if cov is None:
            cov = np.diag([c.stderr ** 2 for c in self.fit.coefficients])
        steps = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        return cov, steps, [self.residual - self._design[:, i] * step for i, step in enumerate(steps)]

    def _u_coefficients(self, metric: Metric, base: float) -> float:
        cov, steps, moved = self._coefficient_steps
        jacobian = np.array([(metric(r) - base) / step if step > 0 else 0.0
                             for r, step in zip(moved, steps, strict=True)])
        return float(np.sqrt(max(jacobian @ cov @ jacobian, 0.0)))

    @functools.cached_property
    def _temperature_residuals(self) -> list[np.ndarray]:
        """The residual with each temperature sensor the calibration uses offset by its standard uncertainty
        (none without a fit: the raw residual reads no sensor)."""
        if self.fit is None:
            return []
        out = []
        p = self.fit.processing
        for sensor in dict.fromkeys((p.model1_sensor, *p.dt_pair, p.housing_sensor)):
            shifted = self.frame.assign(**{sensor: self.frame[sensor] + self.setup.temperature_c})
            out.append(self._rate - self.omega0 - self._design_of(shifted) @ self._k)
        return out

    @functools.cached_property
    def _omega0_residuals(self) -> list[np.ndarray]:
        """The residual with Omega_0 recomputed from each geometry input offset by its standard uncertainty."""
        if "outer_deg" not in self.frame:
            return []   # no table read-back: Omega_0 given as a column, its uncertainty not known here
        outer = self.frame["outer_deg"].to_numpy(dtype=np.float64)[self.valid]
        inner = self.frame["inner_deg"].to_numpy(dtype=np.float64)[self.valid]
        s = self.setup
        return [self._rate - earth.earth_rate_projection(outer + d_outer, inner, self.latitude_deg + d_lat,
                                                         self.tilt_deg + d_tilt) - self._design @ self._k
                for d_outer, d_lat, d_tilt in ((s.azimuth_deg, 0.0, 0.0), (0.0, s.latitude_deg, 0.0),
                                               (0.0, 0.0, s.tilt_deg))]

    @property
    def _omega0_method(self) -> str:
        s = self.setup
        if "outer_deg" not in self.frame:
            return "not evaluated: the data has no table read-back angles"
        return (f"u(lat) {s.latitude_deg:g} deg, u(tilt) {s.tilt_deg:g} deg, "
                f"u(azimuth) {s.azimuth_deg:g} deg (type B)")


def _rss(metric: Metric, base: float, residuals: list[np.ndarray]) -> float:
    """Root sum of squares of the metric's changes over independently perturbed residuals."""
    return math.sqrt(sum((metric(r) - base) ** 2 for r in residuals))
