"""Gyro driver at byte level: exact python-can serial transcripts (tests.support.transcript) over
a real loopback socket, and frame sequences over python-can's virtual bus. No simulator physics
here (test_gyro_sim)."""

import socket
import time
from itertools import count

import can
import numpy as np
import pytest

from drivers import gyro_frames as gf
from drivers.clock import BenchClock
from drivers.errors import InstrumentError, InstrumentTimeout, InstrumentUnreachable
from drivers.gyro import GyroDriver, GyroSettings
from tests.support.gyro_samples import wait_for_samples
from tests.support.transcript import Transcript

# python-can serial framing: aa | timestamp ms u32 | dlc | arbitration id u32 | data | bb
REQUEST_IDENTITY = bytes.fromhex("aa 00000000 08 01020000 03 00 00 00 00 00 00 ed bb")
POWER_ON = bytes.fromhex("aa 00000000 08 01020000 01 00 00 00 00 00 00 57 bb")
IDENTITY = bytes.fromhex("aa 00000000 08 81030000 96 2a 00 01 04 e8 03 df bb")   # RL16-0042 fw 1.4 10 Hz
IDENTITY_2KHZ = bytes.fromhex("aa 00000000 08 81030000 96 2a 00 01 04 d0 87 16 bb")  # the same at 2 kHz
IDENTITY_LAYOUT_1 = bytes.fromhex("aa 00000000 08 81030000 16 2a 00 01 04 e8 03 7e bb")  # 10 Hz, 0.01 Hz counts
UPTIME_OFF = bytes.fromhex("aa 00000000 08 81040000 00 00 00 00 00 00 00 0a bb")  # n 0, status 0
UPTIME_ON = bytes.fromhex("aa 00000000 08 81040000 00 00 00 00 05 00 00 83 bb")   # n 0, powered+warming
UPTIME_100 = bytes.fromhex("aa 00000000 08 81040000 64 00 00 00 03 00 00 5e bb")  # n 100, locked
UPTIME_104 = bytes.fromhex("aa 00000000 08 81040000 68 00 00 00 03 00 00 e5 bb")  # n 104, locked
RATE_101 = bytes.fromhex("aa 00000000 08 81010000 65 00 02 00 00 00 03 7c bb")    # 2 pulses
RATE_102 = bytes.fromhex("aa 00000000 08 81010000 66 00 01 00 00 00 03 25 bb")    # 1 pulse
RATE_104 = bytes.fromhex("aa 00000000 08 81010000 68 00 02 00 00 00 03 9a bb")    # (103 lost)
RATE_105_BAD = bytes.fromhex("aa 00000000 08 81010000 69 00 03 00 00 00 03 c7 bb")  # bit flipped
RATE_106 = bytes.fromhex("aa 00000000 08 81010000 6a 00 01 00 00 00 03 9e bb")
TEMPERATURE = bytes.fromhex("aa 00000000 08 81020000 66 08 e9 07 1b 08 6a 72 bb")  # 21.5 20.25 20.75

_channels = count()


@pytest.fixture
def clock():
    return BenchClock(speed=1.0, start_s=1_000_000.0)


def serial_driver(device: Transcript, clock: BenchClock, **settings) -> GyroDriver:
    return GyroDriver(GyroSettings(**{"interface": "serial", "channel": device.url,
                                      "timeout_s": 1.0, **settings}), clock)


def test_connect_and_power_on_write_exact_serial_bytes():
    with (Transcript([(REQUEST_IDENTITY, IDENTITY + UPTIME_OFF), (POWER_ON, UPTIME_ON)]) as device,
          serial_driver(device, BenchClock()) as driver):
        driver.power_on()


def test_power_on_returns_only_once_the_interface_reports_powered():
    with (Transcript([(REQUEST_IDENTITY, IDENTITY + UPTIME_OFF), (POWER_ON, UPTIME_OFF)]) as device,
          serial_driver(device, BenchClock(), timeout_s=0.3) as driver,
          pytest.raises(InstrumentTimeout, match="powered")):
        driver.power_on()


def test_canned_serial_stream_gives_samples_on_the_gyro_time_base(clock):
    stream = (IDENTITY + UPTIME_100 + RATE_101 + RATE_102 + RATE_104 + RATE_105_BAD + RATE_106
              + TEMPERATURE)
    with (Transcript([(REQUEST_IDENTITY, stream)]) as device,
          serial_driver(device, clock) as driver):
        samples, lost, counter = wait_for_samples(driver, 4)
        stats = driver.stats()
        temps = driver.latest_temperatures()
    assert samples["uptime_s"] == pytest.approx([10.1, 10.2, 10.4, 10.6])
    assert samples["pulses"].tolist() == [2, 1, 2, 1]
    assert samples["pulses"].dtype == np.int64
    assert counter == 101
    assert lost == 2                                  # 103 never came, 105 came corrupt
    assert (stats.lost, stats.corrupt, stats.frames) == (1, 1, 8)
    assert (temps.t1_c, temps.t2_c, temps.housing_c, temps.uptime_s) == pytest.approx(
        (21.5, 20.25, 20.75, 10.6))


def test_sample_bench_time_is_switch_on_estimate_plus_uptime(clock):
    with (Transcript([(REQUEST_IDENTITY, IDENTITY + UPTIME_100 + RATE_101 + RATE_102)]) as device,
          serial_driver(device, clock) as driver):
        samples, _, _ = wait_for_samples(driver, 2)
    switch_on = samples["t_s"] - samples["uptime_s"]
    assert switch_on[0] == switch_on[1]
    # the uptime frame left "now" with 100 samples done: switch-on was 10 s before its arrival
    assert clock.now() - 10.0 - 1.0 < switch_on[0] < clock.now() - 10.0


def test_identity_reports_the_serial_number_and_firmware():
    with (Transcript([(REQUEST_IDENTITY, IDENTITY + UPTIME_OFF),
                      (REQUEST_IDENTITY, IDENTITY + UPTIME_OFF)]) as device,
          serial_driver(device, BenchClock()) as driver):
        identity = driver.identity()
        assert driver.serial_number == "RL16-0042"
        assert driver.sample_interval_s == pytest.approx(0.1)
    assert (identity.kind, identity.serial, identity.firmware) == ("gyro", "RL16-0042", "1.4")
    assert identity.link == f"can serial:{device.url} node 1"


@pytest.mark.parametrize("identity, interval_s", [(IDENTITY_2KHZ, 0.0005), (IDENTITY_LAYOUT_1, 0.1)])
def test_the_sample_interval_comes_from_either_identity_layout(identity, interval_s):
    """2 kHz (beyond the first layout's 655.35 Hz) and a first-generation interface's frame alike."""
    with (Transcript([(REQUEST_IDENTITY, identity + UPTIME_OFF), (REQUEST_IDENTITY, identity + UPTIME_OFF)]) as device,
          serial_driver(device, BenchClock()) as driver):
        assert driver.identity().serial == "RL16-0042"
        assert driver.sample_interval_s == pytest.approx(interval_s)


def test_reconnects_on_the_next_call_after_the_link_drops(clock):
    """The interface hangs up after its first stream; the driver's next call dials again."""
    first = IDENTITY + UPTIME_100 + RATE_101 + RATE_102
    second = IDENTITY + UPTIME_104 + RATE_104 + RATE_106
    with (Transcript([(REQUEST_IDENTITY, first)], [(REQUEST_IDENTITY, second)]) as device,
          serial_driver(device, clock) as driver):
        samples, lost, _ = wait_for_samples(driver, 4)
    assert samples["uptime_s"] == pytest.approx([10.1, 10.2, 10.4, 10.6])
    assert lost == 2                        # 103 and 105 were sent while the link was down


def test_unreachable_port_raises_instrument_unreachable():
    spare = socket.create_server(("127.0.0.1", 0))
    port = spare.getsockname()[1]
    spare.close()
    driver = GyroDriver(GyroSettings(interface="serial", channel=f"socket://127.0.0.1:{port}"),
                        BenchClock())
    with pytest.raises(InstrumentUnreachable):
        driver.connect()


def test_calls_before_connect_are_refused():
    driver = GyroDriver(GyroSettings(channel="gyro-unconnected"), BenchClock())
    with pytest.raises(InstrumentError, match="not connected"):
        driver.read_block()


def test_udp_multicast_interface_is_refused_in_settings():
    with pytest.raises(ValueError, match="udp_multicast"):
        GyroSettings(interface="udp_multicast")


# --- frame sequences over the virtual bus -------------------------------------------------

@pytest.fixture
def bus_pair(clock):
    """A driver and a raw python-can virtual bus standing in for the gyro interface's wires."""
    channel = f"gyro-driver-test-{next(_channels)}"
    driver = GyroDriver(GyroSettings(channel=channel, timeout_s=0.3), clock)
    gyro_side = can.Bus(interface="virtual", channel=channel)
    driver.connect()
    yield driver, gyro_side
    driver.close()
    gyro_side.shutdown()


def send(bus: can.BusABC, arbitration_id: int, payload: bytes) -> None:
    bus.send(can.Message(arbitration_id=arbitration_id, data=payload, is_extended_id=False))


IDS = gf.FrameIds(1)


def announce(bus: can.BusABC, sample_number: int, status: int = 0x03) -> None:
    send(bus, IDS.identity, gf.encode_identity(gf.IdentityFrame("RL16-0042", (1, 4), 10.0)))
    send(bus, IDS.uptime, gf.encode_uptime(gf.UptimeFrame(sample_number, status)))


def test_counter_wrap_is_not_a_gap(bus_pair):
    driver, gyro = bus_pair
    announce(gyro, 65534)
    for n in (65535, 65536, 65537):                   # counters 65535, 0, 1
        send(gyro, IDS.rate, gf.encode_rate(gf.RateFrame(n, 1, 3)))
    samples, lost, counter = wait_for_samples(driver, 3)
    assert samples["uptime_s"] == pytest.approx([6553.5, 6553.6, 6553.7])
    assert (lost, driver.stats().lost, counter) == (0, 0, 65535)


def test_samples_before_the_first_uptime_frame_are_placed_once_it_arrives(bus_pair):
    driver, gyro = bus_pair
    for n in (7, 8):
        send(gyro, IDS.rate, gf.encode_rate(gf.RateFrame(n, 1, 3)))
    announce(gyro, 8)
    samples, _, _ = wait_for_samples(driver, 2)
    assert samples["uptime_s"] == pytest.approx([0.7, 0.8])


def test_switch_off_and_on_starts_a_new_operating_time(bus_pair):
    driver, gyro = bus_pair
    announce(gyro, 50)
    send(gyro, IDS.rate, gf.encode_rate(gf.RateFrame(51, 1, 3)))
    send(gyro, IDS.uptime, gf.encode_uptime(gf.UptimeFrame(0, 0x00)))      # off
    send(gyro, IDS.uptime, gf.encode_uptime(gf.UptimeFrame(0, 0x05)))      # on again
    send(gyro, IDS.rate, gf.encode_rate(gf.RateFrame(21, 1, 3)))
    samples, lost, _ = wait_for_samples(driver, 2)
    assert samples["uptime_s"] == pytest.approx([5.1, 2.1])
    assert samples["t_s"][1] > samples["t_s"][0]
    assert lost == 0


def test_temperature_frame_before_switch_on_has_zero_uptime(bus_pair, clock):
    driver, gyro = bus_pair
    announce(gyro, 0, status=0x00)
    send(gyro, IDS.temperature, gf.encode_temperature(gf.TemperatureFrame(19.9, 20.0, 20.1, 0)))
    deadline = time.monotonic() + 2.0
    while driver.latest_temperatures() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    temps = driver.latest_temperatures()
    assert temps.uptime_s == 0.0
    assert temps.housing_c == pytest.approx(20.1)
    assert abs(temps.t_s - clock.now()) < 1.0


def test_frames_of_another_node_are_ignored(bus_pair):
    driver, gyro = bus_pair
    other = gf.FrameIds(2)
    send(gyro, other.identity, gf.encode_identity(gf.IdentityFrame("RL16-0007", (1, 0), 10.0)))
    announce(gyro, 10)
    deadline = time.monotonic() + 2.0
    while driver.stats().frames < 2 and time.monotonic() < deadline:
        time.sleep(0.002)
    assert driver.serial_number == "RL16-0042"
    assert driver.stats().frames == 2


def test_identity_times_out_when_nothing_answers(bus_pair):
    driver, _ = bus_pair
    started = time.monotonic()
    with pytest.raises(InstrumentTimeout, match="identity"):
        driver.identity()
    assert time.monotonic() - started < 1.0


def test_last_frame_age_grows_while_the_gyro_sends_nothing(bus_pair):
    driver, gyro = bus_pair
    announce(gyro, 10)
    time.sleep(0.05)
    assert driver.stats().last_frame_age_s < 0.2      # wall s
    time.sleep(0.3)
    assert driver.stats().last_frame_age_s > 0.2      # the gyro_silent hold reads this age


def test_a_burst_of_40000_rate_frames_arrives_whole_and_in_order(clock):
    """A link that delivers frames faster than it is read (a busy host catching up) loses none; how
    many frames per CPU s the receive path decodes is benchmarks/bench_gyro_receive.py's figure."""
    n = 40_000
    frames = IDENTITY + UPTIME_100 + b"".join(
        gf.encode_serial_frame(IDS.rate, gf.encode_rate(gf.RateFrame(101 + i, 1, 3)))
        for i in range(n))
    with (Transcript([(REQUEST_IDENTITY, frames)]) as device,
          serial_driver(device, clock) as driver):
        samples, lost, _ = wait_for_samples(driver, n, timeout_s=30.0)
    assert len(samples["pulses"]) == n and lost == 0
    np.testing.assert_array_equal(samples["pulses"], np.ones(n))


def test_a_burst_more_than_half_a_counter_turn_behind_its_uptime_frame_is_placed_in_sequence(bus_pair):
    """The twin sends a round's uptime frame before its rate frames; a reader that fell behind gets
    a burst whose first samples are over half a turn older than the uptime frame's number: they
    continue from the last sample received, not a turn into the future (seen: "lost 65536")."""
    driver, gyro = bus_pair
    announce(gyro, 100)
    for n in range(101, 111):
        send(gyro, IDS.rate, gf.encode_rate(gf.RateFrame(n, 1, 3)))
    wait_for_samples(driver, 10)
    burst = 40_000
    send(gyro, IDS.uptime, gf.encode_uptime(gf.UptimeFrame(110 + burst, 0x03)))
    for n in range(111, 111 + burst):
        send(gyro, IDS.rate, gf.encode_rate(gf.RateFrame(n, 1, 3)))
    samples, lost, counter = wait_for_samples(driver, burst, timeout_s=60)
    assert samples["uptime_s"][0] == pytest.approx(11.1) and samples["uptime_s"][-1] == pytest.approx(4011.0)
    assert (lost, driver.stats().lost, counter) == (0, 0, 111)
