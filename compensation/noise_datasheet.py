"""The data sheet's noise parameters (tag `noise`): the five Allan terms (noise_model.fit_noise)
and the in-run bias stability (IEEE Std 647), from the static segments of the runs.

Static segments: every tagged segment but the warm-up ones (label starting "warmup", the spec's
exclude_segments), on its valid rows (table still, not on hold), split at gaps so no Allan window
spans a table move; the signal is rate - Omega_0 (table geometry), the unit's own noise at
constant temperature. Each piece is an independent record: Allan variances pooled by window pairs,
100 s averages taken about each piece's own mean (its level is the orientation's bias, not noise).

Setup uncertainties: Omega_0's (latitude, tilt, azimuth) is a constant per piece, so it moves
neither an Allan variance nor the scatter about a piece's mean; the pulse weight's (a scale factor
error of ppm) scales the terms by as much. Both are negligible beside the statistical U below.
"""

import math
from collections.abc import Sequence

import numpy as np

from compensation.allan import oadev
from compensation.datasheet import CharacterizedRun, Parameter
from compensation.filters import sample_interval
from compensation.inputs import segments, valid_rows
from compensation.metrics import AVERAGING_S, bias_stability
from compensation.noise_model import NoiseFit, NoiseFitError, fit_noise
from compensation.schema import META_GYRO

WARMUP_PREFIX = "warmup"        # segments after a switch-on: self-heating, not noise
MIN_PIECE_S = 2 * AVERAGING_S   # shorter pieces give no scatter of 100 s averages


def static_pieces(run: CharacterizedRun) -> list[np.ndarray]:
    """rate - Omega_0 (deg/h) of each gap-free stretch of the run's static segments."""
    frame = run.frame
    if "omega0_dph" not in frame:
        raise NoiseFitError(f"{run.name}: no omega0_dph (Omega_0 from the table geometry) in the data")
    labels = {int(k): str(v) for k, v in frame.attrs.get("segment_labels", {}).items()}
    static = [n for n, label in labels.items() if not label.startswith(WARMUP_PREFIX)]
    rows = valid_rows(frame) & np.isin(segments(frame), static)
    time_s = frame["time_s"].to_numpy(dtype=np.float64)
    residual = frame["rate_dph"].to_numpy(dtype=np.float64) - frame["omega0_dph"].to_numpy(dtype=np.float64)
    dt_s = sample_interval(time_s[rows]) if rows.sum() > 1 else 1.0
    index = np.flatnonzero(rows)
    # a new piece where rows are not consecutive, the segment changes or time jumps
    breaks = np.flatnonzero((np.diff(index) > 1) | (np.diff(segments(frame)[index]) != 0)
                            | (np.diff(time_s[index]) > 1.5 * dt_s)) + 1
    pieces = [residual[p] for p in np.split(index, breaks)]
    return [p for p in pieces if len(p) * dt_s >= MIN_PIECE_S]


def characterize_noise(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """The noise terms and the in-run bias stability of the runs' static segments pooled.
    NoiseFitError names the run that has no static data or the pulse weight, or why the fit cannot be
    made."""
    pieces, dt_s, weights = [], set(), set()
    for run in runs:
        own = static_pieces(run)
        if not own:
            raise NoiseFitError(f"{run.name}: no static segment of at least {MIN_PIECE_S:.0f} s "
                                "(table still, after the warm-up) to read the noise from")
        gyro = run.frame.attrs.get("metadata", {}).get(META_GYRO, {})
        if "pulse_weight_arcsec" not in gyro:
            raise NoiseFitError(f"{run.name}: the recording states no gyro pulse_weight_arcsec")
        weights.add(float(gyro["pulse_weight_arcsec"]))
        dt_s.add(round(sample_interval(run.frame["time_s"].to_numpy(dtype=np.float64)), 9))
        pieces += own
    if len(dt_s) > 1 or len(weights) > 1:
        raise NoiseFitError(f"runs {', '.join(r.name for r in runs)} differ in sample interval {sorted(dt_s)} s "
                            f"or pulse weight {sorted(weights)} arcsec: their noise is not one record set")
    (tau0,), (weight,) = dt_s, weights
    names = ", ".join(r.name for r in runs)
    try:
        fit = fit_noise([oadev(p, 1.0 / tau0) for p in pieces], tau0, weight)
    except NoiseFitError as e:
        raise NoiseFitError(f"{names}: {e}") from None
    procedure = ", ".join(dict.fromkeys(r.procedure for r in runs))
    run_names = tuple(r.name for r in runs)
    return [*_term_parameters(fit, len(pieces), procedure, run_names),
            _bias_stability(pieces, tau0, procedure, run_names)]


def _term_parameters(fit: NoiseFit, n_pieces: int, procedure: str, runs: tuple[str, ...]) -> list[Parameter]:
    span = f"taus {fit.taus_s[0]:g}-{fit.taus_s[-1]:g} s"
    out = []
    for e in fit.estimates:
        base = (f"IEEE Std 952 Annex C: edf-weighted non-negative fit of the overlapping Allan variance of "
                f"{n_pieces} static pieces (rate - Omega_0), {span}")
        if e.resolved:
            out.append(Parameter(e.term.key, e.term.name, e.value, e.term.unit, e.u_k2,
                                 f"{base}; U from the fit covariance (Birge ratio {fit.birge_ratio:.2f})",
                                 procedure, runs))
        else:
            out.append(Parameter(e.term.key, f"{e.term.name} (upper bound)", e.value, e.term.unit, math.nan,
                                 f"{base}; not resolved by the data: value is the upper bound (coefficient + U, "
                                 "k = 2)", procedure, runs, upper_bound=True))
    return out


def _bias_stability(pieces: list[np.ndarray], dt_s: float, procedure: str, runs: tuple[str, ...]) -> Parameter:
    """1-sigma of 100 s averages about each piece's mean, pooled; U from the chi-square of the pooled
    variance (its degrees of freedom: averages less one per piece), as if the averages were
    independent (the bias instability correlates them a little)."""
    averages = [len(p) // int(round(AVERAGING_S / dt_s)) for p in pieces]
    dof = sum(a - 1 for a in averages)
    s = math.sqrt(sum((a - 1) * bias_stability(p, dt_s) ** 2 for p, a in zip(pieces, averages, strict=True)) / dof)
    return Parameter("bias_stability_100s_deg_per_h", "in-run bias stability (1-sigma, 100 s)", s, "deg/h",
                     2.0 * s / math.sqrt(2.0 * dof),
                     f"IEEE Std 647: 1-sigma of consecutive {AVERAGING_S:.0f} s averages of rate - Omega_0 about "
                     f"each of {len(pieces)} static pieces' mean, pooled ({dof} degrees of freedom); U from "
                     "their chi-square", procedure, runs)
