"""`bench sensors` and `bench fit --sensors` on runs recorded with the temperature logger, and
`bench apply` of a calibration whose sensors are logger channels."""

import json

import pytest

from bench.commands import invoke
from tests.test_faults import make_run, records
from tests.test_logger_run import LOGGER

LOWPASS = ("--lowpass-s", "300")   # s: the runs are 40 bench min (the shipped procedure's are 2x10^4 s)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    done = []
    for n in (1, 2):
        folder = tmp_path_factory.mktemp(f"run{n}")
        run = make_run(folder, records(40), logger={**LOGGER, "channels": [
            *LOGGER["channels"], {"name": "cathode", "input": 1}, {"name": "mirror_1", "input": 2}]})
        try:
            outcome = run.runner.start()
        finally:
            run.close()
        assert outcome.status == "completed", outcome.message
        done.append(run.run_dir)
    return done


def test_sensors_ranks_every_logger_channel_writes_the_report_and_says_how_to_fit(runs, tmp_path, capsys):
    assert invoke("sensors", [*map(str, runs), *LOWPASS, "--pdf", str(tmp_path / "s.pdf"),
                              "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    ranking = json.loads((tmp_path / "s.json").read_text())
    assert {c["channel"] for c in ranking["channels"]} == {"anode", "cathode", "mirror_1", "housing_top"}
    assert len(ranking["pairs"]) == 6 and [len(s["sensors"]) for s in ranking["forward_selection"]] == [1, 2, 3]
    assert (tmp_path / "s.pdf").read_bytes().startswith(b"%PDF")
    assert "--sensors " in out and "needed:" in out


def test_fit_with_logger_sensors_writes_them_into_the_calibration_and_apply_uses_them(runs, tmp_path):
    calibration = tmp_path / "cal.json"
    assert invoke("fit", [*map(str, runs), "--model", "4", "--sensors", "anode,cathode,housing_top", *LOWPASS,
                          "--out", str(calibration), "--force"]) == 0
    processing = json.loads(calibration.read_text())["processing"]
    assert processing["dt_pair"] == ["logger.anode", "logger.cathode"]
    assert processing["housing_sensor"] == "logger.housing_top"
    assert invoke("apply", [str(calibration), str(runs[0]), "--out", str(tmp_path / "comp.csv")]) == 0


def test_fit_with_a_channel_the_runs_lack_is_bad_input_naming_it(runs, tmp_path, capsys):
    assert invoke("fit", [str(runs[0]), "--model", "3", "--sensors", "anode,mount", *LOWPASS,
                          "--out", str(tmp_path / "c.json")]) == 2
    assert "no temperature column logger.mount" in capsys.readouterr().err


def test_sensors_on_one_run_is_bad_input(runs, capsys):
    assert invoke("sensors", [str(runs[0]), *LOWPASS]) == 2
    assert "two runs or more" in capsys.readouterr().err


def test_the_placement_demo_runs_three_static_runs_on_the_logger_bench_and_ranks_the_channels(tmp_path, capsys):
    """bench demo --placement, shortened: the shipped logger bench (none beside the bench config),
    three switch-ons through the real drivers, then bench sensors with its report. (Runs of 1000 s
    are too short to rank the anode first, whose current drift has a 3000 s correlation time:
    test_placement.py checks the ranking on runs of the procedure's length.)"""
    from bench.cli import main
    from tests.conftest import write_bench_config

    bench = write_bench_config(tmp_path)
    assert main(["demo", "--placement", "--config", str(bench), "--runs-dir", str(tmp_path / "runs"),
                 "--duration-scale", "0.05", "--speed", "3000"]) == 0
    printed = capsys.readouterr().out
    folders = sorted((tmp_path / "runs").glob("*/*_sensor_placement*"))   # a run started in the same second: -2
    assert len(folders) == 3 and printed.count("== bench run procedures/sensor_placement.yaml") == 3
    ranking = json.loads((folders[-1] / "sensors.json").read_text())
    assert {c["channel"] for c in ranking["channels"]} >= {"anode", "cathode", "mount", "housing_top"}
    assert (folders[-1] / "sensors.pdf").read_bytes().startswith(b"%PDF") and "placement   " in printed
