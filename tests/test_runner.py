"""The runner end to end on the embedded simulated bench: what a technician finds in the run folder
after a run, a hold, an abort, a refused second run and a Ctrl-C."""

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from bench.config import load_bench_config
from bench.engine.lock import BenchLock
from bench.engine.runner import RunOutcome
from bench.engine.start import start_run
from bench.procedure.compile import load_procedure
from bench.recording.doctor import diagnose
from compensation import schema
from tests.conftest import (
    REPO,
    SHORT_SWEEP,
    UNIT,
    bench_cli,
    events,
    journal,
    long_record,
    read_recording,
    run_dirs,
    samples_in,
    write_bench_config,
)
from tests.support.bench_runs import RECORD_STEP, BenchRun, wait_for_step_done

POSITIONS_4X4 = ["N", "E", "S", "W", "R0", "R90", "R180", "R270"]


# --- a completed run ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory) -> tuple[RunOutcome, dict]:
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "short_sweep.yaml").write_text(SHORT_SWEEP)
    outcome = start_run(load_bench_config(write_bench_config(folder)), folder / "short_sweep.yaml", UNIT,
                        runs_dir=folder / "runs")
    return outcome, read_recording(outcome.run_dir / "recording.mcap")


@pytest.fixture(scope="module")
def orientation_run(tmp_path_factory) -> tuple[RunOutcome, dict]:
    """The shipped 4+4 procedure, dwell times cut to 1 %."""
    folder = tmp_path_factory.mktemp("orientation")
    outcome = start_run(load_bench_config(write_bench_config(folder)), REPO / "procedures/orientation_4x4.yaml",
                        UNIT, runs_dir=folder / "runs", duration_scale=0.01)
    return outcome, read_recording(outcome.run_dir / "recording.mcap")


def test_short_sweep_completes_with_exit_code_0(sweep_run):
    outcome, _ = sweep_run
    assert (outcome.status, outcome.exit_code) == ("completed", 0)


def test_run_folder_holds_recording_journal_log_and_copies(sweep_run):
    outcome, _ = sweep_run
    names = {p.name for p in outcome.run_dir.iterdir()}
    assert {"recording.mcap", "journal.jsonl", "run.log", "procedure.yaml", "bench_config.yaml"} <= names
    assert outcome.run_dir.parent.name == UNIT and outcome.run_dir.name.endswith("_short_sweep")


def test_recording_has_a_channel_for_every_schema_topic(sweep_run):
    _, recording = sweep_run
    assert set(recording["messages"]) == set(schema.TOPICS)
    assert all(recording["messages"][topic] for topic in schema.TOPICS
               if topic not in schema.OPTIONAL_TOPICS), "a channel stayed empty"


def test_recording_metadata_names_unit_procedure_bench_software_instruments_and_gyro(sweep_run):
    outcome, recording = sweep_run
    meta = recording["metadata"]
    procedure = load_procedure(outcome.run_dir / "procedure.yaml")
    assert meta[schema.META_UNIT]["serial_cli"] == meta[schema.META_UNIT]["serial_reported"] == UNIT
    assert meta[schema.META_PROCEDURE]["name"] == "short_sweep"
    assert meta[schema.META_PROCEDURE]["sha256"] == procedure.sha256
    assert meta[schema.META_BENCH]["site_latitude_deg"] == "50.45"
    assert meta[schema.META_SOFTWARE]["name"] == "gyrobench" and meta[schema.META_SOFTWARE]["version"]
    assert set(meta[schema.META_INSTRUMENTS]) == {"chamber", "table", "gyro"}
    assert float(meta[schema.META_GYRO]["sample_rate_hz"]) == 2.0


def test_recording_attaches_the_procedure_and_the_bench_config_as_run(sweep_run):
    outcome, recording = sweep_run
    attached = recording["attachments"]
    assert attached["procedure.yaml"] == (outcome.run_dir / "procedure.yaml").read_bytes()
    assert attached["bench_config.yaml"] == (outcome.run_dir / "bench_config.yaml").read_bytes()


def test_every_tagged_step_opens_and_closes_its_segment(sweep_run):
    _, recording = sweep_run
    tagged = ["warmup_+20", "ramp_up_+24", "plateau_+24"]
    assert [e["segment"] for e in events(recording, "segment_start")] == tagged
    assert [e["segment"] for e in events(recording, "segment_end")] == tagged
    for start, end in zip(events(recording, "segment_start"), events(recording, "segment_end"), strict=True):
        assert end["t"] > start["t"]


def test_gyro_samples_cover_the_time_since_switch_on(sweep_run):
    _, recording = sweep_run
    on = next(e for e in events(recording, "step_end") if e["label"].startswith("power_gyro"))
    end = events(recording, "run_end")[0]
    expected = (end["t"] - on["t"]) * 2.0                # 2 samples per bench s
    assert samples_in(recording) >= 0.9 * expected


def test_journal_has_one_step_done_per_step_and_ends_completed(sweep_run):
    outcome, _ = sweep_run
    records = journal(outcome.run_dir)
    assert [r["index"] for r in records if r["event"] == "step_done"] == list(range(8))
    assert records[-1]["event"] == "run_end" and records[-1]["status"] == "completed"


def test_finished_recording_passes_the_doctor(sweep_run):
    outcome, _ = sweep_run
    assert diagnose(outcome.run_dir / "recording.mcap").errors == []


def test_shipped_orientation_4x4_completes(orientation_run):
    outcome, _ = orientation_run
    assert outcome.status == "completed", outcome.message


def test_orientation_4x4_marks_every_move_with_its_position_in_order(orientation_run):
    _, recording = orientation_run
    # The first move puts the table at N before switch-on; then the eight positions of the sequence.
    assert [e["label"] for e in events(recording, "orientation")] == ["N"] + POSITIONS_4X4


def test_orientation_4x4_recording_passes_the_doctor(orientation_run):
    outcome, _ = orientation_run
    assert diagnose(outcome.run_dir / "recording.mcap").errors == []


def test_shipped_thermal_sweep_completes_with_its_plateau_and_ramp_segments(tmp_path):
    # 15 bench hours of ramps: a faster clock and a slower gyro keep it to a few wall seconds.
    outcome = start_run(load_bench_config(write_bench_config(tmp_path, speed=8000, sample_rate_hz=0.5)),
                        REPO / "procedures/thermal_sweep.yaml", UNIT, runs_dir=tmp_path / "runs",
                        duration_scale=0.01)
    assert outcome.status == "completed", outcome.message
    recording = read_recording(outcome.run_dir / "recording.mcap")
    assert [e["segment"] for e in events(recording, "segment_end")] == [
        "warmup_+20", "ramp_down_-40", "plateau_-40", "ramp_up_+50", "plateau_+50", "return_+20", "plateau_+20"]
    air = [m["air_c"] for m in recording["messages"]["/chamber/state"]]
    assert min(air) < -39.5 and max(air) > 49.5


# --- holds -------------------------------------------------------------------------------------

@pytest.fixture
def bench_run(tmp_path):
    runs: list[BenchRun] = []

    def make(procedure_text: str, **kwargs) -> BenchRun:
        runs.append(BenchRun(tmp_path, procedure_text, **kwargs))
        return runs[-1]
    yield make
    for run in runs:
        run.close()


def test_chamber_alarm_during_a_record_step_holds_then_resumes_and_the_run_completes(bench_run):
    run = bench_run(long_record(steps=2, minutes=5))
    run.during_step(RECORD_STEP, run.fault_until_held("chamber_alarm_code", 5, 0, "chamber_alarm"))
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    kinds = [(e["kind"], e["label"]) for e in events(run.recording()) if e["kind"] in ("hold", "resume")]
    assert kinds == [("hold", "chamber_alarm"), ("resume", "chamber_alarm")]


def test_hold_time_does_not_count_toward_the_record_duration(bench_run):
    run = bench_run(long_record(steps=1, minutes=10))
    run.during_step(RECORD_STEP, run.fault_until_held("chamber_alarm_code", 5, 0, "chamber_alarm", min_wall_s=0.3))
    assert run.runner.start().status == "completed"
    recording = run.recording()
    start, end = events(recording, "segment_start")[0], events(recording, "segment_end")[0]
    held = events(recording, "resume")[0]["t"] - events(recording, "hold")[0]["t"]
    assert held > 300                                      # 0.3 wall s at speed 2000, bench s
    assert end["t"] - start["t"] >= 600 + held - 5         # 10 bench min of good data, plus the hold


def test_table_interlock_opening_during_a_record_step_holds_then_resumes(bench_run):
    run = bench_run("""\
procedure: {name: interlock, version: "0.1"}
steps:
  - move: {orientation: E}
  - power_gyro: {power: on}
  - record: {duration_min: 20, segment: at_E}
""")
    run.during_step(2, run.fault_until_held("table_interlock_open", True, False, "table_interlock"))
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    kinds = [(e["kind"], e["label"]) for e in events(run.recording()) if e["kind"] in ("hold", "resume")]
    assert kinds == [("hold", "table_interlock"), ("resume", "table_interlock")]
    table = run.session.table.read_state()
    assert table.interlock_closed
    assert (table.outer_deg, table.inner_deg) == pytest.approx(run.loaded.config.orientations["E"], abs=0.01)


def test_a_hold_that_never_clears_fails_the_run_after_the_hold_timeout(bench_run):
    run = bench_run(long_record(steps=1, minutes=20))
    run.during_step(RECORD_STEP, lambda faults: setattr(faults, "chamber_alarm_code", 5))
    outcome = run.runner.start()
    assert (outcome.status, outcome.exit_code) == ("failed", 1)
    assert "chamber_alarm" in outcome.message


# --- abort and the safe state ------------------------------------------------------------------

def test_abort_leaves_the_table_stopped_and_the_chamber_at_the_safe_set_point(bench_run):
    run = bench_run(long_record(steps=5, minutes=5))
    run.during_step(RECORD_STEP + 1, lambda faults: run.runner.signals.abort.set())
    outcome = run.runner.start()
    assert (outcome.status, outcome.exit_code) == ("aborted", 3)
    table = run.session.table.read_state()
    assert (table.outer_rate_dps, table.inner_rate_dps) == (0.0, 0.0)
    assert run.session.chamber.read_setpoint() == pytest.approx(23.0)   # safe_state of the test bench


def test_abort_closes_the_recording_cleanly_and_the_journal_says_aborted(bench_run):
    run = bench_run(long_record(steps=5, minutes=5))
    run.during_step(RECORD_STEP + 1, lambda faults: run.runner.signals.abort.set())
    run.runner.start()
    assert diagnose(run.run_dir / "recording.mcap").errors == []
    assert [e["label"] for e in events(run.recording(), "abort")][-1] == "safe_state"
    last = journal(run.run_dir)[-1]
    assert (last["event"], last["status"]) == ("run_end", "aborted")


def test_an_unexpected_error_in_a_step_still_leaves_the_bench_safe_and_the_journal_closed(bench_run, monkeypatch):
    from bench.steps import KINDS

    def broken_record(ctx, p):
        raise RuntimeError("a bug in a step handler")
    monkeypatch.setattr(KINDS["record"], "run", broken_record)
    run = bench_run(long_record(steps=2, minutes=5))
    outcome = run.runner.start()
    assert (outcome.status, outcome.exit_code) == ("error", 6)
    assert "RuntimeError: a bug in a step handler" in outcome.message
    assert run.session.chamber.read_setpoint() == pytest.approx(23.0)   # safe_state of the test bench
    assert journal(run.run_dir)[-1]["status"] == "error"
    assert diagnose(run.run_dir / "recording.mcap").errors == []


def test_sigterm_aborts_bench_run_with_exit_code_3_and_a_valid_recording(tmp_path):
    (tmp_path / "long.yaml").write_text(long_record(steps=40, minutes=20))
    child = bench_cli("run", tmp_path / "long.yaml", "--unit", UNIT, "--config", write_bench_config(tmp_path))
    run_dir = wait_for_step_done(tmp_path / "runs", count=3, child=child)
    child.send_signal(signal.SIGTERM)
    output, _ = child.communicate(timeout=30)
    assert child.returncode == 3, output
    assert "run aborted: SIGTERM" in output
    assert diagnose(run_dir / "recording.mcap").errors == []
    assert journal(run_dir)[-1]["status"] == "aborted"


# --- one run per bench -------------------------------------------------------------------------

def test_a_second_run_on_the_same_station_exits_4_naming_the_holder(tmp_path):
    config = write_bench_config(tmp_path)
    (tmp_path / "long.yaml").write_text(long_record(steps=1, minutes=1))
    with BenchLock(load_bench_config(config).config.station) as holder:
        holder.acquire("thermal_sweep for RL16-0007")
        second = bench_cli("run", tmp_path / "long.yaml", "--unit", UNIT, "--config", config)
        output, _ = second.communicate(timeout=30)
    assert second.returncode == 4, output
    assert f"held by pid {os.getpid()} (thermal_sweep for RL16-0007)" in output
    assert not (tmp_path / "runs").exists()                 # the refused run made no folder


def test_the_lock_is_free_again_after_a_run(tmp_path, sweep_run):
    outcome, _ = sweep_run
    station = load_bench_config(outcome.run_dir / "bench_config.yaml").config.station
    with BenchLock(station) as lock:
        lock.acquire("the next run")


# --- Ctrl-C ------------------------------------------------------------------------------------

def test_first_ctrl_c_pauses_and_continue_finishes_the_run(bench_run):
    questions = []
    run = bench_run(long_record(steps=2, minutes=5), ask=lambda q: questions.append(q) or "c")
    run.during_step(RECORD_STEP, lambda faults: run.runner.signals.pause.set())
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    assert len(questions) == 1 and "[c]ontinue or [a]bort" in questions[0]
    assert [e["kind"] for e in events(run.recording()) if e["kind"] in ("pause", "resume")] == ["pause", "resume"]


def test_answering_abort_at_the_pause_prompt_aborts_into_the_safe_state(bench_run):
    run = bench_run(long_record(steps=2, minutes=5), ask=lambda q: "a")
    run.during_step(RECORD_STEP, lambda faults: run.runner.signals.pause.set())
    outcome = run.runner.start()
    assert outcome.status == "aborted"
    assert run.session.chamber.read_setpoint() == pytest.approx(23.0)


def test_ctrl_c_in_an_unattended_run_aborts_without_asking(bench_run):
    def no_operator(question):
        raise AssertionError(f"asked {question!r} in an unattended run")
    run = bench_run(long_record(steps=2, minutes=5), unattended=True, ask=no_operator)
    run.during_step(RECORD_STEP, lambda faults: run.runner.signals.pause.set())
    assert run.runner.start().status == "aborted"


def test_ctrl_c_then_c_on_stdin_continues_bench_run_to_completion(tmp_path):
    (tmp_path / "long.yaml").write_text(long_record(steps=6, minutes=10))
    child = bench_cli("run", tmp_path / "long.yaml", "--unit", UNIT, "--config", write_bench_config(tmp_path),
                      stdin=subprocess.PIPE)
    run_dir = wait_for_step_done(tmp_path / "runs", count=3, child=child)
    child.send_signal(signal.SIGINT)
    output, _ = child.communicate("c\n", timeout=60)
    assert child.returncode == 0, output
    assert "[c]ontinue or [a]bort" in output
    assert journal(run_dir)[-1]["status"] == "completed"


def test_unattended_ctrl_c_aborts_the_run_with_exit_code_3(tmp_path):
    (tmp_path / "long.yaml").write_text(long_record(steps=40, minutes=20))
    send_signal_after_steps(tmp_path / "runs", count=3, signum=signal.SIGINT)
    outcome = start_run(load_bench_config(write_bench_config(tmp_path)), tmp_path / "long.yaml", UNIT,
                        unattended=True, ask=lambda q: pytest.fail(f"asked {q!r} in an unattended run"))
    assert (outcome.status, outcome.exit_code) == ("aborted", 3)
    assert "Ctrl-C" in outcome.message


def send_signal_after_steps(runs: Path, count: int, signum: int) -> None:
    """Signal this process (as a terminal would) once a run under `runs` has `count` completed steps."""
    def watch():
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if any(sum(r["event"] == "step_done" for r in journal(d)) >= count for d in run_dirs(runs)):
                os.kill(os.getpid(), signum)
                return
            time.sleep(0.005)
    threading.Thread(target=watch, daemon=True).start()


def test_a_closed_stdin_at_the_pause_prompt_aborts_into_the_safe_state(bench_run):
    def closed_stdin(question):
        raise EOFError
    run = bench_run(long_record(steps=2, minutes=5), ask=closed_stdin)
    run.during_step(RECORD_STEP, lambda faults: run.runner.signals.pause.set())
    outcome = run.runner.start()
    assert outcome.status == "aborted"
    assert journal(run.run_dir)[-1]["status"] == "aborted"


def test_an_operator_prompt_with_a_closed_stdin_fails_the_run_cleanly(bench_run):
    def closed_stdin(question):
        raise EOFError
    run = bench_run("""\
procedure: {name: prompt, version: "0.1"}
steps:
  - prompt: {message: "Door closed?"}
""", ask=closed_stdin)
    outcome = run.runner.start()
    assert (outcome.status, outcome.exit_code) == ("failed", 1)
    assert diagnose(run.run_dir / "recording.mcap").errors == []


def test_a_run_for_another_unit_than_the_mounted_one_is_refused_and_leaves_no_run_folder(loaded, short_sweep):
    from bench.engine.start import UnitMismatch
    with pytest.raises(UnitMismatch, match="the mounted gyro reports RL16-0042"):
        start_run(loaded, short_sweep, "RL16-0099", runs_dir=short_sweep.parent / "runs")
    assert not (short_sweep.parent / "runs" / "RL16-0099").exists()
