"""Bias temperature sensitivity (IEEE Std 647: the change of bias with temperature, deg/h per degC)
from the settled bias of temperature plateaus.

Each plateau's bias is the mean of rate - Omega_0 over its segment (compensation.bias_segments), set
against the unit's own monoblock temperature (mean of T1 and T2) there; the sensitivity is the
weighted least-squares slope through the plateaus. The standard defines it at thermal equilibrium,
so a plateau whose monoblock still drifts more than EQUILIBRIUM_DRIFT_C_PER_H is left out (with a
warning naming it), and too few plateaus left is a refusal.

U (k = 2): the slope's standard error from the plateaus' noise uncertainties (Monte Carlo of the
unit's noise model), scaled up by the Birge ratio sqrt(chi2 / dof) when the plateaus scatter about
the line more than their noise says (separate switch-ons' turn-on offsets, the law's curvature).
Omega_0's uncertainty and a common temperature-sensor offset do not change a slope.
"""

import itertools
import math
import warnings
from collections.abc import Sequence

import numpy as np

from compensation.bias_segments import SegmentBias, segment_biases
from compensation.datasheet import CharacterizationError, CharacterizedRun, Parameter
from compensation.uncertainty import COVERAGE_FACTOR

# degC/h: a plateau at equilibrium. The RL-16's slowest thermal lag is about 1 h, so a block drifting
# at 1 degC/h still has about 1 degC to go: ~0.003 deg/h at a typical 0.003 deg/h/degC, about the
# noise of a 1 h plateau mean.
EQUILIBRIUM_DRIFT_C_PER_H = 1.0
PLATEAU_PREFIXES = ("plateau_", "settled_")   # segments recorded at a held chamber temperature
MIN_SPAN_C = 10.0                             # degC between the coldest and hottest plateau


class NotAtEquilibrium(UserWarning):
    """A plateau left out of the sensitivity: its monoblock temperature was still moving."""


def plateaus_at_equilibrium(runs: Sequence[CharacterizedRun]) -> list[SegmentBias]:
    """Every plateau of the runs whose monoblock temperature had settled; the others are warned about."""
    kept = []
    for run in runs:
        for plateau in segment_biases(run, PLATEAU_PREFIXES):
            if abs(plateau.block_drift_c_per_h) <= EQUILIBRIUM_DRIFT_C_PER_H:
                kept.append(plateau)
            else:
                warnings.warn(NotAtEquilibrium(
                    f"{run.name}: {plateau.segment} left out of the bias temperature sensitivity: the monoblock "
                    f"drifted {plateau.block_drift_c_per_h:+.2f} degC/h (limit {EQUILIBRIUM_DRIFT_C_PER_H:g}, "
                    "not at thermal equilibrium)"), stacklevel=2)
    return kept


def bias_temperature(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """The bias temperature sensitivity and the largest bias change between plateaus."""
    plateaus = plateaus_at_equilibrium(runs)
    names = tuple(dict.fromkeys(run.name for run in runs))
    temperature = np.array([p.block_c for p in plateaus])
    if len(plateaus) < 2 or np.ptp(temperature) < MIN_SPAN_C:
        raise CharacterizationError(
            f"{', '.join(names)}: no bias temperature sensitivity: it needs settled plateaus at least "
            f"{MIN_SPAN_C:g} degC apart, the data has {len(plateaus)} "
            f"({', '.join(f'{p.segment} {p.block_c:.1f} degC' for p in plateaus) or 'none'})")
    bias = np.array([p.bias_dph for p in plateaus])
    u = np.array([p.u_noise_dph for p in plateaus])
    design = np.column_stack((np.ones_like(temperature), temperature)) / u[:, None]
    coefficients, *_ = np.linalg.lstsq(design, bias / u, rcond=None)
    slope = coefficients[1]
    covariance = np.linalg.inv(design.T @ design)
    dof = len(plateaus) - 2
    chi2 = float(np.sum((bias / u - design @ coefficients) ** 2))
    birge = max(1.0, math.sqrt(chi2 / dof)) if dof else 1.0
    u_slope = math.sqrt(covariance[1, 1]) * birge
    procedure = ", ".join(dict.fromkeys(run.procedure for run in runs))
    runs_used = tuple(dict.fromkeys(p.run for p in plateaus))
    sensitivity = Parameter(
        "bias_temperature_sensitivity_dph_per_c", "bias temperature sensitivity", float(slope), "deg/h/degC",
        COVERAGE_FACTOR * u_slope,
        f"IEEE Std 647 bias temperature sensitivity: weighted least-squares slope of the settled plateau bias "
        f"(rate - Omega_0) against the monoblock temperature, {len(plateaus)} plateaus "
        f"{temperature.min():.1f} ... {temperature.max():.1f} degC; U from the noise (Monte Carlo), "
        f"Birge ratio {birge:.2f}", procedure, runs_used)
    (i, j) = max(itertools.combinations(range(len(plateaus)), 2), key=lambda ij: abs(bias[ij[0]] - bias[ij[1]]))
    change = Parameter(
        "bias_temperature_change_dph", "largest plateau-to-plateau bias change", float(abs(bias[i] - bias[j])),
        "deg/h", COVERAGE_FACTOR * math.hypot(u[i], u[j]),
        f"largest difference of two settled plateau biases: {plateaus[i].segment} ({plateaus[i].run}) and "
        f"{plateaus[j].segment} ({plateaus[j].run}); U from their noise (Monte Carlo)", procedure, runs_used)
    return [sensitivity, change]
