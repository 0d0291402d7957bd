"""A calibration's validated residual: the acceptance's drift measurand on runs held out of its fit.

`bench fit A B --validate C` fits on A and B and judges C the way the report would (the unit type's
measurand: its low-pass, window and excluded segments, Omega_0 from the table geometry), with C's
GUM budget (compensation.comparison.run_drift), so a thermal model fitted on some profiles is
shown on a profile it has not seen; the calibration file keeps the figures (`validated_drift`).
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from compensation import comparison as cmp
from compensation.fit import Fit
from compensation.measurands import SetupUncertainty
from compensation.schema import META_BENCH, META_UNIT
from compensation.uncertainty import COVERAGE_FACTOR
from reports.unit_types import DEFAULT_UNIT_TYPES, load_unit_types


@dataclass(frozen=True)
class ValidatedDrift:
    run: str
    drift: cmp.Drift        # compensated, deg/h p-p, standard uncertainty
    measurand: str          # unit type, spec version and what the drift is read over

    def as_dict(self) -> dict:
        d = self.drift
        return {"run": self.run, "drift_dph": d.value_dph, "u_dph": d.u_dph,
                "expanded_dph": COVERAGE_FACTOR * d.u_dph, "noise_floor_dph": d.noise_floor_dph,
                "measurand": self.measurand}


def validated_drifts(fit: Fit, held_out: Sequence[pd.DataFrame],
                     unit_types: Path | None = None) -> tuple[list[ValidatedDrift], list[str]]:
    """The compensated drift of each held-out run under its unit type's measurand, and why a run has
    none (a CSV without the recording's metadata, an unknown unit type, no valid window)."""
    types = load_unit_types(unit_types) if held_out else {}
    out, skipped = [], []
    for frame in held_out:
        name = str(frame.attrs.get("name", "the data"))
        metadata = frame.attrs.get("metadata", {})
        unit_type = types.get(metadata.get(META_UNIT, {}).get("unit_type", ""))
        if unit_type is None:
            skipped.append(f"{name}: no unit type of {unit_types or DEFAULT_UNIT_TYPES} named in its metadata "
                           "(a recording's unit record): its validated drift is not measured")
            continue
        try:
            geometry = cmp.recorded_geometry(frame)
        except ValueError as e:
            skipped.append(f"{name}: {e}: its validated drift is not measured")
            continue
        m = unit_type.measurand
        setup = SetupUncertainty.from_bench_metadata(metadata.get(META_BENCH, {}))[0]
        drift = cmp.run_drift(frame, fit, m.processing, m.exclude_segments, *geometry, setup, name=name).compensated
        if not math.isfinite(drift.value_dph):
            skipped.append(f"{name}: no valid rows in its tagged segments outside {', '.join(m.exclude_segments)}: "
                           "its validated drift is not measured")
            continue
        out.append(ValidatedDrift(name, drift, f"{unit_type.name} spec {unit_type.spec_version}: drift p-p of "
                                              f"rate - Omega_0 - B_TC, low-pass {m.lowpass.cutoff_period_s:g} s, "
                                              f"tagged segments less {', '.join(m.exclude_segments) or 'none'}"))
    return out, skipped
