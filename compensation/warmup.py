"""Warm-up time: from switch-on until the bias stays within WARMUP_BAND_DPH of its settled value.

Per switch-on held at one chamber temperature: the bias (rate - Omega_0, compensation.bias_segments)
low-passed (WARMUP_FILTER), its settled value the mean of the record's last SETTLED_S; the warm-up
time is where the filtered bias last leaves the band, interpolated between samples. Switch-ons at
one temperature (grouped by the housing sensor) give one figure: their mean.

U (k = 2) of one switch-on: the scatter, over Monte Carlo records of the unit's noise model, of the
filtered bias minus the settled mean at the crossing, divided by the bias' slope there. Of several
switch-ons: the larger of their scatter and their noise, over sqrt(n).
"""

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compensation.bias_segments import (
    bias_residual,
    segment_noise,
    switch_ons,
    temperature_group,
    temperature_tag,
)
from compensation.datasheet import CharacterizationError, CharacterizedRun, Parameter
from compensation.filters import LowPass
from compensation.noise import NoiseModel
from compensation.uncertainty import COVERAGE_FACTOR, MONTE_CARLO_TRIALS

# deg/h: under half the RL-16's 0.05 deg/h drift requirement. The filtered bias less its settled mean
# scatters by 0.0087 deg/h on the twin's nominal noise (ARW 0.003 deg/sqrt(h), 3 x 0.003 deg/h
# Gauss-Markov; Monte Carlo, 1800 s filter; 0.0116 with a 600 s one), so the band is only about 2.3
# sigma: a late noise excursion can lengthen one switch-on's figure, which the switch-ons' scatter
# then carries into U.
WARMUP_BAND_DPH = 0.02
WARMUP_FILTER = LowPass()   # the acceptance's low-pass (1800 s cutoff period): ARW and fast wander out
SETTLED_S = 1800.0          # s: the record's end over which the settled bias is averaged
MAX_START_S = 120.0         # s: a record must start this soon after switch-on to see the warm-up
ONE_TEMPERATURE_C = 3.0     # degC: largest housing change of a switch-on at one chamber temperature


class NotSettled(UserWarning):
    """A switch-on left out of the warm-up time: its record cannot show the bias settle."""


@dataclass(frozen=True)
class WarmUp:
    run: str
    switch_on: int
    group_c: float
    time_s: float
    u_s: float


def warmup_times(run: CharacterizedRun, seed: int = 0) -> list[WarmUp]:
    """The warm-up time of every switch-on of the run that shows one; others are warned about."""
    rr = bias_residual(run)
    housing = run.frame["housing_c"].to_numpy(np.float64)[rr.valid]
    periods = switch_ons(rr)
    usable = []
    for period in np.unique(periods):
        rows = periods == period
        if reason := _unusable(rr.time_s[rows], housing[rows]):
            warnings.warn(NotSettled(f"{run.name}: switch-on {period + 1} gives no warm-up time: {reason}"),
                          stacklevel=2)
        else:
            usable.append((int(period), rows))
    if not usable:
        return []
    # the noise as the settled ends show it: the warm-up itself is signal
    noise = segment_noise(rr, [rows & (rr.time_s > rr.time_s[rows][-1] - SETTLED_S) for _, rows in usable])
    out = []
    for period, rows in usable:
        found = _crossing(rr.time_s[rows], rr.residual[rows], rr.dt_s, noise, seed + period)
        if isinstance(found, str):
            warnings.warn(NotSettled(f"{run.name}: switch-on {period + 1} gives no warm-up time: {found}"),
                          stacklevel=2)
            continue
        time_s, u_s = found
        out.append(WarmUp(run.name, period, temperature_group(float(housing[rows][-1])), time_s, u_s))
    return out


def _unusable(time_s: np.ndarray, housing_c: np.ndarray) -> str:
    """Why a switch-on's record cannot show a warm-up ('' if it can)."""
    if time_s[0] > MAX_START_S:
        return f"its record starts {time_s[0]:.0f} s after switch-on (at most {MAX_START_S:g} s)"
    if time_s[-1] - time_s[0] < 2 * SETTLED_S:
        return f"its record lasts {time_s[-1] - time_s[0]:.0f} s (at least {2 * SETTLED_S:g} s)"
    if np.ptp(housing_c) > ONE_TEMPERATURE_C:
        return f"the housing moved {np.ptp(housing_c):.1f} degC (not one chamber temperature)"
    return ""


def _crossing(t: np.ndarray, bias: np.ndarray, dt_s: float, noise: NoiseModel,
              seed: int) -> tuple[float, float] | str:
    """(warm-up time s, its standard uncertainty s) of one switch-on's bias record, or why there is none."""
    settled_rows = t > t[-1] - SETTLED_S
    smooth = WARMUP_FILTER.apply(bias, dt_s)
    excess = np.abs(smooth - bias[settled_rows].mean()) - WARMUP_BAND_DPH
    outside = np.flatnonzero(excess > 0)
    if not outside.size:
        return float(t[0]), dt_s   # within the band from the first sample after laser lock
    k = int(outside[-1])
    if settled_rows[k]:
        return f"the filtered bias is still outside +/-{WARMUP_BAND_DPH:g} deg/h of its end value in the last " \
               f"{SETTLED_S:g} s (record too short to settle)"
    time_s = float(np.interp(0.0, [excess[k + 1], excess[k]], [t[k + 1], t[k]]))
    half = max(1, int(round(0.5 * WARMUP_FILTER.cutoff_period_s / dt_s)))
    lo, hi = max(0, k - half), min(len(t) - 1, k + half)
    slope = abs(smooth[hi] - smooth[lo]) / (t[hi] - t[lo])          # deg/h per s at the crossing
    records = noise.simulate(len(t), dt_s, np.random.default_rng(seed), trials=MONTE_CARLO_TRIALS // 2)
    level = [WARMUP_FILTER.apply(r, dt_s)[k] - r[settled_rows].mean() for r in records]
    return time_s, float(np.std(level, ddof=1)) / slope if slope > 0 else math.inf


def warmup(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """The warm-up time per chamber temperature the runs' switch-ons were held at."""
    times = [w for run in runs for w in warmup_times(run)]
    if not times:
        raise CharacterizationError(
            f"{', '.join(run.name for run in runs)}: no warm-up time: no switch-on recorded from "
            f"switch-on to a settled bias at one temperature (see the warnings)")
    procedure = ", ".join(dict.fromkeys(run.procedure for run in runs))
    out = []
    for group in sorted({w.group_c for w in times}):
        here = [w for w in times if w.group_c == group]
        values = np.array([w.time_s for w in here])
        noise = math.sqrt(np.mean([w.u_s ** 2 for w in here]))
        scatter = float(values.std(ddof=1)) if len(here) > 1 else 0.0
        u = max(noise, scatter) / math.sqrt(len(here))
        out.append(Parameter(
            f"warmup_time_s_{temperature_tag(group)}", f"warm-up time at {group:+.0f} degC", float(values.mean()),
            "s", COVERAGE_FACTOR * u,
            f"time from switch-on until the bias (rate - Omega_0, {WARMUP_FILTER.cutoff_period_s:g} s low-pass) "
            f"stays within +/-{WARMUP_BAND_DPH:g} deg/h of its last {SETTLED_S:g} s mean; mean of {len(here)} "
            f"switch-on(s); U from the noise at the band crossing (Monte Carlo) and the switch-ons' scatter",
            procedure, tuple(dict.fromkeys(w.run for w in here))))
    return out
