"""Turn-on to turn-on bias repeatability (IEEE Std 647): the 1-sigma of the settled bias across
separate switch-ons, per chamber temperature and pooled over all of them.

Each switch-on's settled bias is the mean of rate - Omega_0 over its `settled_` segment
(compensation.bias_segments), switch-ons grouped by temperature (housing sensor). Any list of runs
works, from one night or several: every settled segment is one switch-on.

The sample variance s^2 of n settled biases holds the switch-on scatter and each estimate's own noise
u_w^2 (Monte Carlo of the unit's noise model); the repeatability is sqrt(s^2 - mean u_w^2). Its
95 % interval comes from the chi-square distribution of s^2 with n - 1 degrees of freedom (noise taken
off both ends); U (k = 2) is half that interval's width, and the method line states the interval.
"""

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

from compensation.bias_segments import SegmentBias, segment_biases, temperature_tag
from compensation.datasheet import CharacterizationError, CharacterizedRun, Parameter

SETTLED_PREFIX = "settled_"   # the record of a switch-on's settled bias, after its warm-up
CONFIDENCE = 0.95


def settled_biases(runs: Sequence[CharacterizedRun]) -> list[SegmentBias]:
    return [b for run in runs for b in segment_biases(run, (SETTLED_PREFIX,))]


def repeatability(runs: Sequence[CharacterizedRun]) -> list[Parameter]:
    """Per temperature with at least two switch-ons, and pooled when there are several temperatures."""
    biases = settled_biases(runs)
    groups = {g: [b for b in biases if b.temperature_group_c == g] for g in sorted({b.temperature_group_c
                                                                                   for b in biases})}
    groups = {g: members for g, members in groups.items() if len(members) >= 2}
    if not groups:
        raise CharacterizationError(
            f"{', '.join(run.name for run in runs)}: no turn-on repeatability: it needs at least two "
            f"switch-ons with a '{SETTLED_PREFIX}' segment at one temperature, the data has "
            f"{len(biases)} ({', '.join(f'{b.segment} {b.housing_c:.0f} degC' for b in biases) or 'none'})")
    procedure = ", ".join(dict.fromkeys(run.procedure for run in runs))
    out = []
    for group, members in groups.items():
        bias = np.array([b.bias_dph for b in members])
        dof = len(bias) - 1
        out.append(_parameter(f"turn_on_repeatability_dph_{temperature_tag(group)}",
                              f"turn-on repeatability at {group:+.0f} degC", float(bias.var(ddof=1)), dof,
                              float(np.mean([b.u_noise_dph ** 2 for b in members])), members, procedure))
    if len(groups) > 1:
        dof = sum(len(m) - 1 for m in groups.values())
        pooled = sum(np.var([b.bias_dph for b in m], ddof=1) * (len(m) - 1) for m in groups.values()) / dof
        members = [b for m in groups.values() for b in m]
        out.append(_parameter("turn_on_repeatability_dph", "turn-on repeatability (pooled over temperatures)",
                              float(pooled), dof, float(np.mean([b.u_noise_dph ** 2 for b in members])), members,
                              procedure))
    return out


def _parameter(key: str, name: str, variance: float, dof: int, noise_variance: float,
               members: list[SegmentBias], procedure: str) -> Parameter:
    """The switch-on scatter from a sample variance of `dof` degrees of freedom, with its interval."""
    tail = 0.5 * (1.0 - CONFIDENCE)
    low, high = (math.sqrt(max(dof * variance / stats.chi2.ppf(q, dof) - noise_variance, 0.0))
                 for q in (1.0 - tail, tail))
    value = math.sqrt(max(variance - noise_variance, 0.0))
    return Parameter(
        key, name, value, "deg/h", 0.5 * (high - low),
        f"IEEE Std 647 turn-on to turn-on repeatability: 1-sigma of the settled bias (rate - Omega_0) of "
        f"{len(members)} switch-ons, less each estimate's noise ({math.sqrt(noise_variance):.4f} deg/h); "
        f"{CONFIDENCE:.0%} chi-square interval ({dof} dof) {low:.4f} ... {high:.4f} deg/h, U its half-width",
        procedure, tuple(dict.fromkeys(b.run for b in members)))
