"""Reliability on the simulated bench under injected instrument faults: what a technician finds after
a run whose chamber link dropped, whose table answered an error, whose gyro lost frames or fell
silent, or whose disk filled up (DESIGN.md, reliability expectations)."""

import os
import re
import time
from itertools import pairwise
from pathlib import Path

import pytest
import yaml

import compensation as comp
from bench.recording.doctor import diagnose
from drivers.clock import BenchClock
from drivers.sim.simulated_bench import SimulatedBench
from drivers.sim.world_params import load_world_params
from tests.conftest import (
    REPO,
    UNIT,
    bench_cli,
    events,
    journal,
    samples_in,
    write_bench_config,
)
from tests.support.bench_runs import (
    RECORD_STEP,
    BenchRun,
    fault_for,
    wait_for_step_done,
)

# Short link timeouts on the test bench, so a lost reply costs a fifth of a wall second, not one.
QUICK_LINKS = {"chamber": {"timeout_s": 0.2}, "gyro": {"silent_after_s": 0.3}}   # wall s
PERSISTENT_AFTER_S = 0.5   # wall s a link may stay down before the run ends as a fault (120 on the shipped bench)


def overridden_config(folder: Path, overrides: dict) -> Path:
    """The test bench config with some fields overridden (key -> value, or section -> fields)."""
    config = write_bench_config(folder)
    data = yaml.safe_load(config.read_text())
    for key, value in overrides.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    config.write_text(yaml.safe_dump(data))
    return config


def make_run(folder: Path, procedure_text: str, **overrides) -> BenchRun:
    return BenchRun(folder, procedure_text, config=overridden_config(folder, {**QUICK_LINKS, **overrides}))


@pytest.fixture
def faulty_run(tmp_path):
    """make(procedure_text, **overrides) -> a run on the quick-link test bench, closed after the test."""
    runs: list[BenchRun] = []

    def make(procedure_text: str, **overrides) -> BenchRun:
        runs.append(make_run(tmp_path, procedure_text, **overrides))
        return runs[-1]
    yield make
    for run in runs:
        run.close()


def records(*minutes: float) -> str:
    """Set point, switch-on, then one tagged record step per duration (bench min): steps 2, 3, ..."""
    steps = "".join(f"  - record: {{duration_min: {m}, segment: part_{i}}}\n" for i, m in enumerate(minutes, 1))
    return f"""\
procedure: {{name: records, version: "0.1"}}
steps:
  - set_temperature: {{setpoint_c: 21, ramp_c_per_min: 3}}
  - power_gyro: {{power: on}}
{steps}"""


def fault_now(name: str, value):
    """An action that sets a fault and leaves it set."""
    return lambda faults: setattr(faults, name, value)


def chamber_polls_after(recording: dict, t: float) -> int:
    return sum(m["t"] > t for m in recording["messages"]["/chamber/state"])


def lost_in(recording: dict) -> int:
    return sum(block["lost"] for block in recording["messages"]["/gyro/samples"])


# --- transient chamber link faults: retried, the run completes -----------------------------------

def test_a_few_dropped_modbus_replies_are_retried_and_the_run_completes_intact(faulty_run):
    run = faulty_run(records(10, 10))
    run.during_step(RECORD_STEP, fault_now("modbus_drop_next", 2))
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    assert run.session.sim.faults.modbus_drop_next == 0        # both requests went unanswered
    recording = run.recording()
    assert events(recording, "fault") == []
    assert lost_in(recording) == 0
    assert diagnose(run.run_dir / "recording.mcap").errors == []


def test_modbus_replies_late_beyond_the_timeout_for_a_moment_do_not_end_the_run(faulty_run, caplog):
    run = faulty_run(records(45))                               # 1.35 wall s
    cleared_at = []

    def late_replies(faults):
        fault_for("modbus_delay_s", 0.3, 0.0, wall_s=0.8)(faults)   # 0.3 wall s: beyond the 0.2 s timeout
        cleared_at.append(run.session.clock.now())
    run.during_step(RECORD_STEP, late_replies)
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    recording = run.recording()
    assert events(recording, "fault") == []
    assert "chamber link lost" in caplog.text                  # the late replies were noticed
    assert chamber_polls_after(recording, cleared_at[0]) > 0
    assert lost_in(recording) == 0
    assert diagnose(run.run_dir / "recording.mcap").errors == []


# --- persistent chamber link loss: fault, safe state, everything recorded so far kept ---------------

@pytest.fixture(scope="module")
def chamber_lost(tmp_path_factory):
    """A run whose chamber stops answering for good during its second record step."""
    run = make_run(tmp_path_factory.mktemp("chamber_lost"), records(10, 60, 60),   # 0.3, 1.8, 1.8 wall s
                   chamber={"timeout_s": 0.1}, holds={"link_timeout_s": PERSISTENT_AFTER_S})
    run.during_step(RECORD_STEP + 1, fault_now("modbus_drop_next", 10**9))
    outcome = run.runner.start()
    yield run, outcome
    run.close()


def test_a_chamber_that_stops_answering_ends_the_run_with_status_fault_and_exit_code_5(chamber_lost):
    _, outcome = chamber_lost
    assert (outcome.status, outcome.exit_code) == ("fault", 5), outcome.message
    assert "chamber" in outcome.message


def test_after_a_chamber_link_loss_the_table_is_stopped(chamber_lost):
    run, _ = chamber_lost
    table = run.session.table.read_state()
    assert (table.outer_rate_dps, table.inner_rate_dps) == (0.0, 0.0)


def test_a_chamber_link_loss_is_recorded_as_a_fault_then_run_end_in_a_valid_recording(chamber_lost):
    run, _ = chamber_lost
    recording = run.recording()
    kinds = [e["kind"] for e in events(recording)]
    assert "fault" in kinds and kinds[-1] == "run_end"
    assert events(recording, "run_end")[0]["label"] == "fault"
    assert diagnose(run.run_dir / "recording.mcap").errors == []
    last = journal(run.run_dir)[-1]
    assert (last["event"], last["status"]) == ("run_end", "fault")


def test_every_sample_recorded_before_a_chamber_link_loss_is_kept(chamber_lost):
    run, _ = chamber_lost
    done = [r for r in journal(run.run_dir) if r["event"] == "step_done"]
    assert [r["index"] for r in done] == list(range(RECORD_STEP + 1))
    assert samples_in(run.recording()) >= done[-1]["samples"] > 0


def test_bench_run_exits_5_when_the_chamber_server_goes_away(tmp_path):
    """`bench run` against instruments on loopback ports (no simulator section: speed 1), as on hardware;
    the chamber's server is stopped after switch-on: the run holds on the link, which stays down longer
    than the config's link timeout (1 s)."""
    sim = SimulatedBench(load_world_params(REPO / "config/world_sim.yaml"), BenchClock(speed=1.0), seed=7,
                         gyro_serial=UNIT, sample_rate_hz=2, latitude_deg=50.45, fixture_tilt_deg=55.0,
                         gyro_over_serial=True)
    ends = sim.start()
    try:
        config = tmp_path / "loopback.yaml"
        config.write_text(yaml.safe_dump({
            "station": f"test-{os.getpid()}-{tmp_path.name}", "runs_dir": str(tmp_path / "runs"),
            "chamber": {"port": ends.chamber_port, "timeout_s": 0.2}, "holds": {"link_timeout_s": 1.0},
            "table": {"url": ends.table_url},
            "gyro": {"interface": ends.gyro_interface, "channel": ends.gyro_channel}}))
        (tmp_path / "procedure.yaml").write_text("""\
procedure: {name: chamber_goes, version: "0.1"}
steps:
  - power_gyro: {power: on}
  - record: {duration_min: 1, segment: before}
  - set_temperature: {setpoint_c: 21, ramp_c_per_min: 3}
  - record: {duration_min: 1, segment: after}
""")
        child = bench_cli("run", tmp_path / "procedure.yaml", "--unit", UNIT, "--config", config,
                          "--duration-scale", "0.01")            # 0.6 s records
        run_dir = wait_for_step_done(tmp_path / "runs", count=1, child=child)
        sim.chamber.stop()
        output, _ = child.communicate(timeout=30)
    finally:
        sim.stop()
    assert child.returncode == 5, output
    assert re.search(r"run fault: step [23]: chamber: link down for over 1 s", output), output
    assert journal(run_dir)[-1]["status"] == "fault"
    assert diagnose(run_dir / "recording.mcap").errors == []


def test_the_recording_does_not_claim_a_safe_chamber_set_point_it_could_not_send(chamber_lost):
    run, _ = chamber_lost
    safe_state = [e for e in events(run.recording(), "abort") if e["label"] == "safe_state"][-1]
    assert "chamber safe set point failed" in safe_state["detail"]
    assert "table stop failed" not in safe_state["detail"]


# --- a table error reply during a move ---------------------------------------------------------------

MOVES = """\
procedure: {name: moves, version: "0.1"}
steps:
  - power_gyro: {power: on}
  - move: {orientation: N}
  - record: {duration_min: 5, segment: at_N}
  - move: {orientation: E}
  - record: {duration_min: 5, segment: at_E}
"""


@pytest.fixture(scope="module")
def table_refused(tmp_path_factory):
    """A run whose table answers the first command of the second move with an error. The bench is
    polled only once, at the start, so that command is surely the move's (not a poll's)."""
    run = make_run(tmp_path_factory.mktemp("table_refused"), MOVES, poll_interval_s=1e9)
    run.during_step(3, fault_now("table_error_next", "Execution error; amplifier fault"), after_wall_s=0)
    outcome = run.runner.start()
    yield run, outcome
    run.close()


def test_a_table_error_reply_during_a_move_ends_the_run_as_an_instrument_fault(table_refused):
    # The controller said no: not a step that failed its own job (exit 1) but an instrument that
    # reports a fault, so the bench goes to its safe state and the run ends with exit code 5.
    _, outcome = table_refused
    assert (outcome.status, outcome.exit_code) == ("fault", 5), outcome.message
    assert "amplifier fault" in outcome.message and "step 4" in outcome.message


def test_after_a_table_error_the_table_is_stopped_and_the_chamber_at_its_safe_set_point(table_refused):
    run, _ = table_refused
    table = run.session.table.read_state()
    assert (table.outer_rate_dps, table.inner_rate_dps) == (0.0, 0.0)
    assert run.session.chamber.read_setpoint() == pytest.approx(23.0)


def test_after_a_table_error_the_recording_is_valid_and_keeps_the_first_orientation(table_refused):
    run, _ = table_refused
    recording = run.recording()
    assert [e["label"] for e in events(recording, "orientation")] == ["N"]
    assert [e["segment"] for e in events(recording, "segment_end")] == ["at_N"]
    assert diagnose(run.run_dir / "recording.mcap").errors == []
    assert journal(run.run_dir)[-1]["status"] == "fault"


# --- lost and corrupt gyro frames ----------------------------------------------------------------

@pytest.fixture(scope="module")
def frames_lost(tmp_path_factory):
    """A record step during which 5 gyro frames are lost and 3 arrive corrupt (2 samples/bench s)."""
    run = make_run(tmp_path_factory.mktemp("frames_lost"), records(10))

    def lose_then_corrupt(faults):
        faults.gyro_drop_next = 5
        time.sleep(0.1)
        faults.gyro_corrupt_next = 3
    run.during_step(RECORD_STEP, lose_then_corrupt)
    outcome = run.runner.start()
    yield run, outcome, run.recording()
    run.close()


def test_lost_and_corrupt_gyro_frames_do_not_stop_the_run(frames_lost):
    _, outcome, _ = frames_lost
    assert outcome.status == "completed", outcome.message


def test_gyro_health_counts_the_lost_and_the_corrupt_frames(frames_lost):
    _, _, recording = frames_lost
    last = recording["messages"]["/gyro/health"][-1]
    assert (last["lost"], last["corrupt"]) == (5, 3)


def test_sample_blocks_split_at_each_gap_and_carry_its_lost_count(frames_lost):
    _, _, recording = frames_lost
    blocks = recording["messages"]["/gyro/samples"]
    assert sorted(b["lost"] for b in blocks if b["lost"]) == [3, 5]
    for before, after in pairwise(blocks):
        jump = (after["counter"] - before["counter"] - len(before["pulses"])) % 65536
        assert jump == after["lost"], "a block's counter must jump by the samples lost before it"


def test_loading_a_run_with_lost_frames_warns_about_them(frames_lost):
    run, _, _ = frames_lost
    with pytest.warns(comp.LoadWarning, match="8 gyro frame"):
        comp.load(run.run_dir)


# --- gyro silent ---------------------------------------------------------------------------------

def test_a_gyro_that_falls_silent_holds_the_run_which_resumes_when_frames_return(faulty_run):
    run = faulty_run(records(120))                              # 3.6 wall s
    # Silent until the run holds on it: a gyro reader behind the twin (a loaded machine) goes on
    # reading queued frames for a while, so a silence of fixed length could end before it is noticed.
    silencer = run.during_step(RECORD_STEP, run.fault_until_held("gyro_silent", True, False, "gyro_silent"))
    outcome = run.runner.start()
    silencer.join(timeout=10)
    assert outcome.status == "completed", outcome.message
    holds = [(e["kind"], e["label"]) for e in events(run.recording()) if e["kind"] in ("hold", "resume")]
    assert holds == [("hold", "gyro_silent"), ("resume", "gyro_silent")]


# --- disk low ------------------------------------------------------------------------------------

def test_too_little_free_disk_holds_the_run_and_fails_it_naming_the_disk_after_the_hold_timeout(faulty_run):
    run = faulty_run(records(10), holds={"disk_min_mb": 1e12, "timeout_min": 1})   # 1 EB; 1 bench min
    outcome = run.runner.start()
    assert (outcome.status, outcome.exit_code) == ("failed", 1)
    assert outcome.message.startswith("step 1: hold disk") and " free under " in outcome.message
    assert [e["label"] for e in events(run.recording(), "hold")] == ["disk"]
