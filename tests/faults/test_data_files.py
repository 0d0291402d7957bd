"""Bad data files: CSV cells, calibration files and damaged recordings (issue 11, items 6, 7, 11).

Each input is a real file on disk and every command runs as the CLI runs it, in its own process
where the exit code and stderr matter: a bad file ends with exit 2 and a message naming the file,
the place and what was expected, never a traceback.
"""

import contextlib
import hashlib
import io
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import compensation as comp

REPO = Path(__file__).resolve().parents[2]
HEADER = "time_s,rate_dph,t1_c,t2_c,housing_c\n"


def bench(*args: object, cwd: Path = REPO) -> subprocess.CompletedProcess:
    """`bench ARGS...` in its own process, as a technician runs it."""
    return subprocess.run([sys.executable, "-m", "bench.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def csv_file(folder: Path, cell: str, row: int = 3, column: str = "t1_c") -> Path:
    """A canonical CSV of 5 rows whose `column` holds `cell` on file line `row`."""
    names = HEADER.strip().split(",")
    lines = [HEADER]
    for line in range(2, 7):
        values = {"time_s": str(line - 1), "rate_dph": "15.0", "t1_c": "20.0", "t2_c": "19.5", "housing_c": "21"}
        if line == row:
            values[column] = cell
        lines.append(",".join(values[n] for n in names) + "\n")
    path = folder / "bench_b.csv"
    path.write_text("".join(lines))
    return path


# --- CSV cells --------------------------------------------------------------------------------

@pytest.mark.parametrize("cell", ["inf", "-inf", "Infinity", "+INF", "1e999", "-1e400"])
def test_an_infinite_csv_cell_is_refused_naming_file_row_and_column(tmp_path, cell):
    path = csv_file(tmp_path, cell, row=4, column="t2_c")
    with pytest.raises(comp.LoadError) as refused:
        comp.load(path)
    text = str(refused.value)
    assert str(path) in text and "row 4" in text and "'t2_c'" in text and "finite" in text


@pytest.mark.parametrize("cell", ["nan", "NaN"])
def test_a_nan_csv_cell_is_reported_like_an_empty_one(tmp_path, cell):
    path = csv_file(tmp_path, cell, row=5, column="housing_c")
    with pytest.warns(comp.LoadWarning, match=r"column 'housing_c': 1 empty or NaN cell\(s\), first at row 5"):
        frame = comp.load(path)
    assert frame["housing_c"].isna().sum() == 1


def test_bench_fit_on_an_infinite_csv_cell_exits_2_naming_the_place(tmp_path):
    path = csv_file(tmp_path, "inf", row=3, column="rate_dph")
    done = bench("fit", path, "--out", tmp_path / "c.json")
    assert done.returncode == 2
    assert f"{path}, row 3, column 'rate_dph': 'inf' is not a finite number" in done.stdout + done.stderr
    assert "Traceback" not in done.stderr + done.stdout


# --- calibration files ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> dict[str, Path]:
    """A calibration written by `bench fit` (its own process) on a model (4) run, and data to apply it to."""
    from compensation.synthetic import model4_run
    folder = tmp_path_factory.mktemp("fitted")
    model4_run(seed=5, duration_s=20000.0).to_csv(folder / "sweep.csv", index=False)
    model4_run(seed=6, duration_s=8000.0).to_csv(folder / "check.csv", index=False)
    done = bench("fit", folder / "sweep.csv", "--model", "4", "--out", folder / "calibration.json")
    assert done.returncode == 0, done.stdout + done.stderr
    return {"calibration": folder / "calibration.json", "data": folder / "check.csv"}


def edited(fitted: dict[str, Path], folder: Path, edit) -> Path:
    """A copy of the fitted calibration changed by `edit(record)` (which may return raw text instead)."""
    record = json.loads(fitted["calibration"].read_text())
    text = edit(record)
    path = folder / "calibration.json"
    path.write_text(text if isinstance(text, str) else json.dumps(record, indent=2))   # NaN, Infinity as JSON5 tokens
    return path


def apply_cli(calibration: Path, data: Path, out: Path, capsys) -> tuple[int, str]:
    """`bench apply` as the CLI parses it, in this process: exit code and stderr."""
    from bench.cli import main
    code = main(["apply", str(calibration), str(data), "--out", str(out)])
    return code, capsys.readouterr().err


def _set(path: str, value):
    def edit(record: dict) -> None:
        *parents, leaf = path.split(".")
        node = record
        for key in parents:
            node = node[int(key)] if isinstance(node, list) else node[key]
        node[leaf] = value
    return edit


def _drop(path: str):
    def edit(record: dict) -> None:
        *parents, leaf = path.split(".")
        node = record
        for key in parents:
            node = node[key]
        del node[leaf]
    return edit


BAD_FIELDS = {   # case -> (edit, field named in the message, what the message says was expected)
    "nan coefficient": (_set("coefficients.K1.value", math.nan), "coefficients.K1.value", "finite number"),
    "infinite coefficient": (_set("coefficients.K2.value", math.inf), "coefficients.K2.value", "finite number"),
    "coefficient beyond float range": (
        lambda r: json.dumps(r).replace(f'"value": {json.dumps(r["coefficients"]["K3"]["value"])}',
                                        '"value": 1e999', 1), "coefficients.K3.value", "finite number"),
    "coefficient as text": (_set("coefficients.K4.value", "0.004"), "coefficients.K4.value", "valid number"),
    "nan standard error": (_set("coefficients.K5.stderr", math.nan), "coefficients.K5.stderr", "finite number"),
    "negative standard error": (_set("coefficients.K0.stderr", -1.0), "coefficients.K0.stderr",
                                "greater than or equal to 0"),
    "tau zero": (_set("warmup.tau_s", 0.0), "warmup.tau_s", "greater than 0"),
    "tau negative": (_set("warmup.tau_s", -1800.0), "warmup.tau_s", "greater than 0"),
    "tau infinite": (_set("warmup.tau_s", math.inf), "warmup.tau_s", "finite number"),
    "unknown warm-up form": (_set("warmup.form", "quadratic"), "warmup.form", "'exponential' or 'logarithmic'"),
    "no warm-up for model 4": (_set("warmup", None), "warmup", "needs its F(t) form and tau_s"),
    "format version 3": (_set("format_version", 3), "format_version", "expected 2"),
    "format version 1": (_set("format_version", 1), "format_version", "expected 2"),
    "format version as text": (_set("format_version", "2"), "format_version", "expected 2"),
    "unknown model": (_set("model", "5"), "model", "'1', '3' or '4'"),
    "missing coefficient": (_drop("coefficients.K4"), "coefficients.K4", "needs it"),
    "extra coefficient": (_set("coefficients.K9", {"value": 1.0, "stderr": 0.1, "unit": "deg/h", "regressor": "x"}),
                          "coefficients.K9", "not a coefficient of model (4)"),
    "wrong coefficient unit": (_set("coefficients.K1.unit", "deg/h"), "coefficients.K1", "expected unit 'deg/h/degC'"),
    "zero cutoff period": (_set("processing.lowpass.cutoff_period_s", 0.0), "processing.lowpass.cutoff_period_s",
                           "greater than 0"),
    "unknown sensor": (_set("processing.model1_sensor", "t9_c"), "processing.model1_sensor",
                       "expected t1_c, t2_c, housing_c or logger.<channel>, got 't9_c'"),
    "unknown omega0 method": (_set("processing.omega0", "magic"), "processing.omega0", "'given' or 'segment'"),
    "negative sample count": (_set("fit_quality.n_samples", -1), "fit_quality.n_samples", "greater than or equal to 0"),
    "bad input hash": (_set("inputs.0.sha256", "xyz"), "inputs.0.sha256", "should match pattern"),
    "no integrity": (_drop("integrity"), "integrity", "Field required"),
    "unknown field": (_set("comment", "checked by hand"), "comment", "Extra inputs are not permitted"),
}


@pytest.mark.parametrize("case", BAD_FIELDS)
def test_a_calibration_field_out_of_its_format_is_refused_by_apply_with_exit_2(fitted, tmp_path, capsys, case):
    edit, field, expected = BAD_FIELDS[case]
    path = edited(fitted, tmp_path, edit)
    code, err = apply_cli(path, fitted["data"], tmp_path / "out.csv", capsys)
    assert code == 2
    assert str(path) in err and f"'{field}'" in err and expected in err
    assert not (tmp_path / "out.csv").exists()


EDITS = {   # a well-formed file whose content no longer matches its integrity hash
    "coefficient scaled by 1 %": lambda r: r["coefficients"]["K1"].update(
        value=r["coefficients"]["K1"]["value"] * 1.01),
    "coefficient zeroed": _set("coefficients.K5.value", 0.0),
    "tau changed": _set("warmup.tau_s", 1000.0),
    "warm-up form swapped": lambda r: r["warmup"].update(
        form="logarithmic" if r["warmup"]["form"] == "exponential" else "exponential"),
    "cutoff period changed": _set("processing.lowpass.cutoff_period_s", 900.0),
    "creation date changed": _set("created_utc", "2020-01-01T00:00:00+00:00"),
    "hash replaced": _set("integrity.sha256", "0" * 64),
}


@pytest.mark.parametrize("case", EDITS)
def test_an_edited_calibration_is_refused_saying_which_hash_differs(fitted, tmp_path, capsys, case):
    path = edited(fitted, tmp_path, EDITS[case])
    code, err = apply_cli(path, fitted["data"], tmp_path / "out.csv", capsys)
    stored = json.loads(path.read_text())["integrity"]["sha256"]
    assert code == 2
    assert f"{path}: edited after `bench fit` wrote it: field 'integrity.sha256' says {stored}" in err
    assert not (tmp_path / "out.csv").exists()


UNREADABLE = {   # raw file content -> what the message says
    "truncated JSON": (lambda r: json.dumps(r)[:500], "not valid JSON"),
    "not UTF-8": (lambda r: "\udcff", "not UTF-8"),
    "a list": (lambda r: "[1, 2]", "expected a JSON object"),
    "duplicate key": (lambda r: json.dumps(r).replace('"model": "4"', '"model": "4", "model": "1"', 1),
                      "'model' appear twice"),
    "empty file": (lambda r: "", "not valid JSON"),
}


@pytest.mark.parametrize("case", UNREADABLE)
def test_an_unreadable_calibration_file_is_refused_naming_it(fitted, tmp_path, capsys, case):
    make, expected = UNREADABLE[case]
    path = tmp_path / "calibration.json"
    path.write_bytes(make(json.loads(fitted["calibration"].read_text())).encode("utf-8", "surrogateescape"))
    code, err = apply_cli(path, fitted["data"], tmp_path / "out.csv", capsys)
    assert code == 2 and str(path) in err and expected in err


def test_the_integrity_hash_is_the_sha256_of_the_canonical_content_as_the_readme_says(fitted):
    record = json.loads(fitted["calibration"].read_text())
    seal = record.pop("integrity")
    canonical = json.dumps(record, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    assert seal["algorithm"] == "sha256"
    assert seal["sha256"] == hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def test_an_untouched_calibration_applies(fitted, tmp_path, capsys):
    code, err = apply_cli(fitted["calibration"], fitted["data"], tmp_path / "out.csv", capsys)
    assert code == 0, err
    assert (tmp_path / "out.csv").exists()


def test_bench_apply_and_report_refuse_an_edited_calibration_with_exit_2_and_no_traceback(fitted, tmp_path):
    from tests.support.recorded_runs import write_sweep
    path = edited(fitted, tmp_path, _set("coefficients.K1.value", math.nan))
    applied = bench("apply", path, fitted["data"], "--out", tmp_path / "out.csv")
    assert applied.returncode == 2 and "'coefficients.K1.value'" in applied.stderr
    sweep = write_sweep(tmp_path / "runs", hours=1.0)
    reported = bench("report", sweep, "--calibration", path, "--out", tmp_path / "report.pdf")
    assert reported.returncode == 2 and "'coefficients.K1.value'" in reported.stdout + reported.stderr
    for done in (applied, reported):
        assert "Traceback" not in done.stdout + done.stderr
    assert not (tmp_path / "report.pdf").exists()


# --- damaged and cut recordings ----------------------------------------------------------------

FLIPS = 40          # bit flips spread over a finished recording
CUTS = 40           # cut points spread over it (a kill -9 at any moment)
SMALL_CHUNKS = 16 * 1024   # recorder chunk size, bytes: about 50 chunks in the 2 h sweep


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> dict:
    """A finished 2 h sweep run folder written by the real recorder in small chunks, its chunks as
    mcap's own stream reader sees them, and a calibration fitted on it."""
    from tests.support.recorded_runs import write_calibration_from, write_sweep
    root = tmp_path_factory.mktemp("sweep")
    run = write_sweep(root / "runs", hours=2.0, chunk_size=SMALL_CHUNKS)
    return {"run": run, "data": (run / "recording.mcap").read_bytes(), "chunks": chunks_of(run / "recording.mcap"),
            "calibration": write_calibration_from(run, root / "calibration.json")}


def chunks_of(path: Path) -> list[tuple[int, int, list]]:
    """(first byte, end byte, messages as (topic, log time, data)) of every chunk, by mcap's reader."""
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk
    with open(path, "rb") as f:
        topics = {c.id: c.topic for c in make_reader(f).get_summary().channels.values()}
        f.seek(0)
        chunks, start = [], 8
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                chunks.append((start, f.tell(), [(topics[m.channel_id], m.log_time, m.data)
                                                 for m in breakup_chunk(record) if hasattr(m, "log_time")]))
            start = f.tell()
    return chunks


def flip_offsets(size: int) -> list[tuple[int, int]]:
    """(byte offset, bit) pairs spread evenly over the file, bits from a fixed seed."""
    bits = np.random.default_rng(11).integers(0, 8, FLIPS)
    return [(int(o), int(b)) for o, b in zip(np.linspace(0, size - 1, FLIPS).astype(int), bits, strict=True)]


def flipped(sweep: dict, folder: Path, case: int) -> Path:
    """A copy of the sweep run folder whose recording has one bit flipped; case indexes flip_offsets."""
    offset, bit = flip_offsets(len(sweep["data"]))[case]
    run = folder / sweep["run"].name
    shutil.copytree(sweep["run"], run)
    data = bytearray(sweep["data"])
    data[offset] ^= 1 << bit
    (run / "recording.mcap").write_bytes(bytes(data))
    return run


def read_back(path: Path, topics: set[str] | None = None):
    """Messages as (topic, log time, data), metadata and the reader (its damage, its cut)."""
    from mcap.records import Message, Metadata

    from compensation.recording_reader import RecordingReader
    with RecordingReader(path) as reader:
        messages, metadata = [], {}
        for record in reader.records(topics):
            if isinstance(record, Message):
                messages.append((reader.channels[record.channel_id].topic, record.log_time, record.data))
            elif isinstance(record, Metadata):
                metadata[record.name] = record.metadata
    return messages, metadata, reader


def cli(*argv: object) -> tuple[int, str]:
    """A `bench` command in this process (an exception escaping it fails the test): exit code, output."""
    from bench.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue() + err.getvalue()


@pytest.mark.parametrize("case", range(FLIPS))
def test_a_bit_flip_is_reported_with_the_span_holding_it_or_is_harmless(sweep, tmp_path, case):
    offset, _ = flip_offsets(len(sweep["data"]))[case]
    messages, metadata, reader = read_back(flipped(sweep, tmp_path, case) / "recording.mcap")
    _, original_metadata, _ = read_back(sweep["run"] / "recording.mcap")
    if reader.damage:
        assert any(d.first_byte <= offset < d.end_byte for d in reader.damage), [d.describe() for d in reader.damage]
    else:
        assert messages == [m for _, _, ms in sweep["chunks"] for m in ms] and metadata == original_metadata


def reading_findings(reader) -> tuple:
    return reader.damage, reader.cut, reader.unattributed, reader.named_by_contract, reader.channels


@pytest.mark.parametrize("case", range(FLIPS + CUTS))
def test_reading_some_topics_gives_their_messages_and_the_same_findings(sweep, tmp_path, case):
    run = flipped(sweep, tmp_path, case) if case < FLIPS else cut_copy(sweep, tmp_path, case - FLIPS)[0]
    wanted = {"/gyro/samples", "/gyro/temperature", "/bench/events"}
    messages, metadata, reader = read_back(run / "recording.mcap")
    some, some_metadata, some_reader = read_back(run / "recording.mcap", wanted)
    assert some == [m for m in messages if m[0] in wanted] and some_metadata == metadata
    assert reading_findings(some_reader) == reading_findings(reader)


@pytest.mark.parametrize("case", range(FLIPS))
def test_no_bit_flip_loses_a_message_of_another_chunk(sweep, tmp_path, case):
    messages, _, reader = read_back(flipped(sweep, tmp_path, case) / "recording.mcap")
    lost = [d for d in reader.damage if d.lost == "messages"]
    intact = [(a, b, ms) for a, b, ms in sweep["chunks"] if not any(d.first_byte < b and a < d.end_byte for d in lost)]
    assert len(intact) >= len(sweep["chunks"]) - 1
    read = set(messages)
    assert [m for _, _, ms in intact for m in ms if m not in read] == []


@pytest.mark.parametrize("case", range(FLIPS))
def test_fit_inspect_and_recover_of_a_flipped_recording_end_with_a_clear_status(sweep, tmp_path, case):
    run = flipped(sweep, tmp_path, case)
    recording = run / "recording.mcap"
    messages, _, reader = read_back(recording)
    fitted, fit_text = cli("fit", run, "--model", "1", "--out", tmp_path / "c.json")
    assert fitted == 0 or (fitted == 2 and str(recording) in fit_text and "bytes" in fit_text), fit_text
    inspected, inspect_text = cli("inspect", recording)
    assert inspected == (2 if reader.damage else 0), inspect_text
    assert all(d.describe() in inspect_text for d in reader.damage)
    recovered, recover_text = cli("recover", run)
    if not reader.metadata_trusted:
        assert recovered == 2 and "cannot be repaired" in recover_text
    else:
        assert recovered == 0, recover_text
        assert read_back(recording)[0] == messages   # the rewrite keeps every message that was readable


@pytest.mark.parametrize("case", range(0, FLIPS, 8))
def test_report_of_a_flipped_recording_ends_with_a_verdict_or_bad_input(sweep, tmp_path, case):
    run = flipped(sweep, tmp_path, case)
    code, text = cli("report", run, "--calibration", sweep["calibration"], "--out", tmp_path / "report.pdf")
    assert code in (0, 1, 2, 3), text


def cut_points(size: int) -> list[int]:
    return [int(c) for c in np.linspace(64, size - 1, CUTS).astype(int)]


def cut_copy(sweep: dict, folder: Path, case: int) -> tuple[Path, int]:
    cut = cut_points(len(sweep["data"]))[case]
    run = folder / sweep["run"].name
    shutil.copytree(sweep["run"], run)
    (run / "recording.mcap").write_bytes(sweep["data"][:cut])
    return run, cut


@pytest.mark.parametrize("case", range(CUTS))
def test_recover_of_a_cut_recording_keeps_every_whole_chunk_before_the_cut(sweep, tmp_path, case):
    from bench.recording.recovery import recover
    run, cut = cut_copy(sweep, tmp_path, case)
    recover(run / "recording.mcap")
    whole = [m for _, end, ms in sweep["chunks"] if end <= cut for m in ms]
    assert read_back(run / "recording.mcap")[0] == whole


@pytest.mark.parametrize("case", range(CUTS))
def test_fit_and_inspect_of_a_cut_recording_end_with_a_clear_status(sweep, tmp_path, case):
    run, _ = cut_copy(sweep, tmp_path, case)
    fitted, fit_text = cli("fit", run, "--model", "1", "--out", tmp_path / "c.json")
    assert fitted in (0, 2), fit_text
    inspected, inspect_text = cli("inspect", run / "recording.mcap")
    assert inspected == 2 and "unfinished" in inspect_text


def corrupted_chunk(sweep: dict, folder: Path, index: int, keep_summary: bool = True) -> tuple[Path, tuple]:
    """A copy of the sweep run folder whose chunk `index` has a byte of its compressed data changed
    (without the summary and footer, as a crash leaves it, when not `keep_summary`)."""
    first, end, messages = sweep["chunks"][index]
    run = folder / sweep["run"].name
    shutil.copytree(sweep["run"], run)
    data = bytearray(sweep["data"])
    data[(first + end) // 2] ^= 0x5A
    if not keep_summary:
        data = data[:sweep["chunks"][-1][1]]
    (run / "recording.mcap").write_bytes(bytes(data))
    return run, (first, end, messages)


def test_load_reads_past_a_corrupt_chunk_and_names_its_span(sweep, tmp_path):
    middle = len(sweep["chunks"]) // 2
    run, (first, end, _) = corrupted_chunk(sweep, tmp_path, middle)
    whole = comp.load(sweep["run"])
    with pytest.warns(comp.LoadWarning, match=rf"bytes {first}\.\.{end} .*chunk"):
        frame = comp.load(run)
    assert frame["time_s"].max() == whole["time_s"].max()      # the data after the bad chunk is there
    assert len(frame) >= 0.9 * len(whole)
    assert [(s["first_byte"], s["end_byte"]) for s in frame.attrs["lost_spans"]] == [(first, end)]


def test_a_corrupt_first_chunk_hides_no_channel_of_the_rest(sweep, tmp_path):
    run, _ = corrupted_chunk(sweep, tmp_path, 0)   # the chunk that defines the schemas and channels
    expected = [m for _, _, ms in sweep["chunks"][1:] for m in ms]
    assert read_back(run / "recording.mcap")[0] == expected
    with pytest.warns(comp.LoadWarning, match="damaged span"):
        assert len(comp.load(run)) > 0


def test_a_corrupt_first_chunk_of_an_unfinished_recording_hides_no_channel_of_the_rest(sweep, tmp_path):
    run, _ = corrupted_chunk(sweep, tmp_path, 0, keep_summary=False)   # no summary repeats the channels
    expected = [m for _, _, ms in sweep["chunks"][1:] for m in ms]
    messages, _, reader = read_back(run / "recording.mcap")
    assert messages == expected and reader.unattributed == 0


def test_the_recorder_numbers_its_channels_as_the_recording_contract_says(sweep):
    from mcap.reader import make_reader

    from compensation.schema import CHANNEL_IDS
    with open(sweep["run"] / "recording.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert {c.topic: c.id for c in summary.channels.values()} == CHANNEL_IDS
    assert {c.topic: c.schema_id for c in summary.channels.values()} == CHANNEL_IDS


def test_a_damaged_unfinished_recording_is_read_past_its_bad_chunk(sweep, tmp_path):
    middle = len(sweep["chunks"]) // 2
    run, _ = corrupted_chunk(sweep, tmp_path, middle, keep_summary=False)
    expected = [m for i, (_, _, ms) in enumerate(sweep["chunks"]) if i != middle for m in ms]
    messages, _, reader = read_back(run / "recording.mcap")
    assert messages == expected and len(reader.lost_messages) == 1


def test_bench_recover_rewrites_a_damaged_recording_keeping_every_good_chunk(sweep, tmp_path):
    from mcap.reader import make_reader
    run, (first, end, lost) = corrupted_chunk(sweep, tmp_path, 3)
    done = bench("recover", run)
    assert done.returncode == 0, done.stderr
    assert "recovered" in done.stdout and f"lost bytes {first}..{end}" in done.stdout
    assert (run / "recording.mcap.damaged").read_bytes() != sweep["data"]
    with open(run / "recording.mcap", "rb") as f:   # valid for mcap's own seeking reader again
        kept = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert kept == [m for _, _, ms in sweep["chunks"] for m in ms if m not in lost]


def test_a_recovered_recording_still_names_the_span_it_lost(sweep, tmp_path):
    from bench.recording.recovery import recover
    run, (first, end, _) = corrupted_chunk(sweep, tmp_path, 3)
    recover(run / "recording.mcap")
    frame = comp.load(run)
    assert [(s["first_byte"], s["end_byte"]) for s in frame.attrs["lost_spans"]] == [(first, end)]


def test_bench_inspect_of_a_damaged_recording_shows_the_lost_span_and_exits_2(sweep, tmp_path):
    run, (first, end, _) = corrupted_chunk(sweep, tmp_path, 0)
    done = bench("inspect", run / "recording.mcap", "--check")
    assert done.returncode == 2
    assert f"bytes {first}..{end}" in done.stdout and "lost: the messages of bench time" in done.stdout
    assert "damaged" in done.stderr and "Traceback" not in done.stdout + done.stderr


def test_bench_inspect_shows_lost_and_corrupt_gyro_frame_counts(tmp_path):
    from bench.recording.recorder import Recorder
    from tests.support.recordings import METADATA, T0_S, feed, synthetic_pulses
    path = tmp_path / "recording.mcap"
    with Recorder(path, metadata=METADATA, attachments=[], start_s=T0_S) as recorder:
        pulses = synthetic_pulses(1.0)
        feed(recorder, pulses[:1000])
        feed(recorder, pulses[1000:], first=1007, lost=7)    # 7 frames missing before sample 1007
        recorder.message("/gyro/health", T0_S + 1.0, {"frames": 1993, "lost": 7, "corrupt": 2, "status": 0})
    code, text = cli("inspect", path)
    assert code == 0
    assert "gyro frames lost 7 (gaps before sample blocks)" in text
    assert "last health report: 1993 frames, 7 lost, 2 corrupt" in text


def test_a_changed_metadata_value_is_refused_naming_the_bytes(sweep, tmp_path):
    run = tmp_path / sweep["run"].name
    shutil.copytree(sweep["run"], run)
    data = bytearray(sweep["data"])
    at = data.index(b'pulse_weight_arcsec\x03\x00\x00\x001.0') + len(b"pulse_weight_arcsec") + 4
    data[at] ^= 0x02        # "1.0" arcsec per pulse becomes "3.0": every rate x3, were it believed
    (run / "recording.mcap").write_bytes(bytes(data))
    with pytest.raises(comp.LoadError, match=r"bytes 8\.\.\d+ .*data section fails its CRC.*cannot be trusted"):
        comp.load(run)
    code, text = cli("recover", run)
    assert code == 2 and "cannot be repaired" in text
