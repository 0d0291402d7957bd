"""The unit's noise model from its Allan variance (IEEE Std 952 Annex C): a weighted fit of

    AVAR(tau) = 3 Q^2 / tau^2 + N^2 / tau + (2 ln 2 / pi) B^2 + K^2 tau / 3 + R^2 tau^2 / 2

(quantization Q, angle random walk N, bias instability B, rate random walk K, rate ramp R), each
term's coefficient kept >= 0, with a confidence interval per term.

Weights: each tau's Allan variance is a chi-square estimate with the overlapping estimator's
equivalent degrees of freedom (NIST SP 1065 Table 5, for the noise type the model says dominates at
that tau), so var(AVAR) = 2 AVAR^2 / edf, AVAR taken from the model (iterated: weights from the
measured values would favour the points that scattered low). Several independent records (the
dwells of a 4+4 run) are pooled: their Allan variances averaged by window pairs, their edf added.
Taus fitted: up to a quarter of a record, and from where the pulse count's quantization error is
white (quantization_min_tau: on the twin 8 s; at 1-4 s the 3 Q^2 / tau^2 term does not hold and
pulled Q 20 % low and N 13 % high).

Uncertainty: the weighted fit's covariance on the resolved terms, scaled by the reduced chi-square
when that exceeds 1 (the power-law model does not describe the data within its scatter), U = 2 u.
The octave taus' estimates are correlated, which this covariance ignores: on the twin's noise U held
the truth in 80-98 % of seeds, not 95 % (benchmarks/bench_noise_model.py, ADR 0023). A term is
resolved when its coefficient exceeds its own U; otherwise it is reported as an upper bound
(coefficient + U, the term refitted in), never as a value with an interval.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from compensation.allan import FLICKER_FACTOR, AllanDeviation
from compensation.datasheet import CharacterizationError
from compensation.noise import NoiseModel, gauss_markov_avar

COVERAGE_FACTOR = 2.0
REWEIGHTS = 4          # fits with weights from the previous model; the coefficients settle in 2-3


@dataclass(frozen=True)
class Term:
    """One power-law term: AVAR = coefficient * tau^power, value = scale * sqrt(coefficient)."""
    key: str
    name: str
    unit: str
    power: int
    scale: float     # value per sqrt(coefficient), with tau in s and the rate in deg/h
    alpha: int       # its frequency-noise exponent (S_y ~ f^alpha), which picks the edf formula


# deg/h = arcsec/s; deg/sqrt(h) = 60 deg/h sqrt(s); deg/h/sqrt(h) = deg/h/sqrt(s) * 60; deg/h^2 = deg/h/s * 3600
TERMS = (
    Term("quantization_arcsec", "quantization noise Q", "arcsec", -2, 1.0 / math.sqrt(3.0), 2),
    Term("arw_deg_per_rt_h", "angle random walk N", "deg/sqrt(h)", -1, 1.0 / 60.0, 0),
    Term("bias_instability_deg_per_h", "bias instability B", "deg/h", 0, 1.0 / FLICKER_FACTOR, -1),
    Term("rate_random_walk_deg_per_h_per_rt_h", "rate random walk K", "deg/h/sqrt(h)", 1,
         60.0 * math.sqrt(3.0), -2),
    Term("rate_ramp_deg_per_h2", "rate ramp R", "deg/h^2", 2, 3600.0 * math.sqrt(2.0), -2),
)


@dataclass(frozen=True)
class TermEstimate:
    term: Term
    value: float             # the term (resolved), or its upper bound
    u_k2: float              # expanded uncertainty of a resolved term; nan for an upper bound
    resolved: bool


@dataclass(frozen=True)
class NoiseFit:
    """The fitted model: one estimate per TERMS entry, and what it was fitted to."""
    estimates: tuple[TermEstimate, ...]
    coefficients: np.ndarray   # AVAR coefficients per term, (deg/h)^2 s^power
    taus_s: np.ndarray         # the taus fitted
    avar: np.ndarray           # the (pooled) Allan variance there, (deg/h)^2
    edf: np.ndarray            # its equivalent degrees of freedom
    birge_ratio: float         # sqrt of the reduced chi-square of the weighted fit

    def __getitem__(self, key: str) -> TermEstimate:
        return next(e for e in self.estimates if e.term.key == key)

    def adev(self, taus_s: np.ndarray) -> np.ndarray:
        """The model's Allan deviation at `taus_s`, deg/h."""
        return np.sqrt(_design(np.asarray(taus_s, dtype=np.float64)) @ self.coefficients)


class NoiseFitError(CharacterizationError):
    """The data cannot give a noise model (too few usable taus, no static data); names what is missing."""


MIN_TAUS = 3                # below that not even Q and N can be told apart
# Longest tau a record contributes to, as a fraction of its length: the weights already give long taus
# their few degrees of freedom, but beyond a quarter the chi-square of a single record has fewer
# than about 2 (random walk) to 8 (white rate), too skewed for a least-squares weight.
MAX_TAU_FRACTION = 1 / 4


def fit_noise(deviations: list[AllanDeviation], tau0_s: float, pulse_weight_arcsec: float,
              max_tau_fraction: float = MAX_TAU_FRACTION) -> NoiseFit:
    """The five-term model from one or more independent records' Allan deviations (octave taus, as
    `oadev` gives them): each record counts at the taus up to `max_tau_fraction` of its length; the
    short taus where the pulse count's quantization error is still correlated are left out
    (`quantization_min_tau`). NoiseFitError when fewer than MIN_TAUS taus remain."""
    taus, avar, n_samples = _pooled(deviations, tau0_s, max_tau_fraction)
    keep = np.ones(len(taus), bool)
    fit = _fit(taus, avar, n_samples, tau0_s)
    for _ in range(3):   # the cut follows N and N the cut: it settles in a round or two
        if fit is None:
            break
        cut = taus >= quantization_min_tau(fit["arw_deg_per_rt_h"].value, pulse_weight_arcsec)
        if (cut == keep).all():
            break
        keep = cut
        fit = _fit(taus[keep], avar[keep], n_samples[:, keep], tau0_s)
    if fit is None:
        longest_s = n_samples.max(initial=0) * tau0_s
        raise NoiseFitError(f"only {int(keep.sum())} usable Allan taus (quantization white from "
                            f"{taus[keep][0] if keep.any() else math.nan:g} s, up to {max_tau_fraction:g} of "
                            f"the longest record, {longest_s:.0f} s); the fit needs {MIN_TAUS}")
    return fit


QUANTIZATION_CORRELATION = 0.01   # largest correlation of the quantization error tau apart that is fitted


def quantization_min_tau(arw_deg_per_rt_h: float, pulse_weight_arcsec: float) -> float:
    """Shortest tau, s, at which the pulse count's quantization error is white (3 Q^2 / tau^2).

    The error is the angle's fraction of a pulse; tau later it has moved by the random angle of the
    white rate, N sqrt(tau), so its fundamental keeps the correlation exp(-2 pi^2 N^2 tau / q^2)
    (whatever the constant rate). Below that the model's term would be wrong by about 4/3 of it: on
    the twin (0.18 arcsec per sqrt(s), 1 arcsec pulses) AVAR at 1 s lies 25-40 % below 3 Q^2."""
    n_arcsec_per_rt_s = 60.0 * arw_deg_per_rt_h     # deg/sqrt(h) -> arcsec/sqrt(s)
    if pulse_weight_arcsec <= 0 or not n_arcsec_per_rt_s > 0:
        return 0.0
    return (pulse_weight_arcsec ** 2 * math.log(1.0 / QUANTIZATION_CORRELATION)
            / (2.0 * math.pi ** 2 * n_arcsec_per_rt_s ** 2))


def _fit(taus: np.ndarray, avar: np.ndarray, n_samples: np.ndarray, tau0_s: float) -> "NoiseFit | None":
    """The weighted fit on these taus; None with fewer than MIN_TAUS."""
    if len(taus) < MIN_TAUS:
        return None
    design = _design(taus)
    factors = np.rint(taus / tau0_s)
    model, coef = avar, None
    for _ in range(REWEIGHTS):
        edf = _pooled_edf(n_samples, factors, design, coef)
        coef, active, cov, birge = _weighted_nnls(design, avar, model, edf)
        model = np.maximum(design @ coef, np.finfo(float).tiny)
    estimates = tuple(_estimate(term, i, coef, active, cov, design, model, edf, birge)
                      for i, term in enumerate(TERMS))
    return NoiseFit(estimates, coef, taus, avar, edf, birge)


def _design(taus_s: np.ndarray) -> np.ndarray:
    return np.column_stack([taus_s ** float(t.power) for t in TERMS])


def _pooled(deviations: list[AllanDeviation], tau0_s: float,
            max_tau_fraction: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The taus some record reaches (up to `max_tau_fraction` of its length), the window-pair
    weighted mean Allan variance over the records that reach each, and their lengths in samples
    (records x taus, 0 where a record does not reach the tau)."""
    lengths = np.array([int(ad.pairs[0]) + 1 if len(ad.pairs) else 0 for ad in deviations])  # pairs(m=1) = n - 1
    taus = np.unique(np.concatenate([ad.taus_s for ad in deviations] or [np.zeros(0)]))
    pairs, avars = np.zeros((len(deviations), len(taus))), np.zeros((len(deviations), len(taus)))
    for k, ad in enumerate(deviations):
        at = np.searchsorted(taus, ad.taus_s)
        reach = (ad.taus_s <= max_tau_fraction * lengths[k] * tau0_s) & (ad.adev > 0)
        pairs[k, at[reach]] = ad.pairs[reach]
        avars[k, at[reach]] = ad.adev[reach] ** 2
    used = pairs.sum(axis=0) > 0
    n_samples = np.where(pairs > 0, lengths[:, None], 0)[:, used]
    return taus[used], (pairs * avars).sum(axis=0)[used] / pairs.sum(axis=0)[used], n_samples


def edf_overlapping(n_phase: float, m: np.ndarray, alpha: int) -> np.ndarray:
    """Equivalent degrees of freedom of the overlapping Allan variance at averaging factors `m` from
    `n_phase` phase points, for frequency noise S_y ~ f^alpha (NIST SP 1065 Table 5, Howe's
    approximations; rate ramp, which has none, takes random walk's)."""
    n, m = float(n_phase), np.asarray(m, dtype=np.float64)
    if alpha == 2:
        return (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m))
    if alpha == 0:
        return (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0)
    if alpha == -1:
        return np.where(m == 1, 2.0 * (n - 2.0) ** 2 / (2.3 * n - 4.9), 5.0 * n * n / (4.0 * m * (n + 3.0 * m)))
    return (n - 2.0) / (m * (n - 3.0) ** 2) * ((n - 1.0) ** 2 - 3.0 * m * (n - 1.0) + 4.0 * m * m)


def _pooled_edf(n_samples: np.ndarray, factors: np.ndarray, design: np.ndarray,
                coef: np.ndarray | None) -> np.ndarray:
    """Sum over the records of each tau's edf for the noise type dominating there in the model
    `coef` (white rate before any model exists)."""
    if coef is None:
        alphas = np.zeros(len(factors), dtype=int)
    else:
        alphas = np.array([TERMS[j].alpha for j in np.argmax(design * coef, axis=1)])
    edf = np.zeros(len(factors))
    for lengths in n_samples:           # one record: its length at the taus it reaches, else 0
        for alpha in np.unique(alphas):
            cols = (alphas == alpha) & (lengths > 0)
            if cols.any():
                edf[cols] += edf_overlapping(int(lengths[cols][0]) + 1, factors[cols], int(alpha))
    return np.maximum(edf, 1.0)


def _weighted_nnls(design: np.ndarray, avar: np.ndarray, model: np.ndarray,
                   edf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Non-negative weighted least squares (1-sigma of each point sqrt(2/edf) * model): the
    coefficients, which are positive, the covariance of those, and the Birge ratio."""
    sigma = np.sqrt(2.0 / edf) * model
    a = design / sigma[:, None]
    scale = np.linalg.norm(a, axis=0)            # columns span ~16 decades of tau^power
    coef_scaled, _ = optimize.nnls(a / scale, avar / sigma)
    coef = coef_scaled / scale
    active = coef > 0
    dof = len(avar) - int(active.sum())   # 0: as many terms as taus, nothing left to scale by
    chi2 = float(np.sum(((design @ coef - avar) / sigma) ** 2))
    birge = math.sqrt(chi2 / dof) if dof > 0 else math.nan
    cov = _covariance(a, active) * max(1.0, birge ** 2 if math.isfinite(birge) else 1.0)
    return coef, active, cov, birge


def _covariance(a: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """(A^T A)^-1 on `columns` (weighted design), embedded in the full square (0 elsewhere)."""
    cov = np.zeros((a.shape[1], a.shape[1]))
    idx = np.flatnonzero(columns)
    if len(idx):
        sub = a[:, idx]
        scale = np.linalg.norm(sub, axis=0)
        inv = np.linalg.pinv((sub / scale).T @ (sub / scale))
        cov[np.ix_(idx, idx)] = inv / np.outer(scale, scale)
    return cov


def _estimate(term: Term, i: int, coef: np.ndarray, active: np.ndarray, cov: np.ndarray,
              design: np.ndarray, model: np.ndarray, edf: np.ndarray, birge: float) -> TermEstimate:
    """A resolved term with its U, or the upper bound of one the data cannot tell from zero."""
    u_coef = COVERAGE_FACTOR * math.sqrt(max(cov[i, i], 0.0))
    if active[i] and coef[i] > u_coef:
        value = term.scale * math.sqrt(coef[i])
        return TermEstimate(term, value, value * u_coef / (2.0 * coef[i]), True)
    if not active[i]:
        # at the bound 0: its interval from the fit with this term let in beside the resolved ones
        a = design / (np.sqrt(2.0 / edf) * model)[:, None]
        with_term = active.copy()
        with_term[i] = True
        cov_i = _covariance(a, with_term) * max(1.0, birge ** 2 if math.isfinite(birge) else 1.0)
        u_coef = COVERAGE_FACTOR * math.sqrt(max(cov_i[i, i], 0.0))
    return TermEstimate(term, term.scale * math.sqrt(coef[i] + u_coef), math.nan, False)


def expected_avar(noise: NoiseModel, taus_s: np.ndarray) -> np.ndarray:
    """The Allan variance a NoiseModel's records have in expectation, (deg/h)^2: its white rate, its
    Gauss-Markov terms and white quantization (error variance q^2 / 12). A noise-free record with
    this Allan variance is the known answer a fit of simulated records is scored against."""
    taus = np.asarray(taus_s, dtype=np.float64)
    q_arcsec = noise.pulse_weight_arcsec / math.sqrt(12.0)
    avar = 3.0 * q_arcsec ** 2 / taus ** 2 + (60.0 * noise.arw_dpsh) ** 2 / taus
    for sigma, correlation_time_s in noise.gauss_markov:
        avar = avar + sigma ** 2 * gauss_markov_avar(taus, correlation_time_s)
    return avar
