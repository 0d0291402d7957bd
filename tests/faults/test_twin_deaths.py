"""A simulated instrument whose thread dies is never silent (issue 12): the twin stops whole, says which
instrument died and why in one line, `bench sim` exits 6, and a run sees its links go down and ends
as an instrument fault (exit 5) after the link timeout, not a hang. Failures are injected for real:
a sample rate the identity frame cannot carry, a world whose gyro pulses overflow the rate frame,
and `Faults.crash` for the chamber and the table."""

import logging
import os
import socket
import threading
import time

import pytest
import yaml

from bench.commands.sim import serve
from bench.config import load_bench_config
from bench.engine.start import start_run
from bench.exit_codes import ExitCode
from drivers.chamber import ChamberDriver, ChamberSettings
from drivers.clock import BenchClock
from drivers.errors import InstrumentError
from drivers.sim.simulated_bench import SimulatedBench
from drivers.sim.world_params import WorldParams
from drivers.table import TableDriver, TableSettings
from tests.conftest import events, write_bench_config
from tests.support.bench_runs import RECORD_STEP, BenchRun

DEATH_WITHIN_S = 5.0     # wall s for a death to be seen and the twin to stop


def twin(sample_rate_hz: float = 10.0) -> SimulatedBench:
    return SimulatedBench(WorldParams(), BenchClock(speed=100.0), seed=7, gyro_serial="RL16-0042",
                          sample_rate_hz=sample_rate_hz, latitude_deg=50.45, fixture_tilt_deg=55.0,
                          gyro_over_serial=True)


def listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        return True
    except OSError:
        return False


def wait_until_closed(ports: list[int]) -> list[int]:
    """The ports still listening after DEATH_WITHIN_S."""
    deadline = time.monotonic() + DEATH_WITHIN_S
    while (still := [p for p in ports if listening(p)]) and time.monotonic() < deadline:
        time.sleep(0.05)
    return still


def ports_of(sim: SimulatedBench) -> list[int]:
    ends = sim.endpoints
    return [ends.chamber_port, int(ends.table_url.rsplit(":", 1)[1]), int(ends.gyro_channel.rsplit(":", 1)[1])]


def test_a_gyro_rate_the_identity_frame_cannot_carry_stops_the_whole_twin_naming_it():
    sim = twin(sample_rate_hz=2000.5)       # the config refuses it; the twin itself is not spared
    sim.start()
    ports = ports_of(sim)
    try:
        death = sim.wait_death(DEATH_WITHIN_S)
        assert death is not None and death.instrument == "gyro"
        assert str(death).startswith("simulated gyro stopped: ValueError: sample rate 2000.5 Hz is not one")
        assert wait_until_closed(ports) == []       # chamber and table went down with it
    finally:
        sim.stop()


@pytest.mark.parametrize("instrument", ["chamber", "table"])
def test_a_chamber_or_table_front_end_that_raises_stops_the_twin_and_its_client_sees_an_error(instrument):
    sim = twin()
    ends = sim.start()
    ports = ports_of(sim)
    try:
        sim.faults.crash = instrument
        if instrument == "chamber":
            driver = ChamberDriver(ChamberSettings(transport="tcp", host="127.0.0.1", port=ends.chamber_port,
                                                   timeout_s=0.5))
        else:
            driver = TableDriver(TableSettings(url=ends.table_url, timeout_s=0.5), BenchClock())
        with pytest.raises(InstrumentError):
            driver.connect()
            driver.read_state()
        driver.close()
        death = sim.wait_death(DEATH_WITHIN_S)
        assert (death.instrument, str(death)) == (
            instrument, f"simulated {instrument} stopped: drivers.sim.watch.InjectedCrash: "
                        f"fault injected by Faults.crash = '{instrument}'")
        assert wait_until_closed(ports) == []
    finally:
        sim.stop()


def test_bench_sim_serving_a_twin_whose_gyro_dies_exits_6_with_one_line_naming_it(caplog):
    sim = twin()
    sim.start()
    stop = threading.Event()
    result = []
    server = threading.Thread(target=lambda: result.append(serve(sim, stop)), daemon=True)
    with caplog.at_level(logging.ERROR):
        server.start()
        sim.faults.crash = "gyro"
        server.join(DEATH_WITHIN_S)
    stop.set()
    assert result == [ExitCode.ERROR]
    assert [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR] == [
        "simulated gyro stopped: drivers.sim.watch.InjectedCrash: fault injected by Faults.crash = 'gyro'"]


def test_bench_sim_without_a_death_still_exits_0_when_stopped():
    sim = twin()
    sim.start()
    stop = threading.Event()
    stop.set()
    assert serve(sim, stop) == ExitCode.OK


@pytest.fixture(scope="module")
def table_died(tmp_path_factory):
    """A run on the in-process twin whose table front end dies in the middle of a record step."""
    folder = tmp_path_factory.mktemp("table_died")
    config = write_bench_config(folder)
    data = yaml.safe_load(config.read_text())
    data["holds"]["link_timeout_s"] = 0.5     # wall s (120 on the shipped bench)
    config.write_text(yaml.safe_dump(data))
    run = BenchRun(folder, """\
procedure: {name: records, version: "0.1"}
steps:
  - set_temperature: {setpoint_c: 21, ramp_c_per_min: 3}
  - power_gyro: {power: on}
  - record: {duration_min: 600, segment: part_1}
""", config=config)
    run.during_step(RECORD_STEP, lambda faults: setattr(faults, "crash", "table"), after_wall_s=0.2)
    started = time.monotonic()
    outcome = run.runner.start()
    yield run, outcome, time.monotonic() - started
    run.close()


def test_a_run_whose_twin_died_ends_as_an_instrument_fault_naming_the_dead_instrument(table_died):
    _, outcome, _ = table_died
    assert (outcome.status, outcome.exit_code) == ("fault", 5), outcome.message
    assert "the simulated bench stopped (simulated table stopped: drivers.sim.watch.InjectedCrash" in outcome.message
    assert "link down for over 0.5 s (holds.link_timeout_s)" in outcome.message


def test_a_run_whose_twin_died_holds_on_the_link_then_ends_at_the_link_timeout_not_a_hang(table_died):
    run, _, wall_s = table_died
    holds = events(run.recording(), "hold")
    assert [e["label"] for e in holds] == ["link"]
    assert "the simulated bench stopped" in holds[0]["detail"]
    assert wall_s < 12.0      # the record step alone takes 600 bench min: 18 wall s at 2000x


LOOPBACK_BENCH = """\
station: {name}
chamber: {{transport: tcp, host: 127.0.0.1, port: {chamber_port}, profile: watlow_f4t, timeout_s: 0.2}}
table: {{url: "{table_url}"}}
gyro: {{interface: serial, channel: "{gyro_url}"}}
holds: {{link_timeout_s: 0.5}}
runs_dir: {runs}
"""


def test_a_runner_reaching_the_twin_over_its_links_sees_its_death_as_a_link_fault(tmp_path):
    """As with `bench sim` in another process: the runner knows nothing of the twin, only that every
    link went down; it holds, then ends at the link timeout as an instrument fault."""
    sim = SimulatedBench(WorldParams(), BenchClock(), seed=7, gyro_serial="RL16-0042", sample_rate_hz=2000.0,
                         latitude_deg=50.45, fixture_tilt_deg=55.0, gyro_over_serial=True)
    with sim:
        ends = sim.endpoints
        config = tmp_path / "bench.yaml"
        config.write_text(LOOPBACK_BENCH.format(
            name=f"test-{os.getpid()}-{tmp_path.name}", chamber_port=ends.chamber_port, table_url=ends.table_url,
            gyro_url=ends.gyro_channel, runs=tmp_path / "runs"))
        (tmp_path / "procedure.yaml").write_text("""\
procedure: {name: record, version: "0.1"}
steps:
  - power_gyro: {power: on}
  - record: {duration_min: 1, segment: part_1}
""")
        threading.Timer(1.5, lambda: setattr(sim.faults, "crash", "gyro")).start()
        started = time.monotonic()
        outcome = start_run(load_bench_config(config), tmp_path / "procedure.yaml", "RL16-0042",
                            runs_dir=tmp_path / "runs", unattended=True)
        wall_s = time.monotonic() - started
    assert sim.death is not None and sim.death.instrument == "gyro"
    assert (outcome.status, outcome.exit_code) == ("fault", 5), outcome.message
    assert "link down for over 0.5 s (holds.link_timeout_s)" in outcome.message
    assert wall_s < 30.0      # the record step alone is 60 s at speed 1
