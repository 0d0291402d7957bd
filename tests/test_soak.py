"""The soak step's stability test: the chamber air in tolerance and, if asked, the housing
temperature changing slowly, read over a window long enough for the sensor's resolution."""

import pytest

from bench.steps.soak import HOUSING_RATE_WINDOW_S, HousingRate
from tests.test_faults import make_run


def test_the_housing_rate_is_unknown_until_its_window_is_covered():
    rate = HousingRate()
    assert rate.add(0.0, 20.0) is None
    assert rate.add(HOUSING_RATE_WINDOW_S - 1.0, 20.0) is None
    assert rate.add(HOUSING_RATE_WINDOW_S, 20.0) == 0.0


def test_a_slow_drift_read_at_0_01_degc_resolution_passes_a_limit_that_consecutive_readings_never_would():
    """0.001 degC/min seen through a 0.01 degC sensor, polled every 1 bench s: consecutive readings
    step 0.6 degC/min whenever the reading ticks; over the window the rate reads about 0.001."""
    rate, seen = HousingRate(), []
    for t in range(0, 1200):
        seen.append(rate.add(float(t), round(20.0 + 0.001 * t / 60.0, 2)))
    assert seen[-1] == pytest.approx(0.001, abs=0.002 + 1e-9)


def test_a_missing_reading_keeps_the_window_and_a_ramp_reads_its_rate():
    rate = HousingRate()
    for t in range(0, 601, 10):
        rate.add(float(t), None if t % 100 == 0 else 20.0 + 0.5 * t / 60.0)
    assert rate.add(610.0, None) == pytest.approx(0.5, rel=1e-6)


def test_a_soak_that_waits_for_the_housing_ends_once_the_housing_settles(tmp_path):
    """On the twin: after the air is stable the housing still moves for tens of minutes; a soak asked
    for 0.01 degC/min on it ends (it never did when the rate came from two consecutive readings)."""
    run = make_run(tmp_path, """\
procedure: {name: soak_housing, version: "0.1"}
steps:
  - set_temperature: {setpoint_c: 25, ramp_c_per_min: 3}
  - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 600, housing_max_rate_c_per_min: 0.01}
""")
    try:
        outcome = run.runner.start()
    finally:
        run.close()
    assert outcome.status == "completed", outcome.message
