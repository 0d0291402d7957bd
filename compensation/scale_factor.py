"""Scale factor on the rate table (IEEE Std 647 definitions): the data-sheet characterization
`scale_factor`.

A run declaring `characterization: [scale_factor]` holds the table's outer axis at constant rates
with the sensitive axis on it (procedures/scale_factor.yaml), each plateau a segment named
`sf_<rate>_<group>` and each rest `sf_rest_<group>`, where the group (the chamber temperature, e.g.
`+20`) gathers one input-output line. Per plateau: input x = the table's read-back rate projected
on the sensitive axis plus the Earth rate there (deg/h; the read-back, not the demand, so the
table's own rate error is the table's to report), output y = the mean measured rate (deg/h at the
nominal pulse weight). Only rows where the read-back shows the plateau's steady rate count, less
the first two (the last of the spin-up may share their bin), and none of a hold or pause.

Per group, a weighted least-squares fit y = b + K x + A |x| (b: the bias): K is the scale factor in
the standard's sense (output per input; the nominal pulse weight over K is the arcsec/pulse
figure), 2A/K its asymmetry (positive minus negative inputs, relative). Nonlinearity is the
largest deviation of a plateau's output from that fit, relative to the full-scale output
K x_max (ppm of full scale). Across groups, K against the block temperature (the mean of T1 and
T2) is a line: its value at 20 degC and its slope relative to it (the temperature coefficient).

How U (k = 2) is evaluated: each plateau's output carries the standard error of its rows' mean
(sigma / sqrt(n), conservative: quantization carries between rows); its input the read-back's
last digit (READBACK_RESOLUTION_DPS, rectangular), propagated through K. The fit covariance gives
u(K), u(A), u(b) and each residual's standard uncertainty; u of the temperature line's intercept
adds the slope times the block temperature's uncertainty (the bench's stated sensor uncertainty
and where between T1 and T2 the block mean lies, rectangular). The sensitive axis' alignment on
the outer axis (fixture tilt u 0.02 deg) moves the input by 1 - cos(u) = 6e-8: left out.
The 300 deg/s plateaus of a unit with a fine pulse weight or a slow sample rate can saturate the
rate frame's 32-bit pulse counter: such a plateau is named and left out, never read as a bad SF.
"""

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compensation import earth
from compensation.datasheet import CharacterizedRun, Parameter
from compensation.schema import META_BENCH, META_GYRO

TAG = "scale_factor"
PULSE_COUNT_MAX = (1 << 31) - 1      # the rate frame's i32 (drivers/gyro_frames.py, ADR 0011a)
READBACK_RESOLUTION_DPS = 1e-4       # deg/s, the table read-back's last digit (acutrol dialect)
STEADY_TOLERANCE_DPS = 0.01          # deg/s: a read-back this close to the plateau's last is steady
SPIN_UP_ROWS = 2                     # first steady rows left out (the spin-up's end may share them)
REFERENCE_C = 20.0                   # degC, where the scale factor is stated
_SEGMENT = re.compile(r"^sf_(?P<rate>rest[a-z]*|[+-]?\d+(?:\.\d+)?)_(?P<group>[^_]+)$")


class ScaleFactorRefused(ValueError):
    """The runs cannot give the scale factor parameters (the message names the run and what is missing)."""


@dataclass(frozen=True)
class Plateau:
    run: str
    segment: str
    group: str
    table_dps: float     # read-back, deg/s
    x_dph: float         # input on the sensitive axis, deg/h
    y_dph: float         # mean output, deg/h
    u_x_dph: float       # standard uncertainties, deg/h
    u_y_dph: float
    block_c: float       # mean of T1 and T2, degC
    u_block_c: float


@dataclass(frozen=True)
class LineFit:
    """y = b + K x + A |x| over one group's plateaus, with covariance and residuals."""
    coef: np.ndarray          # (b, K, A)
    cov: np.ndarray
    residual_dph: np.ndarray
    u_residual_dph: np.ndarray

    @property
    def gain(self) -> float:
        return float(self.coef[1])


def fit_line(x: np.ndarray, y: np.ndarray, u_x: np.ndarray, u_y: np.ndarray) -> LineFit:
    """Weighted least squares of y = b + K x + A |x|; the input uncertainty enters through K (~1)."""
    design = np.column_stack((np.ones_like(x), x, np.abs(x)))
    variance = u_y**2 + u_x**2
    weights = 1.0 / variance
    normal = design.T @ (design * weights[:, None])
    cov = np.linalg.inv(normal)
    coef = cov @ (design.T @ (weights * y))
    residual = y - design @ coef
    hat_var = np.einsum("ij,jk,ik->i", design, cov, design)   # variance of the fitted value
    return LineFit(coef, cov, residual, np.sqrt(np.maximum(variance - hat_var, 0.0)))


def nonlinearity_ppm(fit: LineFit, x: np.ndarray) -> tuple[float, float]:
    """Largest |deviation| from the fit relative to the full-scale output, ppm of full scale, and
    the standard uncertainty of that deviation (same unit)."""
    full_scale = fit.gain * np.abs(x).max()
    worst = int(np.argmax(np.abs(fit.residual_dph)))
    return 1e6 * abs(fit.residual_dph[worst]) / full_scale, 1e6 * fit.u_residual_dph[worst] / full_scale


def plateaus(run: CharacterizedRun) -> tuple[list[Plateau], list[str]]:
    """The run's plateaus and rests, and the names of the plateaus its pulse counter saturated."""
    frame = run.frame
    missing = [c for c in ("outer_rate_dps", "outer_deg", "inner_deg", "omega0_dph", "segment")
               if c not in frame]
    if missing:
        raise ScaleFactorRefused(f"run {run.name}: no table read-backs with the gyro data "
                                 f"(missing {', '.join(missing)}); the scale factor needs them")
    meta = frame.attrs.get("metadata", {})
    bench, gyro = meta.get(META_BENCH, {}), meta.get(META_GYRO, {})
    tilt = float(bench.get("fixture_tilt_deg", 55.0))
    u_sensor = float(bench.get("temperature_u_c", 0.0))
    counter_limit_dph = PULSE_COUNT_MAX * float(gyro.get("pulse_weight_arcsec", "nan")) * float(
        gyro.get("sample_rate_hz", "nan"))   # pulses/sample x arcsec x 1/s = arcsec/s = deg/h
    held = frame["held"].to_numpy(dtype=bool) if "held" in frame else np.zeros(len(frame), dtype=bool)
    found, saturated = [], []
    for number, label in frame.attrs.get("segment_labels", {}).items():
        named = _SEGMENT.match(label)
        if not named:
            continue
        rows = frame[(frame["segment"].to_numpy() == number) & ~held & np.isfinite(frame["rate_dph"].to_numpy())]
        if rows.empty:
            continue
        table = rows["outer_rate_dps"].to_numpy()
        unsteady = np.flatnonzero(np.abs(table - table[-1]) > STEADY_TOLERANCE_DPS)
        start = unsteady[-1] + 1 if unsteady.size else 0
        keep = rows.iloc[start + SPIN_UP_ROWS:]
        if len(keep) < 2:
            continue
        rate = keep["rate_dph"].to_numpy()
        if np.abs(rate).max() >= counter_limit_dph * (1.0 - 1e-9):
            saturated.append(f"{label} ({table[-1]:+g} deg/s)")
            continue
        outer, inner, spin = (keep[c].to_numpy() for c in ("outer_deg", "inner_deg", "outer_rate_dps"))
        x = earth.table_rate_on_axis(outer, inner, spin, 0.0, tilt) + keep["omega0_dph"].to_numpy()
        gain_on_axis = np.abs(x - keep["omega0_dph"].to_numpy()).mean() / max(np.abs(spin).mean(), 1e-300)
        u_x = gain_on_axis * READBACK_RESOLUTION_DPS / np.sqrt(12.0) if named["rate"] != "rest" else 0.0
        block = 0.5 * (keep["t1_c"] + keep["t2_c"]).to_numpy()
        u_block = np.hypot(u_sensor / np.sqrt(2.0), np.abs(keep["t1_c"] - keep["t2_c"]).mean() / np.sqrt(12.0))
        found.append(Plateau(run.name, label, named["group"], float(spin.mean()), float(x.mean()),
                             float(rate.mean()), float(u_x), float(rate.std(ddof=1) / np.sqrt(len(rate))),
                             float(block.mean()), float(u_block)))
    return found, saturated


def characterize_scale_factor(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """Scale factor at 20 degC (arcsec/pulse and its error from the nominal weight), temperature
    coefficient, nonlinearity, asymmetry and the input range verified, each with U (k = 2)."""
    names = ", ".join(r.name for r in runs)
    found, saturated = [], []
    for run in runs:
        got, sat = plateaus(run)
        found += got
        saturated += [f"run {run.name}: {s}" for s in sat]
    if saturated:
        warnings.warn(f"pulse counter saturated, plateaus left out: {'; '.join(saturated)}", stacklevel=2)
    groups = sorted({p.group for p in found}, key=lambda g: np.mean([p.block_c for p in found if p.group == g]))
    fits, temps, u_temps, nonlin, asym, top_dps = [], [], [], [], [], []
    for group in groups:
        ps = [p for p in found if p.group == group]
        spinning = [p for p in ps if p.table_dps != 0.0]
        rates = {round(abs(p.table_dps), 6) for p in spinning}
        signs = {np.sign(p.x_dph) for p in spinning}
        if len(rates) < 3 or len(signs) < 2:
            raise ScaleFactorRefused(f"runs {names}: group {group} has plateaus at {sorted(rates)} deg/s "
                                     f"of {len(signs)} sign(s); a line with asymmetry and nonlinearity needs "
                                     "at least 3 rates in both directions (segments sf_<rate>_<group>)")
        x, y, u_x, u_y = (np.array([getattr(p, f) for p in ps]) for f in ("x_dph", "y_dph", "u_x_dph", "u_y_dph"))
        fit = fit_line(x, y, u_x, u_y)
        fits.append(fit)
        temps.append(np.mean([p.block_c for p in ps]))
        u_temps.append(np.mean([p.u_block_c for p in ps]))
        nonlin.append(nonlinearity_ppm(fit, x))
        k, a = fit.coef[1], fit.coef[2]
        jac = np.array([0.0, -2.0 * a / k**2, 2.0 / k])
        asym.append((2e6 * a / k, 1e6 * float(np.sqrt(jac @ fit.cov @ jac))))
        both = {r for r in rates if {np.sign(p.x_dph) for p in spinning if round(abs(p.table_dps), 6) == r} == signs}
        top_dps.append(max(both))
    if len(fits) < 2:
        raise ScaleFactorRefused(f"runs {names}: plateaus at {len(fits)} temperature group(s) "
                                 f"({', '.join(groups) or 'none named sf_<rate>_<group>'}); the temperature "
                                 "coefficient needs at least 2")
    k = np.array([f.gain for f in fits])
    u_k = np.array([np.sqrt(f.cov[1, 1]) for f in fits])
    t = np.array(temps) - REFERENCE_C
    design = np.column_stack((np.ones_like(t), t))
    cov = np.linalg.inv(design.T @ (design / u_k[:, None] ** 2))
    k20, slope = cov @ (design.T @ (k / u_k**2))
    u_k20 = np.sqrt(cov[0, 0] + (slope * np.mean(u_temps)) ** 2)
    tc_jac = np.array([-slope / k20**2, 1.0 / k20])
    u_tc = np.sqrt(tc_jac @ cov @ tc_jac)
    weight = float(runs[0].frame.attrs.get("metadata", {}).get(META_GYRO, {}).get("pulse_weight_arcsec", "nan"))
    worst = int(np.argmax([n for n, _ in nonlin]))
    asym_v = np.array(asym)
    asym_w = 1.0 / asym_v[:, 1] ** 2
    asym_mean, u_asym = float((asym_v[:, 0] * asym_w).sum() / asym_w.sum()), float(1.0 / np.sqrt(asym_w.sum()))
    span = f"{len(fits)} temperatures ({', '.join(groups)})"
    proc = ", ".join(sorted({r.procedure for r in runs}))
    run_names = tuple(r.name for r in runs)
    saturation_note = f"; saturated plateaus left out: {len(saturated)}" if saturated else ""

    def parameter(key, name, value, unit, u, method):
        return Parameter(key, name, float(value), unit, float(2.0 * u), method, proc, run_names)

    return [
        parameter("scale_factor_arcsec_per_pulse", "scale factor at 20 degC", weight / k20, "arcsec/pulse",
                  weight * u_k20 / k20**2,
                  f"IEEE Std 647 scale factor: weighted LS line of output vs table-rate input per temperature, "
                  f"its slope at {span} interpolated to 20 degC of the block; nominal weight {weight:g} over it"
                  + saturation_note),
        parameter("scale_factor_error_ppm", "scale factor error from the nominal pulse weight", 1e6 * (k20 - 1.0),
                  "ppm", 1e6 * u_k20, "slope of output vs input at 20 degC minus 1 (output at the nominal weight)"),
        parameter("scale_factor_tc_ppm_per_degc", "scale factor temperature coefficient", 1e6 * slope / k20,
                  "ppm/degC", 1e6 * u_tc,
                  f"LS line of the per-temperature slopes (output/input) vs block temperature (mean T1, T2), {span}"),
        parameter("scale_factor_nonlinearity_ppm", "scale factor nonlinearity", nonlin[worst][0], "ppm",
                  nonlin[worst][1],
                  "IEEE Std 647: largest deviation of a plateau's output from the LS line (with asymmetry term), "
                  f"relative to full-scale output; worst of {span} (group {groups[worst]})"),
        parameter("scale_factor_asymmetry_ppm", "scale factor asymmetry", asym_mean, "ppm", u_asym,
                  "IEEE Std 647: slope for positive minus negative inputs, relative to the slope; "
                  f"weighted mean of {span}"),
        Parameter("input_rate_range_dps", "input rate range verified", float(min(top_dps)), "deg/s", float("nan"),
                  f"largest table rate with unsaturated plateaus in both directions at every one of {span}",
                  proc, run_names),
    ]
