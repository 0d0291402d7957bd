"""Unit types and their acceptance specification (config/unit_types.yaml), validated before any analysis.

The specification owns the measurand: the signal, Omega_0 method, filter, window and exclusions, the
self-check tolerances, the decision rule and every limit are data here, versioned (`spec_version`,
and the file's SHA-256 in every report). A calibration only supplies B_TC and can never change how a
value is measured or judged; a change to any of this is a new spec version.
"""

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from compensation.filters import LowPass
from compensation.inputs import Processing
from compensation.self_check import SelfCheckTolerance
from reports.shipped import unit_types_file

DEFAULT_UNIT_TYPES = unit_types_file()
UNIT = "deg/h"   # every judged value and limit

# metric -> (definition as the report and README state it, IEEE Std 647 name or "")
METRICS = {
    "drift_pp": ("peak-to-peak of the low-pass-filtered residual over the window (the paper's drift)", ""),
    "level": ("|mean| of the residual over each segment (a dwell's or plateau's compensated bias)", "bias"),
    "level_spread": ("largest minus smallest of the segments' mean residuals", ""),
    "stability": ("1-sigma of consecutive non-overlapping averages of the residual over each segment "
                  "(averaging time: the measurand's stability_window_s)", "bias stability"),
}
PER_SEGMENT = ("level", "stability")   # one judged value per listed segment; the others one per window


class UnitTypeError(ValueError):
    """A unit-types file that cannot be used; the message names the file and the field."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Coverage(_Spec):
    """What a run's data must cover before the requirement is judged on it; short of it the
    requirement is INCOMPLETE, never a PASS on what happens to exist. The run must also have
    completed with every step of its procedure done (the journal), which is not configurable."""

    # degC, both ends reached by `temperature_sensor` in the judged data, within the tolerance
    temperature_c: tuple[float, float] | None = None
    temperature_sensor: Literal["chamber_air_c", "t1_c", "t2_c", "housing_c"] = "chamber_air_c"
    temperature_tolerance_c: float = Field(1.0, gt=0, allow_inf_nan=False)
    # each segment the procedure records (record steps: dwells, plateaus) needs valid data for at least
    # this fraction of its planned duration, and at least min_valid_s (s)
    min_valid_fraction: float = Field(0.9, gt=0, le=1)
    min_valid_s: float = Field(0.0, ge=0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _range_is_ordered(self) -> "Coverage":
        if self.temperature_c is not None and not self.temperature_c[0] < self.temperature_c[1]:
            raise ValueError(f"temperature_c must be [low, high] with low < high, got {list(self.temperature_c)}")
        return self

    def needed_s(self, planned_s: float) -> float:
        """Valid seconds a segment planned for `planned_s` s must hold."""
        return max(self.min_valid_fraction * planned_s, self.min_valid_s)

    def describe(self) -> str:
        """The coverage in words, as the report prints it."""
        parts = ["the run completed with every step of its procedure done (journal)",
                 f"each recorded segment holds valid data for at least {self.min_valid_fraction * 100:g} % of "
                 f"its planned duration" + (f" and at least {self.min_valid_s:g} s" if self.min_valid_s else "")]
        if self.temperature_c is not None:
            low, high = self.temperature_c
            parts.append(f"{SENSOR_NAMES[self.temperature_sensor]} reaches {low:+g} degC and {high:+g} degC "
                         f"within {self.temperature_tolerance_c:g} degC in the judged data")
        return "; ".join(parts)


SENSOR_NAMES = {"chamber_air_c": "chamber air", "t1_c": "monoblock T1", "t2_c": "monoblock T2",
                "housing_c": "housing"}


class LowPassSpec(_Spec):
    """The judged metrics' low-pass; the only kind and edge handling the analysis implements."""

    kind: Literal["butterworth_zero_phase"]
    order: int = Field(ge=1, le=8)
    cutoff_period_s: float = Field(gt=0, allow_inf_nan=False)   # s, -6 dB period of the forward-backward filter
    # each gap-free piece of the window filtered on its own, its ends padded by odd reflection about a
    # straight line fitted over one cutoff period (compensation/filters.py)
    edges: Literal["line_reflection"]


class SelfCheckSpec(_Spec):
    """How far the setup may be off before the Earth-rate self-check faults it (deg, deg/h)."""

    azimuth_deg: float = Field(gt=0, allow_inf_nan=False)
    tilt_deg: float = Field(gt=0, allow_inf_nan=False)
    roll_spread_dph: float = Field(gt=0, allow_inf_nan=False)
    drift_dph: float = Field(gt=0, allow_inf_nan=False)   # |N + S - E - W| beyond which the check is inconclusive


class Measurand(_Spec):
    """What every judged value is computed from (DESIGN.md, acceptance metrics)."""

    signal: Literal["rate - Omega_0 - B_TC"]
    # Omega_0 from the table angles, site latitude and fixture tilt; never estimated per segment, which
    # would remove the orientation and plateau biases under test
    omega0: Literal["table_geometry"]
    lowpass: LowPassSpec
    stability_window_s: float = Field(gt=0, allow_inf_nan=False)   # s, averaging time of `stability`
    # segments left out of every window-wide metric (drift_pp), whose window is the valid rows of the
    # segments the procedure tags; table moves (with their settling margin), holds and pauses are
    # always left out
    exclude_segments: tuple[str, ...] = ()
    self_check: SelfCheckSpec

    @property
    def processing(self) -> Processing:
        """The metrics' filter as the compensation package takes it."""
        return Processing(lowpass=LowPass(self.lowpass.cutoff_period_s, self.lowpass.order))

    @property
    def self_check_tolerance(self) -> SelfCheckTolerance:
        return SelfCheckTolerance(**self.self_check.model_dump())


class DecisionRule(_Spec):
    """ILAC-G8:09/2019: guarded acceptance (guard band w = U) or simple acceptance (w = 0)."""

    rule: Literal["guarded", "simple"]
    stated_risk: str = Field(min_length=1)   # the risk of a wrong decision this rule accepts, in words


class RequirementSpec(_Spec):
    name: str
    metric: Literal["drift_pp", "level", "level_spread", "stability"]
    scope: Literal["sweep", "orientation"]
    limit: float = Field(gt=0)            # deg/h
    segments: tuple[str, ...] = ()        # level, level_spread, stability: the segments measured
    coverage: Coverage = Coverage()       # what the data must cover before it is judged

    @model_validator(mode="after")
    def _segments_fit_the_metric(self) -> "RequirementSpec":
        if self.metric == "drift_pp" and self.segments:
            raise ValueError("drift_pp is measured over the measurand's window; it takes no segments")
        if self.metric != "drift_pp" and len(self.segments) < (2 if self.metric == "level_spread" else 1):
            raise ValueError(f"{self.metric} needs the segments it measures"
                             + (" (two or more)" if self.metric == "level_spread" else ""))
        return self

    @property
    def unit(self) -> str:
        return UNIT

    @property
    def definition(self) -> str:
        """The metric in words, with its IEEE Std 647 name where one exists."""
        text, ieee = METRICS[self.metric]
        return text + (f" (IEEE Std 647: {ieee})" if ieee else "")


class DataSheetLimit(_Spec):
    """A data-sheet parameter's specified bound(s), in the parameter's own unit: `max`, `min` (both: a
    range) or `max_abs` (a magnitude, e.g. a temperature coefficient of either sign)."""
    max: float | None = None
    min: float | None = None
    max_abs: float | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _one_kind(self) -> "DataSheetLimit":
        if self.max_abs is not None and (self.max is not None or self.min is not None):
            raise ValueError("give max_abs, or min and/or max, not both")
        if self.max_abs is None and self.max is None and self.min is None:
            raise ValueError("a limit needs max, min or max_abs")
        if self.max is not None and self.min is not None and self.min >= self.max:
            raise ValueError(f"min {self.min} is not below max {self.max}")
        return self

    def describe(self) -> str:
        if self.max_abs is not None:
            return f"|x| <= {self.max_abs:g}"
        if self.min is not None and self.max is not None:
            return f"{self.min:g} ... {self.max:g}"
        return f"<= {self.max:g}" if self.max is not None else f">= {self.min:g}"


class UnitType(_Spec):
    name: str = ""
    spec_version: str = Field(pattern=r"^\d+(\.\d+)*$")
    description: str = ""
    measurand: Measurand
    decision_rule: DecisionRule
    requirements: tuple[RequirementSpec, ...] = Field(min_length=1)
    datasheet: dict[str, DataSheetLimit] = {}   # data-sheet key -> its limit; the rest: reported, not specified


def load_unit_types(path: Path | None = None) -> dict[str, UnitType]:
    """Every unit type in the file, keyed by its name (e.g. "RL-16")."""
    path = Path(path or DEFAULT_UNIT_TYPES)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as e:
        raise UnitTypeError(f"{path}: cannot read unit types: {e}") from None
    if not isinstance(data, dict) or not data:
        raise UnitTypeError(f"{path}: expected a mapping of unit type name -> specification")
    types = {}
    for name, body in data.items():
        try:
            types[str(name)] = UnitType.model_validate({**(body or {}), "name": str(name)})
        except ValidationError as e:
            first = e.errors()[0]
            field = ".".join(str(p) for p in (name, *first["loc"]))
            raise UnitTypeError(f"{path}: {field}: {first['msg']}") from None
    return types
