"""The unit's bias over a run's segments and switch-ons, Earth rate taken out: what the bias
characterizations (temperature sensitivity, warm-up, turn-on repeatability) read.

The bias is rate - Omega_0 with Omega_0 from the table geometry, as the acceptance computes it
(compensation.measurands.RunResidual without a calibration). The standard uncertainty of a segment's
mean bias is the unit's own noise: a Monte Carlo (GUM S1) over the segment's length of the noise
model (ARW, bias instability, quantization) fitted to the segments themselves, each less its own
line, so that the thermal signal of ramps and warm-ups does not pass for noise. Its Allan taus
reach half the shortest segment: slower wander is seen only as far as a line leaves it. Omega_0's own uncertainty
is left out: every figure here is a difference of biases at one table position, where it cancels.
"""

import math
from dataclasses import dataclass

import numpy as np

from compensation.datasheet import CharacterizationError, CharacterizedRun
from compensation.inputs import Processing
from compensation.measurands import RunResidual, SetupUncertainty
from compensation.noise import NoiseModel, residual_noise_model
from compensation.schema import META_BENCH, META_GYRO
from compensation.uncertainty import monte_carlo_noise_batch

TEMPERATURE_STEP_C = 5.0   # switch-ons whose housing reads within this grid step share a temperature


@dataclass(frozen=True)
class SegmentBias:
    """One segment's mean bias and the unit's temperatures over it."""
    run: str
    segment: str
    bias_dph: float           # mean of rate - Omega_0, deg/h
    u_noise_dph: float        # its standard uncertainty from the unit's noise, deg/h
    block_c: float            # monoblock temperature: mean of T1 and T2, degC
    housing_c: float          # degC
    block_drift_c_per_h: float  # least-squares slope of the monoblock temperature over the segment

    @property
    def temperature_group_c(self) -> float:
        return temperature_group(self.housing_c)


def temperature_group(housing_c: float) -> float:
    """The chamber temperature a reading belongs to: the housing sensor on a TEMPERATURE_STEP_C grid
    (the housing sits about 1 degC over the air from the electronics)."""
    return float(TEMPERATURE_STEP_C * round(housing_c / TEMPERATURE_STEP_C))


def temperature_tag(group_c: float) -> str:
    """A key suffix for a temperature: 20 -> '20c', -40 -> 'm40c'."""
    return f"{'m' if group_c < 0 else ''}{abs(group_c):.0f}c"


def bias_residual(run: CharacterizedRun) -> RunResidual:
    """The run's rate - Omega_0 on its valid rows, with the unit's noise model fitted to it."""
    metadata = run.frame.attrs.get("metadata", {})
    bench, gyro = metadata.get(META_BENCH, {}), metadata.get(META_GYRO, {})
    missing = [key for key, section in (("site_latitude_deg", bench), ("fixture_tilt_deg", bench),
                                        ("pulse_weight_arcsec", gyro)) if key not in section]
    if missing or "omega0_dph" not in run.frame:
        raise CharacterizationError(f"{run.name}: no bias without Omega_0 from the table geometry "
                                    f"(missing {', '.join(missing) or 'table angles'})")
    setup, _ = SetupUncertainty.from_bench_metadata(bench)
    return RunResidual(run.frame, None, Processing(), float(bench["site_latitude_deg"]),
                       float(bench["fixture_tilt_deg"]), float(gyro["pulse_weight_arcsec"]), setup)


def switch_ons(rr: RunResidual) -> np.ndarray:
    """Per valid row, the index of its power-on period: operating time starts again at each switch-on."""
    return np.concatenate(([0], np.cumsum(np.diff(rr.time_s) <= 0)))


def segment_noise(rr: RunResidual, pieces: list[np.ndarray]) -> NoiseModel:
    """The unit's noise model from the rows of `pieces` (masks over the valid rows), each less its line."""
    rows = np.logical_or.reduce(pieces)
    return residual_noise_model(rr.residual[rows], rr.dt_s, rr.noise.pulse_weight_arcsec,
                                [piece[rows] for piece in pieces])


def segment_biases(run: CharacterizedRun, prefixes: tuple[str, ...], seed: int = 0) -> list[SegmentBias]:
    """The mean bias of every segment whose label starts with one of `prefixes`, in run order (a
    segment split by a resume counts all its pieces)."""
    rr = bias_residual(run)
    block = 0.5 * (run.frame["t1_c"].to_numpy(np.float64) + run.frame["t2_c"].to_numpy(np.float64))[rr.valid]
    housing = run.frame["housing_c"].to_numpy(np.float64)[rr.valid]
    chosen: dict[str, np.ndarray] = {}
    for number, label in sorted((int(k), str(v)) for k, v in run.frame.attrs.get("segment_labels", {}).items()):
        if label.startswith(prefixes):
            chosen[label] = chosen.get(label, np.zeros(len(rr.residual), bool)) | rr.rows_of(number)
    chosen = {label: rows for label, rows in chosen.items() if rows.sum() > 2}
    if not chosen:
        return []
    noise = segment_noise(rr, list(chosen.values()))
    out = []
    for label, rows in chosen.items():
        (_, u_noise), = monte_carlo_noise_batch([np.mean], noise, int(rows.sum()), rr.dt_s, seed=seed)
        hours = (rr.time_s[rows] - rr.time_s[rows].mean()) / 3600.0
        drift = float(np.polyfit(hours, block[rows], 1)[0]) if np.ptp(hours) > 0 else math.nan
        out.append(SegmentBias(run.name, label, float(rr.residual[rows].mean()),
                               u_noise, float(block[rows].mean()), float(housing[rows].mean()), drift))
    return out
