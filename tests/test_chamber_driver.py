"""ChamberDriver against the simulated controller over real loopback sockets."""

import socket
import time

import pytest

from drivers.chamber import ChamberAlarm, ChamberDriver, ChamberSettings
from drivers.clock import BenchClock
from drivers.errors import InstrumentError, InstrumentTimeout, InstrumentUnreachable, LimitViolation
from drivers.sim.chamber_physics import ChamberParams, ChamberPhysics
from drivers.sim.chamber_server import ChamberServer
from drivers.sim.world import World


@pytest.fixture
def world() -> World:
    return World(BenchClock(speed=600), chamber=ChamberPhysics(ChamberParams(), seed=1))


@pytest.fixture
def server(world):
    with ChamberServer(world, "watlow_f4t", port=0) as srv:
        yield srv


def driver_for(server: ChamberServer, **overrides) -> ChamberDriver:
    return ChamberDriver(ChamberSettings(port=server.port, **overrides))


@pytest.fixture
def chamber(server):
    with driver_for(server, timeout_s=0.3) as drv:
        yield drv


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_identity_comes_from_modbus_device_identification(chamber, server):
    ident = chamber.identity()
    assert ident.kind == "chamber"
    assert ident.model == "gyrobench Simulated F4T"
    assert ident.serial == "16001"
    assert ident.link == f"modbus-tcp://127.0.0.1:{server.port} unit 1"


def test_identity_falls_back_to_profile_registers_without_function_43(world):
    with ChamberServer(world, "watlow_f4t", port=0, device_identification=False) as srv:
        with driver_for(srv) as drv:
            ident = drv.identity()
    assert (ident.model, ident.serial, ident.firmware) == ("Watlow F4T", "16001", "1")


def test_reads_the_simulated_air_temperature(chamber, world):
    assert chamber.read_air_temperature() == pytest.approx(world.chamber.air_c, abs=1e-5)


def test_written_setpoint_pulls_the_air_toward_it(chamber):
    chamber.write_setpoint(-40.0)
    chamber.write_ramp_rate(3.0)
    chamber.start()
    deadline = time.monotonic() + 3.0   # wall s; 600x clock: 30 bench min
    air = chamber.read_air_temperature()
    while air > 0.0 and time.monotonic() < deadline:
        time.sleep(0.05)
        air = chamber.read_air_temperature()
    # the reading that ended the wait: the air sensor's noise (0.02 degC) may put the next one back above 0
    assert -40.0 < air <= 0.0
    assert chamber.read_setpoint() == -40.0


def test_ramp_rate_reads_back_what_was_written(chamber):
    chamber.write_ramp_rate(1.5)
    assert chamber.read_ramp_rate() == 1.5


def test_start_and_stop_switch_conditioning(chamber, world):
    chamber.start()
    assert chamber.read_state().running and world.chamber.running
    chamber.stop()
    assert not chamber.read_state().running and not world.chamber.running


def test_read_state_reports_every_polled_quantity(chamber):
    chamber.write_setpoint(50.0)
    chamber.write_ramp_rate(2.0)
    state = chamber.read_state()
    assert (state.setpoint_c, state.ramp_c_per_min, state.running) == (50.0, 2.0, False)
    assert state.alarm == ChamberAlarm(active=False, code=61)
    assert 19.0 < state.air_c < 23.0


def test_injected_alarm_reads_as_an_active_alarm(chamber, world):
    world.faults.chamber_alarm_code = 8
    assert chamber.read_alarm() == ChamberAlarm(active=True, code=8)


def test_reconnects_after_the_server_restarts(world, server):
    drv = driver_for(server, timeout_s=0.3)
    before = drv.read_setpoint()
    port = server.port
    server.stop()
    with ChamberServer(world, "watlow_f4t", port=port):
        assert drv.read_setpoint() == before
    drv.close()


def test_unreachable_port_fails_within_the_timeout():
    drv = ChamberDriver(ChamberSettings(port=closed_port(), timeout_s=0.5))
    t0 = time.monotonic()
    with pytest.raises(InstrumentUnreachable):
        drv.read_air_temperature()
    assert time.monotonic() - t0 < 0.5


def test_delayed_reply_raises_timeout(server, world):
    drv = driver_for(server, timeout_s=0.2, retries=0)
    world.faults.modbus_delay_s = 0.6
    t0 = time.monotonic()
    with pytest.raises(InstrumentTimeout):
        drv.read_air_temperature()
    assert time.monotonic() - t0 < 0.5
    drv.close()


def test_one_lost_reply_is_retried_transparently(chamber, world):
    world.faults.modbus_drop_next = 1
    assert chamber.read_setpoint() == 20.0
    assert world.faults.modbus_drop_next == 0


def test_device_exception_raises_instrument_error_with_the_code(server):
    # bench limits wider than the controller's range (max 190 degC): the device says no
    drv = driver_for(server, max_setpoint_c=300.0)
    with pytest.raises(InstrumentError) as refused:
        drv.write_setpoint(250.0)
    drv.close()
    assert not isinstance(refused.value, InstrumentTimeout)
    assert "Modbus exception 3 (ILLEGAL_VALUE)" in refused.value.device_message


def test_setpoint_outside_bench_limits_is_refused_with_nothing_written(chamber, world):
    with pytest.raises(LimitViolation):
        chamber.write_setpoint(181.0)
    with pytest.raises(LimitViolation):
        chamber.write_setpoint(-70.5)
    assert world.chamber.setpoint_c == 20.0


def test_ramp_beyond_the_bench_limit_is_refused_with_nothing_written(chamber, world):
    with pytest.raises(LimitViolation):
        chamber.write_ramp_rate(3.5)
    with pytest.raises(LimitViolation):
        chamber.write_ramp_rate(-1.0)
    assert world.chamber.ramp_c_per_min == 0.0


def test_eurotherm_profile_over_rtu_framing_keeps_one_decimal(world):
    with ChamberServer(world, "eurotherm_3200", port=0, rtu_framing=True) as srv:
        with driver_for(srv, transport="rtu_over_tcp", profile="eurotherm_3200") as drv:
            drv.write_setpoint(23.5)
            drv.write_ramp_rate(0.5)
            state = drv.read_state()
    assert (state.setpoint_c, state.ramp_c_per_min) == (23.5, 0.5)
    assert world.chamber.setpoint_c == 23.5


def test_settings_refuse_rtu_without_a_serial_port():
    with pytest.raises(ValueError, match="serial_port"):
        ChamberSettings(transport="rtu")
