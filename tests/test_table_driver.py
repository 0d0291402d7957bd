"""The table driver against the simulated controller over a real loopback socket (and a pty)."""

import socket
import threading
import time

import pytest

from drivers.clock import BenchClock
from drivers.errors import InstrumentError, InstrumentTimeout, InstrumentUnreachable, LimitViolation
from drivers.sim.table_motion import AxisParams, TableMotion
from drivers.sim.table_server import TablePty, TableServer
from drivers.sim.world import World
from drivers.table import TableDriver, TableSettings
from drivers.table_dialect import Axis, AxisMode

CARDINALS = {"N": 0.0, "E": 90.0, "S": 180.0, "W": 270.0}  # outer (azimuth) angles, deg


@pytest.fixture
def world() -> World:
    return World(BenchClock(speed=100), table=TableMotion(AxisParams(continuous=True), AxisParams()))


@pytest.fixture
def server(world):
    with TableServer(world, port=0) as running:
        yield running


@pytest.fixture
def table(server, world):
    with TableDriver(TableSettings(url=server.url), world.clock) as driver:
        driver.close_interlock()
        yield driver


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_identity_names_the_controller_and_the_link(table, server):
    found = table.identity()
    assert (found.kind, found.model, found.serial) == ("table", "ACUTRONIC ACUTROL3000-SIM", "SIM-0001")
    assert found.link == server.url


def test_the_interlock_reads_as_commanded(table):
    assert table.interlock_closed()
    table.open_interlock()
    assert not table.interlock_closed()


def test_move_to_each_cardinal_azimuth_returns_settled_on_it(table):
    for azimuth in CARDINALS.values():
        reading = table.move_to(azimuth, 35.0)
        assert reading.outer_deg == pytest.approx(azimuth, abs=0.01)
        assert reading.inner_deg == pytest.approx(35.0, abs=0.01)
        assert (reading.outer_rate_dps, reading.inner_rate_dps) == (0.0, 0.0)
        assert table.read_position(Axis.OUTER) == pytest.approx(azimuth, abs=0.01)


def test_move_to_takes_the_trapezoid_time_plus_the_settle_time_in_bench_seconds(table, world):
    start = world.clock.now()
    table.move_to(90.0, 0.0)
    elapsed = world.clock.now() - start
    assert 6.5 + 2.0 <= elapsed < 6.5 + 2.0 + 2.0  # bench s: 90 deg at 20 deg/s, 10 deg/s^2


def test_rate_mode_reaches_and_reads_back_the_demanded_rate(table, world):
    table.set_mode(Axis.OUTER, AxisMode.RATE)
    table.command_rate(Axis.OUTER, -10.0)
    world.clock.sleep(1.5)  # bench s; the ramp takes 1 s
    assert table.read_rate(Axis.OUTER) == -10.0
    assert table.read_status(Axis.OUTER).in_motion


def test_stop_brings_a_turning_table_to_rest(table, world):
    table.set_mode(Axis.OUTER, AxisMode.RATE)
    table.command_rate(Axis.OUTER, 20.0)
    world.clock.sleep(2.5)
    table.stop()
    world.clock.sleep(2.5)  # 20 deg/s braked at 10 deg/s^2: 2 s
    assert table.read_rate(Axis.OUTER) == 0.0
    assert not table.read_status(Axis.OUTER).in_motion


def test_a_move_asked_to_stop_halts_the_table_where_it_is(table, world):
    start = world.clock.now()
    reading = table.move_to(180.0, 0.0, stop_if=lambda: world.clock.now() - start > 3.0)
    assert 10.0 < reading.outer_deg < 170.0              # left before arriving
    world.clock.sleep(3.0)                               # 20 deg/s braked at 10 deg/s^2: 2 s
    assert table.read_rate(Axis.OUTER) == 0.0
    assert table.read_position(Axis.OUTER) < 175.0


def test_an_injected_controller_error_raises_with_the_devices_text(table, world):
    world.faults.table_error_next = "axis 2 amplifier fault"
    with pytest.raises(InstrumentError) as raised:
        table.read_position(Axis.INNER)
    assert "axis 2 amplifier fault" in raised.value.device_message
    assert table.read_position(Axis.INNER) == 0.0  # one-shot: the next exchange is normal


def test_an_interlock_fault_makes_the_controller_refuse_moves(table, world):
    world.faults.table_interlock_open = True
    assert not table.interlock_closed()
    with pytest.raises(InstrumentError) as raised:
        table.move_to(90.0, 0.0)
    assert "interlock" in raised.value.device_message


def test_after_an_interlock_fault_clears_closing_the_interlock_again_restores_moves(table, world):
    world.faults.table_interlock_open = True
    with pytest.raises(InstrumentError):
        table.move_to(90.0, 0.0)
    world.faults.table_interlock_open = False
    assert not table.interlock_closed()  # latched open until the operator closes it
    table.close_interlock()
    assert table.move_to(90.0, 0.0).outer_deg == pytest.approx(90.0, abs=0.01)


def test_an_interlock_trip_during_a_move_ends_the_wait_with_an_error_not_a_timeout(table, world):
    def trip() -> None:
        world.faults.table_interlock_open = True
    tripper = threading.Timer(0.05, trip)  # wall s: 5 bench s into a 90 bench s move
    tripper.start()
    with pytest.raises(InstrumentError, match="interlock opened") as raised:
        table.move_to(180.0, 0.0, rate_dps=2.0)
    tripper.join()
    assert not isinstance(raised.value, InstrumentTimeout)


def test_a_move_that_cannot_finish_in_the_move_timeout_raises_a_timeout(server, world):
    settings = TableSettings(url=server.url, move_timeout_s=3.0)  # bench s; the move needs 11 s
    with TableDriver(settings, world.clock) as driver:
        driver.close_interlock()
        with pytest.raises(InstrumentTimeout, match="not in position"):
            driver.move_to(180.0, 0.0)


def test_a_table_in_position_at_the_move_timeout_is_let_settle(server, world):
    """A move to where the table stands is in position at once but needs settle_s (5 bench s) to say
    so, past the 1 bench s move timeout: only a table out of position times out (a stalled host
    spaces the read-backs out the same way on an accelerated bench)."""
    settings = TableSettings(url=server.url, move_timeout_s=1.0, settle_s=5.0)   # bench s
    with TableDriver(settings, world.clock) as driver:
        driver.close_interlock()
        here = driver.read_state()
        assert driver.move_to(here.outer_deg, here.inner_deg).outer_deg == pytest.approx(here.outer_deg, abs=0.01)


def test_an_out_of_limit_demand_is_refused_before_anything_is_sent(table, server):
    before = list(server.firmware.received)
    with pytest.raises(LimitViolation):
        table.move_to(90.0, 200.0)
    with pytest.raises(LimitViolation):
        table.command_rate(Axis.OUTER, 25.0)
    assert list(server.firmware.received) == before


def test_the_driver_reconnects_by_itself_after_the_controller_restarts(table, server):
    table.move_to(90.0, 0.0)
    server.stop()
    server.start()  # same port, fresh connection needed
    assert table.read_position(Axis.OUTER) == pytest.approx(90.0, abs=0.01)


def test_a_port_nobody_listens_on_is_unreachable_within_the_timeout(world):
    driver = TableDriver(TableSettings(url=f"socket://127.0.0.1:{free_port()}", timeout_s=0.5),
                         world.clock)
    start = time.monotonic()
    with pytest.raises(InstrumentUnreachable):
        driver.connect()
    assert time.monotonic() - start < 0.5


def test_a_missing_serial_device_is_unreachable(world):
    with pytest.raises(InstrumentUnreachable, match="/dev/ttyRLG-none"):
        TableDriver(TableSettings(url="/dev/ttyRLG-none"), world.clock).connect()


def test_the_same_driver_works_over_a_pty_device_path(world):
    with TablePty(world) as pty, TableDriver(TableSettings(url=pty.device_path), world.clock) as driver:
        driver.close_interlock()
        assert driver.move_to(270.0, -20.0).outer_deg == pytest.approx(270.0, abs=0.01)
