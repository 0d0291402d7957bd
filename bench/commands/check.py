"""`bench check`: connect to every instrument of the bench, print identities and live readings.

It takes the bench's lock like a run: a second process on a running bench's serial ports and Modbus
link would steal frames from the run or interleave with its commands."""

import argparse
import sys
import time
from pathlib import Path

from bench.exit_codes import ExitCode


def add_parser(sub) -> None:
    p = sub.add_parser("check", help="reach every instrument, print identities and live values",
                       description=__doc__ + "\nExits 5 naming each instrument it cannot reach.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, help="bench config (default: config/bench.yaml, the simulated bench)")
    p.add_argument("--seconds", type=float, default=2.0, help="wall seconds of gyro data to look at")
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.config import load_bench_config
    from bench.engine.lock import BenchLock

    loaded = load_bench_config(args.config)
    cfg = loaded.config
    with BenchLock(cfg.station) as lock:
        lock.acquire("bench check")
        print(f"bench {cfg.station} ({'simulated, embedded' if cfg.simulated else 'instruments'}) "
              f"config {loaded.path}")
        return _check(loaded, args.seconds)


def _check(loaded, seconds: float) -> int:
    from bench.engine.session import BenchSession
    from drivers.errors import InstrumentError

    session = BenchSession(loaded)
    try:
        session.open(tolerate_unreachable=True)
        for name, identity in session.identities.items():
            print(f"  {name:8s} {identity}")
        for name, exc in session.failures.items():
            print(f"  {name:8s} UNREACHABLE: {exc}", file=sys.stderr)
        try:
            if "chamber" in session.identities:
                c = session.chamber.read_state()
                print(f"  chamber  air {c.air_c:.2f} degC, set point {c.setpoint_c:.2f} degC, "
                      f"ramp {c.ramp_c_per_min:g} degC/min, {'running' if c.running else 'stopped'}, "
                      f"alarm {f'YES (code {c.alarm.code})' if c.alarm.active else 'no'}")
            if "table" in session.identities:
                t = session.table.read_state()
                print(f"  table    outer {t.outer_deg:.3f} deg, inner {t.inner_deg:.3f} deg, rates "
                      f"{t.outer_rate_dps:.3f}/{t.inner_rate_dps:.3f} deg/s, interlock "
                      f"{'closed' if t.interlock_closed else 'open (a procedure closes it before its first move)'}")
            if "logger" in session.identities:
                _logger_readings(session.logger)
            if "gyro" in session.identities:
                _gyro_readings(session.gyro, seconds)
        except InstrumentError as exc:
            print(f"  reading failed: {exc}", file=sys.stderr)
            return ExitCode.FAULT
    finally:
        session.close()
    if session.failures:
        print(f"cannot reach: {', '.join(session.failures)}", file=sys.stderr)
        return ExitCode.FAULT
    return ExitCode.OK


def _gyro_readings(gyro, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    pulses, n = 0, 0
    while time.monotonic() < deadline:
        time.sleep(0.1)
        block = gyro.read_block()
        pulses += int(block.pulses.sum())
        n += len(block.pulses)
    temps = gyro.latest_temperatures()
    stats = gyro.stats()
    if not n:
        print(f"  gyro     no rate samples in {seconds:g} s: the gyro is switched off (a procedure's "
              f"power_gyro step switches it on)")
        return
    rate = pulses * gyro.pulse_weight_arcsec / (n * gyro.sample_interval_s)
    print(f"  gyro     {n} samples, mean rate {rate:.2f} deg/h, frames {stats.frames}, lost {stats.lost}, "
          f"corrupt {stats.corrupt}")
    if temps is not None:
        print(f"  gyro     T1 {temps.t1_c:.2f} degC, T2 {temps.t2_c:.2f} degC, housing {temps.housing_c:.2f} "
              f"degC, operating time {temps.uptime_s:.0f} s")


def _logger_readings(logger) -> None:
    """One line per configured channel: name, reading (or why there is none), where it sits."""
    places = {c.name: c for c in logger.settings.channels}
    for reading in logger.read().channels:
        place = places[reading.name]
        value = (f"{reading.temperature_c:7.1f} degC" if reading.temperature_c is not None
                 else f"{reading.state.value.upper()} ({reading.evidence})")
        print(f"  logger   {reading.name:14s} {value}  input {place.input}, {place.sensor}, "
              f"{place.location or 'location not given'}")
