"""Before/after and unit-to-unit comparisons of drift (PAPER.md experiment 3), and the ensemble of units.

Every drift is the acceptance's measurand (docs/decisions/0010): peak-to-peak of the spec's low-pass
of the residual over the window (valid rows of the tagged segments less the spec's excluded ones),
raw (B_TC = 0) and compensated, each with its GUM budget from compensation.measurands.RunResidual;
the noise part from the unit's noise model read with the run's own trend taken out (unit_noise).

How the numbers combine (GUM, first order, components independent):
- a group's drift is the mean of its runs' drifts; u^2 = sum(u_i^2) / n^2 + s^2 / n, the runs' own
  budgets plus, from two runs on, their scatter s (type A: turn-on to turn-on, unit to unit). The
  scatter holds some of the noise again, so u errs on the large side;
- the improvement ratio R = D_A / D_B of two independent groups has u(R)/R = sqrt((u_A/D_A)^2 +
  (u_B/D_B)^2). Each D is first corrected by its noise floor (the mean p-p of the unit's noise alone,
  Monte Carlo): a p-p reads high by it, and the smaller drift more so, which would bias R low.
"""

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from compensation.fit import CollinearityWarning, Fit, WarmupBoundWarning
from compensation.fit import fit as fit_model
from compensation.inputs import Processing, window_of
from compensation.measurands import RunResidual, SetupUncertainty
from compensation.noise import NoiseModel
from compensation.schema import META_BENCH, META_GYRO
from compensation.uncertainty import COVERAGE_FACTOR


@dataclass(frozen=True)
class Drift:
    """One run's drift (deg/h p-p) with its combined standard uncertainty and noise floor."""

    value_dph: float
    u_dph: float
    noise_floor_dph: float      # expected excess of the p-p over noise alone (measurands' Budget.noise_floor)

    @property
    def corrected_dph(self) -> float:
        return self.value_dph - self.noise_floor_dph


@dataclass(frozen=True)
class RunDrift:
    run: str
    unit: str                   # serial of the unit
    raw: Drift                  # rate - Omega_0
    compensated: Drift | None   # rate - Omega_0 - B_TC; None without a calibration


@dataclass(frozen=True)
class Estimate:
    """A group's mean drift and its standard uncertainty (see the module docstring), deg/h."""

    value_dph: float
    u_dph: float
    corrected_dph: float        # the mean less the mean noise floor: what the ratio divides
    spread_dph: float           # 1-sigma of the runs' drifts (NaN for one run)
    n: int

    @property
    def expanded_dph(self) -> float:
        return COVERAGE_FACTOR * self.u_dph


@dataclass(frozen=True)
class Ratio:
    """Improvement D_A / D_B with its standard uncertainty (GUM first order)."""

    value: float
    u: float

    @property
    def expanded(self) -> float:
        return COVERAGE_FACTOR * self.u


@dataclass(frozen=True)
class GroupDrift:
    label: str
    runs: tuple[RunDrift, ...]
    fit: Fit | None

    def estimate(self, side: str) -> Estimate | None:
        """The group's raw or compensated drift; None when a run has no such side."""
        drifts = [getattr(r, side) for r in self.runs]
        if not drifts or any(d is None for d in drifts):
            return None
        return combine(drifts)


def run_drift(frame: pd.DataFrame, fit: Fit | None, processing: Processing, excluded: tuple[str, ...],
              latitude_deg: float, tilt_deg: float, pulse_weight_arcsec: float,
              setup: SetupUncertainty | None = None, name: str = "", unit: str = "") -> RunDrift:
    """Raw and (with `fit`) compensated drift of one run over the spec's window, with budgets."""
    setup = setup or SetupUncertainty()
    window = window_of(frame, excluded)
    noise = unit_noise(frame, processing, latitude_deg, tilt_deg, pulse_weight_arcsec)

    def drift(with_fit: Fit | None) -> Drift:
        rr = RunResidual(frame, with_fit, processing, latitude_deg, tilt_deg, pulse_weight_arcsec, setup, noise)
        m = rr.measure("drift_pp", rr.drift_pp(window))
        return Drift(m.value, m.budget.combined, m.budget.noise_floor)

    return RunDrift(name or str(frame.attrs.get("name", "")), unit, drift(None),
                    drift(fit) if fit is not None else None)


def recorded_geometry(frame: pd.DataFrame) -> tuple[float, float, float]:
    """(site latitude deg, fixture tilt deg, pulse weight arcsec) a recording's metadata states: what
    Omega_0 and the noise model of its measurands are computed from. ValueError names what is
    missing (the caller names the run)."""
    metadata = frame.attrs.get("metadata", {})
    bench, gyro = metadata.get(META_BENCH, {}), metadata.get(META_GYRO, {})
    try:
        return (float(bench["site_latitude_deg"]), float(bench["fixture_tilt_deg"]),
                float(gyro["pulse_weight_arcsec"]))
    except (KeyError, ValueError) as e:
        raise ValueError(f"the recording's bench/gyro metadata lacks {e}") from None


def unit_noise(frame: pd.DataFrame, processing: Processing, latitude_deg: float, tilt_deg: float,
                pulse_weight_arcsec: float) -> NoiseModel:
    """The unit's noise model, read on the run's residual under a model (4) fitted to this run alone.

    The raw residual's own trend (the warm-up's exponentials, the drift under comparison) is no
    line or cubic, and the noise model's fit would take what is left of it for slow noise: the raw
    drift's u read 8x the scatter of the twin's runs. A throwaway fit takes the trend out; the
    unit's noise does not depend on B_TC, so both sides of a run share the model."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CollinearityWarning)
        warnings.simplefilter("ignore", WarmupBoundWarning)
        own = fit_model([frame], "4", processing)
    return RunResidual(frame, own, processing, latitude_deg, tilt_deg, pulse_weight_arcsec).noise


def combine(drifts: Sequence[Drift]) -> Estimate:
    """Mean of runs' drifts, u from their budgets and (n >= 2) their scatter."""
    values = np.array([d.value_dph for d in drifts])
    n = len(values)
    spread = float(values.std(ddof=1)) if n > 1 else math.nan
    u2 = sum(d.u_dph ** 2 for d in drifts) / n ** 2 + (spread ** 2 / n if n > 1 else 0.0)
    floor = float(np.mean([d.noise_floor_dph for d in drifts]))
    return Estimate(float(values.mean()), math.sqrt(u2), float(values.mean()) - floor, spread, n)


def improvement(before: Estimate, after: Estimate) -> Ratio:
    """D_before / D_after of noise-floor-corrected drifts, u by first-order propagation."""
    a, b = before.corrected_dph, after.corrected_dph
    if not (a > 0 and b > 0):
        return Ratio(math.nan, math.nan)
    r = a / b
    return Ratio(r, r * math.hypot(before.u_dph / a, after.u_dph / b))


@dataclass(frozen=True)
class Spread:
    """Mean, 1-sigma, min and max of one quantity over the units of an ensemble."""

    name: str
    unit: str
    mean: float
    std: float
    low: float
    high: float
    n: int


def spread_of(name: str, unit: str, values: Sequence[float]) -> Spread:
    v = np.array([x for x in values if math.isfinite(x)], dtype=np.float64)
    if not len(v):
        return Spread(name, unit, math.nan, math.nan, math.nan, math.nan, 0)
    return Spread(name, unit, float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else math.nan,
                  float(v.min()), float(v.max()), len(v))


def ensemble(units: Sequence[GroupDrift]) -> list[Spread]:
    """The paper's units as an ensemble: each unit (a group of its runs) counts once; the mean and
    spread of its raw and compensated drift and of each coefficient of its calibration."""
    rows = []
    for side, title in (("raw", "raw drift"), ("compensated", "compensated drift")):
        estimates = [u.estimate(side) for u in units]
        if any(e is not None for e in estimates):
            rows.append(spread_of(title, "deg/h", [e.value_dph for e in estimates if e is not None]))
    names: dict[str, str] = {}
    for u in units:
        for c in (u.fit.coefficients if u.fit else ()):
            names.setdefault(c.name, c.unit)
    for name, unit in names.items():
        rows.append(spread_of(name, unit, [c.value for u in units if u.fit
                                           for c in u.fit.coefficients if c.name == name]))
    return rows
