"""The Aero-style table dialect: the driver at byte level (exact CR-terminated lines, canned
replies), against the twin's Aero-style controller over a real socket and a pty, and a procedure
with moves run on the twin when the bench config says `table: {dialect: aero}`."""

import threading

import pytest
import serial

from drivers.clock import BenchClock
from drivers.errors import InstrumentError
from drivers.sim.aero_firmware import AeroFirmware
from drivers.sim.table_motion import AxisParams, TableMotion
from drivers.sim.table_server import TablePty, TableServer
from drivers.sim.world import World
from drivers.table import TableDriver, TableReading, TableSettings
from drivers.table_dialect import Axis, AxisMode, AxisStatus
from tests.conftest import events, write_bench_config
from tests.support.bench_runs import BenchRun
from tests.support.transcript import Exchange, Transcript

CONNECT = [(b"AC A +010.000\r", b"*\r"), (b"AC B +010.000\r", b"*\r")]  # sent on every connect
NO_ERROR = (b"E?\r", b"00 NO ERROR\r")


def run_script(script: list[Exchange], action, **settings):
    with (Transcript(CONNECT + script) as controller,
          TableDriver(TableSettings(url=controller.url, dialect="aero", timeout_s=0.3, **settings),
                      BenchClock(speed=100)) as driver):
        return action(driver)


# --- byte level -----------------------------------------------------------------------------------

def test_identity_is_asked_with_id_and_split_at_semicolons():
    found = run_script([(b"ID\r", b"IDEAL AEROSMITH;AERO4000;A4K-0311;3.0.2\r")], lambda d: d.identity())
    assert (found.model, found.serial, found.firmware) == ("IDEAL AEROSMITH AERO4000", "A4K-0311", "3.0.2")


def test_a_position_demand_names_the_axis_by_letter_with_signed_three_decimal_numbers():
    run_script([(b"PO B -035.500 +005.000\r", b"*\r"), NO_ERROR],
               lambda d: d.command_position(Axis.INNER, -35.5, 5.0))


def test_mode_and_rate_demands_are_two_letter_mnemonics():
    def action(driver):
        driver.set_mode(Axis.OUTER, AxisMode.RATE)
        driver.command_rate(Axis.OUTER, -12.25)
        driver.set_mode(Axis.INNER, AxisMode.OFF)
    run_script([(b"MR A\r", b"*\r"), NO_ERROR, (b"RA A -012.250\r", b"*\r"), NO_ERROR,
                (b"MO B\r", b"*\r"), NO_ERROR], action)


def test_a_scale_factor_plateau_rate_fills_the_signed_field_and_reads_back():
    def action(driver):
        driver.command_rate(Axis.OUTER, -300.0)
        return driver.read_rate(Axis.OUTER)
    assert run_script([(b"RA A -300.000\r", b"*\r"), NO_ERROR, (b"R? A\r", b"-300.000\r")], action,
                      max_rate_dps=300.0) == -300.0


def test_read_state_reads_both_axes_then_the_interlock():
    reading = run_script([(b"P? A\r", b"+270.000\r"), (b"P? B\r", b"-035.500\r"), (b"R? A\r", b"+000.000\r"),
                          (b"R? B\r", b"-000.004\r"), (b"IS\r", b"C\r")], lambda d: d.read_state())
    assert reading == TableReading(270.0, -35.5, 0.0, -0.004, True)


def test_the_status_byte_carries_motion_in_bit_0_and_the_travel_limit_in_bit_1():
    assert run_script([(b"S? B\r", b"03\r")], lambda d: d.read_status(Axis.INNER)) == AxisStatus(True, True)
    assert run_script([(b"S? A\r", b"01\r")], lambda d: d.read_status(Axis.OUTER)) == AxisStatus(True, False)
    with pytest.raises(InstrumentError, match="hex byte 00...03"):
        run_script([(b"S? A\r", b"1,0\r")], lambda d: d.read_status(Axis.OUTER))


def test_a_refusal_raises_with_the_controller_text_and_drains_the_queue():
    with pytest.raises(InstrumentError, match=r"refused 'PO A \+090.000'.*20 NOT ALLOWED; INTERLOCK OPEN"):
        run_script([(b"PO A +090.000\r", b"?20 NOT ALLOWED; INTERLOCK OPEN\r"), NO_ERROR],
                   lambda d: d.command_position(Axis.OUTER, 90.0))


def test_an_error_queued_between_commands_is_raised_after_the_acknowledged_one():
    with pytest.raises(InstrumentError, match=r"error reported after 'IC'.*30,\"INTERLOCK OPENED"):
        run_script([(b"IC\r", b"*\r"), (b"E?\r", b"30 INTERLOCK OPENED, AXES STOPPED\r"), NO_ERROR],
                   lambda d: d.close_interlock())


def test_an_acutrol_style_acknowledgement_is_not_taken_for_an_aero_one():
    with pytest.raises(InstrumentError, match="unexpected reply to 'HA'"):
        run_script([(b"HA\r", b"OK\r")], lambda d: d.stop())


# --- against the twin's Aero-style controller ------------------------------------------------------

@pytest.fixture
def world() -> World:
    return World(BenchClock(speed=100), table=TableMotion(AxisParams(continuous=True), AxisParams()))


@pytest.fixture
def table(world):
    with (TableServer(world, port=0, dialect="aero") as server,
          TableDriver(TableSettings(url=server.url, dialect="aero"), world.clock) as driver):
        driver.close_interlock()
        yield driver


def test_the_twin_answers_in_its_own_identity_and_moves_to_each_cardinal(table):
    assert table.identity().model == "IDEAL AEROSMITH AERO4000-SIM"
    for azimuth in (0.0, 90.0, 180.0, 270.0):
        reading = table.move_to(azimuth, -35.0)
        assert (reading.outer_deg, reading.inner_deg) == (pytest.approx(azimuth, abs=0.01), -35.0)


def test_the_twin_refuses_a_move_with_the_interlock_open_in_its_own_words(table):
    table.open_interlock()
    with pytest.raises(InstrumentError, match="NOT ALLOWED"):
        table.move_to(90.0, 0.0)


def test_an_interlock_trip_during_a_move_is_queued_and_ends_the_move_as_an_error(table, world):
    tripper = threading.Timer(0.05, lambda: setattr(world.faults, "table_interlock_open", True))
    tripper.start()
    with pytest.raises(InstrumentError, match="interlock"):
        table.move_to(180.0, 0.0)
    tripper.join()


def test_the_firmware_words_every_refusal_with_its_code():
    firmware = AeroFirmware(World(BenchClock(), table=TableMotion(AxisParams(continuous=True), AxisParams())))
    assert firmware.handle("JOG A") == "?10 UNKNOWN COMMAND; JOG"
    assert firmware.handle("PO A") == "?11 1 PARAMETERS; PO TAKES 2...3"
    assert firmware.handle("PO C +001.000") == "?12 NO AXIS C"
    assert firmware.handle("AC A fast") == "?12 NOT A NUMBER; FAST"
    assert firmware.handle("E?") == "00 NO ERROR"


def test_the_pty_controller_speaks_cr_lines_as_a_serial_port_would(world):
    with TablePty(world, dialect="aero") as pty, serial.Serial(pty.device_path, timeout=1.0) as port:
        port.write(b"ID\r")
        assert port.read_until(b"\r") == b"IDEAL AEROSMITH;AERO4000-SIM;SIM-0002;2.3.1\r"


# --- a procedure on the twin in the Aero dialect -------------------------------------------------------

MOVES = """\
procedure: {name: aero_moves, version: "0.1"}
steps:
  - move: {orientation: E}
  - power_gyro: {power: on}
  - record: {duration_min: 2, segment: at_E}
  - move: {outer_deg: 180, inner_deg: -90}
"""


def test_a_procedure_with_moves_runs_on_the_twin_in_the_aero_dialect(tmp_path):
    config = write_bench_config(tmp_path)
    config.write_text(config.read_text() + "table:\n  dialect: aero\n")
    run = BenchRun(tmp_path, MOVES, config=config)
    try:
        outcome = run.runner.start()
        received = list(run.session.sim.table.firmware.received)
    finally:
        run.close()
    assert outcome.status == "completed", outcome.message
    assert "PO A +180.000" in received and "PO B -090.000" in received
    assert not any(line.startswith(("POS", "MODE", "INTL")) for line in received)
    table = run.recording()["messages"]["/table/state"]
    at_e = [m for m in table if m["orientation"] == "E"]
    assert at_e and all(abs(m["outer_deg"] - 90.0) < 0.01 for m in at_e)
    assert (table[-1]["outer_deg"], table[-1]["inner_deg"]) == (pytest.approx(180.0, abs=0.01), -90.0)
    assert len(events(run.recording(), "segment_start")) == 1
