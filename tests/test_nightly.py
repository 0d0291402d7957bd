"""`bench nightly` on the simulated bench, accelerated: verdicts, calibration promotion, lock, resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.cli import main as cli_main
from bench.config import load_bench_config
from bench.engine.journal import Journal
from bench.engine.lock import BenchLock
from bench.exit_codes import ExitCode
from bench.nightly.config import load_nightly_config
from bench.nightly.history import History
from bench.nightly.job import run_nightly
from bench.nightly.status import morning_summary

REPO = Path(__file__).resolve().parent.parent

# A nightly cut to about 50 min of bench time (about 1.5 s wall at speed 2000): warm-up, a small
# sweep, the 4+4 orientations with short dwells.
SHORT_NIGHTLY = """\
procedure: {name: nightly, version: "1.0-test", unit_type: RL-16, acceptance: [warmup, sweep, orientation]}
steps:
  - move: {orientation: N}
  - prompt: {message: "Unit mounted?", unattended: continue}
  - power_gyro: {power: on}
  - record: {duration_min: 10, segment: warmup_+20}
  - set_temperature: {setpoint_c: 10, ramp_c_per_min: 3}
  - soak: {tolerance_c: 1.0, hold_min: 1, timeout_min: 30, segment: ramp_down_+10}
  - set_temperature: {setpoint_c: 30, ramp_c_per_min: 3}
  - soak: {tolerance_c: 1.0, hold_min: 1, timeout_min: 30, segment: ramp_up_+30}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 3}
  - loop:
      over: {position: [N, E, S, W, R0, R90, R180, R270]}
      steps:
        - move: {orientation: "${position}"}
        - record: {duration_min: 2, segment: "${position}"}
"""

# Just enough to fit on: the nightly that ends early in the fault tests.
TINY_NIGHTLY = """\
procedure: {name: nightly, version: "1.0-tiny", unit_type: RL-16, acceptance: [warmup]}
steps:
  - power_gyro: {power: on}
  - record: {duration_min: 30, segment: warmup_+20}
"""

UNIT_TYPES = """\
RL-16:
  spec_version: "0.1"
  measurand:
    signal: rate - Omega_0 - B_TC
    omega0: table_geometry
    lowpass: {kind: butterworth_zero_phase, order: 2, cutoff_period_s: 1800, edges: line_reflection}
    stability_window_s: 100
    exclude_segments: [warmup_+20]
    # 2 min dwells cannot check the setup: tolerances no setup fails
    self_check: {azimuth_deg: 180, tilt_deg: 90, roll_spread_dph: 1e9, drift_dph: 1e9}
  decision_rule: {rule: simple, stated_risk: "none stated: the job's paths are tested here"}
  requirements:
    - {name: compensated drift over the sweep, metric: drift_pp, scope: sweep, limit: LIMIT}
    - name: compensated bias in each orientation
      metric: level
      scope: orientation
      segments: [N, E, S, W, R0, R90, R180, R270]
      limit: LIMIT
"""
# deg/h. The shortened runs cannot show the paper's 0.05 deg/h (see test_strict_limit...); a limit no
# data fails tests the PASS path of the job itself.
LOOSE_LIMIT_DPH = 1e9
STRICT_LIMIT_DPH = 1e-9

PREVIOUS_CALIBRATION = b'{"model": "4", "note": "the calibration in force before tonight"}\n'


def make_bench(root: Path, *, procedure: str = SHORT_NIGHTLY, limit: float = LOOSE_LIMIT_DPH,
               world: str = "{}\n", unit: str | None = "RL16-0042", rule: str = "simple") -> Path:
    """A fast simulated bench (speed 2000, gyro at 2 samples/s) and its nightly config; returns the latter."""
    root.mkdir(parents=True, exist_ok=True)
    bench = (REPO / "config" / "bench.yaml").read_text()
    bench = bench.replace("station: sim-bench-1", f"station: test-nightly-{os.getpid()}-{root.name}")
    bench = bench.replace("speed: 1000", "speed: 2000").replace("sample_rate_hz: 10", "sample_rate_hz: 2")
    bench = bench.replace("world: world_sim.yaml", "world: world.yaml")
    (root / "bench.yaml").write_text(bench)
    (root / "world.yaml").write_text(world)
    spec = UNIT_TYPES.replace("LIMIT", repr(limit)).replace("rule: simple", f"rule: {rule}")
    (root / "unit_types.yaml").write_text(spec)
    (root / "nightly_procedure.yaml").write_text(procedure)
    (root / "nightly.yaml").write_text(
        f"bench_config: bench.yaml\nunit: {unit or ''}\ncalibration: [nightly_procedure.yaml]\n"
        "verification: [nightly_procedure.yaml]\n"
        "results_dir: results\nruns_dir: runs\nhistory: {database: results/history.sqlite}\n")
    return root / "nightly.yaml"


def current_calibration(root: Path) -> Path:
    return root / "results" / "RL16-0042" / "calibration.json"


def with_previous_calibration(root: Path) -> Path:
    path = current_calibration(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(PREVIOUS_CALIBRATION)
    return path


def status(root: Path) -> dict:
    return json.loads((root / "results" / "status.json").read_text())


def nights(root: Path):
    with History(root / "results" / "history.sqlite") as h:
        return h.nights("RL16-0042")


def bench_nightly(config: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bench.cli", "nightly", "--config", str(config)],
                            cwd=config.parent, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def wait_for(predicate, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def passed_night(tmp_path_factory):
    """One full night on the simulated bench that passes (loose limits), for the unit the gyro reports."""
    root = tmp_path_factory.mktemp("pass")
    outcome = run_nightly(load_nightly_config(make_bench(root, unit=None)))
    return root, outcome


def test_a_full_night_ends_pass_with_report_calibration_and_history(passed_night):
    root, outcome = passed_night
    assert (outcome.verdict, outcome.exit_code) == ("PASS", ExitCode.OK), outcome.message
    assert (outcome.night_dir / "report.pdf").read_bytes().startswith(b"%PDF")
    [night] = nights(root)
    assert night.verdict == "PASS" and night.report_id and night.calibration.promoted
    assert {c.name for c in night.calibration.coefficients} >= {"K1", "K2", "K3", "K4", "K5"}
    assert [r.status for r in night.runs] == ["completed", "completed"]   # calibration, then verification


def test_a_conditional_night_keeps_the_current_calibration_until_a_person_signs(tmp_path):
    """Guarded acceptance with the limit inside the measured values' U, whatever the short night measures:
    the table's azimuth known to +-90 deg only (U of an orientation's bias: several deg/h, from the Earth
    rate's horizontal 9.6 deg/h) and a 5 deg/h limit, far above any value (none FAILs) and within their U."""
    root = tmp_path / "conditional"
    previous = with_previous_calibration(root)
    config = make_bench(root, unit=None, limit=5.0, rule="guarded")
    bench = root / "bench.yaml"
    bench.write_text(bench.read_text().replace("table_azimuth_u_deg: 0.02", "table_azimuth_u_deg: 90"))
    outcome = run_nightly(load_nightly_config(config))
    assert outcome.verdict in ("CONDITIONAL PASS", "CONDITIONAL FAIL"), status(root)["report"]["requirements"]
    assert outcome.exit_code == ExitCode.INCOMPLETE
    assert "bench sign" in outcome.message
    assert previous.read_bytes() == PREVIOUS_CALIBRATION
    assert not nights(root)[0].calibration.promoted


def test_a_passed_night_promotes_its_calibration_as_the_units_current_one(passed_night):
    root, outcome = passed_night
    candidate = outcome.night_dir / "calibration.json"
    assert current_calibration(root).read_bytes() == candidate.read_bytes()
    assert json.loads(candidate.read_text())["model"] == "4"


def test_the_status_file_and_morning_summary_tell_the_verdict_and_where_things_are(passed_night):
    root, outcome = passed_night
    s = status(root)
    assert (s["state"], s["verdict"], s["exit_code"], s["unit"]) == ("done", "PASS", 0, "RL16-0042")
    summary = (root / "results" / "morning-summary.txt").read_text()
    assert summary.startswith("gyrobench nightly: PASS (exit code 0)")
    assert str(current_calibration(root)) in summary and s["report"]["path"] in summary


def test_a_night_failing_its_limits_keeps_the_previous_calibration(tmp_path):
    root = tmp_path / "fail"
    config = make_bench(root, limit=STRICT_LIMIT_DPH)
    previous = with_previous_calibration(root)
    outcome = run_nightly(load_nightly_config(config))
    assert (outcome.verdict, outcome.exit_code) == ("FAIL", ExitCode.FAIL), outcome.message
    assert previous.read_bytes() == PREVIOUS_CALIBRATION
    assert (outcome.night_dir / "calibration.json").exists()   # the candidate, beside, not promoted
    [night] = nights(root)
    assert night.verdict == "FAIL" and not night.calibration.promoted


def test_a_chamber_that_cannot_cool_ends_incomplete_with_the_previous_calibration_intact(tmp_path):
    root = tmp_path / "weak"
    # injected fault: the compressor manages 0.05 degC/min, so the soak at +10 degC times out
    config = make_bench(root, world="chamber: {max_ramp_c_per_min: 0.05}\n")
    previous = with_previous_calibration(root)
    outcome = run_nightly(load_nightly_config(config))
    assert (outcome.verdict, outcome.exit_code) == ("INCOMPLETE", ExitCode.INCOMPLETE)
    assert "run nightly failed" in outcome.message
    assert previous.read_bytes() == PREVIOUS_CALIBRATION
    assert not (outcome.night_dir / "calibration.json").exists()
    assert [n.verdict for n in nights(root)] == ["INCOMPLETE"]


def test_a_failure_while_reporting_ends_error_never_pass(tmp_path, monkeypatch):
    root = tmp_path / "error"
    config = make_bench(root, procedure=TINY_NIGHTLY)

    def broken_report(*args, **kwargs):   # injected: a broken limits file is refused before the night starts
        raise OSError("cannot write the report")
    monkeypatch.setattr("reports.acceptance.write_report", broken_report)
    previous = with_previous_calibration(root)
    outcome = run_nightly(load_nightly_config(config))
    assert (outcome.verdict, outcome.exit_code) == ("ERROR", ExitCode.ERROR)
    assert outcome.message.startswith(("report:", "fit:"))
    assert previous.read_bytes() == PREVIOUS_CALIBRATION
    assert [n.verdict for n in nights(root)] == ["ERROR"]
    assert status(root)["verdict"] == "ERROR"


def test_a_bad_procedure_file_is_bad_input_before_the_bench_is_touched(tmp_path):
    root = tmp_path / "bad"
    config = make_bench(root, procedure="procedure: {name: nightly}\nsteps: []\n")
    outcome = run_nightly(load_nightly_config(config))
    assert outcome.exit_code == ExitCode.BAD_INPUT
    assert "nightly_procedure.yaml" in outcome.message
    assert not (root / "runs").exists()


def test_a_bad_input_does_not_wipe_the_status_of_a_night_waiting_to_be_resumed(tmp_path):
    root = tmp_path / "keep"
    config = make_bench(root, procedure="procedure: {name: nightly}\nsteps: []\n")
    loaded = load_nightly_config(config)
    loaded.results_dir.mkdir(parents=True, exist_ok=True)
    waiting = '{"state": "interrupted", "phase": "runs", "night_dir": "x"}\n'
    (loaded.results_dir / "status.json").write_text(waiting)
    outcome = run_nightly(loaded)
    assert outcome.exit_code == ExitCode.BAD_INPUT
    assert (loaded.results_dir / "status.json").read_text() == waiting


def test_a_second_nightly_is_refused_at_once_while_the_bench_is_held(tmp_path, capsys):
    root = tmp_path / "busy"
    config = make_bench(root)
    station = load_bench_config(root / "bench.yaml").config.station
    with BenchLock(station) as first:
        first.acquire("nightly, status of the first night")
        code = cli_main(["nightly", "--config", str(config)])
    assert code == ExitCode.BUSY
    assert f"bench {station} is busy: held by pid {os.getpid()} (nightly" in capsys.readouterr().err
    assert not (root / "runs").exists() and not (root / "results" / "status.json").exists()


def test_a_night_killed_mid_run_is_resumed_by_the_next_invocation(tmp_path):
    root = tmp_path / "crash"
    config = make_bench(root)
    first = bench_nightly(config)

    def recording_started() -> bool:
        journals = list((root / "runs").glob("RL16-0042/*/journal.jsonl"))
        return bool(journals) and len(journals[0].read_text().splitlines()) >= 12   # into the 4+4 loop

    try:
        wait_for(recording_started)
    finally:
        first.send_signal(signal.SIGKILL)   # a power cut, as far as the bench's files can tell
        first.communicate()
    [run_dir] = (root / "runs" / "RL16-0042").iterdir()
    assert Journal(run_dir / "journal.jsonl").read().end is None

    outcome = run_nightly(load_nightly_config(config))
    assert outcome.verdict == "PASS", outcome.message
    assert status(root)["resumes"] == 1
    assert Journal(run_dir / "journal.jsonl").read().resumes == 1
    [night] = nights(root)
    assert [r.run_dir for r in night.runs][0] == str(run_dir)   # the calibration run, resumed; then verification
    assert len(night.runs) == 2


def test_the_morning_summary_of_a_night_that_never_started_says_why():
    text = morning_summary({"verdict": "ERROR", "exit_code": 2, "message": "bench.yaml:3: speed: bad"})
    assert text == "gyrobench nightly: ERROR (exit code 2)\n  bench.yaml:3: speed: bad\n"



NOISE_RUN = """\
procedure: {name: noise_dwell, version: "0.1", unit_type: RL-16, characterization: [noise]}
steps:
  - move: {orientation: N}
  - power_gyro: {power: on}
  - record: {duration_min: 30, segment: dwell_N}
"""


def test_a_nights_characterization_runs_give_its_report_and_history_a_data_sheet(tmp_path):
    """The characterization list runs after verification; the report's data sheet and the night's
    history hold what those runs measure, and the verdict is still the verification runs'."""
    config = make_bench(tmp_path, unit=None)
    (tmp_path / "noise_dwell.yaml").write_text(NOISE_RUN)
    config.write_text(config.read_text() + "characterization: [noise_dwell.yaml]\n")
    outcome = run_nightly(load_nightly_config(config))
    assert outcome.verdict == "PASS", outcome.message
    [night] = nights(tmp_path)
    assert [r.procedure for r in night.runs][-1] == "noise_dwell"
    keys = {d.key for d in night.datasheet}
    assert "bias_stability_100s_deg_per_h" in keys and len(keys) >= 5, keys
    summary = json.loads((outcome.night_dir / "report.summary.json").read_text())
    assert {d["key"] for d in summary["datasheet"]} == keys
