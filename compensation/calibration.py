"""The calibration file (JSON): what was fitted, how well, on which data, by which software.

Written by `bench fit`, read back by `bench apply` and the report. Everything needed to compute
B_TC again is in it: model, coefficients with standard errors and units, sensors, filter,
Omega_0 method and the F(t) form and time constant. `bench fit` seals the file with the SHA-256
of its canonical content (`integrity`); a reader checks every field (calibration_schema.py) and
that hash, so an edited coefficient is refused rather than used.
"""

import hashlib
import json
import math
import os
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from compensation.calibration_schema import field_errors
from compensation.evaluate import Evaluation
from compensation.fit import Coefficient, Fit
from compensation.inputs import Processing
from compensation.models import MODELS, Warmup

FORMAT_VERSION = 2   # 2: the file carries its own integrity hash
COVARIANCE_METHOD = ("sandwich (cluster-robust) over consecutive blocks of one low-pass cutoff period; "
                     "stderr = sqrt(diagonal)")
INTEGRITY_FORM = ("SHA-256 of the UTF-8 JSON of every field but integrity, keys sorted, no whitespace "
                  "(separators ',' and ':'), non-ASCII characters as they are")
SOFTWARE = "gyrobench"
METRIC_DEFINITIONS = {
    "drift_pp_dph": "peak-to-peak of the low-pass-filtered residual (see filter), deg/h",
    "bias_stability_100s_dph": "1-sigma of consecutive 100 s averages of the residual, deg/h",
    "arw_dpsh": "angle random walk: overlapping Allan deviation's -1/2 line at tau = 1 s, deg/sqrt(h)",
    "bias_instability_dph": "flat minimum of the overlapping Allan deviation / 0.664, deg/h",
    "improvement": "raw drift_pp / compensated drift_pp",
    "worst case": "top-level raw/compensated values are the worst over the runs listed",
}


def software_version() -> str:
    try:
        return metadata.version(SOFTWARE)
    except metadata.PackageNotFoundError:
        return "unknown (package not installed)"


def _finite(value):
    """JSON has no NaN: undefined metrics (too short a window) are written as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def calibration_record(fit: Fit, fit_metrics: Evaluation, inputs: list[dict],
                       validation_metrics: Evaluation | None = None,
                       validation_inputs: list[dict] = (), validated_drift: list[dict] | None = None) -> dict:
    """The calibration file's content; `inputs` are the frames' `attrs["sources"]` entries;
    `validated_drift`: the acceptance's drift measurand on each held-out run (reports.validation)."""
    p = fit.processing
    return _finite({
        "format_version": FORMAT_VERSION,
        "model": fit.model.name,
        "formula": fit.model.formula,
        "coefficients": {c.name: {"value": c.value, "stderr": c.stderr, "unit": c.unit,
                                  "regressor": c.regressor} for c in fit.coefficients},
        "covariance": None if fit.covariance is None else {
            "order": [c.name for c in fit.coefficients], "matrix": fit.covariance.tolist(),
            "method": COVARIANCE_METHOD},
        "sensors": {"T": p.model1_sensor, "dT": f"{p.dt_pair[0]} - {p.dt_pair[1]}",
                    "T_K": p.housing_sensor},
        "filter": p.lowpass.as_dict(),
        "processing": p.as_dict(),
        "warmup": None if fit.warmup is None else {
            "form": fit.warmup.form, "formula": fit.warmup.formula, "tau_s": fit.warmup.tau_s,
            "rss_by_form": fit.warmup_rss,
            "chosen_by": fit.warmup_chosen_by},
        "fit_quality": {"condition_number": fit.condition_number, "n_samples": fit.n_samples,
                        "residual_rms_dph": fit.residual_rms_dph},
        "metrics": {"definitions": METRIC_DEFINITIONS, "fit": fit_metrics.as_dict(),
                    "validation": validation_metrics.as_dict() if validation_metrics else None},
        "inputs": [{**i, "role": "fit"} for i in inputs]
                  + [{**i, "role": "validation"} for i in validation_inputs],
        **({} if validated_drift is None else {"validated_drift": validated_drift}),
        "software": {"name": SOFTWARE, "version": software_version()},
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    })


def content_sha256(record: dict) -> str:
    """SHA-256 of the record's canonical form, every field but `integrity` (see INTEGRITY_FORM)."""
    content = {k: v for k, v in record.items() if k != "integrity"}
    canonical = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                           allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def write_calibration(path: str | Path, record: dict) -> None:
    """Seal the record with its integrity hash and write it atomically: a crash mid-write leaves
    the old calibration, never half of one."""
    content = json.loads(json.dumps(record, allow_nan=False))   # tuples to lists: what a reader sees
    content["integrity"] = {"algorithm": "sha256", "of": INTEGRITY_FORM, "sha256": content_sha256(content)}
    write_atomically(Path(path), (json.dumps(content, indent=2, allow_nan=False) + "\n").encode())


def write_atomically(path: Path, data: bytes) -> None:
    """Write beside, fsync, rename over: a reader sees the old file or the new one, never half."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


class CalibrationError(ValueError):
    """A calibration file that must not be used; the message names the file and the field."""


def read_calibration(path: str | Path) -> Fit:
    """The fit stored in a calibration file, ready for `apply`, once every field and the integrity
    hash check out; CalibrationError otherwise."""
    path = Path(path)
    record = _read_record(path)
    version = record.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        hint = " (written before calibration files carried an integrity hash: fit again with `bench fit`)" \
            if version == 1 else ""
        raise CalibrationError(f"{path}: field 'format_version': expected {FORMAT_VERSION}, the format this "
                               f"software reads, got {version!r}{hint}")
    errors = field_errors(record)
    if errors:
        raise CalibrationError(f"{path}: not a usable calibration file: " + "; ".join(errors))
    stored, computed = record["integrity"]["sha256"], content_sha256(record)
    if stored != computed:
        raise CalibrationError(f"{path}: edited after `bench fit` wrote it: field 'integrity.sha256' says "
                               f"{stored} but the content's SHA-256 is {computed}; refit, or restore the "
                               "file `bench fit` wrote")
    return _fit_of(record)


def _read_record(path: Path) -> dict:
    def unique_keys(pairs: list[tuple[str, object]]) -> dict:
        keys = [k for k, _ in pairs]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise CalibrationError(f"{path}: field(s) {', '.join(map(repr, twice))} appear twice in one object")
        return dict(pairs)

    try:
        record = json.loads(path.read_bytes().decode("utf-8"), object_pairs_hook=unique_keys)
    except OSError as e:
        raise CalibrationError(f"{path}: cannot read the calibration file: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        raise CalibrationError(f"{path}: not UTF-8 text (byte {e.start}): not a calibration file") from e
    except json.JSONDecodeError as e:
        raise CalibrationError(f"{path}, line {e.lineno}, column {e.colno}: not valid JSON: {e.msg}") from e
    if not isinstance(record, dict):
        raise CalibrationError(f"{path}: expected a JSON object (a calibration record), got {type(record).__name__}")
    return record


def _fit_of(record: dict) -> Fit:
    """The Fit of a checked record."""
    model = MODELS[record["model"]]
    coefficients = record["coefficients"]
    warm = record["warmup"]
    quality = record["fit_quality"]
    return Fit(model=model,
               coefficients=tuple(Coefficient(t.coefficient, t.regressor, float(coefficients[t.coefficient]["value"]),
                                              float(coefficients[t.coefficient]["stderr"] or 0.0), t.unit)
                                  for t in model.terms),
               processing=Processing.from_dict(record["processing"]),
               warmup=Warmup(warm["form"], float(warm["tau_s"])) if warm else None,
               warmup_rss=(warm or {}).get("rss_by_form", {}),
               condition_number=float(quality["condition_number"] or math.nan),
               n_samples=int(quality["n_samples"]),
               residual_rms_dph=float(quality["residual_rms_dph"] or math.nan),
               covariance=_covariance(record["covariance"], model) if record["covariance"] else None,
               warmup_chosen_by=str((warm or {}).get("chosen_by", "")))


def _covariance(section: dict, model) -> np.ndarray:
    """The coefficients' covariance (checked square over the model's coefficients) in term order."""
    order = list(section["order"])
    matrix = np.asarray(section["matrix"], dtype=np.float64)
    index = [order.index(t.coefficient) for t in model.terms]
    return matrix[np.ix_(index, index)]
