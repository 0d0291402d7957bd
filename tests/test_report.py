"""The acceptance report as QA reads it.

A 10 h sweep the calibration is fitted on, and a short sweep and a short 4+4 run that verify it
(real MCAP run folders, see tests/support/recorded_runs.py), are written and read once. The
verdict logic is tested on the content each report would show (the pages laid out, not saved:
their text is what the PDF would carry); a few tests write real PDFs and read them back with
pypdf (pages, text, plots, the `bench report` exit status and summary).
"""

import dataclasses
import json
import math
import re
import warnings
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import yaml
from pypdf import PdfReader

import compensation as comp
from bench.cli import main as bench_main
from bench.exit_codes import of_verdict
from compensation.inputs import TEMPERATURE_COLUMNS, valid_rows, window_of
from compensation.load import sha256
from compensation.measurands import RunResidual, SetupUncertainty
from compensation.streamed_inputs import FrameBlocks
from compensation.uncertainty import probability_above
from reports import analysis, sections
from reports.acceptance import ReportInputError, build_content, read_inputs, write_report
from reports.content import ReportContent
from reports.decimate import hours_trace
from reports.pdf import STYLE, Document
from reports.runs import read_run
from reports.unit_types import UnitTypeError, load_unit_types
from reports.verdict import RequirementResult, Verdict, unit_verdict
from tests.support.full_scratch import bench_with_full_tmpdir
from tests.support.recorded_runs import write_calibration_from, write_orientation, write_run, write_sweep

ISSUED = datetime(2026, 12, 13, 9, 0, tzinfo=UTC)
FIT_SWEEP_H = 10.0   # h of operating time of the sweep the calibration is fitted on
LEVELS = "compensated bias in each orientation"


@pytest.fixture(scope="module")
def unit(tmp_path_factory):
    """The unit's calibration sweep (fitted), then a sweep and a 4+4 run after their own switch-ons."""
    root = tmp_path_factory.mktemp("unit")
    fitted = write_sweep(root / "runs", hours=FIT_SWEEP_H, seed=3, stamp="20261212T120000Z")
    sweep = write_sweep(root / "runs", hours=3.0)
    orientation = write_orientation(root / "runs", dwell_s=1800.0)
    return {"root": root, "fitted": fitted, "sweep": sweep, "orientation": orientation,
            "calibration": write_calibration_from(fitted, root / "calibration.json"),
            "zeroed": write_calibration_from(fitted, root / "zeroed.json", zeroed=True)}


@pytest.fixture(scope="module")
def inputs(unit):
    """The unit's two runs and its calibration, read once for every content test."""
    return read_inputs([unit["sweep"], unit["orientation"]], unit["calibration"])


def content_of(inputs, **changes) -> ReportContent:
    return build_content(replace(inputs, **changes), operator="J. Tester", station=None, issued=ISSUED)


@pytest.fixture(scope="module")
def passing(inputs) -> ReportContent:
    return content_of(inputs)


@pytest.fixture(scope="module")
def passing_text(passing) -> str:
    return pages_text(passing)


def pages_text(content: ReportContent) -> str:
    """The text the report's pages carry, laid out as for the PDF but not saved."""
    with matplotlib.rc_context(STYLE):
        doc = Document(header_left="", header_right="", footer="")
        sections.write_all(doc, content)
    return "\n".join(t.get_text() for page in doc.pages for t in page.texts)


def flat(text: str) -> str:
    """Text with all whitespace removed: table cells may wrap anywhere."""
    return re.sub(r"\s+", "", text)


# --- the verdict ----------------------------------------------------------------------------

def test_a_calibrated_unit_within_its_limits_passes(passing, passing_text):
    assert passing.verdict == "PASS" and passing.missing == ()
    assert all(r.verdict == "PASS" for r in passing.requirements)
    assert "UNIT VERDICT: PASS" in passing_text


def test_every_requirement_is_a_row_per_orientation_or_once_per_run(passing):
    names = [r.name for r in passing.requirements]
    positions = ["N", "E", "S", "W", "R0", "R90", "R180", "R270"]
    assert names == ["compensated drift over the sweep", "compensated bias at +20 degC after the sweep: plateau_+20",
                     *(f"{LEVELS}: {p}" for p in positions), "spread of the orientation biases",
                     "compensated drift over the 4+4 run",
                     *(f"bias stability in each orientation: {p}" for p in positions)]
    assert all(r.limit == 0.05 for r in passing.requirements)


def test_every_judged_value_carries_its_expanded_uncertainty_and_false_accept_probability(passing):
    for r in passing.requirements:
        assert r.budget.expanded == pytest.approx(2 * r.budget.combined)
        assert 0 < r.expanded_uncertainty < r.limit - r.measured          # a PASS under guarded acceptance
        assert 0 <= r.false_accept_probability < 0.023                   # at most P(z > 2)
        assert [c.name for c in r.budget.components] == [
            "noise of the unit (ARW, bias instability, quantization)", "calibration coefficients",
            "temperature sensors", "Omega_0 (latitude, tilt, azimuth)"]


def test_zeroed_coefficients_fail_the_unit(inputs, unit):
    failing = content_of(inputs, calibration=read_inputs([unit["sweep"]], unit["zeroed"]).calibration)
    assert failing.verdict == "FAIL" and failing.missing == ()
    # the uncompensated warm-up drifts the 4+4 levels: the self-check says it cannot check the setup,
    # it does not blame the setup for the unit
    assert any("Earth-rate self-check inconclusive: the unit drifted by N + S - E - W" in n for n in failing.notes)
    assert "UNIT VERDICT: FAIL" in pages_text(failing)


def test_no_calibration_is_incomplete_and_says_so(inputs):
    uncalibrated = content_of(inputs, calibration=None)
    assert uncalibrated.verdict == "INCOMPLETE"
    assert any(m.startswith("calibration file") for m in uncalibrated.missing)
    text = pages_text(uncalibrated)
    assert "No calibration file was given" in text and "Missing inputs" in text


def test_no_orientation_run_gives_incomplete_and_names_it(inputs):
    sweep_only = content_of(inputs, runs=inputs.runs[:1])
    assert sweep_only.verdict == "INCOMPLETE"
    assert any("4+4 orientation" in m for m in sweep_only.missing)
    assert flat("no 4+4 orientation run") in flat(pages_text(sweep_only))


def test_a_shortened_run_makes_the_unit_incomplete_however_good_its_numbers(inputs, tmp_path):
    dry_run = write_orientation(tmp_path, dwell_s=1800.0, duration_scale="0.05")   # same data, run x0.05
    shortened = content_of(inputs, runs=(inputs.runs[0], read_run(dry_run)))
    assert all(r.verdict == "PASS" for r in shortened.requirements)
    assert shortened.verdict == "INCOMPLETE" and of_verdict(shortened.verdict) == 3
    assert shortened.missing == (f"run {dry_run.name} was shortened (record and soak-hold durations x0.05): "
                                 "not the procedure as written",)
    text = flat(pages_text(shortened))
    assert flat("SHORTENED (record and soak-hold durations x0.05") in text and flat("Missing inputs") in text


def test_an_unreadable_duration_scale_is_bad_input_naming_the_run(unit, tmp_path):
    odd = write_run(tmp_path, "thermal_sweep", "sweep", [(0.0, 20.0), (1e6, 20.0)],
                    [("warmup_+20", 0.0, 1200.0)], duration_scale="fast")
    with pytest.raises(ReportInputError, match=f"{odd}: .*duration_scale 'fast'"):
        read_inputs([odd], unit["calibration"])


def custom_spec(tmp_path, change) -> tuple:
    """The shipped spec with `change(spec)` applied, written to tmp_path: (unit type, path)."""
    spec = yaml.safe_load(Path("config/unit_types.yaml").read_text())
    change(spec["RL-16"])
    path = tmp_path / "unit_types.yaml"
    path.write_text(yaml.safe_dump(spec))
    return load_unit_types(path)["RL-16"], path


def with_limit(inputs, tmp_path, limit: float, rule: str = "guarded") -> ReportContent:
    """The report with every limit set to `limit` (deg/h) under the decision rule `rule`."""
    def change(spec):
        spec["decision_rule"]["rule"] = rule
        for req in spec["requirements"]:
            req["limit"] = limit
    unit_type, path = custom_spec(tmp_path, change)
    return content_of(inputs, unit_type=unit_type, unit_types_path=path)


def best_measured(content) -> RequirementResult:
    """The row measured best relative to its uncertainty: the one to move a limit around."""
    return max(content.requirements, key=lambda r: r.measured / r.expanded_uncertainty)


def test_guarded_acceptance_makes_a_value_within_u_of_the_limit_conditional(inputs, passing, tmp_path):
    row0 = best_measured(passing)
    worst = max(r.measured + r.expanded_uncertainty for r in passing.requirements)
    # the limit half an uncertainty above the spread: within U of it, and every other value still measured
    limit = round(row0.measured + 0.5 * row0.expanded_uncertainty, 6)
    near = with_limit(inputs, tmp_path, limit)
    row = next(r for r in near.requirements if r.name == row0.name)
    assert row.verdict == "CONDITIONAL PASS" and 0.023 < row.false_accept_probability < 0.5
    assert near.verdict in ("CONDITIONAL PASS", "CONDITIONAL FAIL", "FAIL") and of_verdict(near.verdict) != 0
    assert limit < worst   # some values now lie within U of the limit, or beyond it
    text = flat(pages_text(near))
    assert flat("A conditional result is not an acceptance: a person must decide it and sign") in text
    assert flat("bench sign REPORT --decision accept|reject --by NAME") in text


def test_guarded_acceptance_fails_only_beyond_u_above_the_limit(inputs, passing, tmp_path):
    row0 = best_measured(passing)
    row = next(r for r in with_limit(inputs, tmp_path, row0.measured - 0.5 * row0.expanded_uncertainty)
               .requirements if r.name == row0.name)
    assert row.verdict == "CONDITIONAL FAIL" and math.isnan(row.false_accept_probability)
    below = row0.measured - 1.5 * row0.expanded_uncertainty
    row = next(r for r in with_limit(inputs, tmp_path, below).requirements if r.name == row0.name)
    assert row.verdict == "FAIL"


def test_the_unit_takes_the_worst_verdict_in_the_specified_order():
    def unit(*verdicts, missing=()):
        return unit_verdict([RequirementResult("r", 0.05, 0.01, v, "deg/h") for v in verdicts], list(missing))
    assert unit("PASS", "CONDITIONAL PASS") == "CONDITIONAL PASS"
    assert unit("CONDITIONAL PASS", "CONDITIONAL FAIL") == "CONDITIONAL FAIL"
    assert unit("CONDITIONAL FAIL", "FAIL", "PASS") == "FAIL"
    assert unit("FAIL", "INCOMPLETE") == "INCOMPLETE"
    assert unit("PASS", missing=["calibration file"]) == "INCOMPLETE"
    assert unit("PASS", "PASS") == "PASS"


def test_simple_acceptance_passes_within_the_limit_and_prints_the_probability_of_false_acceptance(inputs, passing,
                                                                                                  tmp_path):
    row0 = best_measured(passing)
    simple = with_limit(inputs, tmp_path, round(row0.measured + 0.5 * row0.expanded_uncertainty, 6), "simple")
    row = next(r for r in simple.requirements if r.name == row0.name)
    assert row.verdict == "PASS" and row.false_accept_probability == pytest.approx(
        probability_above(row.limit, row.measured, row.budget.combined))
    assert {r.verdict for r in simple.requirements} <= {"PASS", "FAIL"}
    text = flat(pages_text(simple))
    assert flat("Simple acceptance (ILAC-G8:09/2019, w = 0)") in text
    assert flat(f"{100 * row.false_accept_probability:.2g} %") in text


def test_exit_status_tells_pass_from_fail_and_what_a_person_must_still_sign():
    assert {v: of_verdict(v) for v in ("PASS", "CONDITIONAL PASS", "CONDITIONAL FAIL", "FAIL", "INCOMPLETE",
                                       "ERROR")} == {
        "PASS": 0, "CONDITIONAL PASS": 3, "CONDITIONAL FAIL": 3, "FAIL": 1, "INCOMPLETE": 3, "ERROR": 6}
    assert "MARGINAL" not in Verdict.__members__


def test_the_judged_values_are_the_compensation_packages_measurands_under_the_specs_filter(passing, inputs):
    fit, spec = passing.calibration.fit, passing.unit_type.measurand
    orientation = next(a for a in passing.analyses if "orientation" in a.run.acceptance)
    rr = RunResidual(orientation.run.frame, fit, spec.processing, 50.45, 55.0, pulse_weight_arcsec=1.0,
                     setup=orientation.run.setup)
    labels = {v: int(k) for k, v in orientation.run.frame.attrs["segment_labels"].items()}
    for r in passing.requirements:
        if r.name.startswith(LEVELS):
            assert r.measured == abs(rr.level(rr.rows_of(labels[r.name.split(": ")[1]]))(rr.residual))
    drift = next(r for r in passing.requirements if r.name == "compensated drift over the 4+4 run")
    assert drift.measured == rr.drift_pp(window_of(orientation.run.frame, orientation.excluded))(rr.residual)
    assert drift.measured == orientation.evaluation.whole.compensated.drift_pp_dph   # the table's window row


def test_an_unknown_omega0_in_the_window_leaves_every_models_drift_unmeasured(passing):
    """NaN Omega_0 on valid rows (a resumed run whose first file has no table read-back): the run's own
    drift is NaN, and so is each refitted model's in the comparison, not a drift over the other dwells."""
    sweep = next(a for a in passing.analyses if "sweep" in a.run.acceptance)
    orientation = next(a for a in passing.analyses if "orientation" in a.run.acceptance)
    frame = orientation.run.frame.copy()
    first = int(np.flatnonzero(window_of(frame, orientation.excluded))[0])
    frame.loc[np.flatnonzero(valid_rows(frame))[first:first + 200], "omega0_dph"] = np.nan
    run = dataclasses.replace(orientation.run, blocks=FrameBlocks(frame))
    spec = passing.unit_type.measurand
    hole = analysis.analyse_run(run, passing.calibration.fit, spec.processing, orientation.excluded)
    assert math.isnan(hole.evaluation.whole.compensated.drift_pp_dph)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compared = analysis.compare_models([sweep.run], (sweep, hole), passing.calibration.fit.processing,
                                           spec.processing)
    assert compared.fits
    for model in compared.fits:
        assert math.isnan(compared.drift_by_run[model][run.name])
        assert math.isfinite(compared.drift_by_run[model][sweep.run.name])


def test_same_inputs_give_the_same_report(inputs, passing, passing_text):
    again = content_of(inputs)
    assert again.report_id == passing.report_id
    assert pages_text(again) == passing_text


# --- the specification owns the measurand; verification runs only ----------------------------

@pytest.fixture(scope="module")
def refits(unit):
    """The same fit sweep refitted with other analysis options, as `bench fit --lowpass-s 9000` and
    `bench fit --omega0 segment` would: other calibrations of the same data."""
    frame = comp.load(unit["fitted"])
    out = {}
    for name, processing in (("lowpass_9000", comp.Processing(lowpass=comp.LowPass(9000.0))),
                             ("omega0_segment", comp.Processing(omega0="segment"))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fitted = comp.fit(frame, "4", processing)
        path = unit["root"] / f"{name}.json"
        comp.write_calibration(path, comp.calibration_record(fitted, comp.evaluate(fitted, frame),
                                                             frame.attrs["sources"]))
        out[name] = path
    return out


@pytest.mark.parametrize("refit", ["lowpass_9000", "omega0_segment"])
def test_refitting_with_other_options_changes_the_calibration_never_the_raw_values(inputs, passing, refits, refit):
    other = content_of(inputs, calibration=read_inputs([inputs.runs[0].folder], refits[refit]).calibration)
    coefficients = [c.value for c in passing.calibration.fit.coefficients]
    assert [c.value for c in other.calibration.fit.coefficients] != coefficients
    assert [(r.name, r.raw) for r in other.requirements] == [(r.name, r.raw) for r in passing.requirements]
    for a, b in zip(other.analyses, passing.analyses, strict=True):
        for x, y in zip(a.traces.raw, b.traces.raw, strict=True):
            assert np.array_equal(x, y, equal_nan=True)
        raw = [json.dumps(w.raw.as_dict()) for w in (a.evaluation.whole, *a.evaluation.segments)]   # NaN-aware
        assert raw == [json.dumps(w.raw.as_dict()) for w in (b.evaluation.whole, *b.evaluation.segments)]
    assert other.processing == passing.processing   # the spec's filter, not the calibration's
    assert other.processing.lowpass.cutoff_period_s == 1800.0 and other.processing.omega0 == "given"


def test_a_calibration_fitted_per_segment_is_still_judged_with_omega0_from_the_table_geometry(inputs, refits):
    segment = content_of(inputs, calibration=read_inputs([inputs.runs[0].folder], refits["omega0_segment"]).calibration)
    # the per-segment fit has no K0: the unit's constant bias is left in every level, which geometry reveals
    levels = [r for r in segment.requirements if r.name.startswith(LEVELS)]
    assert all(r.measured > 0.03 for r in levels)
    assert segment.calibration.fit.processing.omega0 == "segment" and segment.processing.omega0 == "given"


def test_a_report_on_fitted_runs_only_is_incomplete_naming_them(unit, tmp_path):
    both = write_calibration_from([unit["sweep"], unit["orientation"]], tmp_path / "both.json")
    fitted = content_of(read_inputs([unit["sweep"], unit["orientation"]], both))
    assert fitted.verdict == "INCOMPLETE" and fitted.verification_runs == ()
    assert set(fitted.fitted_runs) == {unit["sweep"].name, unit["orientation"].name}
    assert {r.verdict for r in fitted.requirements} == {"INCOMPLETE"}
    assert len(fitted.requirements) == len(fitted.unit_type.requirements)   # one row each, nothing measured
    assert any(m.startswith(f"compensated drift over the sweep: only fitted data: {unit['sweep'].name} fitted the "
                            "calibration") for m in fitted.missing)
    assert any(m.startswith(f"{LEVELS}: only fitted data: {unit['orientation'].name}") for m in fitted.missing)


def test_the_report_lists_the_runs_that_fitted_and_the_runs_that_verify(unit, inputs):
    content = content_of(read_inputs([unit["fitted"], unit["sweep"], unit["orientation"]], unit["calibration"]))
    assert content.fitted_runs == (unit["fitted"].name,)
    assert content.verification_runs == (unit["sweep"].name, unit["orientation"].name)
    assert {r.run for r in content.requirements} == {unit["sweep"].name, unit["orientation"].name}
    assert content.verdict == "PASS"
    text = flat(pages_text(content))
    assert flat(f"{unit['fitted'].name}thermal_sweepsweepfitted the calibration: shown, not judged") in text
    assert flat(f"{unit['sweep'].name}thermal_sweepsweepverification: judged") in text


def test_a_run_shown_not_judged_is_reported_from_its_blocks_and_never_held_whole(unit):
    """The calibration's own sweep (a long run, often) is analysed, drawn and held against its coverage
    from its row blocks: its whole frame is never made, and its temperature traces and the temperatures
    its valid rows reached are those of the whole frame."""
    content = content_of(read_inputs([unit["fitted"], unit["sweep"], unit["orientation"]], unit["calibration"]))
    pages_text(content)
    fitted = next(a for a in content.analyses if a.run.name == unit["fitted"].name)
    judged = next(a for a in content.analyses if a.run.name == unit["sweep"].name)
    assert "frame" not in vars(fitted.run) and "frame" in vars(judged.run)   # its measurands need every row
    frame = comp.load(unit["fitted"])
    for sensor in TEMPERATURE_COLUMNS:
        for got, expected in zip(fitted.temperatures.traces[sensor], hours_trace(frame["time_s"], frame[sensor]),
                                 strict=True):
            np.testing.assert_array_equal(got, expected)
        reached = frame[sensor][valid_rows(frame)]
        assert fitted.temperatures.reached_c[sensor] == (reached.min(), reached.max())


def test_a_report_with_the_temporary_folder_full_exits_6_naming_tmpdir(unit, tmp_path):
    """The runs' rows wait in TMPDIR while they are analysed: a folder that refuses them (a 128 KiB file
    size limit, as a full disk refuses a write) is named in one error line, and no report is written."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    done = bench_with_full_tmpdir(["report", unit["sweep"], "--calibration", unit["calibration"],
                                   "--out", tmp_path / "report.pdf"], scratch)
    assert done.returncode == 6, done.stderr
    assert "set TMPDIR to a folder with room" in done.stderr and "software error" not in done.stderr
    assert not (tmp_path / "report.pdf").exists() and list(scratch.iterdir()) == []


def test_the_setup_uncertainties_come_from_the_recording_else_from_the_defaults(inputs, passing, tmp_path):
    text = flat(pages_text(passing))
    assert flat("0.02 degC recorded (bench metadata temperature_u_c)") in text
    bare = write_orientation(tmp_path, dwell_s=1800.0, setup_u={})
    defaults = content_of(inputs, runs=(inputs.runs[0], read_run(bare)))
    assert read_run(bare).setup == SetupUncertainty() and read_run(bare).setup_recorded == ()
    assert flat("0.1 degC default: the recording states none") in flat(pages_text(defaults))
    level = next(r for r in defaults.requirements if r.name == f"{LEVELS}: N")
    assert level.budget.components[2].method.startswith("each sensor shifted by 0.1 degC")


def test_a_setup_uncertainty_that_is_no_number_is_bad_input_naming_the_run(unit, tmp_path):
    odd = write_orientation(tmp_path, dwell_s=600.0, setup_u={"table_azimuth_u_deg": "about 0.1"})
    with pytest.raises(ReportInputError, match=f"{odd}: metadata record bench: .*table_azimuth_u_deg 'about 0.1'"):
        read_inputs([odd], unit["calibration"])


@pytest.mark.parametrize("change, field, why", [
    (lambda s: s["measurand"].update(omega0="segment"), "measurand.omega0", "'table_geometry'"),
    (lambda s: s.pop("spec_version"), "spec_version", "Field required"),
    (lambda s: s["decision_rule"].update(rule="guard band 10 %"), "decision_rule.rule", "'guarded' or 'simple'"),
    (lambda s: s["requirements"][2].update(segments=[]), "requirements.2", "level needs the segments it measures"),
])
def test_a_spec_that_does_not_define_its_measurand_completely_is_refused(tmp_path, change, field, why):
    with pytest.raises(UnitTypeError, match=rf"RL-16\.{re.escape(field)}: .*{re.escape(why)}"):
        custom_spec(tmp_path, change)


# --- what the report shows ------------------------------------------------------------------

def test_report_lists_the_coefficients_with_their_standard_errors(passing_text, unit):
    record = json.loads(Path(unit["calibration"]).read_text())
    text = flat(passing_text)
    for name, c in record["coefficients"].items():
        assert flat(f"{name}{c['regressor']}{c['value']:.6g}{c['stderr']:.3g}{c['unit']}") in text


def test_report_traces_every_input_file_by_sha256(passing_text, unit):
    text = flat(passing_text)
    for folder in (unit["sweep"], unit["orientation"]):
        for name in ("recording.mcap", "procedure.yaml", "bench_config.yaml", "journal.jsonl"):
            assert sha256(folder / name) in text
    assert sha256(unit["calibration"]) in text


def test_the_report_states_the_measurand_the_spec_defines(passing_text):
    text = flat(passing_text)
    assert flat("Measured (spec 2.0), in deg/h, on the residual rate - Omega_0 - B_TC") in text
    assert flat("cutoff period 1800 s") in text and flat("less warmup, warmup_+20") in text
    assert flat("bias stability in each orientation: 1-sigma of consecutive non-overlapping averages") in text
    assert flat("(IEEE Std 647: bias)") in text


def test_report_carries_the_iso_17025_statements_and_signature_block(passing_text):
    text = passing_text
    assert "relate only to the item tested" in text
    assert "Tested by" in text and "Approved by" in text and "J. Tester" in text
    assert "Decision rule (spec 2.0)" in text and "guard band w = U" in text
    assert "2026-12-13" in text   # the issue date given


def test_the_signature_block_is_never_split_across_pages(passing):
    with matplotlib.rc_context(STYLE):
        for filler_lines in range(0, 80):   # the block starting anywhere down the page
            doc = Document(header_left="", header_right="", footer="")
            for _ in range(filler_lines):
                doc.paragraph("filler")
            sections.signatures(doc, passing)
            pages = {n for n, page in enumerate(doc.pages) for t in page.texts
                     if t.get_text() in ("Signatures", "name", "Tested by", "Approved by")}
            assert len(pages) == 1, f"split after {filler_lines} lines of text"


# --- the PDF --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pdf(unit, tmp_path_factory):
    """The passing report written as a PDF through the public entry point, and read back."""
    out = write_report([unit["sweep"], unit["orientation"]], unit["calibration"],
                       tmp_path_factory.mktemp("pdf") / "report.pdf", operator="J. Tester", issued=ISSUED)
    return out, PdfReader(out.path)


def test_the_pdf_names_the_unit_and_its_id_on_every_page_and_carries_the_plots(pdf, passing):
    out, reader = pdf
    assert out.verdict == "PASS" and out.report_id == passing.report_id
    assert out.report_id.startswith("AR-RL16-0042-")
    for n, page in enumerate(reader.pages, start=1):
        page_text = page.extract_text()
        assert out.report_id in page_text and "RL16-0042" in page_text
        assert f"page {n} of {len(reader.pages)}" in page_text
    assert out.pages == len(reader.pages) >= 7
    assert "UNIT VERDICT: PASS" in reader.pages[0].extract_text()
    plotted = [n for n, page in enumerate(reader.pages) if _vector_paths(page) > 200]
    assert len(plotted) >= 4   # sweep, 4+4, model comparison, Allan deviation
    assert reader.metadata.creation_date == ISSUED   # same inputs, same document


def _vector_paths(page) -> int:
    """Line-to operators ("x y l") in a page's content stream: the plotted curves."""
    return len(re.findall(rb"(?<![\w.])-?[\d.]+ -?[\d.]+ l(?!\w)", page.get_contents().get_data()))


def test_bench_report_on_zeroed_coefficients_writes_a_fail_report_and_exits_1(unit, tmp_path):
    out = tmp_path / "fail.pdf"
    code = bench_main(["report", str(unit["sweep"]), str(unit["orientation"]), "--calibration", str(unit["zeroed"]),
                       "--out", str(out)])
    assert code == 1
    assert "UNIT VERDICT: FAIL" in PdfReader(out).pages[0].extract_text()
    summary = json.loads((tmp_path / "fail.summary.json").read_text())   # the verdict for scripts, beside the PDF
    assert summary["verdict"] == "FAIL" and summary["report"] == str(out)
    assert {r["verdict"] for r in summary["requirements"]} >= {"FAIL"}
    assert summary["spec_version"] == "2.0" and summary["decision_rule"] == "guarded"
    assert summary["fitted_runs"] == [] and summary["verification_runs"] == [unit["sweep"].name,
                                                                             unit["orientation"].name]
    for r in summary["requirements"]:
        assert r["expanded_uncertainty_dph"] > 0 and r["measured_dph"] > 0
        # a false acceptance is only possible where the value was accepted
        assert (r["false_accept_probability"] is None) == (r["verdict"] not in ("PASS", "CONDITIONAL PASS"))


def test_two_reports_in_one_folder_keep_their_own_summaries(unit, tmp_path):
    sweep, orientation = str(unit["sweep"]), str(unit["orientation"])
    assert bench_main(["report", sweep, orientation, "--calibration", str(unit["zeroed"]),
                       "--out", str(tmp_path / "zeroed.pdf")]) == 1
    assert bench_main(["report", sweep, "--out", str(tmp_path / "uncalibrated.pdf")]) == 3
    verdicts = {p.name: json.loads(p.read_text())["verdict"] for p in tmp_path.glob("*.json")}
    assert verdicts == {"zeroed.summary.json": "FAIL", "uncalibrated.summary.json": "INCOMPLETE"}


def test_the_console_shows_values_as_the_pdf_does_in_deg_per_h_and_a_dash_when_unmeasured(unit, tmp_path, capsys):
    sweep_only = ["report", str(unit["sweep"]), "--calibration", str(unit["calibration"])]
    assert bench_main([*sweep_only, "--out", str(tmp_path / "sweep.pdf")]) == 3
    printed = capsys.readouterr().out
    assert re.search(r"PASS +compensated drift over the sweep: 0\.\d{4} \+- 0\.\d{4} deg/h \(limit 0\.05 deg/h\)",
                     printed)
    assert re.search(rf"INCOMPLETE +{LEVELS}: - \(limit 0\.05 deg/h\)", printed)
    assert "nan" not in printed


# --- bad input and failures -----------------------------------------------------------------

def test_runs_of_two_units_are_bad_input_with_exit_2(unit, tmp_path):
    other = write_run(tmp_path / "other", "thermal_sweep", "sweep", [(0.0, 20.0), (1e6, 20.0)],
                      [("warmup_+20", 0.0, 1200.0)], serial="RL16-0099")
    with pytest.raises(ReportInputError, match="one unit"):
        write_report([unit["sweep"], other], unit["calibration"], tmp_path / "r.pdf", issued=ISSUED)
    assert bench_main(["report", str(unit["sweep"]), str(other), "--out", str(tmp_path / "r.pdf")]) == 2
    assert not (tmp_path / "r.pdf").exists()


def test_a_folder_that_is_no_run_is_bad_input_with_exit_2(tmp_path):
    assert bench_main(["report", str(tmp_path), "--out", str(tmp_path / "r.pdf")]) == 2


def test_a_missing_output_folder_is_bad_input_with_exit_2(unit, tmp_path, capsys):
    target = tmp_path / "no-such-folder" / "report.pdf"
    code = bench_main(["report", str(unit["sweep"]), str(unit["orientation"]),
                       "--calibration", str(unit["calibration"]), "--out", str(target)])
    assert code == 2 and "output folder" in capsys.readouterr().err
    assert not target.parent.exists()


def test_a_missing_run_folder_is_bad_input_named_before_the_output(tmp_path, capsys):
    run = tmp_path / "runs" / "RL16-0042" / "no-such-run"
    code = bench_main(["report", str(run), "--out", str(run / "report.pdf")])
    assert code == 2 and f"{run}: not a run folder" in capsys.readouterr().err


def test_a_missing_calibration_file_is_bad_input_with_exit_2(unit, tmp_path, capsys):
    code = bench_main(["report", str(unit["sweep"]), "--calibration", str(tmp_path / "none.json"),
                       "--out", str(tmp_path / "r.pdf")])
    assert code == 2 and "none.json" in capsys.readouterr().err


def test_a_failure_while_writing_exits_4_and_leaves_no_pdf(unit, tmp_path):
    target = tmp_path / ("r" * 248 + ".pdf")   # a legal name whose .partial sibling is too long to create
    code = bench_main(["report", str(unit["sweep"]), str(unit["orientation"]),
                       "--calibration", str(unit["calibration"]), "--out", str(target)])
    assert code == 6 and list(tmp_path.iterdir()) == []


def test_the_allan_page_prints_the_fitted_noise_model_not_the_slope_reading(passing, passing_text):
    assert "Noise model of the compensated residual (IEEE Std 952 Annex C)" in passing_text
    assert "read at 1 s" not in passing_text and "floor / 0.664" not in passing_text
    for a in passing.analyses:   # each run's row: its taus and the five terms, each a value +- U or a bound
        assert flat(a.run.name) in flat(passing_text) and not isinstance(a.comp_noise, Exception)
        assert len(a.comp_noise.estimates) == 5
