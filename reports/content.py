"""Everything one acceptance report says, gathered before any page is drawn."""

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import compensation as comp
from reports.analysis import ModelComparison, RunAnalysis
from reports.coverage import RunCoverage
from reports.datasheet import DataSheet
from reports.measuring import RunMeasurements
from reports.runs import TracedFile
from reports.unit_types import UnitType
from reports.verdict import RequirementResult, Verdict


@dataclass(frozen=True, eq=False)
class Calibration:
    path: Path
    sha256: str
    fit: comp.Fit
    record: dict          # the calibration file's JSON (inputs, software, created_utc)


@dataclass(frozen=True, eq=False)
class ReportContent:
    report_id: str
    verdict: Verdict
    serial: str
    serial_reported: str
    unit_type: UnitType
    issued: datetime
    operator: str
    station: str
    software: str                          # version of the software writing the report
    analyses: tuple[RunAnalysis, ...]
    calibration: Calibration | None
    comparison: ModelComparison | None
    requirements: tuple[RequirementResult, ...]
    missing: tuple[str, ...]
    notes: tuple[str, ...]                 # caveats from loading and cross-checks
    traced: tuple[TracedFile, ...]         # every input file with its SHA-256
    coverage: tuple[RunCoverage, ...]      # each run's planned segments against its recorded data
    fitted_runs: tuple[str, ...]           # runs whose recordings fitted the calibration: never judged
    measurements: dict[str, RunMeasurements]   # run name -> its judged values and self-check
    datasheet: DataSheet = DataSheet((), ())   # the unit's characterized parameters (IEEE Std 647)

    @property
    def processing(self) -> comp.Processing:
        """The spec's measurand as the analysis takes it: every metric's filter."""
        return self.unit_type.measurand.processing

    @property
    def verification_runs(self) -> tuple[str, ...]:
        """Runs with an acceptance scope that did not fit the calibration: the ones judged."""
        return tuple(a.run.name for a in self.analyses if a.run.acceptance and a.run.name not in self.fitted_runs)
