"""The simulated RL-16's physics on its own: thermal response, output quantization, noise, status."""

import dataclasses

import allantools
import numpy as np
import pytest

from compensation import earth
from drivers.sim.gyro_physics import STATUS_LOCKED, STATUS_POWERED, STATUS_WARMING, GyroParams, GyroPhysics

SEED = 11
UP_AZIMUTH = earth.up_in_body(0.0, 0.0)        # gravity in the body, mount normal up
UP_ON_AXIS = earth.up_in_body(0.0, -55.0)      # gravity along the sensitive axis
NO_BIAS = dict(bias_offset_dph=0.0, flow_dph_per_c=0.0, flow_rate_dph_per_c_per_h=0.0,
               block_dph_per_c=0.0, block_dph_per_c2=0.0, warmup_fast_dph=0.0, warmup_slow_dph=0.0,
               hysteresis_dph=0.0)
NO_NOISE = dict(arw_deg_per_rt_h=0.0, instability_sigma_dph=(0.0, 0.0, 0.0))


def gyro(seed: int = SEED, keep_readings: bool = True, **changes) -> GyroPhysics:
    return GyroPhysics(dataclasses.replace(GyroParams(), **changes), seed,
                       keep_readings=keep_readings)


def hold(g: GyroPhysics, duration_s: float, step_s: float, air_c: float = 20.0,
         omega_dph: float = 10.0, up=UP_AZIMUTH) -> None:
    """Advance in steps of step_s (the last one shorter) with the inputs held."""
    left = duration_s
    while left > 1e-9:
        dt = min(step_s, left)
        g.advance(dt, air_c=air_c, omega_in_dph=omega_dph, up_body=up)
        left -= dt


def readings_every(g: GyroPhysics, duration_s: float, every_s: float, **inputs) -> np.ndarray:
    out = []
    for _ in range(int(duration_s / every_s)):
        hold(g, every_s, every_s, **inputs)
        out.append(g.temperatures())
    return np.array(out)


# --- thermal ------------------------------------------------------------------------------------
@pytest.mark.parametrize("new_air_c", [30.0, 10.0])
def test_unpowered_unit_follows_a_chamber_step_in_the_direction_of_the_step(new_air_c):
    g = gyro()
    hold(g, 1.0, 1.0, air_c=20.0)
    temps = readings_every(g, 8 * 3600.0, 60.0, air_c=new_air_c)
    direction = np.sign(new_air_c - 20.0)
    assert np.all(direction * (temps[-1] - 20.0) > 9.9)        # settled at the new air
    ten_minute_means = temps[:, 2].reshape(-1, 10).mean(axis=1)  # sensor noise averaged out
    assert np.all(direction * np.diff(ten_minute_means) > -0.01)  # housing moves one way only


def test_housing_leads_and_the_block_lags_by_tens_of_minutes():
    g = gyro()
    hold(g, 1.0, 1.0, air_c=20.0)
    temps = readings_every(g, 6 * 3600.0, 60.0, air_c=30.0)
    minutes_to_63 = [(np.argmax(temps[:, k] >= 26.32) + 1) for k in range(3)]  # 63 % of 10 degC
    t1_min, t2_min, housing_min = minutes_to_63
    assert 15 <= housing_min <= 40
    assert 40 <= t1_min <= 150 and 40 <= t2_min <= 150
    assert t1_min > housing_min and t2_min > housing_min


def test_self_heating_rises_a_few_degrees_then_settles():
    g = gyro()
    g.switch_on()
    temps = readings_every(g, 8 * 3600.0, 600.0, air_c=20.0)
    t1 = temps[:, 0]
    rise = t1[-1] - 20.0
    assert 1.0 <= rise <= 6.0
    assert t1[2] - 20.0 > 0.4 * rise                         # most of it in the first half hour
    assert abs(t1[-1] - t1[-7]) < 0.05 * rise               # the last hour is flat


def test_convection_changes_the_gradient_with_the_direction_of_gravity():
    diffs = []
    for up in (UP_AZIMUTH, UP_ON_AXIS):
        g = gyro()
        g.switch_on()
        t1, t2, _ = readings_every(g, 4 * 3600.0, 3600.0, up=up)[-1]
        diffs.append(t1 - t2)
    assert diffs[0] - diffs[1] == pytest.approx(0.63, abs=0.1)  # convection_c * change of up.axis


def test_temperature_readings_have_the_sensor_resolution():
    temps = readings_every(gyro(), 600.0, 10.0)
    np.testing.assert_allclose(temps * 100.0, np.round(temps * 100.0), atol=1e-9)


# --- output ---------------------------------------------------------------------------------------
def test_pulse_sum_equals_the_true_angle_within_one_pulse():
    g = gyro(**NO_BIAS, **NO_NOISE, pulse_weight_arcsec=0.9876)
    g.switch_on()
    hold(g, 2.0, 0.5, omega_dph=12.3456)                    # before laser lock: nothing counted
    g.take_samples()
    rates = np.random.default_rng(3).uniform(-40.0, 40.0, 7200)  # deg/h, a new one every 0.5 s
    for rate in rates:
        g.advance(0.5, air_c=20.0, omega_in_dph=rate, up_body=UP_AZIMUTH)
    _, pulses = g.take_samples()
    assert pulses.dtype == np.int64
    true_pulses = np.sum(rates * 0.5) / 0.9876             # deg/h * s = arcsec
    assert abs(pulses.sum() - true_pulses) < 1.0


def test_one_pulse_per_second_is_one_degree_per_hour():
    g = gyro(**NO_BIAS, **NO_NOISE)
    g.switch_on()
    hold(g, 3602.0, 0.5, omega_dph=15.0)
    _, pulses = g.take_samples()
    assert pulses.sum() == pytest.approx(3600 * 15.0, abs=1)  # 1 h at 15 deg/h = 54000 arcsec


def test_output_does_not_depend_on_how_advance_is_chunked():
    outputs = []
    for step_s in (0.5, 0.37, 60.0):
        g = gyro()
        g.switch_on()
        for air_c, omega in ((20.0, 11.0), (25.0, -3.0), (18.0, 7.5)):  # held 20 min each
            hold(g, 1200.0, step_s, air_c=air_c, omega_dph=omega)
        outputs.append(g.take_readings())
    for uptime, pulses, readings in outputs[1:]:
        np.testing.assert_allclose(uptime, outputs[0][0], atol=1e-9)
        np.testing.assert_array_equal(pulses, outputs[0][1])
        np.testing.assert_allclose(readings, outputs[0][2], atol=1e-9)


def test_same_seed_gives_the_same_output_and_another_seed_does_not():
    runs = []
    for seed in (SEED, SEED, SEED + 1):
        g = gyro(seed)
        g.switch_on()
        hold(g, 600.0, 0.5)
        runs.append(g.take_samples()[1])
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_samples_come_on_the_sample_grid_after_laser_lock():
    g = gyro()
    g.switch_on()
    hold(g, 10.0, 0.5)
    uptime, _ = g.take_samples()
    np.testing.assert_allclose(uptime, np.arange(21, 101) * 0.1)  # lock at 2 s, 10 Hz grid


def test_status_reports_power_lock_and_warm_up():
    g = gyro()
    assert g.status == 0 and g.uptime_s == 0.0
    g.switch_on()
    hold(g, 1.0, 0.5)
    assert g.status == STATUS_POWERED | STATUS_WARMING
    hold(g, 2.0, 0.5)
    assert g.status == STATUS_POWERED | STATUS_LOCKED | STATUS_WARMING
    hold(g, 600.0, 60.0)
    assert g.status == STATUS_POWERED | STATUS_LOCKED
    assert g.uptime_s == pytest.approx(603.0)
    g.switch_off()
    assert g.status == 0 and g.uptime_s == 0.0


# --- noise ----------------------------------------------------------------------------------------
def one_second_rates(duration_s: float, **changes) -> np.ndarray:
    """Settled, noise-only rate (deg/h) at 1 s: the run advanced in one vectorized call."""
    g = gyro(keep_readings=False, **NO_BIAS, **changes)
    g.switch_on()
    hold(g, duration_s + 2.0, duration_s + 2.0, omega_dph=0.0)
    _, pulses = g.take_samples()
    return pulses[: pulses.size // 10 * 10].reshape(-1, 10).sum(axis=1) * 1.0  # arcsec/s = deg/h


def test_angle_random_walk_is_three_thousandths_degree_per_root_hour():
    rates = one_second_rates(6 * 3600.0, instability_sigma_dph=(0.0, 0.0, 0.0))
    taus, adev, _, _ = allantools.oadev(rates, rate=1.0, data_type="freq", taus=[512.0, 1024.0])
    arw = adev * np.sqrt(taus / 3600.0)  # deg/h * sqrt(h) on the -1/2 line
    np.testing.assert_allclose(arw, 0.003, rtol=0.2)


def test_bias_instability_is_about_five_thousandths_degree_per_hour():
    rates = one_second_rates(30 * 3600.0, arw_deg_per_rt_h=0.0)
    taus, adev, _, _ = allantools.oadev(rates, rate=1.0, data_type="freq",
                                        taus=[2048.0, 4096.0, 8192.0])
    assert 0.003 <= adev.max() / 0.664 <= 0.008


def test_an_up_pass_reads_the_hysteresis_above_a_down_pass_after_any_soak():
    g = gyro(**{**NO_BIAS, "hysteresis_dph": 0.004}, **NO_NOISE)
    g.switch_on()
    levels = []
    for air_c in (0.0, 40.0, 0.0):          # far beyond the memory's 2 degC width each way
        hold(g, 12 * 3600.0, 60.0, air_c=air_c)
        g.take_truth()
        hold(g, 600.0, 60.0, air_c=air_c)
        levels.append(g.take_truth()[2].mean())
    assert levels[1] - levels[2] == pytest.approx(0.004, rel=1e-3)   # reached from below minus from above
    offset = g.turn_on_draws[-1].bias_offset_dph                       # this switch-on's own null bias
    assert levels[1] - offset == pytest.approx(0.002, rel=1e-3)      # half the difference each way


def test_the_hysteresis_memory_survives_a_snapshot():
    a = gyro(hysteresis_dph=0.004)
    a.switch_on()
    hold(a, 3 * 3600.0, 60.0, air_c=40.0)
    a.take_truth()
    b = gyro(hysteresis_dph=0.004)
    b.restore(a.snapshot())
    for g in (a, b):
        hold(g, 3600.0, 60.0, air_c=0.0)
    np.testing.assert_array_equal(a.take_truth()[2], b.take_truth()[2])
