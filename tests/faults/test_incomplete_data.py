"""A verdict is judged only on data that covers what the procedure and the unit type's spec require
(issue 11, item 1): an aborted sweep, a recording cut short or hidden behind a corrupt chunk is
INCOMPLETE (exit 3) and the report names what is missing, never a PASS on whatever data exists.

The unit's runs are the report tests' recorded fixtures (tests/support/recorded_runs.py): a 3 h sweep
20 -> -40 -> +50 -> 20 degC at 10 samples/s (blocks of 200 s, as on the bench) and a 4+4 run with
30 min dwells, each journal planning one record step per segment, judged under a calibration fitted
on a third run (a 10 h sweep). Damage is done to copies of the files.
"""

import json
import re
import shutil
import struct
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import pytest
import yaml
from pypdf import PdfReader

import compensation as comp
from bench.cli import main as bench_main
from bench.config import load_bench_config
from bench.engine.start import start_run
from bench.exit_codes import ExitCode
from compensation.run_folder import JOURNAL, RECORDING, read_journal
from reports import analysis
from reports.acceptance import ReportInputError, build_content, read_inputs
from reports.coverage import run_coverage, shortfalls
from reports.runs import read_run
from reports.unit_types import Coverage, UnitTypeError, load_unit_types
from tests.conftest import SHORT_SWEEP, UNIT, write_bench_config
from tests.support.bench_runs import BenchRun
from tests.support.recorded_runs import write_calibration_from, write_orientation, write_sweep
from tests.test_report import flat, pages_text

ISSUED = datetime(2026, 12, 13, 9, 0, tzinfo=UTC)
SWEEP_H = 3.0                 # h of operating time in the sweep fixture
SWEEP = "compensated drift over the sweep"
ORIENTATION = "compensated bias in each orientation"
SWEEP_SEGMENTS = ["warmup_+20", "ramp_down_-40", "plateau_-40", "ramp_up_+50", "plateau_+50", "return_+20",
                  "plateau_+20"]
CHUNK_OPCODE = 0x06           # MCAP record opcode of a Chunk


@pytest.fixture(scope="module")
def unit(tmp_path_factory):
    root = tmp_path_factory.mktemp("unit")
    fitted = write_sweep(root / "runs", hours=10.0, seed=3, stamp="20261212T120000Z")
    sweep = write_sweep(root / "runs", hours=SWEEP_H, sample_rate_hz=10.0)
    return {"root": root, "sweep": sweep, "orientation": write_orientation(root / "runs"),
            "calibration": write_calibration_from(fitted, root / "calibration.json")}


@pytest.fixture(scope="module")
def inputs(unit):
    return read_inputs([unit["sweep"], unit["orientation"]], unit["calibration"])


def content_with(inputs, sweep: Path | None = None, orientation: Path | None = None):
    """The report's content with the sweep and/or the 4+4 run replaced by the folders given."""
    runs = (read_run(sweep) if sweep else inputs.runs[0], read_run(orientation) if orientation else inputs.runs[1])
    return build_content(replace(inputs, runs=runs), operator="", station=None, issued=ISSUED)


def damaged_copy(folder: Path, where: Path) -> Path:
    copy = where / folder.parent.name / folder.name
    shutil.copytree(folder, copy)
    return copy


def truncate(folder: Path, fraction: float) -> None:
    """Cut the recording to its first `fraction` of bytes, as a kill -9 or a full disk leaves it."""
    path = folder / RECORDING
    with open(path, "r+b") as f:
        f.truncate(int(path.stat().st_size * fraction))


def chunks(path: Path) -> list[tuple[int, int, float, float]]:
    """(offset, length) of each chunk's compressed records in the file, with its first and last
    message times (bench s), read from the MCAP record framing (opcode u8, length u64, content)."""
    data, out, at = path.read_bytes(), [], 8   # after the magic
    while at + 9 <= len(data):
        opcode, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        if opcode == CHUNK_OPCODE:
            start_ns, end_ns = struct.unpack_from("<QQ", data, at + 9)
            name_len = struct.unpack_from("<I", data, at + 9 + 28)[0]
            records_at = at + 9 + 32 + name_len + 8
            out.append((records_at, struct.unpack_from("<Q", data, records_at - 8)[0], start_ns / 1e9, end_ns / 1e9))
        at += 9 + length
    return out


def corrupt_middle_chunk(folder: Path) -> tuple[float, float]:
    """Flip 16 bytes in the middle of the middle chunk's compressed data; returns its time span, bench s."""
    path = folder / RECORDING
    found = chunks(path)
    offset, length, start_s, end_s = found[len(found) // 2]
    data = bytearray(path.read_bytes())
    for i in range(offset + length // 2, offset + length // 2 + 16):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    return start_s, end_s


def short_segments(missing: tuple[str, ...], requirement: str) -> set[str]:
    return {m.group(1) for m in (re.search(rf"^{requirement}: run \S+: segment (\S+) \(step [\d, ]+\): \d+ s of "
                                           r"valid data, needs \d+ s \(90 % of \d+ s planned\)$", text)
                                 for text in missing) if m}


def row(content, name: str):
    return next(r for r in content.requirements if r.name == name)


# --- what still passes ---------------------------------------------------------------------------

def test_a_complete_good_unit_still_passes_on_the_same_figures(inputs):
    content = content_with(inputs)
    assert content.verdict == "PASS" and content.missing == ()
    assert {r.verdict for r in content.requirements} == {"PASS"}
    for r in content.requirements:
        a = next(a for a in content.analyses if a.run.name == r.run)
        if r.name.startswith("compensated drift"):   # the judged drifts are the metrics table's window rows
            assert r.measured == a.evaluation.whole.compensated.drift_pp_dph
        elif r.name.startswith("bias stability"):
            segment = next(s for s in a.evaluation.segments if s.label == r.name.split(": ")[1])
            assert r.measured == segment.compensated.bias_stability_100s_dph


def test_each_planned_segment_of_a_complete_run_holds_its_planned_valid_data(inputs):
    sweep = run_coverage(content_with(inputs).analyses[0])
    assert [d.segment for d in sweep.dwells] == SWEEP_SEGMENTS
    assert all(0.99 * d.planned_s <= d.valid_s <= d.planned_s for d in sweep.dwells)


# --- an aborted run --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def aborted_sweep(tmp_path_factory) -> Path:
    """Aborted half-way up the ramp to +50 degC (at 55 % of the sweep, air about +5 degC)."""
    return write_sweep(tmp_path_factory.mktemp("aborted"), hours=SWEEP_H, sample_rate_hz=10.0,
                       aborted_at_s=0.55 * SWEEP_H * 3600.0)


def test_an_aborted_sweep_is_incomplete_naming_the_steps_not_done_and_the_temperature_not_reached(
        inputs, aborted_sweep):
    content = content_with(inputs, sweep=aborted_sweep)
    assert content.verdict == "INCOMPLETE" and row(content, SWEEP).verdict == "INCOMPLETE"
    run = aborted_sweep.name
    assert f"{SWEEP}: run {run} did not complete: its journal ends with run_end 'aborted'" in content.missing
    assert (f"{SWEEP}: run {run}: 4 of 7 steps not done: 4 record [ramp_up_+50], 5 record [plateau_+50], "
            "6 record [return_+20], 7 record [plateau_+20]") in content.missing
    assert any(re.fullmatch(rf"{SWEEP}: run {run}: chamber air reached -40\.0 to \+\d+\.\d degC in the judged "
                            r"data; \+50 degC not reached \(within 1 degC\)", m) for m in content.missing)
    assert short_segments(content.missing, SWEEP) == {"ramp_up_+50", "plateau_+50", "return_+20", "plateau_+20"}


def test_an_aborted_4x4_run_judges_none_of_its_orientations(inputs, tmp_path):
    aborted = write_orientation(tmp_path, aborted_at_s=1800 + 6.5 * 1800)   # half-way through R180
    content = content_with(inputs, orientation=aborted)
    assert content.verdict == "INCOMPLETE"
    assert {r.verdict for r in content.requirements if r.run == aborted.name} == {"INCOMPLETE"}
    assert f"{ORIENTATION}: run {aborted.name}: 2 of 9 steps not done: 8 record [R180], 9 record [R270]" \
        in content.missing


def test_bench_report_on_an_aborted_sweep_exits_3_and_names_what_is_missing_everywhere(unit, aborted_sweep,
                                                                                        tmp_path, capsys):
    out = tmp_path / "report.pdf"
    code = bench_main(["report", str(aborted_sweep), str(unit["orientation"]),
                       "--calibration", str(unit["calibration"]), "--out", str(out)])
    assert code == ExitCode.INCOMPLETE == 3
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "report.summary.json").read_text())
    assert summary["verdict"] == "INCOMPLETE"
    assert next(r for r in summary["requirements"] if r["name"] == SWEEP)["verdict"] == "INCOMPLETE"
    pdf = flat("".join(page.extract_text() for page in PdfReader(out).pages))
    for item in summary["missing"]:
        assert f"missing: {item}" in printed
        assert flat(item) in pdf
    assert any("+50 degC not reached" in m for m in summary["missing"])
    assert printed.rstrip().splitlines()[-1].startswith("INCOMPLETE: wrote")


# --- recordings cut short or damaged ------------------------------------------------------------

# fraction of the file's bytes kept -> segments then short of their planned data, temperatures not reached
TRUNCATIONS = {
    0.12: ({"ramp_down_-40", "plateau_-40", "ramp_up_+50", "plateau_+50", "return_+20", "plateau_+20"},
           "-40 degC and +50 degC"),
    0.16: ({"ramp_down_-40", "plateau_-40", "ramp_up_+50", "plateau_+50", "return_+20", "plateau_+20"},
           "-40 degC and +50 degC"),
    0.59: ({"ramp_up_+50", "plateau_+50", "return_+20", "plateau_+20"}, "+50 degC"),
    0.86: ({"return_+20", "plateau_+20"}, None),   # 0.78 under contract 1's JSON blocks (ADR 0016)
}


@pytest.mark.parametrize("fraction", TRUNCATIONS)
def test_a_truncated_sweep_recording_is_incomplete_naming_the_short_segments(inputs, unit, tmp_path, fraction):
    cut = damaged_copy(unit["sweep"], tmp_path)
    truncate(cut, fraction)
    content = content_with(inputs, sweep=cut)
    assert read_run(cut).progress.status == "completed"   # the journal is whole: the data is what is short
    assert content.verdict == "INCOMPLETE" and row(content, SWEEP).verdict == "INCOMPLETE"
    segments, unreached = TRUNCATIONS[fraction]
    assert short_segments(content.missing, SWEEP) == segments
    temperature = [m for m in content.missing if "not reached" in m]
    if unreached is None:
        assert temperature == []
    else:
        assert len(temperature) == 1 and f"; {unreached} not reached (within 1 degC)" in temperature[0]


def test_a_corrupt_chunk_in_the_middle_of_the_sweep_makes_it_incomplete(inputs, unit, tmp_path):
    damaged = damaged_copy(unit["sweep"], tmp_path)
    corrupt_middle_chunk(damaged)
    content = content_with(inputs, sweep=damaged)
    assert content.verdict == "INCOMPLETE" and row(content, SWEEP).verdict == "INCOMPLETE"
    # the chunk lies in the ramp to +50 degC: whether the loader stops there or reads past it, that
    # segment loses more than a tenth of its data
    assert "ramp_up_+50" in short_segments(content.missing, SWEEP)


def test_a_4x4_recording_cut_in_its_last_dwells_judges_only_the_dwells_it_holds(inputs, unit, tmp_path):
    cut = damaged_copy(unit["orientation"], tmp_path)
    truncate(cut, 0.9)
    content = content_with(inputs, orientation=cut)
    verdicts = {r.name.split(": ")[1]: r.verdict for r in content.requirements if r.name.startswith(ORIENTATION)}
    assert verdicts == {"N": "PASS", "E": "PASS", "S": "PASS", "W": "PASS", "R0": "PASS", "R90": "PASS",
                        "R180": "INCOMPLETE", "R270": "INCOMPLETE"}
    # what needs every dwell, or the whole run, is not judged on part of it
    assert row(content, "spread of the orientation biases").verdict == "INCOMPLETE"
    assert row(content, "compensated drift over the 4+4 run").verdict == "INCOMPLETE"
    assert content.verdict == "INCOMPLETE"
    assert short_segments(content.missing, ORIENTATION) == {"R180", "R270"}
    budgets = flat(pages_text(content))   # the dwells not recorded leave dashes in their budget columns
    assert flat("Uncertainty budgets") in budgets
    assert not any("not recorded in" in m for m in content.missing)   # said once, by the coverage check


# --- journals that cannot vouch for the data --------------------------------------------------------

def rewrite_journal(folder: Path, change) -> None:
    records = [change(r) for r in read_journal(folder / JOURNAL)]
    (folder / JOURNAL).write_text("".join(json.dumps(r) + "\n" for r in records if r is not None))


def test_a_run_whose_journal_has_no_step_plan_is_incomplete(inputs, unit, tmp_path):
    old = damaged_copy(unit["sweep"], tmp_path)
    rewrite_journal(old, lambda r: {k: v for k, v in r.items() if k != "plan"})
    content = content_with(inputs, sweep=old)
    assert content.verdict == "INCOMPLETE" and row(content, SWEEP).verdict == "INCOMPLETE"
    assert any(m.startswith(f"{SWEEP}: run {old.name}: its journal records no step plan") for m in content.missing)


def test_a_run_without_a_journal_is_incomplete(inputs, unit, tmp_path):
    bare = damaged_copy(unit["sweep"], tmp_path)
    (bare / JOURNAL).unlink()
    content = content_with(inputs, sweep=bare)
    assert row(content, SWEEP).verdict == "INCOMPLETE"
    assert f"{SWEEP}: run {bare.name}: no {JOURNAL}, so whether it completed cannot be established" in content.missing


def test_a_run_killed_before_its_run_end_is_incomplete(inputs, unit, tmp_path):
    killed = damaged_copy(unit["sweep"], tmp_path)
    # killed during the last step (index 6): neither its step_done nor the run_end was written
    last_step_or_end = {("step_done", 6), ("run_end", None)}
    rewrite_journal(killed, lambda r: None if (r["event"], r.get("index")) in last_step_or_end else r)
    content = content_with(inputs, sweep=killed)
    assert row(content, SWEEP).verdict == "INCOMPLETE"
    assert (f"{SWEEP}: run {killed.name} did not complete: its journal has no run_end (the run was killed, "
            "or is still running)") in content.missing
    assert f"{SWEEP}: run {killed.name}: 1 of 7 steps not done: 7 record [plateau_+20]" in content.missing


def test_a_malformed_journal_plan_is_bad_input_naming_the_field(unit, tmp_path):
    odd = damaged_copy(unit["sweep"], tmp_path)
    rewrite_journal(odd, lambda r: {**r, "plan": [*r["plan"][:2], {"index": 2, "kind": "record", "dwell_s": "long"}]}
                    if r["event"] == "run_start" else r)
    with pytest.raises(ReportInputError, match=rf"{odd / JOURNAL}: run_start record: plan\[2\]\.dwell_s: "):
        read_inputs([odd], unit["calibration"])
    assert bench_main(["report", str(odd), "--out", str(tmp_path / "r.pdf")]) == ExitCode.BAD_INPUT


# --- the spec ------------------------------------------------------------------------------------------

def test_the_report_prints_the_coverage_each_requirement_needs(inputs):
    text = flat(pages_text(content_with(inputs)))
    for spec in inputs.unit_type.requirements:
        assert flat(f"- {spec.name}: {spec.coverage.describe()}.") in text
    assert flat("chamber air reaches -40 degC and +50 degC within 1 degC in the judged data") in text
    assert flat("Data coverage: planned against recorded") in text


def test_the_shipped_sweep_requirement_asks_for_the_full_temperature_range():
    sweep = next(s for s in load_unit_types()["RL-16"].requirements if s.scope == "sweep")
    assert sweep.coverage == Coverage(temperature_c=(-40.0, 50.0), temperature_tolerance_c=1.0, min_valid_fraction=0.9)


def test_a_stricter_dwell_fraction_in_the_spec_makes_a_slightly_short_segment_incomplete(inputs, unit, tmp_path):
    # every 4+4 dwell loses its first 5.5 s to the table's settling margin: 99.7 % of 1800 s is valid
    text = Path("config/unit_types.yaml").read_text().replace("min_valid_fraction: 0.9         # of each 30",
                                                                "min_valid_fraction: 0.999       # of each 30")
    (tmp_path / "unit_types.yaml").write_text(text)
    strict = load_unit_types(tmp_path / "unit_types.yaml")["RL-16"]
    content = build_content(replace(inputs, unit_type=strict), operator="", station=None, issued=ISSUED)
    assert {r.verdict for r in content.requirements if r.run == inputs.runs[1].name} == {"INCOMPLETE"}
    assert row(content, SWEEP).verdict == "PASS"


@pytest.mark.parametrize("coverage, field, why", [
    ("{temperature_c: [50, -40]}", "coverage", "temperature_c must be [low, high] with low < high"),
    ("{min_valid_fraction: 1.5}", "coverage.min_valid_fraction", "less than or equal to 1"),
    ("{temperature_sensor: air}", "coverage.temperature_sensor", "Input should be 'chamber_air_c'"),
    ("{min_valid_s: .inf}", "coverage.min_valid_s", "finite number"),
])
def test_a_bad_coverage_in_the_unit_types_file_is_named(tmp_path, coverage, field, why):
    spec = yaml.safe_load(Path("config/unit_types.yaml").read_text())
    spec["RL-16"]["requirements"] = [{"name": "sweep", "metric": "drift_pp", "scope": "sweep", "limit": 0.05,
                                      "coverage": yaml.safe_load(coverage)}]
    path = tmp_path / "unit_types.yaml"
    path.write_text(yaml.safe_dump(spec))
    named = re.escape(f"{path}: RL-16.requirements.0.{field}: ")
    with pytest.raises(UnitTypeError, match=f"{named}.*{re.escape(why)}"):
        load_unit_types(path)


# --- the runner's side: the plan it journals, on real runs of the simulated bench -------------------------

@pytest.fixture(scope="module")
def real_sweep(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("real")
    (folder / "short_sweep.yaml").write_text(SHORT_SWEEP)
    outcome = start_run(load_bench_config(write_bench_config(folder)), folder / "short_sweep.yaml", UNIT,
                        runs_dir=folder / "runs")
    assert outcome.status == "completed", outcome.message
    return outcome.run_dir


def test_the_runner_journals_every_step_with_its_segment_and_planned_good_data(real_sweep):
    start = read_journal(real_sweep / JOURNAL)[0]
    planned = [(p["kind"], p["segment"], p["dwell_s"]) for p in start["plan"]]
    assert planned == [("move", "", None), ("set_temperature", "", None), ("soak", "", None),
                       ("power_gyro", "", None), ("record", "warmup_+20", 180.0), ("set_temperature", "", None),
                       ("soak", "ramp_up_+24", None), ("record", "plateau_+24", 180.0)]
    assert start["steps"] == len(planned)


def test_a_real_completed_run_covers_its_plan_and_temperatures(real_sweep):
    run = read_run(real_sweep)
    short = shortfalls(run_coverage(analysis.analyse_run(run, None, comp.Processing())),
                       Coverage(temperature_c=(20.0, 24.0), temperature_tolerance_c=0.5))
    assert short == []


def test_a_hold_inside_a_record_step_still_gives_the_segment_its_planned_valid_data(tmp_path):
    bench = BenchRun(tmp_path, "procedure: {name: held, version: '0.1'}\nsteps:\n  - power_gyro: {power: on}\n"
                               "  - record: {duration_min: 10, segment: held}\n")
    try:
        bench.during_step(1, bench.fault_until_held("chamber_alarm_code", 5, 0, "chamber_alarm"))
        assert bench.runner.start().status == "completed"
    finally:
        bench.close()
    coverage = run_coverage(analysis.analyse_run(read_run(bench.run_dir), None, comp.Processing()))
    [dwell] = coverage.dwells
    assert dwell.planned_s == 600.0 and dwell.valid_s >= 0.9 * 600.0
    assert shortfalls(coverage, Coverage()) == []
