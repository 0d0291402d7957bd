"""What every field of a calibration file must hold, checked before a coefficient is used.

A calibration file is an input a person can edit: a NaN coefficient, a time constant of zero or
an unknown F(t) form would otherwise turn into a compensated rate of garbage. The models here
(pydantic, strict: no string-to-number coercion, no NaN or infinity, no unknown fields) state the
format; `model_errors` checks what depends on the model named (its coefficients, units, F(t)).
"""

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

from compensation.inputs import LOGGER_PREFIX, TEMPERATURE_COLUMNS, is_temperature_column
from compensation.models import MODELS, WARMUP_FORMS

Finite = Annotated[float, Field(allow_inf_nan=False)]
Hex64 = Annotated[str, Field(pattern="^[0-9a-f]{64}$")]
def _sensor(name: str) -> str:
    if not is_temperature_column(name):
        raise ValueError(f"expected {', '.join(TEMPERATURE_COLUMNS)} or {LOGGER_PREFIX}<channel>, got {name!r}")
    return name


# one of the gyro's own sensors, or a temperature logger channel
Sensor = Annotated[str, AfterValidator(_sensor)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class CoefficientEntry(_Section):
    value: Finite
    stderr: Annotated[Finite, Field(ge=0)] | None   # null: not determined
    unit: str
    regressor: str


class WarmupEntry(_Section):
    form: Literal[WARMUP_FORMS]
    formula: str
    tau_s: Annotated[Finite, Field(gt=0)]          # s
    rss_by_form: dict[Literal[WARMUP_FORMS], Finite | None]
    chosen_by: str


class LowPassEntry(_Section):
    kind: Literal["butterworth_zero_phase"]
    order: Annotated[int, Field(ge=1, le=10)]
    cutoff_period_s: Annotated[Finite, Field(gt=0)]  # s
    description: str


class ProcessingEntry(_Section):
    lowpass: LowPassEntry
    model1_sensor: Sensor
    dt_pair: Annotated[list[Sensor], Field(min_length=2, max_length=2)]   # dT = first - second
    housing_sensor: Sensor
    omega0: Literal["given", "segment"]


class FitQualityEntry(_Section):
    condition_number: Annotated[Finite, Field(ge=1)] | None
    n_samples: Annotated[int, Field(ge=0)]
    residual_rms_dph: Annotated[Finite, Field(ge=0)] | None   # deg/h


class CovarianceEntry(_Section):
    order: list[str]                      # coefficient names, the matrix's row and column order
    matrix: list[list[Finite]]            # unit_i * unit_j
    method: str


class InputEntry(_Section):
    path: str
    sha256: Hex64
    role: Literal["fit", "validation"]


class ValidatedDriftEntry(_Section):
    """The acceptance's drift measurand on one held-out run (deg/h p-p; u standard, expanded k = 2)."""
    run: str
    drift_dph: Finite
    u_dph: Annotated[Finite, Field(ge=0)] | None
    expanded_dph: Annotated[Finite, Field(ge=0)] | None
    noise_floor_dph: Finite | None
    measurand: str


class SoftwareEntry(_Section):
    name: str
    version: str


class IntegrityEntry(_Section):
    algorithm: Literal["sha256"]
    of: str
    sha256: Hex64


class CalibrationFile(_Section):
    format_version: int
    model: Literal[tuple(MODELS)]
    formula: str
    coefficients: dict[str, CoefficientEntry]
    covariance: CovarianceEntry | None
    sensors: dict[str, str]
    filter: dict
    processing: ProcessingEntry
    warmup: WarmupEntry | None
    fit_quality: FitQualityEntry
    metrics: dict
    inputs: list[InputEntry]
    validated_drift: list[ValidatedDriftEntry] | None = None   # null or absent: nothing held out
    software: SoftwareEntry
    created_utc: str
    integrity: IntegrityEntry


def field_errors(record: object) -> list[str]:
    """`field: what was expected (got value)` for every field the format refuses."""
    try:
        checked = CalibrationFile.model_validate(record)
    except ValidationError as refused:
        return [f"field '{'.'.join(map(str, e['loc'])) or '(top level)'}': {e['msg']}"
                + ("" if e["type"] == "missing" else f" (got {_shown(e['input'])})")
                for e in refused.errors(include_url=False)]
    return model_errors(checked)


def model_errors(checked: CalibrationFile) -> list[str]:
    """What the named model requires: exactly its coefficients with its units, and F(t) if it has one."""
    model = MODELS[checked.model]
    errors = []
    expected = {t.coefficient: t for t in model.terms}
    for name in expected.keys() - checked.coefficients.keys():
        errors.append(f"field 'coefficients.{name}': model ({model.name}) needs it, the file lacks it")
    for name in checked.coefficients.keys() - expected.keys():
        errors.append(f"field 'coefficients.{name}': not a coefficient of model ({model.name}) "
                      f"(expected {', '.join(expected)})")
    for name, entry in checked.coefficients.items():
        term = expected.get(name)
        if term is not None and (entry.unit, entry.regressor) != (term.unit, term.regressor):
            errors.append(f"field 'coefficients.{name}': expected unit {term.unit!r} and regressor "
                          f"{term.regressor!r} of model ({model.name}), got {entry.unit!r} and {entry.regressor!r}")
    cov = checked.covariance
    if cov is not None and (sorted(cov.order) != sorted(expected) or len(cov.matrix) != len(cov.order)
                            or any(len(row) != len(cov.order) for row in cov.matrix)):
        errors.append(f"field 'covariance': expected a square matrix over the coefficients {', '.join(expected)}")
    if model.has_warmup and checked.warmup is None:
        errors.append(f"field 'warmup': model ({model.name}) needs its F(t) form and tau_s, got null")
    if not model.has_warmup and checked.warmup is not None:
        errors.append(f"field 'warmup': model ({model.name}) has no F(t), expected null")
    return errors


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
