"""The temperature logger as a SCPI data-acquisition unit over VISA: its exact lines (a scripted
instrument and a pyvisa-sim DAQ, tests/data/daq_visa_sim.yaml), the driver against the twin's DAQ
over a real socket, a `bench run` and `bench check` on it, and bad logger sections named at their line."""

import socket
import threading
from pathlib import Path

import pytest
import yaml

from bench.commands import invoke
from bench.config import load_bench_config
from bench.yamlfile import InputError
from drivers.clock import BenchClock
from drivers.errors import InstrumentError, InstrumentTimeout
from drivers.logger import SensorState
from drivers.logger_scpi import ScpiDaqDriver, ScpiDaqSettings, channel_list, channel_state
from drivers.sim.daq_server import DaqServer
from drivers.sim.gyro_physics import GyroParams, GyroPhysics
from drivers.sim.logger_spots import LoggerParams, LoggerSpots
from drivers.sim.offline import SteppedClock
from drivers.sim.simulated_bench import SimulatedBench
from drivers.sim.world import World
from drivers.sim.world_params import WorldParams
from tests.conftest import REPO, UNIT, events, read_recording, run_dirs
from tests.support.bench_runs import RECORD_STEP
from tests.support.transcript import Transcript
from tests.test_faults import make_run, records

SIM_LIBRARY = f"{REPO / 'tests' / 'data' / 'daq_visa_sim.yaml'}@sim"
LAN, GPIB = "TCPIP::127.0.0.1::5025::SOCKET", "GPIB0::9::INSTR"
WIRED = ({"name": "anode", "input": 101, "location": "discharge anode region"},
         {"name": "cathode", "input": 102},
         {"name": "block_centre", "input": 103, "sensor": "pt100"})


def daq(resource: str, channels=WIRED, **settings) -> ScpiDaqDriver:
    return ScpiDaqDriver(ScpiDaqSettings(kind="scpi_daq", resource=resource, channels=channels, **settings))


# --- the language ---------------------------------------------------------------------------

def test_a_channel_list_gives_runs_of_consecutive_channels_as_ranges():
    assert channel_list([103, 101, 102, 107, 110, 111]) == "(@101:103,107,110:111)"
    assert channel_list([205]) == "(@205)"


def test_the_overload_reads_as_burnout_and_not_a_number_as_a_fault():
    assert channel_state(9.9e37) is SensorState.BURNOUT
    assert channel_state(-9.9e37) is SensorState.FAULT
    assert channel_state(9.91e37) is SensorState.FAULT       # the instrument's not-a-number
    assert channel_state(21.345) is SensorState.OK


# --- byte level -----------------------------------------------------------------------------

CONFIGURE = [(b"*CLS\n", b""), (b"CONF:TEMP TC,T,(@101:102)\n", b""), (b"CONF:TEMP FRTD,85,(@103)\n", b""),
             (b"TEMP:TRAN:TC:CHEC ON,(@101:102)\n", b""), (b"ROUT:SCAN (@101:103)\n", b""),
             (b"SYST:ERR?\n", b'+0,"No error"\n')]
NO_ERROR = (b"SYST:ERR?\n", b'+0,"No error"\n')


def test_on_connect_the_driver_configures_each_sensor_type_the_tc_check_and_the_scan_then_reads_one_scan():
    scan = (b"READ?\n", b"+2.134500E+01,+9.900000E+37,+2.087000E+01\n")
    with Transcript(CONFIGURE + [scan, NO_ERROR]) as instrument, \
            daq(f"TCPIP::127.0.0.1::{instrument.port}::SOCKET", timeout_s=0.5) as logger:
        reading = logger.read()
    assert reading.temperatures() == {"anode": 21.345, "cathode": None, "block_centre": 20.87}
    (broken,) = reading.broken()
    assert (broken.name, broken.state, broken.evidence) == ("cathode", SensorState.BURNOUT, "reading +9.900000E+37")


def test_an_error_the_daq_queued_after_a_query_is_raised_with_its_words():
    scan = (b"READ?\n", b"+2.1E+01,+2.2E+01,+2.3E+01\n")
    queued = [(b"SYST:ERR?\n", b'-230,"Data stale"\n'), NO_ERROR]
    with Transcript(CONFIGURE + [scan, *queued]) as instrument, \
            daq(f"TCPIP::127.0.0.1::{instrument.port}::SOCKET", timeout_s=0.5) as logger, \
            pytest.raises(InstrumentError, match=r"error reported after 'READ\?'.*-230,\"Data stale\""):
        logger.read()


def test_a_silent_daq_is_a_timeout_naming_the_query():
    with socket.create_server(("127.0.0.1", 0)) as listener:
        held = []
        threading.Thread(target=lambda: held.append(listener.accept()), daemon=True).start()
        logger = daq(f"TCPIP::127.0.0.1::{listener.getsockname()[1]}::SOCKET", timeout_s=0.3)
        with pytest.raises(InstrumentTimeout, match=r"logger: no complete reply to 'SYST:ERR\?' within 0.3 s"):
            logger.connect()
        for conn, _ in held:
            conn.close()


# --- pyvisa-sim -----------------------------------------------------------------------------

@pytest.mark.parametrize("resource", [LAN, GPIB])
def test_a_pyvisa_sim_daq_identifies_itself_and_its_open_thermocouple_reads_burnout(resource):
    with daq(resource, visa_library=SIM_LIBRARY) as logger:
        identity = logger.identity()
        reading = logger.read()
    assert (identity.model, identity.serial, identity.link) == ("Keysight Technologies DAQ970A", "MY58004321", resource)
    assert reading.temperatures() == {"anode": 21.345, "cathode": None, "block_centre": 20.87}
    assert [c.state for c in reading.channels] == [SensorState.OK, SensorState.BURNOUT, SensorState.OK]


def test_a_channel_the_daq_does_not_accept_refuses_the_scan_configuration_with_its_error():
    wired = (*WIRED, {"name": "mount", "input": 104})   # the simulated DAQ knows nothing of 104
    with pytest.raises(InstrumentError, match=r"refused the scan configuration.*-113,\"Undefined header\""):
        daq(LAN, wired, visa_library=SIM_LIBRARY).connect()


# --- the twin's DAQ over a real socket ------------------------------------------------------

@pytest.fixture
def twin_daq():
    """The twin's DAQ on loopback, its world standing still at bench time 600 s after switch-on."""
    clock = SteppedClock()
    world = World(clock, gyro=GyroPhysics(GyroParams(), seed=1), logger=LoggerSpots(LoggerParams(), seed=2))
    world.gyro.switch_on()
    clock.set(600.0)
    with DaqServer(world, port=0) as server:
        yield world, server


def test_the_twin_daq_reads_on_channel_1nn_the_spot_the_modbus_twin_reads_on_input_nn_minus_1(twin_daq):
    world, server = twin_daq
    with daq(server.visa_resource) as logger:
        reading = logger.read()
    with world.lock:   # read again at the same bench time: the same scan (drivers.sim.logger_spots)
        spots = dict(zip(world.logger.names, (world.logger_input_c(k, k) for k in range(8)), strict=True))
    assert reading.temperatures() == pytest.approx({"anode": spots["anode"], "cathode": spots["cathode"],
                                                    "block_centre": spots["mirror_1"]}, abs=1e-5)  # 7 digits sent
    assert spots["anode"] > spots["housing_top"]   # 600 s after switch-on the discharge has warmed it
    assert list(server.firmware.received)[:6] == [line.decode().strip() for line, _ in CONFIGURE]


def test_a_burnout_on_the_twin_reads_the_overload_and_is_reported_as_burnout(twin_daq):
    world, server = twin_daq
    world.faults.logger_burnout = (102,)
    with daq(server.visa_resource) as logger:
        reading = logger.read()
    assert reading.temperatures()["cathode"] is None and reading.temperatures()["anode"] is not None
    assert [c.evidence for c in reading.broken()] == ["reading +9.900000E+37"]


def test_a_silent_twin_daq_is_a_timeout_and_answers_again_after(twin_daq):
    world, server = twin_daq
    with daq(server.visa_resource, timeout_s=0.3) as logger:
        world.faults.logger_silent = True
        with pytest.raises(InstrumentTimeout, match=r"no complete reply to 'READ\?'"):
            logger.read()
        world.faults.logger_silent = False
        assert len(logger.read().channels) == 3   # the link is reopened and the scan configured again


def test_a_crash_of_the_twin_daqs_firmware_is_its_death_named_logger(twin_daq):
    world, server = twin_daq
    with daq(server.visa_resource, timeout_s=0.3) as logger:
        world.faults.crash = "logger"
        with pytest.raises(InstrumentError):
            logger.read()
    death = server.watch.wait(2.0)
    assert death is not None and death.instrument == "logger" and "Faults.crash" in str(death)


def test_the_twin_refuses_a_channel_its_card_does_not_have_in_its_error_queue(twin_daq):
    _, server = twin_daq
    assert server.firmware.handle("ROUT:SCAN (@101:121)") is None
    assert server.firmware.handle("SYST:ERR?") == '-222,"Data out of range"'
    assert server.firmware.handle("SYST:ERR?") == '+0,"No error"'


# --- on the bench ---------------------------------------------------------------------------

SCPI_LOGGER = {"kind": "scpi_daq", "resource": "TCPIP::127.0.0.1::15024::SOCKET", "timeout_s": 0.3,
               "channels": [{"name": "anode", "input": 101, "location": "discharge anode region"},
                            {"name": "housing_top", "input": 108, "sensor": "pt100"}]}


def test_a_burnout_on_the_scpi_daq_holds_the_run_naming_the_overload_until_the_sensor_reads_again(tmp_path):
    run = make_run(tmp_path, records(30), logger=SCPI_LOGGER)
    try:
        run.during_step(RECORD_STEP, run.fault_until_held("logger_burnout", (108,), (), "logger_sensor"))
        outcome = run.runner.start()
        recording = run.recording()
    finally:
        run.close()
    assert outcome.status == "completed", outcome.message
    holds = events(recording, "hold")
    assert [h["label"] for h in holds] == ["logger_sensor"]
    assert "housing_top reads burnout (reading +9.900000E+37)" in holds[0]["detail"]
    states = [m["state"]["housing_top"] for m in recording["messages"]["/logger/temperatures"]]
    assert "burnout" in states and states[-1] == "ok"


def test_a_silent_scpi_daq_holds_the_run_on_its_link_until_it_answers_again(tmp_path):
    run = make_run(tmp_path, records(60), logger=SCPI_LOGGER)       # 1.8 wall s
    try:
        run.during_step(RECORD_STEP, run.fault_until_held("logger_silent", True, False, "link"))
        outcome = run.runner.start()
        recording = run.recording()
    finally:
        run.close()
    assert outcome.status == "completed", outcome.message
    assert [(e["kind"], e["label"]) for e in events(recording) if e["kind"] in ("hold", "resume")] == [
        ("hold", "link"), ("resume", "link")]


def shipped_daq_bench(folder: Path, **changes) -> Path:
    """config/bench_daq.yaml with its files found from `folder` (runs go there) and `changes`."""
    data = yaml.safe_load((REPO / "config" / "bench_daq.yaml").read_text())
    data["simulator"]["world"] = str(REPO / "config" / data["simulator"]["world"])
    data.update(station=f"daq-test-{folder.name}", unit_types=str(REPO / "config" / "unit_types.yaml"),
                runs_dir=str(folder / "runs"), **changes)
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_bench_run_on_the_shipped_daq_bench_records_every_channel_by_name(tmp_path):
    procedure = tmp_path / "procedure.yaml"
    procedure.write_text(records(0.5))
    assert invoke("run", [str(procedure), "--unit", UNIT, "--config", str(shipped_daq_bench(tmp_path)),
                          "--unattended", "--speed", "20"]) == 0
    (run_dir,) = run_dirs(tmp_path / "runs")
    messages = read_recording(run_dir / "recording.mcap")["messages"]["/logger/temperatures"]
    assert len(messages) >= 10
    assert list(messages[-1]["temperature_c"]) == ["anode", "cathode", "mirror_1", "mirror_2", "mirror_3",
                                                   "block_centre", "mount", "housing_top"]
    assert set(messages[-1]["state"].values()) == {"ok"}


def test_bench_check_on_the_shipped_daq_bench_lists_every_channel_with_its_daq_channel(tmp_path, capsys):
    assert invoke("check", ["--config", str(shipped_daq_bench(tmp_path)), "--seconds", "0.2"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("  logger")]
    assert "GYROBENCH DAQ970-TWIN s/n SIM-DAQ-0001 fw 1.0.0 via TCPIP::127.0.0.1::" in lines[0]
    assert len(lines) == 9 and "degC  input 101, thermocouple_t, discharge anode region" in lines[1]


REAL_BENCH = """\
station: daq-{name}
chamber: {{transport: tcp, host: 127.0.0.1, port: {chamber_port}, profile: watlow_f4t}}
table: {{url: "{table}"}}
gyro: {{interface: serial, channel: "{gyro}"}}
logger:
  kind: scpi_daq
  resource: "{daq}"
  visa_library: "{library}"
  channels:
    - {{name: anode, input: 101, location: discharge anode region}}
    - {{name: cathode, input: 102, location: far side}}
    - {{name: block_centre, input: 103, sensor: pt100}}
"""


def test_bench_check_on_a_bench_with_a_pyvisa_sim_daq_says_burnout_with_the_reading(tmp_path, capsys):
    twin = SimulatedBench(WorldParams(), BenchClock(), seed=5, gyro_serial=UNIT, sample_rate_hz=10.0,
                          latitude_deg=50.45, fixture_tilt_deg=55.0, gyro_over_serial=True)
    with twin:
        ends = twin.endpoints
        config = tmp_path / "bench.yaml"
        config.write_text(REAL_BENCH.format(name=tmp_path.name, chamber_port=ends.chamber_port, table=ends.table_url,
                                            gyro=ends.gyro_channel, daq=LAN, library=SIM_LIBRARY))
        assert invoke("check", ["--config", str(config), "--seconds", "0.2"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("  logger")]
    assert f"Keysight Technologies DAQ970A s/n MY58004321 fw A.03.01-01.00-03.01-00.02-01.01 via {LAN}" in lines[0]
    assert "cathode        BURNOUT (reading +9.900000E+37)  input 102" in lines[2]
    assert "anode             21.3 degC  input 101" in lines[1]


# --- bad config -----------------------------------------------------------------------------

def logger_section_error(folder, change: str, new: str) -> str:
    path = folder / "bench.yaml"
    text = shipped_daq_bench(folder).read_text()
    assert change in text
    path.write_text(text.replace(change, new, 1))
    with pytest.raises(InputError) as caught:
        load_bench_config(path)
    return str(caught.value)


def line_of(folder, text: str) -> int:
    return next(n for n, line in enumerate((folder / "bench.yaml").read_text().splitlines(), 1) if text in line)


def test_a_channel_no_card_has_is_named_at_its_line(tmp_path):
    message = logger_section_error(tmp_path, "input: 103", "input: 121")
    assert message == (f"{tmp_path / 'bench.yaml'}:{line_of(tmp_path, 'input: 121')}: logger.channels.2.input: "
                       "input 121 is no DAQ channel (slot x 100 + channel: 101 ... 120, 201 ... 220 or 301 ... 320)")


def test_a_sensor_the_daq_does_not_configure_is_named_with_the_ones_it_does(tmp_path):
    message = logger_section_error(tmp_path, "sensor: pt100", "sensor: pt1000")
    assert f":{line_of(tmp_path, 'pt1000')}: logger.channels.5.sensor: sensor pt1000 is not configured" in message
    assert "thermocouple_k, thermocouple_t, thermocouple_j, pt100, ntc" in message


def test_an_unknown_logger_kind_is_named_with_the_kinds_there_are(tmp_path):
    message = logger_section_error(tmp_path, "kind: scpi_daq", "kind: scpi_dac")
    assert message.endswith(f":{line_of(tmp_path, 'scpi_dac')}: logger.kind: expected one of modbus, scpi_daq, "
                            "got 'scpi_dac'")


def test_a_daq_address_that_is_no_visa_resource_is_refused(tmp_path):
    message = logger_section_error(tmp_path, "TCPIP::127.0.0.1::15024::SOCKET", "socket://127.0.0.1:15024")
    assert "logger.resource: expected a VISA resource string" in message


def test_a_modbus_only_field_in_a_daq_section_is_an_unknown_field(tmp_path):
    message = logger_section_error(tmp_path, "  timeout_s: 2.0", "  port: 15023")
    assert f":{line_of(tmp_path, 'port: 15023')}: logger.port: unknown field" in message
