"""The thermal model's data-sheet figures from thermal profiles (tag `thermal_model`, issue 13).

- Bias thermal hysteresis: the settled bias on a plateau reached from below minus the one at the
  same temperature reached from above, within one switch-on (a switch-on's own bias offset would
  otherwise enter). The plateaus are the tagged `plateau*` segments; a plateau's approach is the
  direction the housing temperature came from (the last row before it more than APPROACH_C away).
  U: per pair, the unit's noise by Monte Carlo of its noise model through the same difference
  (compensation.measurands), the Omega_0 inputs (type B), and the settling: the difference still
  moving within the plateaus (second halves' difference minus first halves'), taken as the standard
  uncertainty of a transient not yet decayed; pairs are combined as compensation.comparison.combine
  does runs (their budgets and, from two pairs on, their scatter).
- Validated residual: each profile held out in turn, model (4) fitted on the others, the held-out
  profile's compensated drift under the acceptance's measurand (compensation.comparison.run_drift,
  its GUM budget); the worst held-out profile is the figure.
- Ramp rates covered: the chamber air's rate over the `ramp*` segments, as recorded (10 % to 90 %).
"""

import math
from collections.abc import Sequence

import numpy as np

from compensation.comparison import Drift, combine, recorded_geometry, run_drift, unit_noise
from compensation.datasheet import CharacterizationError, CharacterizedRun, Parameter
from compensation.fit import fit as fit_model
from compensation.inputs import Processing, segments, valid_rows
from compensation.measurands import RunResidual, SetupUncertainty
from compensation.schema import META_BENCH
from compensation.uncertainty import COVERAGE_FACTOR

APPROACH_C = 5.0          # degC: how far away the temperature must have been to say where it came from
SAME_TEMPERATURE_C = 1.0  # degC: two plateaus closer than this are at the same temperature
MIN_EXCURSION_C = 2.0     # degC: a ramp segment the chamber air moved less over gives no rate
EXCLUDED = ("warmup",)    # segment label prefixes left out of the validated drift (self-heating)
MODEL = "4"               # the paper's model the profiles identify


def characterize_thermal_model(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """Hysteresis, validated residual and ramp rates of the thermal-profile runs; ValueError names the
    runs and what they lack when the data cannot give a figure."""
    processing = Processing()
    return [hysteresis(runs, processing), validated_residual(runs, processing), *ramp_rates(runs)]


def _procedures(runs: Sequence[CharacterizedRun]) -> str:
    return ", ".join(dict.fromkeys(r.procedure for r in runs))


def _setup(run: CharacterizedRun) -> SetupUncertainty:
    return SetupUncertainty.from_bench_metadata(run.frame.attrs.get("metadata", {}).get(META_BENCH, {}))[0]


def _geometry(run: CharacterizedRun) -> tuple[float, float, float]:
    try:
        return recorded_geometry(run.frame)
    except ValueError as e:
        raise CharacterizationError(f"{run.name}: {e}") from None


# --- hysteresis -------------------------------------------------------------------------------------

def plateaus(run: CharacterizedRun) -> list[tuple[np.ndarray, float, int]]:
    """(rows among the valid rows, mean housing temperature degC, approach +1 from below / -1 from
    above) of each tagged plateau whose approach the data shows."""
    frame = run.frame
    valid = valid_rows(frame)
    labels = frame.attrs.get("segment_labels", {})
    segment = segments(frame)
    housing = frame["housing_c"].to_numpy(dtype=np.float64)
    out = []
    for number, label in labels.items():
        if not str(label).startswith("plateau"):
            continue
        rows = segment == int(number)
        if not (rows & valid).any():
            continue
        level = float(np.nanmean(housing[rows & valid]))
        before = np.flatnonzero((np.arange(len(frame)) < np.flatnonzero(rows)[0])
                                & (np.abs(housing - level) > APPROACH_C))
        if len(before):
            out.append((rows[valid], level, 1 if housing[before[-1]] < level else -1))
    return out


def _halves(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    index = np.flatnonzero(rows)
    first = np.zeros_like(rows)
    first[index[: len(index) // 2]] = True
    return first, rows & ~first


def _pair_drifts(run: CharacterizedRun, processing: Processing) -> list[Drift]:
    """Up minus down level of each pair of plateaus at one temperature, with its standard uncertainty."""
    found = plateaus(run)
    ups = [p for p in found if p[2] > 0]
    downs = [p for p in found if p[2] < 0]
    pairs = [(up, min(downs, key=lambda d: abs(d[1] - up[1]))) for up in ups if downs]
    pairs = [(up, down) for up, down in pairs if abs(up[1] - down[1]) < SAME_TEMPERATURE_C]
    if not pairs:
        return []
    geometry = _geometry(run)
    noise = unit_noise(run.frame, processing, *geometry)
    residual = RunResidual(run.frame, None, processing, *geometry, _setup(run), noise)
    def difference(up: np.ndarray, down: np.ndarray):
        return lambda r: residual.level(up)(r) - residual.level(down)(r)

    out = []   # a Drift is what comparison.combine averages: a value, its u, no noise floor (a level's is 0)
    for (up, _, _), (down, _, _) in pairs:
        m = residual.measure("hysteresis", difference(up, down))
        (up1, up2), (down1, down2) = _halves(up), _halves(down)
        settling = difference(up2, down2)(residual.residual) - difference(up1, down1)(residual.residual)
        out.append(Drift(m.value, math.hypot(m.budget.combined, settling), 0.0))
    return out


def hysteresis(runs: Sequence[CharacterizedRun], processing: Processing) -> Parameter:
    drifts = [d for run in runs for d in _pair_drifts(run, processing)]
    if not drifts:
        raise CharacterizationError(f"{', '.join(r.name for r in runs)}: no pair of plateaus at one temperature "
                         f"(within {SAME_TEMPERATURE_C:g} degC) reached once from below and once from above "
                         "in one switch-on (tagged plateau* segments); the bias hysteresis is not measured")
    estimate = combine(drifts)
    return Parameter("thermal_hysteresis_dph", "bias thermal hysteresis (up minus down pass)",
                     estimate.value_dph, "deg/h", estimate.expanded_dph,
                     f"settled bias on a plateau reached from below minus from above at the same temperature, "
                     f"one switch-on, mean of {estimate.n} pair(s); U: noise (Monte Carlo), Omega_0, settling "
                     "within the plateaus, pair scatter", _procedures(runs), tuple(r.name for r in runs))


# --- validated residual -----------------------------------------------------------------------------

def validated_residual(runs: Sequence[CharacterizedRun], processing: Processing) -> Parameter:
    if len(runs) < 2:
        raise CharacterizationError(f"{', '.join(r.name for r in runs)}: one thermal profile only; the validated "
                         "residual needs a profile held out from the fit (two or more profiles)")
    worst: tuple[Drift, str] | None = None
    for held_out in runs:
        others = [r.frame for r in runs if r is not held_out]
        fitted = fit_model(others, MODEL, processing)
        excluded = tuple(str(label) for label in held_out.frame.attrs.get("segment_labels", {}).values()
                         if str(label).startswith(EXCLUDED))
        drift = run_drift(held_out.frame, fitted, processing, excluded, *_geometry(held_out),
                          _setup(held_out), name=held_out.name).compensated
        if not math.isfinite(drift.value_dph):
            raise CharacterizationError(f"{held_out.name}: no valid rows in tagged segments outside the warm-up; "
                             "the validated residual is not measured")
        if worst is None or drift.value_dph > worst[0].value_dph:
            worst = (drift, held_out.name)
    drift, name = worst
    return Parameter("thermal_model_validated_drift_dph", "validated residual drift, held-out profile",
                     drift.value_dph, "deg/h", COVERAGE_FACTOR * drift.u_dph,
                     f"model ({MODEL}) fitted on the other profiles, the held-out profile's compensated drift "
                     f"p-p (acceptance measurand, GUM budget); worst of {len(runs)} held out: {name}",
                     _procedures(runs), tuple(r.name for r in runs))


# --- ramp rates ---------------------------------------------------------------------------------------

def _ramp_rates(run: CharacterizedRun) -> list[tuple[float, float]]:
    """The chamber air's rate over each tagged ramp* segment and its U (k = 2), degC/min: 80 % of the
    segment's excursion over the time from its 10 % to its 90 % point (the final approach to the set
    point is slower). The crossings are interpolated between the chamber's samples (recorded every few
    bench minutes at high clock speeds), so each is known to a sample interval (rectangular, u = s/sqrt(12))."""
    chamber = run.frame.attrs.get("chamber")
    if chamber is None or len(chamber.time_s) < 2:
        return []
    time_s = run.frame["time_s"].to_numpy(dtype=np.float64)
    segment = segments(run.frame)
    out = []
    for number, label in run.frame.attrs.get("segment_labels", {}).items():
        rows = segment == int(number)
        if not str(label).startswith("ramp") or not rows.any():
            continue
        t = time_s[rows]
        air = np.interp(t, chamber.time_s, chamber.air_c)   # the chamber's samples just outside count too
        if abs(air[-1] - air[0]) < MIN_EXCURSION_C:
            continue
        travelled = np.maximum.accumulate((air - air[0]) / (air[-1] - air[0]))   # 0 ... 1, never back
        t10, t90 = np.interp([0.1, 0.9], travelled, t)
        inside = (chamber.time_s >= t[0]) & (chamber.time_s <= t[-1])
        spacing = float(np.median(np.diff(chamber.time_s[inside]))) if inside.sum() > 1 else t[-1] - t[0]
        if t90 > t10:
            rate = 0.8 * abs(air[-1] - air[0]) / (t90 - t10) * 60.0
            out.append((float(rate), float(COVERAGE_FACTOR * rate * spacing / math.sqrt(6.0) / (t90 - t10))))
    return out


def ramp_rates(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    rates = sorted(r for run in runs for r in _ramp_rates(run))
    if not rates:
        raise CharacterizationError(f"{', '.join(r.name for r in runs)}: no tagged ramp* segment with a recorded "
                                    "chamber air ramp; the ramp rates covered are not known")
    listed = ", ".join(f"{r:.2f}" for r, _ in rates)
    method = (f"chamber air rate from 10 % to 90 % of each ramp* segment's excursion, degC/min: {listed}; "
              "U: each crossing known to one chamber sample interval")
    return [Parameter(f"thermal_ramp_rate_{end}_c_per_min", f"{end} ramp rate covered", value, "degC/min",
                      u, method, _procedures(runs), tuple(r.name for r in runs))
            for end, (value, u) in (("min", rates[0]), ("max", rates[-1]))]
