"""The comparison report (PAPER.md experiment 3): groups of runs side by side, before/after a design
revision or unit against unit, or several units as an ensemble; a PDF plus the numbers as CSV and JSON.

Every drift is the acceptance's measurand (the unit type's filter and window, docs/decisions/0010),
computed by compensation.comparison; this module reads the run folders and calibrations, and lays
out tables and figures with the acceptance report's page layout and plots.
"""

import csv
import json
import math
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

from compensation import comparison as cmp
from compensation.calibration import software_version
from compensation.schema import META_UNIT
from reports import analysis, plots, thermal
from reports.acceptance import ReportInputError, calibration_file, check_output, fitted_runs
from reports.content import Calibration
from reports.numbers import DASH, num
from reports.pdf import STYLE, Column, Document
from reports.runs import Run, RunFolderError, read_run
from reports.sections import HASH_COLUMNS
from reports.unit_types import DEFAULT_UNIT_TYPES, UnitType, UnitTypeError, load_unit_types

GROUP_COLORS = ("#b0413e", "#1f5fa8", "#6a8f3a", "#d08c2b", "#7b4ea3", "#2c9c9c")
METHOD = ("Drift: peak-to-peak of the unit type's low-pass of the residual over the window (valid rows of the "
          "tagged segments less the spec's excluded segments), as the acceptance reads it; raw = rate - "
          "Omega_0, compensated = rate - Omega_0 - B_TC. Each run's u: its GUM budget (noise by Monte Carlo "
          "of the unit's noise model, read on the run's residual under a model (4) fitted to it alone; "
          "calibration covariance, sensors, Omega_0). A group's "
          "drift: the mean of its runs; u^2 = sum(u_i^2)/n^2 + s^2/n, s the runs' scatter (type A, from two "
          "runs on). Improvement R = D_A / D_B of the noise-floor-corrected means (a p-p reads high by the "
          "noise alone's p-p), u(R)/R = sqrt((u_A/D_A)^2 + (u_B/D_B)^2): GUM first order, groups independent. "
          "U = 2u.")


@dataclass(frozen=True, eq=False)
class Group:
    label: str
    runs: tuple[Run, ...]
    calibration: Calibration | None


@dataclass(frozen=True, eq=False)
class ComparisonContent:
    title: str
    unit_type: UnitType
    groups: tuple[Group, ...]
    drifts: tuple[cmp.GroupDrift, ...]
    analyses: tuple[tuple[analysis.RunAnalysis, ...], ...]   # per group, per run: the curves
    fitted: frozenset[str]                                   # runs among their group calibration's fit inputs
    raw_ratio: cmp.Ratio | None                              # first group / second group
    comp_ratio: cmp.Ratio | None
    ensemble: tuple[cmp.Spread, ...]                         # empty unless an ensemble
    issued: datetime
    notes: tuple[str, ...] = ()                              # runs the measurand finds no window in


@dataclass(frozen=True)
class ComparisonOutcome:
    pdf: Path
    csv: Path
    json: Path
    pages: int
    content: ComparisonContent


def read_groups(labels: list[str], folders: list[list[Path]], calibrations: list[Path | None],
                unit_types: Path | None = None) -> tuple[list[Group], UnitType]:
    """Read every group's runs and calibration, and the unit type they share; ReportInputError names
    what is wrong."""
    given = [Path(f).resolve() for runs in folders for f in runs]
    twice = sorted({str(f) for f in given if given.count(f) > 1})
    if twice:
        raise ReportInputError(f"{', '.join(twice)}: given twice; a run counts once in a comparison")
    try:
        types = load_unit_types(unit_types)
        groups = [Group(label, tuple(read_run(Path(f)) for f in runs),
                        calibration_file(cal) if cal is not None else None)
                  for label, runs, cal in zip(labels, folders, calibrations, strict=True)]
    except (RunFolderError, UnitTypeError) as e:
        raise ReportInputError(str(e)) from None
    for g in groups:
        if not g.runs:
            raise ReportInputError(f"group {g.label!r} has no run folder")
    named = {r.metadata.get(META_UNIT, {}).get("unit_type", "") for g in groups for r in g.runs}
    if len(named) != 1 or next(iter(named)) not in types:
        raise ReportInputError(f"the runs name unit type(s) {sorted(named)}: a comparison needs one unit type "
                               f"with a measurand in {unit_types or DEFAULT_UNIT_TYPES} (known: {', '.join(types)})")
    return groups, types[named.pop()]


def by_unit(runs: list[Run], calibrations: list[Calibration]) -> list[Group]:
    """An ensemble's groups: one per unit (serial), each with the calibration fitted on its runs."""
    serials = list(dict.fromkeys(serial(r) for r in runs))
    groups = []
    for s in serials:
        mine = tuple(r for r in runs if serial(r) == s)
        cals = [c for c in calibrations if fitted_runs(list(mine), c)]
        groups.append(Group(s, mine, cals[0] if cals else None))
    unmatched = [str(c.path) for c in calibrations if not any(g.calibration is c for g in groups)]
    if unmatched:
        raise ReportInputError(f"{', '.join(unmatched)}: fitted on none of the given runs (an ensemble's calibration "
                               "is matched to its unit by the SHA-256 of the recordings it was fitted on)")
    return groups


def serial(run: Run) -> str:
    return run.metadata.get(META_UNIT, {}).get("serial_cli", "") or "unknown serial"


def build(groups: list[Group], unit_type: UnitType, *, ensemble: bool = False,
          issued: datetime | None = None) -> ComparisonContent:
    """Drifts of every run and group, the improvement of the first group over the second, the ensemble."""
    m = unit_type.measurand
    drifts, analyses, fitted = [], [], set()
    for g in groups:
        fit = g.calibration.fit if g.calibration else None
        fitted |= fitted_runs(list(g.runs), g.calibration)
        drifts.append(cmp.GroupDrift(g.label, tuple(_run_drift(r, fit, unit_type) for r in g.runs), fit))
        analyses.append(tuple(analysis.analyse_run(r, fit, m.processing, m.exclude_segments) for r in g.runs))
    raw_ratio = comp_ratio = None
    if not ensemble and len(drifts) == 2:
        raw_ratio = cmp.improvement(drifts[0].estimate("raw"), drifts[1].estimate("raw"))
        a, b = drifts[0].estimate("compensated"), drifts[1].estimate("compensated")
        comp_ratio = cmp.improvement(a, b) if a and b else None
    title = ("Ensemble of units: " if ensemble else "Comparison: ") + " vs ".join(g.label for g in groups)
    notes = tuple(f"{d.label}: {r.run} has no valid rows in the window (its tagged segments are missing or all "
                  f"excluded by the spec: {', '.join(m.exclude_segments)}); its drift is not measured"
                  for d in drifts for r in d.runs if not math.isfinite(r.raw.value_dph))
    return ComparisonContent(title, unit_type, tuple(groups), tuple(drifts), tuple(analyses), frozenset(fitted),
                             raw_ratio, comp_ratio, tuple(cmp.ensemble(drifts)) if ensemble else (),
                             issued or datetime.now(UTC), notes)


def _run_drift(run: Run, fit, unit_type: UnitType) -> cmp.RunDrift:
    m = unit_type.measurand
    try:
        geometry = cmp.recorded_geometry(run.frame)
    except ValueError as e:
        raise ReportInputError(f"{run.folder}: {e}") from None
    return cmp.run_drift(run.frame, fit, m.processing, m.exclude_segments, *geometry, run.setup,
                         name=run.name, unit=serial(run))


# --- output ---------------------------------------------------------------------------------------

def write_comparison(content: ComparisonContent, out: Path) -> ComparisonOutcome:
    """The PDF at `out`, the numbers beside it (<stem>.csv per run, <stem>.json everything)."""
    check_output(out)
    pages = _render(content, out)
    csv_path, json_path = out.with_suffix(".csv"), out.with_suffix(".json")
    _write_csv(content, csv_path)
    json_path.write_text(json.dumps(numbers(content), indent=2, allow_nan=False) + "\n")
    return ComparisonOutcome(out, csv_path, json_path, pages, content)


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _drift_dict(d: cmp.Drift | None) -> dict | None:
    return None if d is None else {"drift_dph": _finite(d.value_dph), "u_dph": _finite(d.u_dph),
                                   "noise_floor_dph": _finite(d.noise_floor_dph)}


def _estimate_dict(e: cmp.Estimate | None) -> dict | None:
    return None if e is None else {"drift_dph": _finite(e.value_dph), "u_dph": _finite(e.u_dph),
                                   "expanded_dph": _finite(e.expanded_dph), "corrected_dph": _finite(e.corrected_dph),
                                   "spread_dph": _finite(e.spread_dph), "runs": e.n}


def _ratio_dict(r: cmp.Ratio | None) -> dict | None:
    return None if r is None else {"ratio": _finite(r.value), "u": _finite(r.u), "expanded": _finite(r.expanded)}


def numbers(c: ComparisonContent) -> dict:
    """Everything the PDF's tables say, machine-readable."""
    return {"title": c.title, "unit_type": c.unit_type.name, "spec_version": c.unit_type.spec_version,
            "method": METHOD, "software": software_version(),
            "groups": [{"label": d.label, "calibration": str(g.calibration.path) if g.calibration else None,
                        "raw": _estimate_dict(d.estimate("raw")),
                        "compensated": _estimate_dict(d.estimate("compensated")),
                        "coefficients": {k.name: {"value": k.value, "stderr": k.stderr, "unit": k.unit}
                                         for k in (d.fit.coefficients if d.fit else ())},
                        "runs": [{"run": r.run, "unit": r.unit, "fitted": r.run in c.fitted, "raw": _drift_dict(r.raw),
                                  "compensated": _drift_dict(r.compensated)} for r in d.runs]}
                       for g, d in zip(c.groups, c.drifts, strict=True)],
            "improvement": {"raw": _ratio_dict(c.raw_ratio), "compensated": _ratio_dict(c.comp_ratio)},
            "ensemble": [{"quantity": s.name, "unit": s.unit, "mean": _finite(s.mean), "std": _finite(s.std),
                          "min": _finite(s.low), "max": _finite(s.high), "units": s.n} for s in c.ensemble]}


def _write_csv(c: ComparisonContent, path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["group", "run", "unit", "fitted", "raw_drift_dph", "raw_u_dph", "raw_noise_floor_dph",
                    "comp_drift_dph", "comp_u_dph", "comp_noise_floor_dph"])
        for d in c.drifts:
            for r in d.runs:
                comp_side = ([r.compensated.value_dph, r.compensated.u_dph, r.compensated.noise_floor_dph]
                             if r.compensated else ["", "", ""])
                w.writerow([d.label, r.run, r.unit, r.run in c.fitted, r.raw.value_dph, r.raw.u_dph,
                            r.raw.noise_floor_dph, *comp_side])


def _render(c: ComparisonContent, out: Path) -> int:
    partial = out.with_name(out.name + ".partial")
    try:
        with matplotlib.rc_context(STYLE):
            doc = Document(header_left=c.title, header_right=c.unit_type.name,
                           footer=f"gyrobench {software_version()}. Comparison of recorded runs; no acceptance "
                                  "verdict is given here (bench report judges a unit).")
            _write_pages(doc, c)
            pages = doc.save(partial, title=c.title, subject="drift comparison", issued=c.issued)
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
    return pages


def _pm(value: float, expanded: float) -> str:
    return DASH if not math.isfinite(value) else f"{value:.4f} +- {num(expanded)}"


def _write_pages(doc: Document, c: ComparisonContent) -> None:
    doc.title(c.title)
    doc.fields([("Unit type", f"{c.unit_type.name}, spec {c.unit_type.spec_version}"),
                ("Issued", c.issued.strftime("%Y-%m-%d %H:%M UTC")),
                ("Groups", "; ".join(f"{g.label}: {len(g.runs)} run(s) of "
                                     f"{', '.join(sorted({serial(r) for r in g.runs}))}" for g in c.groups))])
    for note in c.notes:
        doc.paragraph(f"Note: {note}.", weight="bold")
    doc.heading("Drift by group (deg/h, +- U at k = 2)")
    rows = []
    for d in c.drifts:
        raw, comp_side = d.estimate("raw"), d.estimate("compensated")
        rows.append([d.label, str(len(d.runs)), _pm(raw.value_dph, raw.expanded_dph), num(raw.spread_dph),
                     _pm(comp_side.value_dph, comp_side.expanded_dph) if comp_side else "no calibration",
                     num(comp_side.spread_dph) if comp_side else DASH])
    doc.table([Column("group", 0.26), Column("runs", 0.07, "right"), Column("raw drift", 0.2, "right"),
               Column("raw spread", 0.12, "right"), Column("compensated drift", 0.21, "right"),
               Column("comp. spread", 0.14, "right")], rows)
    if c.raw_ratio is not None:
        doc.heading(f"Improvement: {c.groups[0].label} / {c.groups[1].label}")
        doc.table([Column("signal", 0.3), Column("ratio", 0.2, "right"), Column("U (k = 2)", 0.2, "right"),
                   Column("u", 0.3, "right")],
                  [[side, num(r.value, "{:.2f}"), num(r.expanded, "{:.2f}"), num(r.u, "{:.2f}")]
                   for side, r in (("raw", c.raw_ratio), ("compensated", c.comp_ratio)) if r is not None])
    doc.paragraph(METHOD, size=7)
    if c.ensemble:
        doc.heading(f"Ensemble of {len(c.groups)} units: mean and spread (each unit counts once)")
        doc.table([Column("quantity", 0.28), Column("unit", 0.16), Column("mean", 0.14, "right"),
                   Column("1-sigma", 0.14, "right"), Column("min", 0.1, "right"), Column("max", 0.1, "right"),
                   Column("units", 0.08, "right")],
                  [[s.name, s.unit, num(s.mean, "{:.5g}"), num(s.std, "{:.3g}"), num(s.low, "{:.5g}"),
                    num(s.high, "{:.5g}"), str(s.n)] for s in c.ensemble])
    doc.heading("Runs (deg/h, +- U at k = 2; noise floor: the p-p of the unit's noise alone)")
    doc.table([Column("group", 0.16), Column("run", 0.3), Column("unit", 0.1), Column("raw drift", 0.17, "right"),
               Column("noise floor", 0.1, "right"), Column("compensated", 0.17, "right")],
              [[d.label, r.run + (" (fitted)" if r.run in c.fitted else ""), r.unit,
                _pm(r.raw.value_dph, 2 * r.raw.u_dph), num(r.raw.noise_floor_dph),
                _pm(r.compensated.value_dph, 2 * r.compensated.u_dph) if r.compensated else DASH]
               for d in c.drifts for r in d.runs])
    if c.fitted:
        doc.paragraph("(fitted): the run is among its calibration's fit inputs, so its compensated drift is read "
                      "on the data the model was fitted to; it is shown, not evidence of the compensation.", size=7)
    _coefficients(doc, c)
    _figures(doc, c)
    thermal.thermal_images(doc, [r for g in c.groups for r in g.runs])   # e.g. a stabilizer board before/after
    _inputs(doc, c)


def _inputs(doc: Document, c: ComparisonContent) -> None:
    """Every file the numbers come from, with its SHA-256 (as the acceptance report traces them)."""
    doc.new_page()
    doc.heading("Inputs with their SHA-256")
    rows = [[f"{g.label}: {f.role}", str(f.path), f.sha256] for g in c.groups for r in g.runs for f in r.files]
    rows += [[f"{g.label}: calibration", str(g.calibration.path), g.calibration.sha256]
             for g in c.groups if g.calibration is not None]
    doc.table(HASH_COLUMNS, rows, size=6)


def _coefficients(doc: Document, c: ComparisonContent) -> None:
    with_fit = [d for d in c.drifts if d.fit is not None]
    if not with_fit:
        return
    doc.heading("Coefficients (value +- standard error)")
    names = list(dict.fromkeys(k.name for d in with_fit for k in d.fit.coefficients))
    width = 0.7 / len(with_fit)
    rows = []
    for name in names:
        cells = []
        for d in with_fit:
            k = next((k for k in d.fit.coefficients if k.name == name), None)
            cells.append(DASH if k is None else f"{k.value:.4g} +- {k.stderr:.2g}")
        unit = next(k.unit for d in with_fit for k in d.fit.coefficients if k.name == name)
        rows.append([name, unit, *cells])
    doc.table([Column("coefficient", 0.12), Column("unit", 0.18),
               *[Column(f"{d.label} (model {d.fit.model.name})", width, "right") for d in with_fit]], rows)


def _figures(doc: Document, c: ComparisonContent) -> None:
    raw, comp_side, temps = [], [], []
    for n, (g, group) in enumerate(zip(c.groups, c.analyses, strict=True)):
        color = GROUP_COLORS[n % len(GROUP_COLORS)]
        for i, a in enumerate(group):
            label = g.label if i == 0 else None
            raw.append((label, a.traces.raw, color, "-"))
            if g.calibration is not None:
                comp_side.append((label, a.traces.compensated, color, "-"))
            for sensor, name, style in (("t1_c", "T1", "-"), ("housing_c", "T_K", "--")):
                temps.append((label and f"{label}: {name}", a.temperatures.traces[sensor], color, style))
    doc.new_page()
    panels = doc.axes(8.4 if comp_side else 5.6, 3 if comp_side else 2, share_x=True)
    plots.overlay(panels[0], raw, "residual rate, deg/h", "Raw drift (rate - Omega_0, low-pass), aligned on switch-on")
    if comp_side:
        plots.overlay(panels[1], comp_side, "residual rate, deg/h", "Compensated (rate - Omega_0 - B_TC, low-pass)")
    plots.overlay(panels[-1], temps, "temperature, degC", "Monoblock T1 (solid) and housing T_K (dashed)")
