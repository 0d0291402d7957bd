"""A run on a simulated bench with a temperature logger: what it records, and how a broken sensor
or a lost logger link holds the run (as the chamber's link does)."""

import json

import pytest

from compensation import schema
from tests.conftest import events
from tests.support.bench_runs import RECORD_STEP
from tests.test_faults import make_run, records

LOGGER = {"timeout_s": 0.2, "retries": 0, "channels": [
    {"name": "anode", "input": 0, "location": "discharge anode region", "position_mm": [0, 45]},
    {"name": "housing_top", "input": 7, "location": "outside of the case, top", "sensor": "pt100"}]}


@pytest.fixture
def logger_run(tmp_path):
    runs = []

    def make(procedure_text: str, **overrides):
        runs.append(make_run(tmp_path, procedure_text, logger=LOGGER, **overrides))
        return runs[-1]
    yield make
    for run in runs:
        run.close()


def holds_of(recording: dict) -> list[tuple[str, str]]:
    return [(e["kind"], e["label"]) for e in events(recording) if e["kind"] in ("hold", "resume")]


def test_the_logger_channels_are_recorded_by_name_with_every_chamber_poll(logger_run):
    run = logger_run(records(20))
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    recording = run.recording()["messages"]
    messages = recording["/logger/temperatures"]
    assert abs(len(messages) - len(recording["/chamber/state"])) <= 1 and len(messages) > 5
    assert set(messages[-1]["temperature_c"]) == {"anode", "housing_top"}
    assert messages[-1]["state"] == {"anode": "ok", "housing_top": "ok"}
    assert messages[-1]["temperature_c"]["anode"] > messages[-1]["temperature_c"]["housing_top"]


def test_the_recording_says_where_each_channel_sits(logger_run):
    run = logger_run(records(0.2))
    run.runner.start()
    placed = run.recording()["metadata"][schema.META_LOGGER]
    assert json.loads(placed["anode"]) == {"input": 0, "location": "discharge anode region",
                                           "sensor": "thermocouple_t", "position_mm": [0.0, 45.0]}
    assert json.loads(placed["housing_top"])["sensor"] == "pt100"


def test_a_burnout_holds_the_run_which_resumes_when_the_sensor_reads_again(logger_run):
    run = logger_run(records(30))
    run.during_step(RECORD_STEP, run.fault_until_held("logger_burnout", (7,), (), "logger_sensor"))
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    recording = run.recording()
    assert holds_of(recording) == [("hold", "logger_sensor"), ("resume", "logger_sensor")]
    (hold,) = events(recording, "hold")
    assert "housing_top reads burnout" in hold["detail"]
    states = [m["state"]["housing_top"] for m in recording["messages"]["/logger/temperatures"]]
    assert "burnout" in states and states[-1] == "ok"


def test_a_silent_logger_holds_the_run_on_its_link_until_it_answers_again(logger_run):
    run = logger_run(records(60))                                # 1.8 wall s
    run.during_step(RECORD_STEP, run.fault_until_held("logger_silent", True, False, "link"))
    outcome = run.runner.start()
    assert outcome.status == "completed", outcome.message
    assert holds_of(run.recording()) == [("hold", "link"), ("resume", "link")]


def test_bench_check_lists_every_logger_channel_with_its_reading_and_place(capsys):
    from bench.commands import invoke
    from tests.conftest import REPO
    assert invoke("check", ["--config", str(REPO / "config" / "bench_logger.yaml"), "--seconds", "0.2"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("  logger")]
    assert "Advantech ADAM-6018+" in lines[0] and "fw 104" in lines[0]
    assert len(lines) == 9 and "anode" in lines[1]
    assert "degC  input 0, thermocouple_t, discharge anode region" in lines[1]


def test_the_status_pages_live_rows_carry_each_logger_channel_by_name(tmp_path):
    from bench.config import load_bench_config
    from bench.engine.start import start_run
    from tests.conftest import UNIT
    from tests.test_faults import QUICK_LINKS, overridden_config

    (tmp_path / "records.yaml").write_text(records(30))
    loaded = load_bench_config(overridden_config(tmp_path, {**QUICK_LINKS, "logger": LOGGER}))
    outcome = start_run(loaded, tmp_path / "records.yaml", UNIT)
    assert outcome.status == "completed", outcome.message
    rows = [json.loads(line) for line in (outcome.run_dir / "live.jsonl").read_text().splitlines()]
    readings = [r["logger_c"] for r in rows if r["logger_c"]]
    assert readings and set(readings[-1]) == {"anode", "housing_top"}
    assert all(isinstance(r["anode"], float) for r in readings)


def test_the_progress_line_names_each_logger_channel_and_a_broken_one_by_its_state():
    """What the terminal panel and the run log show: a channel in burnout is the word, never a number."""
    from bench.engine.progress import logger_text
    from drivers.logger import ChannelReading, LoggerReading, SensorState

    reading = LoggerReading((ChannelReading("anode", 20.314, SensorState.OK, 0),
                             ChannelReading("housing_top", None, SensorState.BURNOUT, 8)))
    assert logger_text(reading) == "logger anode 20.31 housing_top burnout degC"
