"""`<pdf stem>.summary.json` beside a report: its verdict and measurands for scripts, `bench sign` and
the lab's store, named after its report so two reports in one folder keep their own."""

import json
import math
from pathlib import Path

from compensation.calibration import write_atomically


def summary_path(pdf: Path) -> Path:
    """report.pdf -> report.summary.json, in the same folder."""
    return pdf.with_name(f"{pdf.stem}.summary.json")


def write_summary(outcome) -> Path:
    """Write the summary of a reports.acceptance.ReportOutcome; returns its path."""
    path = summary_path(Path(outcome.path))
    record = {"report_id": outcome.report_id, "verdict": outcome.verdict, "report": str(outcome.path),
              "pages": outcome.pages, "missing": list(outcome.missing), "spec_version": outcome.spec_version,
              "spec_sha256": outcome.spec_sha256, "decision_rule": outcome.decision_rule,
              "fitted_runs": list(outcome.fitted_runs), "verification_runs": list(outcome.verification_runs),
              "requirements": [{"name": r.name, "limit_dph": r.limit, "verdict": r.verdict, "run": r.run,
                                "measured_dph": _finite(r.measured), "raw_dph": _finite(r.raw),
                                "expanded_uncertainty_dph": _finite(r.expanded_uncertainty),
                                "false_accept_probability": _finite(r.false_accept_probability)}
                               for r in outcome.results],
              "datasheet": [r.as_dict() for r in outcome.datasheet.rows],
              "datasheet_notes": list(outcome.datasheet.notes)}
    write_atomically(path, (json.dumps(record, indent=2) + "\n").encode())
    return path


def _finite(value: float | None) -> float | None:
    """JSON has no NaN: a value not measured is null."""
    return value if value is not None and math.isfinite(value) else None
