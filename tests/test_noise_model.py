"""The IEEE Std 952 noise-model fit on known answers: simulated twin noise (NoiseModel.simulate with
1 arcsec pulses, fixed seeds) whose terms are known, records too short to resolve a term, and records
too short to fit at all."""

import math

import allantools
import numpy as np
import pytest

from compensation.allan import AllanDeviation, oadev, octave_factors
from compensation.noise import NoiseModel
from compensation.noise_model import NoiseFitError, edf_overlapping, expected_avar, fit_noise

# The twin's noise (config/world_sim.yaml): ARW 0.003 deg/sqrt(h), three Gauss-Markov terms, 1 arcsec pulses
TWIN = NoiseModel(0.003, ((0.003, 100.0), (0.003, 1000.0), (0.003, 10000.0)), 1.0)
TRUE_Q_ARCSEC = 1.0 / math.sqrt(12.0)    # a uniform quantization error of one pulse weight: q / sqrt(12)


def expected_fit(noise: NoiseModel, n: int, records: int = 1):
    """The fit of a noise-free record set: the Allan variance `noise` has in expectation, over the
    same taus and weights as `records` records of `n` samples."""
    m = octave_factors(n).astype(float)
    ad = AllanDeviation(m, np.sqrt(expected_avar(noise, m)), n + 1 - 2 * m.astype(np.int64))
    return fit_noise([ad] * records, 1.0, noise.pulse_weight_arcsec)


def within_u(estimate, truth: float) -> bool:
    return estimate.resolved and abs(estimate.value - truth) <= estimate.u_k2


@pytest.mark.parametrize("alpha", [2, 0, -2])
def test_degrees_of_freedom_are_nist_sp1065_table_5_as_allantools_has_them(alpha):
    n, m = 10001, np.array([1, 4, 64, 1024])
    assert np.allclose(edf_overlapping(n, m, alpha), [allantools.edf_simple(n, k, alpha) for k in m], rtol=1e-12)


def test_flicker_degrees_of_freedom_follow_sp1065_beyond_m_1():
    n, m = 10001, np.array([2, 16, 256])
    assert np.allclose(edf_overlapping(n, m, -1), [allantools.edf_simple(n, k, -1) for k in m], rtol=1e-12)


@pytest.fixture(scope="module")
def long_record_fit():
    """200000 s (2.3 days) of the twin's noise at 1 Hz, seed 1."""
    rate = TWIN.simulate(200_000, 1.0, np.random.default_rng(1))[0]
    return fit_noise([oadev(rate)], 1.0, TWIN.pulse_weight_arcsec)


def test_fit_recovers_the_twins_quantization_within_its_u(long_record_fit):
    assert within_u(long_record_fit["quantization_arcsec"], TRUE_Q_ARCSEC)


def test_fit_recovers_the_twins_angle_random_walk_within_its_u(long_record_fit):
    assert within_u(long_record_fit["arw_deg_per_rt_h"], TWIN.arw_dpsh)


def test_fit_recovers_the_bias_instability_the_twins_gauss_markov_terms_imply_within_its_u(long_record_fit):
    # B of a noise-free record with the twin's Allan variance (0.0033 deg/h): the three Gauss-Markov
    # peaks lie a decade apart, so their floor is lower than NoiseModel.bias_instability_dph's
    # reading of them as one peak (0.0048 deg/h)
    truth = expected_fit(TWIN, 200_000)["bias_instability_deg_per_h"]
    assert truth.resolved and truth.value < TWIN.bias_instability_dph
    assert within_u(long_record_fit["bias_instability_deg_per_h"], truth.value)


def test_a_noise_free_record_gives_back_the_white_terms_exactly():
    fit = expected_fit(TWIN, 200_000)
    assert fit["quantization_arcsec"].value == pytest.approx(TRUE_Q_ARCSEC, rel=0.01)
    assert fit["arw_deg_per_rt_h"].value == pytest.approx(TWIN.arw_dpsh, rel=0.01)


def test_the_short_taus_where_quantization_is_not_white_are_left_out(long_record_fit):
    assert long_record_fit.taus_s[0] == 8.0   # 1 arcsec pulses, 0.18 arcsec/sqrt(s) of ARW


def test_half_an_hour_resolves_no_bias_instability_and_gives_its_upper_bound():
    rate = TWIN.simulate(1800, 1.0, np.random.default_rng(2))[0]
    fit = fit_noise([oadev(rate)], 1.0, TWIN.pulse_weight_arcsec)
    for key in ("bias_instability_deg_per_h", "rate_random_walk_deg_per_h_per_rt_h", "rate_ramp_deg_per_h2"):
        assert not fit[key].resolved and math.isnan(fit[key].u_k2) and fit[key].value > 0
    assert fit["bias_instability_deg_per_h"].value > TWIN.bias_instability_dph   # a bound above the truth
    assert fit["arw_deg_per_rt_h"].resolved


def test_a_rate_ramp_in_the_data_is_resolved_as_one():
    rate = TWIN.simulate(86_400, 1.0, np.random.default_rng(3))[0]
    rate += 0.02 / 3600.0 * np.arange(86_400)      # 0.02 deg/h per hour
    fit = fit_noise([oadev(rate)], 1.0, TWIN.pulse_weight_arcsec)
    assert within_u(fit["rate_ramp_deg_per_h2"], 0.02)


def test_a_record_too_short_for_three_taus_is_refused():
    rate = TWIN.simulate(100, 1.0, np.random.default_rng(4))[0]
    with pytest.raises(NoiseFitError, match="usable Allan taus"):
        fit_noise([oadev(rate)], 1.0, TWIN.pulse_weight_arcsec)


def test_pooled_records_fit_like_one_record_of_their_total_length():
    rng = np.random.default_rng(5)
    pieces = [oadev(r) for r in TWIN.simulate(1800, 1.0, rng, trials=8)]
    fit = fit_noise(pieces, 1.0, TWIN.pulse_weight_arcsec)
    assert within_u(fit["arw_deg_per_rt_h"], TWIN.arw_dpsh)
    assert within_u(fit["quantization_arcsec"], TRUE_Q_ARCSEC)
