"""The twin's imperfections: turn-on to turn-on scatter of the bias and a misaligned table.

Both exist so that acceptance on a separate switch-on and the Earth-rate self-check have something
to find; with their defaults (small scatter, perfect table) the default unit stays a good unit.
"""

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.clock import BenchClock
from drivers.gyro import GyroSettings, open_gyro
from drivers.sim import kinematics, offline
from drivers.sim.gyro_physics import GyroParams, GyroPhysics, TurnOnDraw
from drivers.sim.gyro_server import GyroServer
from drivers.sim.simulated_bench import SimulatedBench
from drivers.sim.world import World
from drivers.sim.world_params import WorldParams, load_world_params

LAT = 50.45      # deg
TILT = 55.0      # deg, the fixture
CONFIG = Path(__file__).resolve().parents[1] / "config" / "world_sim.yaml"
SWITCH_ONS = 200
UP = kinematics.up_in_body(0.0, 0.0, TILT)
NO_NOISE = dict(arw_deg_per_rt_h=0.0, instability_sigma_dph=(0.0, 0.0, 0.0))
A = kinematics.EARTH_RATE_DPH * np.cos(np.radians(LAT)) * np.sin(np.radians(TILT))  # horizontal part, deg/h


def draws(seeds, **changes):
    params = dataclasses.replace(GyroParams(), **changes)
    return [offline.simulate_with_truth(offline.warmup_plan(5.0), gyro_params=params, seed=s).turn_on
            for s in seeds]


@pytest.fixture(scope="module")
def many_switch_ons():
    return draws(range(SWITCH_ONS))


# --- turn-on to turn-on repeatability ------------------------------------------------------------
@pytest.mark.parametrize("field, sigma, centre", [("bias_offset_dph", 0.005, 0.0), ("warmup_scale", 0.10, 1.0)])
def test_draws_over_many_switch_ons_scatter_with_the_configured_sigma(many_switch_ons, field, sigma, centre):
    values = np.array([getattr(d, field) for d in many_switch_ons])
    assert GyroParams().turn_on_bias_sigma_dph == 0.005 and GyroParams().turn_on_warmup_sigma == 0.10
    # a sample std of n normal draws scatters by sigma / sqrt(2 (n - 1)), its mean by sigma / sqrt(n)
    assert values.std(ddof=1) == pytest.approx(sigma, abs=3 * sigma / np.sqrt(2 * (SWITCH_ONS - 1)))
    assert values.mean() == pytest.approx(centre, abs=3 * sigma / np.sqrt(SWITCH_ONS))


def test_the_same_seed_draws_the_same_and_another_seed_does_not():
    first, again, other = draws([4, 4, 5])
    assert first == again
    assert first != other


def test_zero_sigmas_draw_nothing():
    assert set(draws(range(3), turn_on_bias_sigma_dph=0.0, turn_on_warmup_sigma=0.0)) == {
        TurnOnDraw(0.0, 1.0)}


def test_a_power_cycle_draws_anew_and_a_repeated_power_on_does_not():
    g = GyroPhysics(GyroParams(), seed=3)
    g.switch_on()
    g.advance(60.0, air_c=20.0, omega_in_dph=0.0, up_body=UP)
    g.switch_on()                            # already on: not a switch-on
    assert len(g.turn_on_draws) == 1
    g.switch_off()
    g.switch_on()
    first, second = g.turn_on_draws
    assert first != second


def test_the_draw_shifts_the_noise_free_bias_by_its_offset_and_scales_the_warm_up():
    """Same seed with and without scatter: the thermal state is the same, so the noise-free biases
    differ by exactly offset + (scale - 1) * warm-up(t)."""
    plan = offline.warmup_plan(1800.0)
    scattered, nominal = (offline.simulate_with_truth(plan, gyro_params=params, seed=9) for params in
                          (GyroParams(), dataclasses.replace(GyroParams(), turn_on_bias_sigma_dph=0.0,
                                                             turn_on_warmup_sigma=0.0)))
    p, draw = GyroParams(), scattered.turn_on
    # the truth is the 1 s mean of the bias at the second's ten samples, 0.1 ... 1.0 s before its end
    uptime = scattered.frame["time_s"].to_numpy()[:, None] - np.arange(0.0, 1.0, 0.1)
    warmup = np.mean(p.warmup_fast_dph * np.exp(-uptime / p.warmup_fast_tau_s)
                     + p.warmup_slow_dph * np.exp(-uptime / p.warmup_slow_tau_s), axis=1)
    np.testing.assert_allclose(scattered.truth["bias_true_dph"] - nominal.truth["bias_true_dph"],
                               draw.bias_offset_dph + (draw.warmup_scale - 1.0) * warmup, rtol=0, atol=1e-12)


def test_without_noise_the_output_pays_out_the_noise_free_truth_to_the_pulse():
    params = dataclasses.replace(GyroParams(), **NO_NOISE)
    run = offline.simulate_with_truth(offline.orientation_4x4_plan(dwell_s=300.0, warmup_s=300.0),
                                      gyro_params=params, seed=2)
    paid_arcsec = np.cumsum(run.frame["rate_dph"])        # deg/h over 1 s = arcsec
    true_arcsec = np.cumsum(run.truth["rate_true_dph"])
    assert np.abs(paid_arcsec - true_arcsec).max() < 1.0  # quantization only: the carry is under one pulse


def test_the_noise_free_output_is_the_true_rate_plus_the_noise_free_bias():
    truth = offline.simulate_with_truth(offline.warmup_plan(60.0), seed=1).truth
    assert list(truth.columns) == list(offline.TRUTH_COLUMNS)
    np.testing.assert_array_equal(truth["rate_true_dph"], truth["omega_true_dph"] + truth["bias_true_dph"])


def test_the_twin_keeps_no_truth_where_it_keeps_no_readings():
    with pytest.raises(RuntimeError, match="keep_readings"):
        GyroPhysics(GyroParams(), seed=1).take_truth()


def test_a_power_command_over_the_wire_is_a_switch_on():
    world = World(BenchClock(speed=1000.0), gyro=GyroPhysics(GyroParams(), seed=7))
    server = GyroServer(world, interface="virtual", channel="gyro-sim-test-scatter")
    server.start()
    driver = open_gyro(GyroSettings(interface="virtual", channel=server.channel), world.clock)
    try:
        driver.connect()
        for _ in range(2):
            driver.power_on()
            time.sleep(0.01)
            driver.power_off()
        driver.power_on()
    finally:
        driver.close()
        server.stop()
    assert len(world.gyro.turn_on_draws) == 3
    assert len(set(world.gyro.turn_on_draws)) == 3


# --- table misalignment ----------------------------------------------------------------------------
def azimuth_group(alignment: kinematics.TableAlignment) -> dict[str, float]:
    """Earth rate the gyro truly sees at N, E, S, W, deg/h."""
    rates = kinematics.earth_rate_on_axis(np.array([0.0, 90.0, 180.0, 270.0]), 0.0, LAT, TILT, alignment)
    return dict(zip("NESW", rates, strict=True))


def test_an_aligned_table_is_the_identity():
    np.testing.assert_array_equal(kinematics.ALIGNED.matrix(), np.eye(3))
    assert load_world_params(CONFIG) == WorldParams()   # the shipped world: defaults, table aligned


def test_a_table_zero_off_north_moves_n_minus_s_and_e_minus_w_as_the_geometry_says():
    """Azimuth az + d: N - S = 2 A cos d, E - W = -2 A sin d, A = Omega_E cos(lat) sin(tilt)."""
    d = np.radians(0.2)
    true, nominal = azimuth_group(kinematics.TableAlignment(azimuth_offset_deg=0.2)), azimuth_group(kinematics.ALIGNED)
    assert (true["N"] - true["S"]) - (nominal["N"] - nominal["S"]) == pytest.approx(2 * A * (np.cos(d) - 1), abs=1e-9)
    assert (true["E"] - true["W"]) - (nominal["E"] - nominal["W"]) == pytest.approx(-2 * A * np.sin(d), abs=1e-9)
    # first order: d(Omega)/d(az) = -A sin(az) per rad, -A at E and +A at W; the rest is A d^3 / 3
    assert true["E"] - true["W"] == pytest.approx(-2 * A * d, abs=A * d**3)


def test_an_outer_axis_leaning_north_tilts_the_azimuth_plane_through_north_and_south():
    e = np.radians(0.3)
    rates = azimuth_group(kinematics.TableAlignment(outer_tilt_deg=0.3, outer_tilt_toward_deg=0.0))
    lat, tilt = np.radians(LAT), np.radians(TILT)
    omega = kinematics.EARTH_RATE_DPH
    # the N axis leans further toward north (tilt + e), the S axis less toward south (tilt - e)
    assert rates["N"] == pytest.approx(omega * (np.sin(lat) * np.cos(tilt + e) + np.cos(lat) * np.sin(tilt + e)),
                                       abs=1e-9)
    assert rates["S"] == pytest.approx(omega * (np.sin(lat) * np.cos(tilt - e) - np.cos(lat) * np.sin(tilt - e)),
                                       abs=1e-9)


@pytest.mark.parametrize("toward", [0.0, 90.0, 200.0])
def test_on_the_outer_axis_the_gyro_sees_the_lean_of_that_axis(toward):
    """R positions: the axis is the outer axis, e from the vertical toward azimuth b."""
    e, b, lat = np.radians(0.5), np.radians(toward), np.radians(LAT)
    alignment = kinematics.TableAlignment(azimuth_offset_deg=1.0, outer_tilt_deg=0.5, outer_tilt_toward_deg=toward)
    expected = kinematics.EARTH_RATE_DPH * (np.sin(lat) * np.cos(e) + np.cos(lat) * np.sin(e) * np.cos(b))
    rates = kinematics.earth_rate_on_axis(np.array([0.0, 90.0, 180.0, 270.0]), -TILT, LAT, TILT, alignment)
    np.testing.assert_allclose(rates, expected, rtol=0, atol=1e-9)


def test_a_misaligned_world_keeps_the_nominal_angles_and_omega0_while_the_gyro_sees_the_truth():
    alignment = kinematics.TableAlignment(azimuth_offset_deg=0.2)
    plan = offline.orientation_4x4_plan(dwell_s=60.0, warmup_s=10.0)
    runs = [offline.simulate_with_truth(plan, alignment=a, seed=1) for a in (kinematics.ALIGNED, alignment)]
    aligned, misaligned = (r.frame for r in runs)
    for column in ("outer_deg", "inner_deg", "omega0_dph"):
        np.testing.assert_array_equal(misaligned[column], aligned[column])
    still = misaligned["valid"].to_numpy()
    np.testing.assert_allclose(runs[0].truth["omega_true_dph"][still], aligned["omega0_dph"][still], rtol=0, atol=1e-9)
    means = runs[1].truth["omega_true_dph"][still].groupby(misaligned["label"][still]).mean()
    d = np.radians(0.2)
    assert means["N"] - means["S"] == pytest.approx(2 * A * np.cos(d), abs=1e-9)
    assert means["E"] - means["W"] == pytest.approx(-2 * A * np.sin(d), abs=1e-9)


def test_the_world_config_carries_the_alignment_to_the_simulated_bench(tmp_path):
    config = tmp_path / "world.yaml"
    config.write_text("table_alignment: {azimuth_offset_deg: 0.2, outer_tilt_deg: 0.01, outer_tilt_toward_deg: 90}\n")
    params = load_world_params(config)
    assert params.table_alignment == kinematics.TableAlignment(0.2, 0.01, 90.0)
    bench = SimulatedBench(params, BenchClock(), seed=1, gyro_serial="RL16-0042", sample_rate_hz=10.0,
                           latitude_deg=LAT, fixture_tilt_deg=TILT)
    assert bench.world.alignment == params.table_alignment


def test_a_misspelt_alignment_key_is_an_error_naming_it(tmp_path):
    config = tmp_path / "world.yaml"
    config.write_text("table_alignment: {azimuth_ofset_deg: 0.2}\n")
    with pytest.raises(ValueError, match="table_alignment: unknown key.*azimuth_ofset_deg"):
        load_world_params(config)
