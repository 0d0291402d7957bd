"""The report's sections in reading order, written onto the page layout from the gathered content.

Order follows what QA reads first: identification and verdict with the decision rule and the
signature block (the ISO/IEC 17025 section 7.8.2.1 and 7.8.6 items), then which runs verify, the
setup self-check, test conditions and coefficients, the uncertainty budgets, metrics, figures,
and the traceability of every input file.
"""

import math
from datetime import UTC, datetime

from compensation.noise_model import TERMS, NoiseFit
from compensation.schema import META_BENCH, META_GYRO, META_INSTRUMENTS, META_SOFTWARE
from reports import evidence, plots, thermal
from reports.analysis import RunAnalysis
from reports.content import ReportContent
from reports.coverage import RunCoverage
from reports.datasheet import u_text, value_text
from reports.numbers import DASH, num, percent
from reports.pdf import Column, Document
from reports.runs import Run
from reports.unit_types import SENSOR_NAMES
from reports.verdict import CONDITIONAL, Verdict, decision_rule

VERDICT_COLORS = {"PASS": "#1a7f37", "CONDITIONAL PASS": "#b7791f", "CONDITIONAL FAIL": "#c0562b",
                  "FAIL": "#c0392b", "INCOMPLETE": "#c0392b"}
SIGN_COMMAND = "bench sign REPORT --decision accept|reject --by NAME"
HASH_COLUMNS = [Column("role", 0.12), Column("file", 0.38), Column("SHA-256", 0.5, mono=True)]


def _utc(t_s: float) -> str:
    if not math.isfinite(t_s):
        return "not recorded"
    return datetime.fromtimestamp(t_s, UTC).strftime("%Y-%m-%d %H:%M UTC")


def write_all(doc: Document, c: ReportContent) -> None:
    identification(doc, c)
    verdict(doc, c)
    datasheet(doc, c)
    signatures(doc, c)
    doc.new_page()
    evidence.run_roles(doc, c)
    evidence.self_checks(doc, c)
    conditions(doc, c)
    coverage(doc, c)
    coefficients(doc, c)
    evidence.budgets(doc, c)
    doc.new_page()
    metrics(doc, c)
    figures(doc, c)
    thermal.thermal_images(doc, [a.run for a in c.analyses])
    traceability(doc, c)


# --- page 1 -----------------------------------------------------------------------------------

def identification(doc: Document, c: ReportContent) -> None:
    doc.title(f"Acceptance test report: {c.unit_type.name} ring laser gyroscope")
    bench = c.analyses[0].run.metadata.get(META_BENCH, {})
    instruments = {}
    for a in c.analyses:
        instruments.update(a.run.metadata.get(META_INSTRUMENTS, {}))
    recorded_software = sorted({f"{a.run.metadata.get(META_SOFTWARE, {}).get('name', '?')} "
                                f"{a.run.metadata.get(META_SOFTWARE, {}).get('version', '?')}" for a in c.analyses})
    simulated = bench.get("simulated") == "True"
    doc.fields([
        ("Report id", c.report_id),
        ("Item tested", f"{c.unit_type.name} serial {c.serial} (the gyro reports serial {c.serial_reported}); "
                        f"{c.unit_type.description}"),
        ("Test dates", "; ".join(f"{a.run.procedure.get('name', a.run.name)}: {_utc(a.run.started_s)} to "
                                 f"{_utc(a.run.ended_s)}" for a in c.analyses)
         + (" (bench clock)" if not simulated else f" (simulated bench clock, x{bench.get('speed', '?')})")),
        ("Date of issue", c.issued.strftime("%Y-%m-%d")),
        ("Test station", c.station + (" (simulated bench: digital twin on loopback)" if simulated else "")),
        ("Instruments", "; ".join(f"{k}: {v}" for k, v in sorted(instruments.items())) or "not recorded"),
        ("Method (procedures)", "; ".join(f"{a.run.procedure.get('name', '?')} version "
                                          f"{a.run.procedure.get('version', '?')}{_shortened(a.run)}"
                                          for a in c.analyses)),
        ("Operator", c.operator or "not given"),
        ("Software", f"report: gyrobench {c.software}; recording: {', '.join(recorded_software)}"),
    ])


def _shortened(run: Run) -> str:
    """A run whose dwell and soak-hold times were scaled down (a dry run) says so on the report."""
    scale = run.duration_scale
    if scale == 1.0:
        return ""
    return f" SHORTENED (record and soak-hold durations x{scale:g}, not the procedure as written)"


def verdict(doc: Document, c: ReportContent) -> None:
    doc.heading("Verdict")
    doc.paragraph(f"UNIT VERDICT: {c.verdict}", size=14, weight="bold", color=VERDICT_COLORS[c.verdict])
    if c.verdict in CONDITIONAL:
        doc.paragraph(f"A conditional result is not an acceptance: a person must decide it and sign "
                      f"({SIGN_COMMAND}).", weight="bold", color=VERDICT_COLORS[c.verdict])
    rows = [[r.name, _short_run(c, r.run), f"{r.limit:g}", num(r.raw), num(r.measured),
             num(r.expanded_uncertainty), percent(r.false_accept_probability), r.verdict]
            for r in c.requirements]
    colors = {n: VERDICT_COLORS[r.verdict] for n, r in enumerate(c.requirements) if r.verdict != Verdict.PASS}
    doc.table([Column("requirement", 0.37), Column("run", 0.13), Column("limit", 0.06, "right"),
               Column("raw", 0.07, "right"), Column("measured", 0.08, "right"), Column("U", 0.07, "right"),
               Column("P(false accept)", 0.1, "right"), Column("verdict", 0.12)], rows, colors=colors, size=6.5)
    if c.missing:
        doc.paragraph("Missing inputs (the verdict cannot be PASS until they are supplied):", weight="bold",
                      color=VERDICT_COLORS["INCOMPLETE"])
        for item in c.missing:
            doc.paragraph(f"- {item}", color=VERDICT_COLORS["INCOMPLETE"])
    measurand(doc, c)
    rule = c.unit_type.decision_rule
    doc.paragraph(f"Decision rule (spec {c.unit_type.spec_version}): {decision_rule(rule.rule, rule.stated_risk)}",
                  size=7.5)


def datasheet(doc: Document, c: ReportContent) -> None:
    """The data sheet after the verdict: what the unit is, beside whether it is accepted."""
    sheet = c.datasheet
    if not sheet.rows and not sheet.notes:
        return
    doc.heading("Data sheet (IEEE Std 647)")
    rows = [[f"{r.parameter.name} [{r.parameter.unit}]", value_text(r.parameter), u_text(r.parameter),
             r.limit.describe() if r.limit else DASH, r.conformity_text, r.parameter.method,
             f"{r.parameter.procedure}: {', '.join(r.parameter.runs)}"] for r in sheet.rows]
    colors = {n: VERDICT_COLORS[r.conformity] for n, r in enumerate(sheet.rows)
              if r.conformity is not None and r.conformity != Verdict.PASS}
    doc.table([Column("parameter", 0.2), Column("value", 0.1, "right"), Column("U (k=2)", 0.08, "right"),
               Column("spec limit", 0.07), Column("conformity", 0.1), Column("method", 0.28),
               Column("procedure: run", 0.17)], rows, colors=colors, size=6)
    for note in sheet.notes:
        doc.paragraph(f"Not measured: {note}", size=7.5, color=VERDICT_COLORS["INCOMPLETE"])
    doc.paragraph("The data sheet characterizes the unit; the verdict above is the specification's requirements "
                  "alone. Conformity to a data-sheet limit follows the same decision rule.", size=7.5)


def measurand(doc: Document, c: ReportContent) -> None:
    """What was measured, as the spec defines it (never the calibration)."""
    m = c.unit_type.measurand
    doc.paragraph(f"Measured (spec {c.unit_type.spec_version}), in deg/h, on the residual {m.signal}: Omega_0 from "
                  f"the table geometry (angles, site latitude, fixture tilt), B_TC from the calibration under test. "
                  f"Filter: {c.processing.lowpass.describe()}; each gap-free piece of the window filtered on its "
                  f"own, its ends padded by odd reflection about a line fitted over one cutoff period. Window: the "
                  f"valid rows (table still, 5 s settling either side of a move, no hold or pause) of the segments "
                  f"the procedure tags, less {', '.join(m.exclude_segments) or 'none'}.", size=7.5)
    for spec in c.unit_type.requirements:
        doc.paragraph(f"- {spec.name}: {spec.definition}.", size=7.5)
    doc.paragraph("raw: the same metric on rate - Omega_0 (no B_TC). U: expanded uncertainty, k = 2 (the budgets "
                  "follow the calibration). P(false accept): probability that the true value lies beyond the "
                  "limit, for an accepted value.", size=7.5)


def _short_run(c: ReportContent, name: str) -> str:
    """A run's procedure name where that tells the runs apart, else its folder name."""
    found = next((a for a in c.analyses if a.run.name == name), None)
    return _short(c, found) if found else (name or DASH)


def signatures(doc: Document, c: ReportContent) -> None:
    doc.paragraph("These results relate only to the item tested, as received and in the conditions stated. "
                  "This report shall not be reproduced except in full.", size=7.5)
    columns = [Column("", 0.16), Column("name", 0.34), Column("signature", 0.32), Column("date", 0.18)]
    rows = [["Tested by\n\n", c.operator or "", "", ""], ["Approved by\n\n", "", "", ""]]
    doc.room(doc.heading_height() + doc.table_height(columns, rows, size=9))   # the block is never split
    doc.heading("Signatures")
    doc.table(columns, rows, size=9)


# --- conditions and coefficients -------------------------------------------------------------

def conditions(doc: Document, c: ReportContent) -> None:
    doc.heading("Test conditions")
    rows = []
    for a in c.analyses:
        bench, gyro = a.run.metadata.get(META_BENCH, {}), a.run.metadata.get(META_GYRO, {})
        rows.append([a.run.name, f"{bench.get('site_latitude_deg', '?')} deg N",
                     f"{bench.get('fixture_tilt_deg', '?')} deg", f"{gyro.get('sample_rate_hz', '?')} Hz",
                     f"{a.rate_hz:g} Hz", f"{gyro.get('pulse_weight_arcsec', '?')} arcsec"])
    doc.table([Column("run", 0.36), Column("site latitude", 0.14), Column("sensitive axis tilt", 0.15),
               Column("gyro sample rate", 0.13), Column("analysis rate", 0.11), Column("pulse weight", 0.11)],
              rows)
    excluded = ", ".join(c.unit_type.measurand.exclude_segments)
    doc.fields([("Filter", c.processing.lowpass.describe()),
                ("Omega_0", "Earth rate projected on the sensitive axis from the table angles, site latitude "
                            "and fixture tilt (15.04107 deg/h Earth rate), whatever the calibration was fitted with"),
                ("Excluded", "table moves (with 5 s settling either side) and holds/pauses; from window-wide "
                             f"metrics also the segments {excluded or 'none'}")])
    for a in c.analyses:
        values = set(round(v, 4) for v in a.omega0_by_segment.values())
        if len(values) == 1:
            doc.paragraph(f"Omega_0, {a.run.name}: {num(values.pop())} deg/h in every segment "
                          "(one table position).")
        elif values:
            doc.paragraph(f"Omega_0 per segment, {a.run.name}:", weight="bold")
            doc.table([Column("segment", 0.3), Column("Omega_0, deg/h", 0.2, "right"),
                       Column("starts at, h after switch-on", 0.3, "right")],
                      [[s, num(v), num(a.segment_starts_s.get(s, math.nan) / 3600.0, "{:.2f}")]
                       for s, v in a.omega0_by_segment.items()])


def coverage(doc: Document, c: ReportContent) -> None:
    """What each run was planned to record against what its data holds (the coverage check's inputs)."""
    doc.heading("Data coverage: planned against recorded")
    doc.paragraph("A requirement is judged only on runs whose data covers what the unit type's spec requires "
                  "(config/unit_types.yaml), else it is INCOMPLETE:", size=7.5)
    for spec in c.unit_type.requirements:
        doc.paragraph(f"- {spec.name}: {spec.coverage.describe()}.", size=7.5)
    sensors = sorted({s.coverage.temperature_sensor for s in c.unit_type.requirements
                      if s.coverage.temperature_c is not None})
    for cov in c.coverage:
        doc.paragraph(f"{cov.run.name}: {_progress(cov)}" + "".join(
            f"; {SENSOR_NAMES[s]} over the judged data {_span_c(cov.reached_c(s))}" for s in sensors) + ".",
            size=7.5)
        if cov.dwells:
            doc.table([Column("segment", 0.3), Column("steps", 0.14), Column("planned, min", 0.18, "right"),
                       Column("valid data, min", 0.18, "right"), Column("valid / planned", 0.2, "right")],
                      [[d.segment, ", ".join(str(s.index + 1) for s in d.steps), num(d.planned_s / 60, "{:.1f}"),
                        num(d.valid_s / 60, "{:.1f}"),
                        num(100 * d.valid_s / d.planned_s if d.planned_s else math.nan, "{:.0f} %")]
                       for d in cov.dwells], size=7)


def _progress(cov: RunCoverage) -> str:
    p = cov.run.progress
    if not p.journal:
        return "no journal"
    steps = f"{len(p.done)} of {p.steps} steps done" if p.steps is not None else f"{len(p.done)} steps done"
    return f"journal says {p.status or 'no run_end'}, {steps}" + ("" if p.plan is not None else ", no step plan")


def _span_c(span: tuple[float, float]) -> str:
    lo, hi = span
    return f"{lo:+.1f} to {hi:+.1f} degC" if math.isfinite(lo) else "no values"


def coefficients(doc: Document, c: ReportContent) -> None:
    doc.heading("Calibration under test")
    cal = c.calibration
    if cal is None:
        doc.paragraph("No calibration file was given: no coefficients, no compensated values.",
                      color=VERDICT_COLORS["INCOMPLETE"], weight="bold")
        return
    fit, record = cal.fit, cal.record
    doc.fields([("File", str(cal.path)), ("SHA-256", cal.sha256),
                ("Model", f"({fit.model.name}): {fit.model.formula}"),
                ("F(t)", DASH if fit.warmup is None else
                 f"{fit.warmup.formula}, tau = {fit.warmup.tau_s:.0f} s, t = operating time since switch-on"),
                ("Sensors", ", ".join(f"{k} = {v}" for k, v in record.get("sensors", {}).items())),
                ("Fit quality", f"{fit.n_samples} samples, residual RMS {num(fit.residual_rms_dph)} deg/h, "
                                f"condition number {num(fit.condition_number, '{:.3g}')}"),
                ("Created", f"{record.get('created_utc', '?')} by "
                            f"{record.get('software', {}).get('name', '?')} "
                            f"{record.get('software', {}).get('version', '?')}")])
    doc.table([Column("coefficient", 0.14), Column("term", 0.14), Column("value", 0.2, "right"),
               Column("std. error", 0.18, "right"), Column("unit", 0.34)],
              [[k.name, k.regressor, f"{k.value:.6g}", f"{k.stderr:.3g}", k.unit] for k in fit.coefficients])
    method = (record.get("covariance") or {}).get("method")
    doc.paragraph(f"Standard errors and covariance: {method}." if method else
                  "Standard errors: the calibration file stores no covariance; the budgets take the standard "
                  "errors as uncorrelated.", size=7)


# --- metrics ------------------------------------------------------------------------------------

def metrics(doc: Document, c: ReportContent) -> None:
    doc.heading("Metrics per run and segment (raw / compensated)")
    doc.paragraph("drift: peak-to-peak of the low-pass-filtered residual; 100 s: 1-sigma of consecutive 100 s "
                  "averages (IEEE Std 647 style); ARW: Allan -1/2 line at tau = 1 s; BI: Allan flat minimum / "
                  "0.664. deg/h unless noted. Improvement = raw drift / compensated drift.", size=7)
    columns = [Column("window", 0.16), Column("length, h", 0.09, "right"), Column("drift raw", 0.1, "right"),
               Column("drift comp.", 0.1, "right"), Column("100 s raw", 0.1, "right"),
               Column("100 s comp.", 0.1, "right"), Column("ARW comp., deg/sqrt(h)", 0.13, "right"),
               Column("BI comp.", 0.09, "right"), Column("improvement", 0.13, "right")]
    for a in c.analyses:
        doc.paragraph(a.run.name, weight="bold")
        rows = []
        for w in (a.evaluation.whole, *a.evaluation.segments):
            rows.append([w.label, num(w.raw.duration_s / 3600.0, "{:.2f}"), num(w.raw.drift_pp_dph),
                         num(w.compensated.drift_pp_dph), num(w.raw.bias_stability_100s_dph),
                         num(w.compensated.bias_stability_100s_dph), num(w.compensated.arw_dpsh),
                         num(w.compensated.bias_instability_dph),
                         num(w.improvement, "{:.1f}x") if c.calibration else DASH])
        doc.table(columns, rows, size=7)


# --- figures ------------------------------------------------------------------------------------

def _first(c: ReportContent, scope: str) -> RunAnalysis | None:
    return next((a for a in c.analyses if scope in a.run.acceptance), None)


def figures(doc: Document, c: ReportContent) -> None:
    sweep, orient = _first(c, "sweep"), _first(c, "orientation")
    note = "" if c.calibration else " (no calibration: compensated equals raw)"
    if sweep is not None:
        doc.new_page()
        doc.heading(f"Thermal sweep: {sweep.run.name}")
        t_ax, raw_ax, comp_ax = doc.axes(8.6, n=3)
        plots.temperature_profile(t_ax, sweep.run.chamber, sweep.temperatures)
        plots.residual(raw_ax, sweep.traces, "raw", "Raw rate over the sweep")
        plots.residual(comp_ax, sweep.traces, "comp", "Compensated rate over the sweep" + note)
        comp_ax.set_xlabel("time since gyro switch-on, h")
        before = (sweep.run.chamber.time_s < 0).any()
        doc.paragraph(f"Residuals low-pass filtered ({c.processing.lowpass.describe()}); table moves and holds "
                      "excluded." + (" Negative times: chamber before the gyro switch-on." if before else ""),
                      size=7)
    if orient is not None:
        doc.new_page()
        doc.heading(f"4+4 orientation test: {orient.run.name}")
        changes = {s: t for s, t in orient.segment_starts_s.items() if s != "warmup"}
        raw_ax, comp_ax = doc.axes(7.4, n=2)
        plots.residual(raw_ax, orient.traces, "raw", "Raw rate, each orientation change marked", changes)
        plots.residual(comp_ax, orient.traces, "comp", "Compensated rate" + note, changes)
        comp_ax.set_xlabel("time since gyro switch-on, h")
        doc.paragraph("Vertical lines: start of each position (N, E, S, W: azimuths, sensitive axis up; "
                      "R0..R270: turns about the sensitive axis). Omega_0 of each position is removed.", size=7)
    if c.comparison is not None and sweep is not None:
        model_page(doc, c, sweep)
    allan_page(doc, c)


def _short(c: ReportContent, a: RunAnalysis) -> str:
    """A run's procedure name where that tells the runs apart, else its folder name."""
    names = [x.run.procedure.get("name", x.run.name) for x in c.analyses]
    name = a.run.procedure.get("name", a.run.name)
    return name if names.count(name) == 1 else a.run.name


def model_page(doc: Document, c: ReportContent, sweep: RunAnalysis) -> None:
    cmp = c.comparison
    doc.new_page()
    doc.heading("Model comparison")
    (ax,) = doc.axes(4.6)
    plots.model_comparison(ax, sweep.traces, cmp.sweep_traces)
    runs = [a.run.name for a in c.analyses]
    titles = [_short(c, a) for a in c.analyses]
    rows = [["raw (no model)", *(num(a.evaluation.whole.raw.drift_pp_dph) for a in c.analyses)]]
    rows += [[f"model ({m}) {cmp.fits[m].model.formula}", *(num(cmp.drift_by_run[m][r]) for r in runs)]
             for m in cmp.fits]
    rows += [[f"model ({m})", f"not fitted: {why}"] + [""] * (len(runs) - 1) for m, why in cmp.failures.items()]
    share = 0.6 / max(len(runs), 1)
    doc.table([Column("drift peak-to-peak, deg/h (window)", 0.4), *(Column(t, share, "right") for t in titles)],
              rows)
    doc.paragraph("The three models are refitted here on the sweep run(s) the calibration was fitted on (all "
                  "sweeps if none was) with the calibration's sensor processing, to show what each achieves, and "
                  "read under the spec's measurand; the verdict uses the coefficients of the calibration file "
                  "under test, not these refits.", size=7)


def allan_page(doc: Document, c: ReportContent) -> None:
    doc.new_page()
    doc.heading("Allan deviation (overlapping, octave taus) of the residual")
    axes = doc.axes(3.9 * len(c.analyses[:2]), n=len(c.analyses[:2]), share_x=False)
    for ax, a in zip(axes, c.analyses[:2], strict=True):
        plots.allan(ax, a.raw_adev, a.comp_adev, a.comp_noise if isinstance(a.comp_noise, NoiseFit) else None,
                    a.run.name)
    doc.paragraph("Noise model of the compensated residual (IEEE Std 952 Annex C): AVAR = 3 Q^2/tau^2 + N^2/tau "
                  "+ (2 ln2/pi) B^2 + K^2 tau/3 + R^2 tau^2/2, weighted by each tau's equivalent degrees of "
                  "freedom, coefficients >= 0; value +- U (k = 2) from the fit covariance, '<' an upper bound "
                  "where the data does not resolve the term. Over a whole run the residual's drift enters B, K "
                  "and R; the data sheet reads the noise from the static dwells only.", size=7)
    columns = [Column("run", 0.3), Column("taus fitted, s", 0.1, "right")] + [
        Column(f"{t.name.split()[-1]}, {t.unit}", 0.12, "right") for t in TERMS]
    rows = []
    for a in c.analyses:
        fit = a.comp_noise
        if isinstance(fit, NoiseFit):
            rows.append([a.run.name, f"{fit.taus_s[0]:g}-{fit.taus_s[-1]:g}",
                         *(plots.term_text(e) for e in fit.estimates)])
        else:
            rows.append([a.run.name, f"not fitted: {fit}"] + [""] * len(TERMS))
    doc.table(columns, rows, size=7)


# --- traceability -------------------------------------------------------------------------------

def traceability(doc: Document, c: ReportContent) -> None:
    doc.new_page()
    doc.heading("Traceability: every input with its SHA-256")
    doc.table(HASH_COLUMNS, [[f.role, str(f.path), f.sha256] for f in c.traced], size=6)
    doc.heading("Procedure and bench configuration as recorded")
    rows = []
    for a in c.analyses:
        bench = a.run.metadata.get(META_BENCH, {})
        rows.append([a.run.name, f"procedure {a.run.procedure.get('name', '?')} "
                                 f"version {a.run.procedure.get('version', '?')}",
                     a.run.procedure.get("sha256", "not recorded")])
        rows.append([a.run.name, f"bench config {bench.get('config_file', '')}",
                     bench.get("config_sha256", "not recorded")])
    doc.table([Column("run", 0.24), Column("recorded item", 0.26), Column("SHA-256", 0.5, mono=True)],
              rows, size=6)
    if c.calibration is not None:
        doc.paragraph("Calibration fitted on:", weight="bold")
        doc.table(HASH_COLUMNS, [[i.get("role", "fit"), i.get("path", "?"), i.get("sha256", "?")]
                   for i in c.calibration.record.get("inputs", [])], size=6)
    doc.heading("Notes")
    for note in c.notes or ("none",):
        doc.paragraph(f"- {note}", size=7.5)
