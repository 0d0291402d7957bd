"""The unit's acceptance report: gather the runs and the calibration, judge, write one PDF.

`write_report` is the contract `bench report`, `bench demo` and the nightly job call. Bad input
(no run, unreadable folder or calibration, runs of two units, unknown unit type, no writable
output folder) raises ReportInputError before any analysis or writing; the PDF is written beside
its target and moved into place only once complete, so a failure never leaves a report that
looks finished.
"""

import hashlib
import json
import os
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

import compensation as comp
from compensation.calibration import software_version
from compensation.load import sha256
from compensation.schema import META_BENCH, META_UNIT
from reports import analysis, sections
from reports.content import Calibration, ReportContent
from reports.coverage import run_coverage
from reports.datasheet import DataSheet, data_sheet
from reports.judging import requirement_rows
from reports.measuring import RunMeasurements, measure_run
from reports.pdf import STYLE, Document
from reports.runs import Run, RunFolderError, TracedFile, read_run
from reports.unit_types import DEFAULT_UNIT_TYPES, UnitType, UnitTypeError, load_unit_types
from reports.verdict import RequirementResult, Verdict, unit_verdict


class ReportInputError(ValueError):
    """Input the report cannot be made from; the message says which file and why."""


@dataclass(frozen=True)
class ReportOutcome:
    verdict: Verdict
    path: Path
    report_id: str
    pages: int
    results: tuple[RequirementResult, ...]   # the verdict table's rows, with their units
    missing: list[str]
    spec_version: str = ""
    decision_rule: str = ""                   # "guarded" or "simple" (ILAC-G8:09/2019)
    spec_sha256: str = ""                     # of the unit-types file judged with
    fitted_runs: tuple[str, ...] = ()         # run folders whose recordings fitted the calibration
    verification_runs: tuple[str, ...] = ()   # run folders judged
    datasheet: DataSheet = DataSheet((), ())  # the unit's characterized parameters

    @property
    def requirements(self) -> list[tuple[str, float, float, Verdict]]:
        """name, limit, measured, verdict of each row: what the nightly job stores."""
        return [(r.name, r.limit, r.measured, r.verdict) for r in self.results]


@dataclass(frozen=True, eq=False)
class ReportInputs:
    """The checked inputs of one report: the unit's runs, its calibration and its limits."""

    runs: tuple[Run, ...]
    calibration: Calibration | None
    unit_type: UnitType
    unit_types_path: Path
    serial: str
    serial_reported: str


def write_report(run_dirs: list[Path], calibration: Path | None, out: Path, *,
                 unit_types: Path | None = None, operator: str = "", station: str | None = None,
                 issued: datetime | None = None) -> ReportOutcome:
    """Write the acceptance report of the unit recorded in `run_dirs`; `issued` fixes the issue date
    (default now, UTC) so a rerun on the same inputs can reproduce a report exactly."""
    out = Path(out)
    inputs = read_inputs(run_dirs, calibration, unit_types)
    check_output(out)
    content = build_content(inputs, operator=operator, station=station,
                            issued=issued or datetime.now(UTC))
    pages = render(content, out)
    return ReportOutcome(verdict=content.verdict, path=out, report_id=content.report_id, pages=pages,
                         results=content.requirements, missing=list(content.missing),
                         spec_version=content.unit_type.spec_version,
                         decision_rule=content.unit_type.decision_rule.rule, spec_sha256=sha256(inputs.unit_types_path),
                         fitted_runs=content.fitted_runs,
                         verification_runs=content.verification_runs, datasheet=content.datasheet)


def read_inputs(run_dirs: list[Path], calibration: Path | None, unit_types: Path | None = None) -> ReportInputs:
    """Read and check the runs, the calibration and the unit's limits; ReportInputError names what is wrong."""
    if not run_dirs:
        raise ReportInputError("no run folder given: a report needs the unit's runs")
    try:
        runs = [read_run(Path(d)) for d in run_dirs]
        types = load_unit_types(unit_types)
    except (RunFolderError, UnitTypeError) as e:
        raise ReportInputError(str(e)) from None
    serial, reported, type_name = _unit(runs)
    if type_name not in types:
        raise ReportInputError(f"{unit_types or DEFAULT_UNIT_TYPES}: no acceptance limits for unit type "
                               f"{type_name!r} (known: {', '.join(types)})")
    return ReportInputs(runs=tuple(runs),
                        calibration=calibration_file(calibration) if calibration is not None else None,
                        unit_type=types[type_name], unit_types_path=Path(unit_types or DEFAULT_UNIT_TYPES),
                        serial=serial, serial_reported=reported)


def check_output(out: Path) -> None:
    """A report needs an existing, writable folder to go to: say so before hours of analysis."""
    folder = out.parent
    if not folder.is_dir():
        raise ReportInputError(f"{out}: the output folder {folder} does not exist")
    if out.is_dir():
        raise ReportInputError(f"{out}: is a folder; give the PDF file to write")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ReportInputError(f"{out}: the output folder {folder} is not writable")


def render(content: ReportContent, out: Path) -> int:
    """Write the PDF of `content` to `out` (via a .partial file moved into place); returns the page count."""
    partial = out.with_name(out.name + ".partial")
    try:
        with matplotlib.rc_context(STYLE):
            doc = Document(header_left=f"Acceptance report {content.report_id}",
                           header_right=f"{content.unit_type.name}  serial {content.serial}",
                           footer=f"gyrobench {content.software}. The results relate only to the item "
                                  f"tested ({content.unit_type.name} serial {content.serial}).")
            sections.write_all(doc, content)
            pages = doc.save(partial, title=f"Acceptance report {content.report_id}",
                             subject=f"{content.unit_type.name} {content.serial}: {content.verdict}",
                             issued=content.issued)
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
    return pages


def build_content(inputs: ReportInputs, *, operator: str, station: str | None, issued: datetime) -> ReportContent:
    """Analyse the runs under the spec's measurand and the calibration's B_TC, and judge them on the
    runs that did not fit the calibration: everything the report will say."""
    runs, cal, spec = list(inputs.runs), inputs.calibration, inputs.unit_type
    measurand = spec.measurand
    excluded = measurand.exclude_segments
    analyses = tuple(analysis.analyse_run(r, cal.fit if cal else None, measurand.processing, excluded) for r in runs)
    fitted = fitted_runs(runs, cal)
    sweeps = [r for r in runs if "sweep" in r.acceptance]
    comparison = analysis.compare_models(
        [r for r in sweeps if r.name in fitted] or sweeps, analyses,
        replace(cal.fit.processing, omega0="given") if cal else measurand.processing,
        measurand.processing) if sweeps else None
    coverage = tuple(run_coverage(a) for a in analyses)
    measured = {a.run.name: measure_run(a, cal.fit, spec) for a in analyses
                if cal and a.run.name not in fitted and a.run.acceptance}
    rows, missing = requirement_rows(spec, coverage, measured, fitted, cal is not None)
    missing += shortened(runs)
    traced = tuple(f for r in runs for f in r.files)
    if cal:
        traced += (TracedFile("calibration", cal.path, cal.sha256),)
    traced += (TracedFile(f"unit types (spec {spec.spec_version})", inputs.unit_types_path,
                          sha256(inputs.unit_types_path)),)
    software = software_version()
    return ReportContent(
        report_id=_report_id(inputs.serial, traced, software), verdict=unit_verdict(rows, missing),
        serial=inputs.serial, serial_reported=inputs.serial_reported, unit_type=spec, issued=issued,
        operator=operator, station=_station(runs, station), software=software, analyses=analyses,
        calibration=cal, comparison=comparison, requirements=tuple(rows), missing=tuple(missing),
        notes=_notes(runs, cal, measured), traced=traced, coverage=coverage, fitted_runs=tuple(sorted(fitted)),
        measurements=measured, datasheet=data_sheet(runs, spec))


def fitted_runs(runs: list[Run], cal: Calibration | None) -> frozenset[str]:
    """Runs whose recording is among the calibration's fit inputs (by SHA-256): never judged."""
    if cal is None:
        return frozenset()
    fit_on = {i.get("sha256") for i in cal.record.get("inputs", []) if i.get("role", "fit") == "fit"}
    return frozenset(r.name for r in runs if r.recordings & fit_on)


def _unit(runs: list[Run]) -> tuple[str, str, str]:
    units = {(r.metadata.get(META_UNIT, {}).get("serial_cli", ""),
              r.metadata.get(META_UNIT, {}).get("unit_type", "")) for r in runs}
    if len(units) != 1 or not next(iter(units))[0]:
        listed = "; ".join(f"{r.folder}: {r.metadata.get(META_UNIT, {}).get('serial_cli') or 'no serial'}"
                           for r in runs)
        raise ReportInputError(f"a report covers one unit, these runs name {len(units)}: {listed}")
    serial, type_name = units.pop()
    reported = {r.metadata.get(META_UNIT, {}).get("serial_reported", "") for r in runs}
    return serial, ", ".join(sorted(reported)), type_name


def _station(runs: list[Run], given: str | None) -> str:
    recorded = sorted({r.metadata.get(META_BENCH, {}).get("station", "") for r in runs} - {""})
    text = ", ".join(recorded) or "not recorded"
    if given and given not in recorded:
        return f"{given} (recordings name: {text})"
    return given or text


def calibration_file(path: Path) -> Calibration:
    path = Path(path)
    try:
        fit = comp.read_calibration(path)
        record = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ReportInputError(str(e)) from None
    return Calibration(path=path, sha256=sha256(path), fit=fit, record=record)


def shortened(runs: list[Run]) -> list[str]:
    """Runs whose record and soak-hold steps were scaled down: a dry run, never an acceptance."""
    return [f"run {r.name} was shortened (record and soak-hold durations x{r.duration_scale:g}): "
            "not the procedure as written" for r in runs if r.duration_scale != 1.0]


def _notes(runs: list[Run], cal: Calibration | None, measured: dict[str, RunMeasurements]) -> tuple[str, ...]:
    notes = [f"{r.name}: {n}" for r in runs for n in r.notes]
    notes += [f"{name}: Earth-rate self-check inconclusive: {m.self_check.inconclusive}; the setup is not "
              "verified by this run" for name, m in measured.items()
              if m.self_check is not None and m.self_check.inconclusive]
    notes += [f"{r.name}: the procedure declares no acceptance scope; shown, not judged"
              for r in runs if not r.acceptance]
    if cal:
        ours = {f.sha256 for r in runs for f in r.files}
        fitted_on = [i for i in cal.record.get("inputs", []) if i.get("role", "fit") == "fit"]
        foreign = [i.get("path", "?") for i in fitted_on if i.get("sha256") not in ours]
        if foreign:
            notes.append(f"the calibration was fitted on {len(foreign)} recording(s) not among this report's "
                         f"inputs ({', '.join(foreign)}); check they are of this unit")
    return tuple(notes)


def _report_id(serial: str, traced: tuple[TracedFile, ...], software: str) -> str:
    """Same inputs, same id: a digest of every input file's hash and the software version."""
    digest = hashlib.sha256("\n".join([serial, software, *sorted(f.sha256 for f in traced)]).encode())
    return f"AR-{serial}-{digest.hexdigest()[:10].upper()}"
