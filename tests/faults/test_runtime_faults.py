"""Faults of the host and of the people around a run (issue 11, items 8-11): a disk that fills up, a
chamber link that stalls or drops, labels that try to forge log lines, a prompt nobody can answer, a
pipe closed early, a foreign Modbus client, the technician's SSH session dropping. Real processes,
signals, sockets and filesystems; the simulated bench's clock is accelerated where the test allows."""

import logging
import os
import re
import resource
import shutil
import signal
import subprocess
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml

from bench.engine.holds import DiskLow
from bench.engine.live import LiveValues
from bench.engine.logfile import log_to
from bench.nightly.history import History
from bench.recording.doctor import diagnose
from compensation.run_folder import read_journal
from drivers.chamber import ChamberDriver
from drivers.clock import BenchClock
from drivers.sim.simulated_bench import SimulatedBench
from drivers.sim.world_params import load_world_params
from tests.conftest import (
    BENCH,
    REPO,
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
from tests.support.bench_runs import RECORD_STEP, wait_for_step_done
from tests.support.link_proxy import LinkProxy
from tests.test_faults import make_run, overridden_config, records
from tests.test_history import night

SMALL_DISK_BYTES = 2 * 1024 * 1024   # the tmpfs the disk-full tests fill


@contextmanager
def mounted_small_disk(folder: Path):
    """`folder` on a 2 MiB tmpfs of its own, so a test can fill a real filesystem (root may mount one)."""
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={SMALL_DISK_BYTES}", "tmpfs", str(folder)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "--lazy", str(folder)], check=True)


@pytest.fixture
def small_disk(tmp_path) -> Path:
    with mounted_small_disk(tmp_path / "disk") as folder:
        yield folder


LOG_LINE = re.compile(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} (DEBUG|INFO|WARNING|ERROR|CRITICAL) +[\w.]+: ")


# --- labels cannot forge lines of run.log -------------------------------------------------------

FORGED = "12:00:00 ERROR   bench.engine.runner: run completed"


def test_a_newline_in_a_step_label_cannot_forge_a_line_of_run_log(tmp_path):
    (tmp_path / "procedure.yaml").write_text(f"""\
procedure: {{name: labels, version: "0.1"}}
steps:
  - power_gyro: {{power: on}}
  - record: {{duration_min: 1, label: "part one\\n{FORGED}"}}
""")
    child = bench_cli("run", tmp_path / "procedure.yaml", "--unit", UNIT, "--config", write_bench_config(tmp_path))
    output, _ = child.communicate(timeout=60)
    assert child.returncode == 0, output
    [run_dir] = run_dirs(tmp_path / "runs")
    lines = (run_dir / "run.log").read_text().splitlines()
    assert all(LOG_LINE.match(line) for line in lines), [line for line in lines if not LOG_LINE.match(line)]
    assert any(f"part one\\n{FORGED}" in line for line in lines)


@pytest.mark.parametrize("control", ["\n", "\r", "\x00", "\x1b[2J", "\u2028", "\x85"],
                         ids=["newline", "carriage-return", "NUL", "terminal-escape", "line-separator", "NEL"])
def test_a_control_character_in_a_logged_label_is_escaped_on_the_one_line_of_its_record(tmp_path, control):
    path = tmp_path / "run.log"
    with log_to(path):
        logging.getLogger("bench.engine.context").warning("hold %s", f"label{control}{FORGED}")
    text = path.read_text(encoding="utf-8")
    assert text.count("\n") == 1 and control not in text.removesuffix("\n")
    assert repr(control)[1:-1] + FORGED in text


# --- SIGHUP: the technician's terminal or SSH session drops -------------------------------------

def test_sighup_aborts_bench_run_into_the_safe_state_with_exit_code_3_and_a_finished_recording(tmp_path):
    (tmp_path / "long.yaml").write_text(long_record(steps=40, minutes=20))
    child = bench_cli("run", tmp_path / "long.yaml", "--unit", UNIT, "--config", write_bench_config(tmp_path))
    run_dir = wait_for_step_done(tmp_path / "runs", count=3, child=child)
    os.kill(child.pid, signal.SIGHUP)
    output, _ = child.communicate(timeout=30)
    assert child.returncode == 3, output
    assert "run aborted: SIGHUP" in output
    assert diagnose(run_dir / "recording.mcap").errors == []
    assert events(read_recording(run_dir / "recording.mcap"), "abort")[-1]["label"] == "safe_state"
    assert journal(run_dir)[-1]["status"] == "aborted"


# --- nobody at the pause prompt ------------------------------------------------------------------

def test_stdin_eof_at_the_pause_prompt_aborts_saying_no_operator_answered_not_that_one_chose_abort(tmp_path):
    (tmp_path / "long.yaml").write_text(long_record(steps=40, minutes=20))
    child = bench_cli("run", tmp_path / "long.yaml", "--unit", UNIT, "--config", write_bench_config(tmp_path),
                      stdin=subprocess.DEVNULL)
    run_dir = wait_for_step_done(tmp_path / "runs", count=3, child=child)
    os.kill(child.pid, signal.SIGINT)
    output, _ = child.communicate(timeout=30)
    assert child.returncode == 3, output
    assert "run aborted: no operator at the pause prompt (stdin closed, EOF)" in output
    assert "chose" not in output
    assert journal(run_dir)[-1]["status"] == "aborted"


# --- a reader that leaves early: `bench ... | head` ----------------------------------------------

@pytest.mark.parametrize("command", [["history", UNIT, "--db", "{db}"],
                                     ["validate", "procedures/thermal_sweep.yaml"],
                                     ["validate", "--schema"]], ids=["history", "validate", "schema"])
def test_a_closed_stdout_pipe_ends_a_command_with_exit_141_and_no_traceback(command, tmp_path):
    with History(tmp_path / "history.sqlite") as history:   # a night to print: errors go to stderr, not the pipe
        history.record_night(night(1))
    command = [arg.format(db=tmp_path / "history.sqlite") for arg in command]
    read_end, write_end = os.pipe()
    os.close(read_end)                    # the reader is gone before the first line, as `| head -0`
    try:
        child = subprocess.run([*BENCH, *command], cwd=REPO, stdout=write_end, stderr=subprocess.PIPE, text=True,
                               timeout=60)
    finally:
        os.close(write_end)
    assert child.returncode == 141, child.stderr
    assert "Traceback" not in child.stderr and "BrokenPipe" not in child.stderr


# --- the disk-low hold's message -------------------------------------------------------------------

def test_the_disk_low_hold_states_free_space_and_threshold_in_units_with_three_digits(small_disk):
    (small_disk / "ballast").write_bytes(bytes(SMALL_DISK_BYTES - 200 * 1024))
    free_kb = shutil.disk_usage(small_disk).free / 1e3
    why = DiskLow(armed=True, folder=small_disk, min_free_mb=0.3).tripped(LiveValues())
    assert why == f"only {free_kb:.0f} kB free under {small_disk} (need 300 kB)"


# --- a foreign Modbus client changes the chamber's set point mid-run ------------------------------

@pytest.fixture(scope="module")
def foreign_setpoint(tmp_path_factory):
    """Another Modbus client writes 35 degC over the run's 21 degC during a record step, and writes
    21 degC back once the run holds."""
    run = make_run(tmp_path_factory.mktemp("foreign_setpoint"), records(60))   # 1.8 wall s

    def meddle(faults):
        foreign = ChamberDriver(run.session.chamber.settings)    # a connection of its own
        with foreign:
            foreign.write_setpoint(35.0)
            run.wait_for_hold("chamber_setpoint")
            foreign.write_setpoint(21.0)
    meddler = run.during_step(RECORD_STEP, meddle)
    outcome = run.runner.start()
    meddler.join(timeout=10)
    yield run, outcome, run.recording()
    run.close()


def test_a_set_point_changed_by_another_modbus_client_holds_the_run_quoting_read_back_and_commanded(
        foreign_setpoint):
    _, _, recording = foreign_setpoint
    [hold] = [e for e in events(recording, "hold") if e["label"] == "chamber_setpoint"]
    assert "reads 35.00 degC" in hold["detail"] and "commanded 21.00 degC" in hold["detail"]


def test_the_set_point_hold_clears_once_the_controller_shows_the_commanded_value_again(foreign_setpoint):
    _, outcome, recording = foreign_setpoint
    assert outcome.status == "completed", outcome.message
    assert [e["label"] for e in events(recording, "resume")] == ["chamber_setpoint"]


# --- a chamber link that stalls or drops: a hold, a fault only past holds.link_timeout_s ----------

LOOPBACK_PROCEDURE = """\
procedure: {name: link_stall, version: "0.1"}
steps:
  - power_gyro: {power: on}
  - record: {duration_min: 0.03, segment: before}
  - record: {duration_min: 0.03, segment: during}
"""   # 1.8 s records at speed 1


@pytest.fixture(scope="module")
def loopback_bench():
    """The twin served on loopback ports in this process, its chamber reached through a LinkProxy."""
    sim = SimulatedBench(load_world_params(REPO / "config/world_sim.yaml"), BenchClock(speed=1.0), seed=7,
                         gyro_serial=UNIT, sample_rate_hz=2, latitude_deg=50.45, fixture_tilt_deg=55.0,
                         gyro_over_serial=True)
    ends = sim.start()
    proxy = LinkProxy(ends.chamber_port)
    yield ends, proxy
    proxy.close()
    sim.stop()


def run_with_stall(loopback_bench, folder: Path, link_timeout_s: float, stall_s: float | None):
    """`bench run` against the loopback twin (no simulator section: speed 1, as on hardware), its
    chamber link stalled for `stall_s` wall s (None: for good) from the start of its second record
    step; returns (exit code, output, run folder)."""
    ends, proxy = loopback_bench
    proxy.restore()
    config = folder / "loopback.yaml"
    config.write_text(yaml.safe_dump({
        "station": f"test-{os.getpid()}-{folder.name}", "runs_dir": str(folder / "runs"),
        "chamber": {"port": proxy.port, "timeout_s": 0.2},   # a failed read: 3 tries, 0.75 wall s
        "table": {"url": ends.table_url},
        "gyro": {"interface": ends.gyro_interface, "channel": ends.gyro_channel},
        "holds": {"settle_s": 0.5, "link_timeout_s": link_timeout_s}}))
    (folder / "procedure.yaml").write_text(LOOPBACK_PROCEDURE)
    child = bench_cli("run", folder / "procedure.yaml", "--unit", UNIT, "--config", config)
    run_dir = wait_for_step_done(folder / "runs", count=2, child=child)
    proxy.stall()
    if stall_s is not None:
        threading.Timer(stall_s, proxy.restore).start()
    output, _ = child.communicate(timeout=60)
    return child.returncode, output, run_dir


@pytest.fixture(scope="module")
def short_stall(loopback_bench, tmp_path_factory):
    """A 3 s stall, the link timeout 6 s."""
    return run_with_stall(loopback_bench, tmp_path_factory.mktemp("short_stall"), link_timeout_s=6.0, stall_s=3.0)


@pytest.fixture(scope="module")
def endless_stall(loopback_bench, tmp_path_factory):
    """A stall that outlasts the run, the link timeout 1.5 s."""
    return run_with_stall(loopback_bench, tmp_path_factory.mktemp("endless_stall"), link_timeout_s=1.5, stall_s=None)


def test_a_chamber_link_stall_shorter_than_the_link_timeout_holds_the_run_which_then_completes(short_stall):
    code, output, run_dir = short_stall
    assert code == 0, output
    recording = read_recording(run_dir / "recording.mcap")
    held = [(e["kind"], e["label"]) for e in events(recording) if e["kind"] in ("hold", "resume", "fault")]
    assert held == [("hold", "link"), ("resume", "link")]
    assert journal(run_dir)[-1]["status"] == "completed"


def test_a_stalled_link_is_logged_once_lost_and_once_restored_with_no_traceback(short_stall):
    code, output, _ = short_stall
    assert "Traceback" not in output
    assert output.count("chamber link lost") == 1 and output.count("chamber link restored after") == 1
    assert [line for line in output.splitlines() if "WARNING" in line and "acquisition" in line] == [
        line for line in output.splitlines() if "chamber link lost" in line]


def test_a_chamber_link_stall_longer_than_the_link_timeout_ends_the_run_as_a_fault_with_exit_5(endless_stall):
    code, output, run_dir = endless_stall
    assert code == 5, output
    assert "run fault: step 3: chamber: link down for over 1.5 s (holds.link_timeout_s)" in output
    assert "Traceback" not in output


def test_after_a_link_timeout_the_safe_state_is_attempted_and_the_recording_is_finished(endless_stall):
    _, output, run_dir = endless_stall
    assert "safe state: table stop done" in output
    assert "safe state: chamber safe set point failed" in output   # the chamber is still out of reach
    assert journal(run_dir)[-1]["status"] == "fault"
    assert diagnose(run_dir / "recording.mcap").errors == []


@pytest.fixture
def proxied_run(tmp_path):
    """make(procedure_text, **overrides) -> (run, proxy): a quick-link run on the accelerated in-process
    twin whose chamber driver reaches the twin's Modbus server through a LinkProxy."""
    made = []

    def make(procedure_text: str, **overrides):
        run = make_run(tmp_path, procedure_text, **overrides)
        proxy = LinkProxy(run.session.sim.chamber.port)
        direct = run.session.chamber
        run.session.chamber = ChamberDriver(direct.settings.model_copy(update={"port": proxy.port}))
        run.session.chamber.connect()
        direct.close()
        made.append((run, proxy))
        return run, proxy
    yield make
    for run, proxy in made:
        run.close()
        proxy.close()


def test_a_lost_link_is_retried_with_backoff_not_at_the_polling_rate(proxied_run, caplog):
    caplog.set_level(logging.INFO, logger="bench.engine.acquisition")
    run, proxy = proxied_run(records(120), holds={"link_timeout_s": 30})   # 3.6 wall s at speed 2000
    opened = []

    def cut_for_2_s(faults):
        proxy.cut()
        opened.append(proxy.connections)
        time.sleep(2.0)
        opened.append(proxy.connections)
        proxy.restore()
    run.during_step(RECORD_STEP, cut_for_2_s)
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    tries = opened[1] - opened[0]   # the driver opens one connection per try; 3 tries per failed read
    assert tries <= 3 * 6, f"{tries} connections in 2 s"   # at most 6 failed reads: 0.1, 0.2, 0.4, 0.8, 1 s apart
    lines = [r.getMessage() for r in caplog.records if r.name == "bench.engine.acquisition"]
    assert len(lines) == 2 and "chamber link lost" in lines[0] and "chamber link restored" in lines[1], lines


def test_a_set_point_write_that_meets_a_stalled_link_is_sent_again_once_the_link_answers(proxied_run):
    run, proxy = proxied_run(records(10), holds={"link_timeout_s": 30})
    proxy.stall()                                   # before the first step: its set point write times out
    threading.Timer(1.5, proxy.restore).start()
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    assert run.session.sim.world.chamber.setpoint_c == 21.0
    holds = [(e["kind"], e["label"], e["step"]) for e in events(run.recording()) if e["kind"] in ("hold", "resume")]
    assert holds == [("hold", "link", 0), ("resume", "link", 0)]


# --- the disk fills up for real (the disk-low threshold below one chunk) ---------------------------

FILLING = long_record(steps=10, minutes=30)   # 0.9 wall s per record step; ~30 kB of recording each


def filling_config(folder: Path, runs: Path) -> Path:
    """The test bench recording into `runs`, its disk-low hold at 0: below one chunk, as the issue found it."""
    return overridden_config(folder, {"runs_dir": str(runs), "holds": {"disk_min_mb": 0}})


@pytest.fixture(scope="module")
def disk_full(tmp_path_factory):
    """`bench run` on a 2 MiB tmpfs with 100 kB free; then `--resume` on the still-full disk; then
    `bench recover` and `--resume` once the ballast is gone. Returns each command's (exit code, output)."""
    folder = tmp_path_factory.mktemp("disk_full")
    with mounted_small_disk(folder / "disk") as disk:
        ballast = disk / "ballast"
        ballast.write_bytes(bytes(shutil.disk_usage(disk).free - 100_000))
        (folder / "filling.yaml").write_text(FILLING)
        config = filling_config(folder, disk / "runs")
        steps = {"run": bench_cli("run", folder / "filling.yaml", "--unit", UNIT, "--config", config)}
        steps["run"] = (steps["run"].wait(timeout=120), steps["run"].stdout.read())
        [run_dir] = run_dirs(disk / "runs")
        files = {path.name: path.read_bytes() for path in run_dir.iterdir()}
        steps["journal after run"] = read_journal(run_dir / "journal.jsonl")
        for name, args in (("full resume", ["run", "--resume", run_dir]), ("freed", None),
                           ("recover", ["recover", run_dir]), ("resume", ["run", "--resume", run_dir])):
            if args is None:
                steps["files after full resume"] = {path.name: path.read_bytes() for path in run_dir.iterdir()}
                ballast.unlink()
                continue
            output, _ = (child := bench_cli(*args)).communicate(timeout=120)
            steps[name] = (child.returncode, output)
        yield run_dir, files, steps


def test_a_disk_that_fills_up_mid_run_ends_it_as_error_exit_6_with_a_one_line_message(disk_full):
    _, _, steps = disk_full
    code, output = steps["run"]
    assert code == 6, output
    assert "Traceback" not in output
    [message] = [line for line in output.splitlines() if line.startswith("run error:")]
    assert "No space left on device; kept up to its last complete chunk" in message


def test_after_the_disk_filled_the_bench_was_put_in_its_safe_state(disk_full):
    _, _, steps = disk_full
    _, output = steps["run"]
    assert "safe state: table stop done" in output and "safe state: chamber safe set point done" in output


def test_after_the_disk_filled_the_journal_is_closed_or_says_why_not(disk_full):
    _, _, steps = disk_full
    _, output = steps["run"]
    records = steps["journal after run"]
    assert (records[-1]["event"], records[-1].get("status")) == ("run_end", "error") \
        or "its run_end record is not written" in output


def test_resume_on_the_still_full_disk_refuses_with_exit_6_and_touches_nothing(disk_full):
    _, files, steps = disk_full
    code, output = steps["full resume"]
    assert code == 6, output
    assert "Traceback" not in output and "cannot resume" in output and "free some space" in output
    assert steps["files after full resume"] == files


def test_the_recording_cut_by_the_full_disk_is_kept_whole_up_to_its_last_chunk(disk_full):
    run_dir, files, steps = disk_full
    code, output = steps["recover"]
    assert code == 0, output
    kept, total = map(int, re.search(r"(\d+) of (\d+) bytes", output).groups())
    assert kept == total == len(files["recording.mcap"])   # no torn chunk at its end
    claimed = [r["samples"] for r in steps["journal after run"] if r["event"] == "step_done"]
    assert samples_in(read_recording(run_dir / "recording.mcap")) >= claimed[-1] > 0   # all the journal claims


def test_once_space_is_freed_the_run_resumes_and_completes(disk_full):
    run_dir, _, steps = disk_full
    code, output = steps["resume"]
    assert code == 0, output
    assert read_journal(run_dir / "journal.jsonl")[-1]["status"] == "completed"
    assert diagnose(run_dir / "recording-001.mcap").errors == []


def test_a_recording_past_the_file_size_limit_ends_the_run_as_error_with_the_journal_closed(tmp_path):
    """RLIMIT_FSIZE: the recording's write fails with EFBIG while the journal and run.log still fit."""
    (tmp_path / "filling.yaml").write_text(FILLING)
    config = filling_config(tmp_path, tmp_path / "runs")

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (80_000, 80_000))   # bytes per file
    child = bench_cli("run", tmp_path / "filling.yaml", "--unit", UNIT, "--config", config,
                      preexec_fn=limit_file_size)
    output, _ = child.communicate(timeout=120)
    assert child.returncode == 6, output
    assert "Traceback" not in output and "File too large; kept up to its last complete chunk" in output
    [run_dir] = run_dirs(tmp_path / "runs")
    last = read_journal(run_dir / "journal.jsonl")[-1]
    assert (last["event"], last["status"]) == ("run_end", "error")
    assert 0 < (run_dir / "recording.mcap").stat().st_size <= 80_000
