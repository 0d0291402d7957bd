"""Scale factor on the rate table (IEEE Std 647 definitions): the data-sheet characterization
`scale_factor`.

A run declaring `characterization: [scale_factor]` holds the table's outer axis at constant rates
with the sensitive axis on it (procedures/scale_factor.yaml), each plateau a segment named
`sf_<rate>_<group>` and each rest `sf_rest*_<group>`, the group naming its chamber temperature
(`+20`). Per plateau: input x = the table's read-back rate projected on the sensitive axis plus the
Earth rate there (deg/h; the read-back, not the demand, so the table's own rate error does not
enter), output y = the mean measured rate (deg/h at the nominal pulse weight) over the longest run
of rows whose output stands at the plateau's level (less EDGE_ROWS at each end) and none of a hold
or pause.

One weighted least-squares fit over every plateau (docs/decisions/0025):
y = b_g + d_g (t - t_g) + K x + K c (T - 20) x + A |x|, a bias and its drift per group (the rests at
both ends fix them), T each plateau's block temperature (mean of T1 and T2). K is the scale factor
at 20 degC in the standard's sense (output per input; the nominal pulse weight over K is the
arcsec/pulse figure), c its temperature coefficient, 2A/K the asymmetry (positive minus negative
inputs, relative). Nonlinearity: the largest residual of a group relative to its full-scale output
K x_max (ppm of full scale), the worst group reported.

How U (k = 2) is evaluated: each plateau's output carries the standard error of its rows' mean
(sigma / sqrt(n), conservative: quantization carries between rows); its input the read-back's
last digit (READBACK_RESOLUTION_DPS, rectangular) and the read-backs' scatter, propagated through
K ~ 1. The fit covariance gives u(K), u(c), u(A) and each residual's standard uncertainty; u(K)
adds K c times the block temperature's uncertainty (the bench's stated sensor uncertainty and where
between T1 and T2 the block mean lies, rectangular), since a common temperature offset moves K at
20 degC. The sensitive axis' alignment on the outer axis (fixture tilt u 0.02 deg) moves the input
by 1 - cos(u) = 6e-8: left out. A plateau whose output reaches the rate frame's 32-bit pulse
counter limit (a fine pulse weight, a slow sample rate) is named and left out, never read as a bad
scale factor; the range verified then ends below it. A plateau whose output is more than 1000 ppm
+ 10 deg/h off its input is left out with a warning: its gyro rows and the table's read-backs do not
belong together (on an overloaded machine at 1000x the recorded gyro data lagged the table by a
whole plateau), which also refuses a unit whose pulse weight is more than 1000 ppm off the config's.
"""

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compensation import earth
from compensation.datasheet import CharacterizationError, CharacterizedRun, Parameter
from compensation.schema import META_BENCH, META_GYRO

PULSE_COUNT_MAX = (1 << 31) - 1      # the rate frame's i32 (drivers/gyro_frames.py, ADR 0011a)
READBACK_RESOLUTION_DPS = 1e-4       # deg/s, the table read-back's last digit (acutrol dialect)
STEADY_TOLERANCE_DPS = 0.01          # deg/s: a read-back this close to the plateau's last is steady
# A row is on the plateau when its output is within 1000 ppm + 10 deg/h of the plateau's median
# (scale factor effects are tens of ppm; a bin of the spin-up at 10 deg/s^2 is off by thousands of
# deg/h; 10 deg/h covers the 1 deg/h quantization of one bin): read-backs and gyro bins are stamped
# on different links, tens of bench seconds apart on a clock run at 1000x, so the read-back alone
# cannot place the plateau's edges.
STEADY_RELATIVE = 1e-3
STEADY_ABSOLUTE_DPH = 10.0
EDGE_ROWS = 2                        # rows left out at each end of the steady run (partial bins)
REFERENCE_C = 20.0                   # degC, where the scale factor is stated
_SEGMENT = re.compile(r"^sf_(?P<rate>rest[a-z]*|[+-]?\d+(?:\.\d+)?)_(?P<group>[^_]+)$")


class ScaleFactorRefused(CharacterizationError):
    """The runs cannot give the scale factor parameters (the message names the run and what is missing);
    the data sheet shows it as a note and the other characterizations go on."""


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
    time_s: float        # mean operating time of its rows, s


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
        at_final = np.abs(table - table[-1]) <= STEADY_TOLERANCE_DPS   # the read-backs of the plateau
        keep = rows.iloc[_steady_run(rows["rate_dph"].to_numpy(), at_final)]
        if len(keep) < 2:
            warnings.warn(f"run {run.name}: {label}: no steady output to read, left out", stacklevel=2)
            continue
        rate = keep["rate_dph"].to_numpy()
        if np.abs(rate).max() >= counter_limit_dph * (1.0 - 1e-9):
            saturated.append(f"{label} ({table[-1]:+g} deg/s)")
            continue
        spin = table[at_final]
        inner = float(keep["inner_deg"].mean())
        on_axis = float(earth.table_rate_on_axis(0.0, inner, 1.0, 0.0, tilt))   # deg/h per deg/s
        x = on_axis * spin.mean() + float(keep["omega0_dph"].mean())
        if abs(rate.mean() - x) > STEADY_RELATIVE * abs(x) + STEADY_ABSOLUTE_DPH:
            warnings.warn(f"run {run.name}: {label}: output {rate.mean():.6g} deg/h does not follow the table's "
                          f"{x:.6g} deg/h (beyond 1000 ppm + 10 deg/h): gyro data and table read-backs do not "
                          "line up (lost frames, a clock too fast for the machine) or the pulse weight is off; "
                          "left out", stacklevel=2)
            continue
        u_x = abs(on_axis) * np.hypot(READBACK_RESOLUTION_DPS / np.sqrt(12.0), spin.std())
        block = 0.5 * (keep["t1_c"] + keep["t2_c"]).to_numpy()
        u_block = np.hypot(u_sensor / np.sqrt(2.0), np.abs(keep["t1_c"] - keep["t2_c"]).mean() / np.sqrt(12.0))
        found.append(Plateau(run.name, label, named["group"], float(spin.mean()), float(x),
                             float(rate.mean()), float(u_x), float(rate.std(ddof=1) / np.sqrt(len(rate))),
                             float(block.mean()), float(u_block), float(keep["time_s"].mean())))
    return found, saturated


def _steady_run(rate_dph: np.ndarray, at_final_rate: np.ndarray) -> slice:
    """The longest run of rows whose output stands at the plateau's (the median of the rows whose
    read-back shows the final rate), less EDGE_ROWS at each end."""
    if not at_final_rate.any():
        return slice(0, 0)
    level = np.median(rate_dph[at_final_rate])
    steady = np.abs(rate_dph - level) <= STEADY_RELATIVE * abs(level) + STEADY_ABSOLUTE_DPH
    edges = np.flatnonzero(np.diff(np.concatenate(([0], steady.astype(np.int8), [0]))))
    starts, ends = edges[::2], edges[1::2]
    if starts.size == 0:
        return slice(0, 0)
    longest = int(np.argmax(ends - starts))
    return slice(starts[longest] + EDGE_ROWS, ends[longest] - EDGE_ROWS)


@dataclass(frozen=True)
class ScaleFactorFit:
    """The weighted least-squares fit over every plateau of every group:
    y = b_g + d_g (t - t_g) + K x + K c (T - 20) x + A |x|, per group g a bias and its drift in time
    (from the rests at both ends), K the scale factor at 20 degC, c its temperature coefficient,
    A the asymmetry term. Linear in (b, d, K, Kc, A): coefficients, covariance and residuals."""
    groups: tuple[str, ...]
    coef: np.ndarray
    cov: np.ndarray
    residual_dph: np.ndarray
    u_residual_dph: np.ndarray

    @property
    def gain(self) -> float:
        return float(self.coef[-3])


def fit_plateaus(ps: Sequence[Plateau], groups: Sequence[str]) -> ScaleFactorFit:
    x = np.array([p.x_dph for p in ps])
    group = np.array([groups.index(p.group) for p in ps])
    time_s = np.array([p.time_s for p in ps])
    design = np.zeros((len(ps), 2 * len(groups) + 3))
    for g in range(len(groups)):
        mine = group == g
        design[mine, 2 * g] = 1.0
        design[mine, 2 * g + 1] = (time_s[mine] - time_s[mine].mean()) / 3600.0   # deg/h per h
    design[:, -3] = x
    design[:, -2] = x * (np.array([p.block_c for p in ps]) - REFERENCE_C)
    design[:, -1] = np.abs(x)
    variance = np.array([p.u_y_dph**2 + p.u_x_dph**2 for p in ps])   # input error enters through K ~ 1
    normal = design.T @ (design / variance[:, None])
    cov = np.linalg.inv(normal)
    coef = cov @ (design.T @ (np.array([p.y_dph for p in ps]) / variance))
    residual = np.array([p.y_dph for p in ps]) - design @ coef
    fitted_var = np.einsum("ij,jk,ik->i", design, cov, design)
    return ScaleFactorFit(tuple(groups), coef, cov, residual, np.sqrt(np.maximum(variance - fitted_var, 0.0)))


def nonlinearity_ppm(fit: ScaleFactorFit, ps: Sequence[Plateau], group: str) -> tuple[float, float]:
    """The group's largest |deviation| from the fit relative to its full-scale output K x_max, ppm
    of full scale, with the standard uncertainty of that deviation (same unit)."""
    mine = np.array([p.group == group for p in ps])
    full_scale = fit.gain * max(abs(p.x_dph) for p, m in zip(ps, mine, strict=True) if m)
    worst = np.flatnonzero(mine)[int(np.argmax(np.abs(fit.residual_dph[mine])))]
    return 1e6 * abs(fit.residual_dph[worst]) / full_scale, 1e6 * fit.u_residual_dph[worst] / full_scale


def characterize_scale_factor(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """Scale factor at 20 degC (arcsec/pulse and its error from the nominal weight), temperature
    coefficient, nonlinearity, asymmetry and the input range verified, each with U (k = 2)."""
    found, saturated = [], []
    for run in runs:
        got, sat = plateaus(run)
        found += got
        saturated += [f"run {run.name}: {s}" for s in sat]
    if saturated:
        warnings.warn(f"pulse counter saturated, plateaus left out: {'; '.join(saturated)}", stacklevel=2)
    weight = float(runs[0].frame.attrs.get("metadata", {}).get(META_GYRO, {}).get("pulse_weight_arcsec", "nan"))
    return datasheet(found, weight, [r.name for r in runs], sorted({r.procedure for r in runs}), len(saturated))


def verified_rates(ps: Sequence[Plateau], group: str) -> list[float]:
    """Table rates (deg/s) with a plateau in both directions in the group."""
    spins = {(round(abs(p.table_dps), 6), np.sign(p.table_dps)) for p in ps if p.group == group and p.table_dps}
    return sorted(r for r, sign in spins if sign > 0 and (r, -1.0) in spins)


def datasheet(ps: Sequence[Plateau], weight_arcsec: float, run_names: Sequence[str], procedures: Sequence[str],
              saturated: int = 0) -> list[Parameter]:
    """The parameters from the plateaus; ScaleFactorRefused when they cannot give them."""
    names = ", ".join(run_names)
    groups = sorted({p.group for p in ps}, key=lambda g: np.mean([p.block_c for p in ps if p.group == g]))
    for group in groups:
        if len(verified_rates(ps, group)) < 3:
            raise ScaleFactorRefused(f"runs {names}: group {group} has plateaus in both directions at "
                                     f"{verified_rates(ps, group)} deg/s; a line with asymmetry and nonlinearity "
                                     "needs at least 3 rates in both directions (segments sf_<rate>_<group>)")
    if len(groups) < 2:
        raise ScaleFactorRefused(f"runs {names}: plateaus at {len(groups)} temperature group(s) "
                                 f"({', '.join(groups) or 'no segment named sf_<rate>_<group>'}); the temperature "
                                 "coefficient needs at least 2")
    fit = fit_plateaus(ps, groups)
    k, kc, a = fit.coef[-3:]
    cov = fit.cov[-3:, -3:]
    u_temperature = float(np.mean([p.u_block_c for p in ps]))
    u_k = np.sqrt(cov[0, 0] + (kc * u_temperature) ** 2)   # a common temperature offset moves K(20)
    tc_jac, asym_jac = np.array([-kc / k**2, 1.0 / k, 0.0]), np.array([-2.0 * a / k**2, 0.0, 2.0 / k])
    nonlin = [nonlinearity_ppm(fit, ps, g) for g in groups]
    worst = int(np.argmax([n for n, _ in nonlin]))
    span = f"{len(groups)} temperatures ({', '.join(groups)})"
    proc, runs = ", ".join(procedures), tuple(run_names)
    note = f"; {saturated} saturated plateau(s) left out" if saturated else ""

    def parameter(key, name, value, unit, u, method):
        return Parameter(key, name, float(value), unit, float(2.0 * u), method, proc, runs)

    return [
        parameter("scale_factor_arcsec_per_pulse", "scale factor at 20 degC", weight_arcsec / k, "arcsec/pulse",
                  weight_arcsec * u_k / k**2,
                  f"IEEE Std 647: weighted LS of output vs table-rate input over {span}, bias per temperature; "
                  f"nominal weight {weight_arcsec:g} over the slope at 20 degC of the block" + note),
        parameter("scale_factor_error_ppm", "scale factor error from the nominal pulse weight", 1e6 * (k - 1.0),
                  "ppm", 1e6 * u_k, "slope of output vs input at 20 degC minus 1 (output at the nominal weight)"),
        parameter("scale_factor_tc_ppm_per_degc", "scale factor temperature coefficient", 1e6 * kc / k,
                  "ppm/degC", 1e6 * np.sqrt(tc_jac @ cov @ tc_jac),
                  f"slope's change per degC of the block (mean T1, T2) relative to the slope, same fit, {span}"),
        parameter("scale_factor_nonlinearity_ppm", "scale factor nonlinearity", nonlin[worst][0], "ppm",
                  nonlin[worst][1],
                  "IEEE Std 647: largest deviation of a plateau's output from the LS fit, relative to full-scale "
                  f"output (ppm of full scale); worst of {span}, at {groups[worst]}"),
        parameter("scale_factor_asymmetry_ppm", "scale factor asymmetry", 2e6 * a / k, "ppm",
                  1e6 * np.sqrt(asym_jac @ cov @ asym_jac),
                  f"IEEE Std 647: slope for positive minus negative inputs, relative to the slope, {span}"),
        Parameter("input_rate_range_dps", "input rate range verified", float(min(max(verified_rates(ps, g))
                                                                                 for g in groups)),
                  "deg/s", float("nan"),
                  f"largest table rate with unsaturated plateaus in both directions at each of {span}", proc, runs),
    ]
