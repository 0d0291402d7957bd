"""The fit against a plain least-squares reference: the solver as it was before the warm-up search
was factored (one numpy.linalg.lstsq per trial time constant, the same grid and refinement, and
leave-one-run-out refitting each fold from scratch). Coefficients must agree to 1e-9 relative."""

import numpy as np
import pytest
from scipy import optimize

import compensation as comp
from compensation.inputs import model_inputs, omega0, valid_rows
from compensation.models import MODELS, WARMUP_FORMS, Warmup
from compensation.synthetic import model4_run

MODEL = MODELS["4"]
GRID_POINTS = 25   # the search's log grid from 60 s to half the longest run


def reference_system(frames, processing, warmup):
    """Design and target of model (4) stacked over `frames`, valid rows only."""
    xs, ys = [], []
    for frame in frames:
        mask = valid_rows(frame)
        xs.append(MODEL.design(model_inputs(frame, processing), warmup)[mask])
        ys.append((frame["rate_dph"].to_numpy() - omega0(frame, processing, np.zeros(len(frame))))[mask])
    return np.vstack(xs), np.concatenate(ys)


def reference_lstsq(frames, processing, warmup):
    """Coefficients and residual sum of squares by one plain lstsq on column-normalized inputs."""
    x, y = reference_system(frames, processing, warmup)
    norms = np.linalg.norm(x, axis=0)
    coef, *_ = np.linalg.lstsq(x / norms, y, rcond=None)
    resid = y - (x / norms) @ coef
    return coef / norms, float(resid @ resid)


def reference_tau(frames, processing, form, tau_max_s):
    cost = lambda log_tau: reference_lstsq(frames, processing, Warmup(form, float(np.exp(log_tau))))[1]  # noqa: E731
    grid = np.linspace(np.log(60.0), np.log(tau_max_s), GRID_POINTS)
    costs = [cost(g) for g in grid]
    i = int(np.argmin(costs))
    res = optimize.minimize_scalar(cost, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]),
                                   method="bounded", options={"xatol": 1e-3})
    return float(np.exp(res.x)) if res.fun < costs[i] else float(np.exp(grid[i]))


def tau_max(frames):
    return 0.5 * max(float(np.ptp(f["time_s"].to_numpy())) for f in frames)


@pytest.fixture(scope="module")
def runs():
    return [model4_run(seed=11, duration_s=30000.0, quantized=True), model4_run(seed=12, duration_s=16000.0)]


def test_one_run_gives_the_coefficients_and_tau_of_the_plain_lstsq_search(runs) -> None:
    processing = comp.Processing()
    fitted = comp.fit(runs[0], "4", processing)
    tau = reference_tau(runs[:1], processing, fitted.warmup.form, tau_max(runs[:1]))
    assert fitted.warmup.tau_s == pytest.approx(tau, rel=1e-9)
    coef, rss = reference_lstsq(runs[:1], processing, fitted.warmup)
    np.testing.assert_allclose([c.value for c in fitted.coefficients], coef, rtol=1e-9)
    assert fitted.warmup_rss[fitted.warmup.form] == pytest.approx(rss, rel=1e-9)


def test_each_form_reports_the_residual_of_its_best_tau(runs) -> None:
    processing = comp.Processing()
    fitted = comp.fit(runs[0], "4", processing)
    for form in WARMUP_FORMS:
        tau = reference_tau(runs[:1], processing, form, tau_max(runs[:1]))
        assert fitted.warmup_rss[form] == pytest.approx(
            reference_lstsq(runs[:1], processing, Warmup(form, tau))[1], rel=1e-9), form


def test_two_runs_choose_the_form_by_the_held_out_residual_of_fits_from_scratch(runs) -> None:
    processing = comp.Processing()
    fitted = comp.fit(runs, "4", processing)
    held_out = {}
    for form in WARMUP_FORMS:
        total = 0.0
        for i, test in enumerate(runs):
            train = runs[:i] + runs[i + 1:]
            warmup = Warmup(form, reference_tau(train, processing, form, tau_max(runs)))
            coef, _ = reference_lstsq(train, processing, warmup)
            x, y = reference_system([test], processing, warmup)
            total += float(((y - x @ coef) ** 2).sum())
        held_out[form] = total
    assert fitted.warmup.form == min(held_out, key=held_out.get)
    for form, value in held_out.items():
        assert f"{form} {value:.4g}" in fitted.warmup_chosen_by
    coef, _ = reference_lstsq(runs, processing, fitted.warmup)
    np.testing.assert_allclose([c.value for c in fitted.coefficients], coef, rtol=1e-9)


def test_models_without_warmup_match_plain_lstsq(runs) -> None:
    for model in ("1", "3"):
        fitted = comp.fit(runs, model)
        x = np.vstack([MODELS[model].design(model_inputs(f, comp.Processing()), None)[valid_rows(f)] for f in runs])
        y = np.concatenate([(f["rate_dph"] - f["omega0_dph"]).to_numpy()[valid_rows(f)] for f in runs])
        norms = np.linalg.norm(x, axis=0)
        coef, _, _, sv = np.linalg.lstsq(x / norms, y, rcond=None)
        np.testing.assert_allclose([c.value for c in fitted.coefficients], coef / norms, rtol=1e-9)
        assert fitted.condition_number == pytest.approx(sv[0] / sv[-1], rel=1e-6)


def test_the_logarithmic_warmup_is_ln_1_plus_t_over_tau_to_rounding() -> None:
    from compensation.models import warmup_columns
    t = np.linspace(0.0, 3e6, 10001)
    taus = np.array([60.0, 1813.0, 1.2e6])
    exact = np.log1p(t[:, None] / taus)
    got = warmup_columns("logarithmic", t, taus)
    assert got[0].tolist() == [0.0, 0.0, 0.0]
    assert (np.linalg.norm(got - exact, axis=0) / np.linalg.norm(exact, axis=0)).max() < 1e-14


@pytest.mark.filterwarnings("ignore::compensation.fit.WarmupBoundWarning")
def test_a_run_starting_long_after_switch_on_gives_each_forms_plain_lstsq_residual() -> None:
    """A run that starts 12000 s after switch-on: every exp(-t/tau) of the shortest taus is tiny
    (1e-87) but not zero, and each form's residual is still the plain lstsq search's."""
    late = model4_run(seed=13, duration_s=40000.0).iloc[12000:].reset_index(drop=True)
    processing = comp.Processing()
    fitted = comp.fit(late, "4", processing)
    for form in WARMUP_FORMS:
        tau = reference_tau([late], processing, form, tau_max([late]))
        assert fitted.warmup_rss[form] == pytest.approx(
            reference_lstsq([late], processing, Warmup(form, tau))[1], rel=1e-9), form


@pytest.mark.parametrize("seed", [0, 3])
def test_long_datas_coarse_scan_starts_the_refinement_where_the_full_scan_would(seed, monkeypatch) -> None:
    """Long data scans tau on block means of its rows (compensation.fit.COARSE_STEP) and refines on
    all of them: the same tau, form and coefficients as scanning all the rows, here on three
    quantized runs (a quantized rate's noise is what picking every 16th row would alias)."""
    fit_module = __import__("sys").modules["compensation.fit"]
    runs = [model4_run(seed=seed * 10 + i, duration_s=40000.0, quantized=True) for i in range(3)]
    monkeypatch.setattr(fit_module, "COARSE_MIN_ROWS", 10**12)   # every row scanned: the reference
    full = comp.fit(runs, "4")
    monkeypatch.setattr(fit_module, "COARSE_MIN_ROWS", 1000)     # these runs count as long data
    coarse = comp.fit(runs, "4")
    assert (coarse.warmup, coarse.warmup_chosen_by) == (full.warmup, full.warmup_chosen_by)
    assert [c.value for c in coarse.coefficients] == [c.value for c in full.coefficients]


def test_a_short_logarithmic_warm_up_in_a_long_run_gives_the_plain_lstsq_search() -> None:
    """ln(1 + t/tau) with tau near 100 s over 100000 s: the row blocks past 10000 s take the form's
    products from their moments (compensation.fit.LOG_SERIES_RATIO) at every trial near the best
    tau; tau, residual and coefficients are still the plain lstsq search's."""
    run = model4_run(seed=14, duration_s=100000.0, warmup=Warmup("logarithmic", 100.0))
    processing = comp.Processing()
    fitted = comp.fit(run, "4", processing)
    assert fitted.warmup.form == "logarithmic"
    tau = reference_tau([run], processing, "logarithmic", tau_max([run]))
    assert fitted.warmup.tau_s == pytest.approx(tau, rel=1e-9)
    coef, rss = reference_lstsq([run], processing, fitted.warmup)
    np.testing.assert_allclose([c.value for c in fitted.coefficients], coef, rtol=1e-9)
    assert fitted.warmup_rss["logarithmic"] == pytest.approx(rss, rel=1e-9)


@pytest.mark.filterwarnings("ignore::compensation.fit.WarmupBoundWarning")
def test_a_row_block_starting_just_below_100_times_the_shortest_tau_gives_the_plain_lstsq_residual() -> None:
    """The grid's shortest tau is 60 s less a rounding (exp(ln 60)); a row block whose least uptime is
    the double just below 6000 s is then far past it (compensation.fit.LOG_SERIES_RATIO) by that
    rounding: its moments are made on demand, and the residual is the plain lstsq search's."""
    run = model4_run(seed=1, duration_s=70000.0)
    run["time_s"] = run["time_s"] - run["time_s"].iloc[32768] + np.nextafter(6000.0, 0.0)   # 2nd block
    processing = comp.Processing()
    fitted = comp.fit(run, "4", processing)
    tau = reference_tau([run], processing, "logarithmic", tau_max([run]))
    assert fitted.warmup_rss["logarithmic"] == pytest.approx(
        reference_lstsq([run], processing, Warmup("logarithmic", tau))[1], rel=1e-9)
