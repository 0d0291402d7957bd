"""Least-squares fit of a bias model over one or more runs, with standard errors.

The target is the unfiltered rate minus Omega_0 on valid rows; the regressors are built from
low-pass-filtered temperatures, so the quantization noise stays in the residual. The residual is
not white (bias wander, model mismatch over the filter's scale), so the covariance is the sandwich
estimator over blocks of one low-pass cutoff period (cluster-robust: each block's score is summed
before its outer product), not the white-noise OLS one, which would be optimistic. Several runs are
stacked into one system, each with its own F(t) from its own switch-on, so a sweep can be fitted
together with a static warm-up. The F(t) form is chosen by leave-one-run-out when there are two
runs or more; its time constant is bounded by the data's length (beyond it exp(-t/tau) is a line).
"""

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import optimize
from threadpoolctl import threadpool_limits

from compensation.filters import sample_interval
from compensation.inputs import Processing, model_inputs, omega0, segments, valid_rows
from compensation.models import MODELS, WARMUP_FORMS, Model, ModelInputs, Warmup, warmup_columns

# Condition number of the column-normalized design above which coefficients are ill-determined
# (Belsley's rule of thumb puts strong collinearity at 30..100; we warn later, at 1000).
COLLINEARITY_LIMIT = 1e3
# Above this the coefficients are numerical noise (cancelling terms of 1e8 and more), not just
# uncertain: a calibration built on them is refused unless forced.
CONDITION_HARD_LIMIT = 1e8
# Valid data needed, in low-pass cutoff periods: the model inputs are filtered over one period,
# so shorter data cannot show the slow temperature terms apart from the offset.
MIN_CUTOFF_PERIODS = 3.0
TAU_MIN_S = 60.0            # shortest warm-up time constant searched, s
TAU_MAX_FRACTION = 0.5      # longest: this fraction of the longest run's operating time
TAU_AT_BOUND = 0.98         # a best tau above this fraction of the longest is "at the bound"
# Conditioning guard of the warm-up search's normal equations (the normalized design's condition
# number squared): beyond it they would lose more than 1e-6 of the trial's residual, so that trial is
# solved by lstsq on its rows instead.
NORMAL_CONDITION_LIMIT = 1e10
# t/tau, counted from a run's first row, beyond which exp(-t/tau) is below 4e-44 of that row's value:
# such rows change no product of the F(t) column by more than 1e-37 of the column's norm, so the search
# skips them (it used to go on to 746, where exp underflows to 0.0)
EXP_NEGLIGIBLE = 100.0
ROW_BLOCK = 1 << 15         # rows per block of the trial F(t) products (a block's trials stay in cache)
# ln(1 + t/tau) in a row block whose least t is at least LOG_SERIES_RATIO x tau: ln t - ln tau plus
# LOG_SERIES_TERMS terms of the series of ln(1 + x), x = tau/t <= 0.01 (left out: under 1e-18 of
# the column), its products taken from moments of the block computed once (_LogMoments).
LOG_SERIES_RATIO = 100.0
LOG_SERIES_TERMS = 8
# The tau scan of long data runs on block means of COARSE_STEP rows of each run (when at least
# COARSE_MIN_ROWS of them remain) and re-evaluates its SCAN_CANDIDATES best points on all rows
# (_Search.best_tau).
COARSE_STEP = 16
COARSE_MIN_ROWS = 1 << 16
SCAN_CANDIDATES = 3


class WarmupBoundWarning(UserWarning):
    """F(t)'s time constant ended at the longest allowed: the data does not show the warm-up's end."""


class CollinearityWarning(UserWarning):
    """The design matrix is nearly singular: some coefficients are not separately determined."""


@dataclass(frozen=True)
class Coefficient:
    name: str
    regressor: str
    value: float
    stderr: float
    unit: str


@dataclass(frozen=True)
class Fit:
    """A fitted model: everything needed to compute B_TC on new data."""

    model: Model
    coefficients: tuple[Coefficient, ...]
    processing: Processing
    warmup: Warmup | None
    warmup_rss: dict[str, float]   # F(t) form -> residual sum of squares at its best tau, (deg/h)^2
    condition_number: float
    n_samples: int
    residual_rms_dph: float
    covariance: np.ndarray | None = None   # of the coefficients, in their order, unit_i * unit_j
    warmup_chosen_by: str = ""

    def bias_tc(self, frame: pd.DataFrame) -> np.ndarray:
        """B_TC per row of `frame`, deg/h."""
        return self.bias_tc_of(model_inputs(frame, self.processing))

    def bias_tc_of(self, inputs: ModelInputs) -> np.ndarray:
        """B_TC from filtered model inputs (a whole run's, or a block of a streamed one), deg/h."""
        k = np.array([c.value for c in self.coefficients])
        return self.model.bias_tc(inputs, self.warmup, k)


@dataclass(frozen=True)
class _Stack:
    """Per-run design pieces stacked once; only the F(t) column changes during the tau search."""

    fixed: np.ndarray        # columns of every term, F(t) column left zero
    warm_col: int | None
    uptime_s: np.ndarray
    target: np.ndarray
    dummies: np.ndarray      # per-segment offsets (omega0 estimated per segment), or no columns
    block_rows: int          # rows per block of the robust covariance (one low-pass cutoff period)
    run_rows: tuple[slice, ...]   # each run's rows, in the order of the frames


def warm_column(model: Model) -> int | None:
    """Index of F(t)'s term in `model`, whose column the warm-up search fills; None without one."""
    names = [t.regressor for t in model.terms]
    return names.index("F(t)") if "F(t)" in names else None


def stack_rows(model: Model, processing: Processing, inputs: ModelInputs, frame: pd.DataFrame, mask: np.ndarray,
               warm_col: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stack's rows of `frame` (a run, or a block of one with its model `inputs`) on its `mask`:
    every term's column but F(t)'s (left zero; K0's too when the offsets are per segment), the target
    (rate - Omega_0 given, or the rate when Omega_0 is estimated per segment), the uptime."""
    rows = np.zeros((int(mask.sum()), len(model.terms)))
    for j, term in enumerate(model.terms):
        if j != warm_col and not (processing.omega0 == "segment" and term.regressor == "1"):
            rows[:, j] = term.feature(inputs, None)[mask]
    rate = frame["rate_dph"].to_numpy(dtype=np.float64)[mask]
    if processing.omega0 == "given":
        rate = rate - omega0(frame, processing, np.zeros(len(frame)))[mask]
    return rows, rate, inputs.uptime_s[mask]


def _stack(frames: list[pd.DataFrame], model: Model, processing: Processing) -> _Stack:
    masks = [valid_rows(f) for f in frames]
    ends = np.cumsum([0] + [int(m.sum()) for m in masks])
    names = [t.regressor for t in model.terms]
    warm_col = warm_column(model)
    fixed = np.zeros((int(ends[-1]), len(names)), order="F")
    uptimes, targets, dummy_keys = [], [], []
    for run, (frame, mask) in enumerate(zip(frames, masks, strict=True)):
        rows, target, uptime = stack_rows(model, processing, model_inputs(frame, processing), frame, mask, warm_col)
        fixed[ends[run]:ends[run + 1]] = rows
        targets.append(target)
        uptimes.append(uptime)
        if processing.omega0 == "segment":
            dummy_keys.append([(run, s) for s in segments(frame)[mask]])
    if not np.isfinite(fixed).all():   # rows counted only for the message (slow across F-ordered columns)
        raise ValueError(f"{int((~np.isfinite(fixed).all(axis=1)).sum())} valid rows have non-finite model inputs")
    if processing.omega0 == "segment":
        keys = [k for run_keys in dummy_keys for k in run_keys]
        labels = {k: i for i, k in enumerate(dict.fromkeys(keys))}
        index = np.array([labels[k] for k in keys])
        dummies = np.zeros((len(index), len(labels)))
        dummies[np.arange(len(index)), index] = 1.0
    else:
        dummies = np.zeros((len(fixed), 0))
    dt_s = min(sample_interval(f["time_s"].to_numpy(dtype=np.float64)) for f in frames)
    block_rows = max(1, int(round(processing.lowpass.cutoff_period_s / dt_s)))
    run_rows = tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True))
    return _Stack(fixed, warm_col, np.concatenate(uptimes), np.concatenate(targets), dummies, block_rows,
                  run_rows)


def _design(stack: _Stack, warmup: Warmup | None, in_place: bool = False) -> np.ndarray:
    """The design of every term (F(t) at `warmup`) and the per-segment offsets; `in_place` fills the
    stack's own columns (its last use: a long run's design is hundreds of MB) instead of a copy."""
    x = stack.fixed if in_place else stack.fixed.copy(order="K")
    if stack.warm_col is not None:
        x[:, stack.warm_col] = warmup(stack.uptime_s)
    return np.hstack([x, stack.dummies]) if stack.dummies.shape[1] else x


def _solve(x: np.ndarray, y: np.ndarray,
           block_rows: int | None = None) -> tuple[np.ndarray, np.ndarray | None, float, float]:
    """Coefficients, their covariance (block sandwich; None without `block_rows`), residual sum of
    squares, condition number of the column-normalized design. Normal equations with one step of
    iterative refinement (a few passes over the rows) while their condition is within
    NORMAL_CONDITION_LIMIT; lstsq (SVD, minimum norm) beyond it. `x` is the caller's fresh design,
    normalized in place (a long run's design is hundreds of MB)."""
    norms = np.sqrt(np.einsum("ij,ij->j", x, x))
    used = norms > 0
    xs = np.divide(x, norms, out=x) if used.all() else x[:, used] / norms[used]
    gram = xs.T @ xs
    eig = np.linalg.eigvalsh(gram)
    if eig[0] > 0 and eig[-1] / eig[0] <= NORMAL_CONDITION_LIMIT:
        coef_s = np.linalg.solve(gram, xs.T @ y)
        resid = y - xs @ coef_s
        coef_s += np.linalg.solve(gram, xs.T @ resid)   # refinement: lstsq's digits at cond x eps
        cond = float(np.sqrt(eig[-1] / eig[0]))
    else:
        coef_s, _, _, sv = np.linalg.lstsq(xs, y, rcond=None)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    resid = y - xs @ coef_s
    rss = float(resid @ resid)
    coef = np.zeros(x.shape[1])
    coef[used] = coef_s / norms[used]
    if block_rows is None:
        return coef, None, rss, cond
    bread = np.linalg.pinv(gram)
    starts = np.arange(0, len(y), block_rows)
    blocks = len(starts)
    score = np.empty(len(y))   # one column's x_i * resid_i at a time: no rows x columns temporary
    sums = np.column_stack([np.add.reduceat(np.multiply(xs[:, j], resid, out=score), starts)
                            for j in range(xs.shape[1])])   # each block's score, summed
    meat = sums.T @ sums * (blocks / max(blocks - 1, 1))   # small-sample factor of cluster-robust errors
    cov_s = bread @ meat @ bread
    cov = np.zeros((x.shape[1], x.shape[1]))
    cov[np.ix_(used, used)] = cov_s / np.outer(norms[used], norms[used])
    return coef, cov, rss, cond


class _LogMoments:
    """Per row block (on first use), the products of [fixed | r0] with the basis 1, l, v, v^2 .. v^K
    and that basis' Gram matrix, where l = ln t less the block's mean ln t and v = (block's least t) / t.
    Far past tau, ln(1 + t/tau) is d + l + sum_k (-1)^(k+1)/k (rho v)^k with d = mean ln t - ln tau and
    rho = tau / least t: a trial's products over the block are then the moments times its
    coefficients, with no logarithm of the block's rows."""

    def __init__(self, m: np.ndarray, uptime_s: np.ndarray):
        self.m, self.uptime_s = m, uptime_s
        self._of: dict[int, tuple[float, float, np.ndarray, np.ndarray]] = {}   # block start: moments

    def _moments(self, block: slice) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(least t, mean ln t, products with [fixed | r0], Gram matrix) of the basis over `block`."""
        if block.start not in self._of:
            t = self.uptime_s[block]
            least, ln_t = float(t.min()), np.log(t)
            basis = np.empty((len(t), LOG_SERIES_TERMS + 2))
            basis[:, 0] = 1.0
            basis[:, 1] = ln_t - ln_t.mean()
            np.divide(least, t, out=basis[:, 2])
            for k in range(3, LOG_SERIES_TERMS + 2):   # v^k by products: a power per element costs 10x
                np.multiply(basis[:, k - 1], basis[:, 2], out=basis[:, k])
            self._of[block.start] = (least, float(ln_t.mean()), self.m[block].T @ basis, basis.T @ basis)
        return self._of[block.start]

    def products(self, block: slice, taus_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ln(1 + t/tau)'s products with [fixed | r0] ((q+1) x taus) and with itself (taus) over
        `block`, for taus of at most its least t / LOG_SERIES_RATIO."""
        least, mean_ln, products, gram = self._moments(block)
        k = np.arange(1, LOG_SERIES_TERMS + 1)[:, None]
        c = np.vstack([mean_ln - np.log(taus_s), np.ones(len(taus_s)), (-1.0) ** (k + 1) / k * (taus_s / least) ** k])
        return products @ c, np.einsum("ij,ij->j", c, gram @ c)


class _Factored:
    """The fixed columns (every term but F(t), and the per-segment offsets) reduced once to
    normal-equation sums per run, taken about r0, the all-runs residual of the fixed columns alone
    (so the sums stay at the residual's scale, not the rate's). A trial F(t) column only adds its
    products with those columns, r0 and itself: one pass over the rows per trial (a batch of trials
    shares it), and any set of runs (leave-one-run-out) is solved from its runs' sums. Each small
    system is guarded: beyond NORMAL_CONDITION_LIMIT the trial is solved by lstsq on its rows instead."""

    def __init__(self, stack: _Stack):
        self.stack = stack
        columns = [stack.fixed[:, j] for j in range(stack.fixed.shape[1]) if j != stack.warm_col]
        columns = [(c, n) for c in columns + list(stack.dummies.T) if (n := float(np.linalg.norm(c))) > 0]
        self.q = q = len(columns)
        self.m = m = np.empty((len(stack.target), q + 1), order="F")   # [normalized fixed columns | r0]
        for j, (column, norm) in enumerate(columns):
            np.divide(column, norm, out=m[:, j])
        fixed, y = m[:, :q], stack.target
        gram = fixed.T @ fixed
        b0 = np.linalg.lstsq(gram, fixed.T @ y, rcond=None)[0]
        b0 += np.linalg.lstsq(gram, fixed.T @ (y - fixed @ b0), rcond=None)[0]   # one refinement step
        m[:, q] = y - fixed @ b0
        self.sums = np.stack([m[rows].T @ m[rows] for rows in stack.run_rows])   # per run, (q+1) x (q+1)
        self.uptime_s = np.maximum(stack.uptime_s, 0.0, out=stack.uptime_s)   # as F(t) clips it: no copy
        # per run: its first uptime, and each row block's start and least uptime (computed once: the
        # exponential's trials skip a block by it)
        self.blocks = [(self.uptime_s[rows].min(), np.arange(rows.start, rows.stop, ROW_BLOCK),
                        np.minimum.reduceat(self.uptime_s[rows], np.arange(0, rows.stop - rows.start, ROW_BLOCK)))
                       for rows in stack.run_rows]
        self._trials: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}
        self._far = _LogMoments(self.m, self.uptime_s)

    def trials(self, form: str, taus_s: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per trial tau: products of its F(t) column with [fixed | r0] and with itself, per run
        (runs x (q+1), runs); computed once per (form, tau), in row blocks, all runs together."""
        new = np.array([t for t in dict.fromkeys(taus_s) if (form, t) not in self._trials])
        if len(new):
            runs = len(self.stack.run_rows)
            mf, ff = np.zeros((runs, self.q + 1, len(new))), np.zeros((runs, len(new)))
            buffer = np.empty(ROW_BLOCK * len(new))   # reused by every block: fresh temporaries fault pages
            for run, (rows, (first_s, starts, least_s)) in enumerate(zip(self.stack.run_rows, self.blocks,
                                                                         strict=True)):
                for start, block_s in zip(starts, least_s, strict=True):
                    block = slice(start, min(start + ROW_BLOCK, rows.stop))
                    if form == "exponential":
                        # exp(-t/tau) is negligible where t/tau > EXP_NEGLIGIBLE past the run's first row
                        live = new * EXP_NEGLIGIBLE >= block_s - first_s
                    else:   # far past tau, ln(1 + t/tau) comes from the block's moments
                        live = new * LOG_SERIES_RATIO > block_s
                        if not live.all():
                            products, squares = self._far.products(block, new[~live])
                            mf[run][:, ~live] += products
                            ff[run][~live] += squares
                    if not live.any():
                        continue
                    shape = (block.stop - block.start, int(live.sum()))
                    f = warmup_columns(form, self.uptime_s[block], new[live],
                                       buffer[: shape[0] * shape[1]].reshape(shape))
                    mf[run][:, live] += self.m[block].T @ f
                    ff[run][live] += np.einsum("ij,ij->j", f, f)
            self._trials.update({(form, t): (mf[:, :, j], ff[:, j]) for j, t in enumerate(new)})
        return [self._trials[(form, t)] for t in taus_s]

    def system(self, runs: list[int], trial: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Normal equations of [fixed | F(t) | r0] over `runs`: the (q+2) x (q+2) sums, r0 last."""
        mf, ff = trial
        q = self.q
        out = np.empty((q + 2, q + 2))
        sums = self.sums[runs].sum(axis=0)
        out[:q, :q], out[:q, q + 1], out[q + 1, q + 1] = sums[:q, :q], sums[:q, q], sums[q, q]
        out[:q, q] = mf[runs, :q].sum(axis=0)
        out[q, q + 1] = mf[runs, q].sum()
        out[q, q] = ff[runs].sum()
        return np.triu(out) + np.triu(out, 1).T

    def solve(self, runs: list[int], trial: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, float] | None:
        """Least squares of r0 on [fixed | F(t)] over `runs`: the steps from the reference point and the
        residual sum of squares; None when the guard finds the system too ill-conditioned."""
        s = self.system(runs, trial)
        k, rhs = s[:-1, :-1], s[:-1, -1]
        d = np.sqrt(np.diag(k))
        if not (d > 0).all():
            return None
        kn = k / np.outer(d, d)
        if not np.linalg.cond(kn) <= NORMAL_CONDITION_LIMIT:
            return None
        z = np.linalg.solve(kn, rhs / d) / d
        return z, float(s[-1, -1] - z @ rhs)

    def rss(self, runs: list[int], z: np.ndarray, trial: tuple[np.ndarray, np.ndarray]) -> float:
        """Residual sum of squares of `runs` under the steps `z` (fitted on other runs)."""
        s = self.system(runs, trial)
        return float(s[-1, -1] - 2 * z @ s[:-1, -1] + z @ s[:-1, :-1] @ z)


def _exact(stack: _Stack, runs: list[int], warmup: Warmup) -> tuple[np.ndarray, float]:
    """Coefficients and residual sum of squares by lstsq on the runs' rows (the guard's way out)."""
    rows = np.concatenate([np.arange(stack.run_rows[r].start, stack.run_rows[r].stop) for r in runs])
    coef, _, rss, _ = _solve(_design(stack, warmup)[rows], stack.target[rows])
    return coef, rss


def _trial_rss(factored: _Factored, form: str, runs: list[int]):
    """The search's cost: residual sum of squares of `runs` for each trial tau of `form`."""
    def rss(taus_s: np.ndarray) -> np.ndarray:
        out = []
        for tau, trial in zip(taus_s, factored.trials(form, taus_s), strict=True):
            solved = factored.solve(runs, trial)
            out.append(solved[1] if solved else _exact(factored.stack, runs, Warmup(form, float(tau)))[1])
        return np.array(out)
    return rss


def _coarse(stack: _Stack) -> _Stack | None:
    """Each run's rows averaged in blocks of COARSE_STEP (the scan's rows on long data; means, not
    every COARSE_STEP-th row: a quantized rate's noise is high-pass and averages out, while picking rows
    would alias it onto the slow regressors); None for shorter data."""
    if len(stack.target) < COARSE_STEP * COARSE_MIN_ROWS:
        return None
    per_run = [np.arange(r.start, r.stop, COARSE_STEP) for r in stack.run_rows]   # each run's block starts
    starts = np.concatenate(per_run)
    counts = np.diff(np.append(starts, len(stack.target)))

    def means(a: np.ndarray) -> np.ndarray:
        return np.add.reduceat(a, starts, axis=0) / (counts if a.ndim == 1 else counts[:, None])
    ends = np.cumsum([0] + [len(b) for b in per_run])
    return _Stack(np.asfortranarray(means(stack.fixed)), stack.warm_col, means(np.maximum(stack.uptime_s, 0.0)),
                  means(stack.target), means(stack.dummies), stack.block_rows,
                  tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True)))


class _Search:
    """The warm-up search's sums: of all rows, and of the coarse rows that scan long data."""

    def __init__(self, stack: _Stack):
        self.full = _Factored(stack)
        coarse = _coarse(stack)
        self.coarse = None if coarse is None else _Factored(coarse)

    def best_tau(self, form: str, runs: list[int], tau_max_s: float) -> tuple[float, float]:
        """(tau, rss) of least residual of `runs` for `form`: a log-grid scan (one batch), then a
        bounded refinement between its best point's neighbours. On long data the scan runs on the
        coarse rows and only its SCAN_CANDIDATES best points are evaluated on all rows: the two
        residual curves differ by the noise of the rows left out, not in shape, so the refinement
        starts where the full scan would unless the full scan's best point is not among them."""
        rss_of = _trial_rss(self.full, form, runs)
        grid = np.linspace(np.log(TAU_MIN_S), np.log(tau_max_s), 25)
        if self.coarse is None:
            costs = rss_of(np.exp(grid))
            i, best = int(np.argmin(costs)), float(costs.min())
        else:
            candidates = np.argsort(_trial_rss(self.coarse, form, runs)(np.exp(grid)), kind="stable")
            candidates = candidates[:SCAN_CANDIDATES]
            costs = rss_of(np.exp(grid[candidates]))
            i, best = int(candidates[np.argmin(costs)]), float(costs.min())
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        res = optimize.minimize_scalar(lambda g: float(rss_of(np.array([np.exp(g)]))[0]), bounds=(a, b),
                                       method="bounded", options={"xatol": 1e-3})
        log_tau, rss = (res.x, res.fun) if res.fun < best else (grid[i], best)
        return float(np.exp(log_tau)), float(rss)

    def held_out_rss(self, form: str, tau_max_s: float) -> float:
        """Residual sum of squares of each run under the fit (this form) on all the other runs, from
        the same factored sums as the fit on all of them."""
        factored = self.full
        runs = list(range(len(factored.stack.run_rows)))
        total = 0.0
        for i in runs:
            train = runs[:i] + runs[i + 1:]
            tau, _ = self.best_tau(form, train, tau_max_s)
            trial = factored.trials(form, np.array([tau]))[0]
            solved = factored.solve(train, trial)
            if solved is not None:
                total += factored.rss([i], solved[0], trial)
                continue
            warmup = Warmup(form, tau)
            coef, _ = _exact(factored.stack, train, warmup)
            rows = factored.stack.run_rows[i]
            resid = factored.stack.target[rows] - _design(factored.stack, warmup)[rows] @ coef
            total += float(resid @ resid)
        return total


def _tau_max(stack: _Stack, frames: list[pd.DataFrame]) -> float:
    """Longest tau searched: a fraction of the longest run's operating time (uptime span), s."""
    span = max(float(np.ptp(f["time_s"].to_numpy(dtype=np.float64))) for f in frames)
    if stack.uptime_s.min() > span:   # F(t) would be flat over the data: K5 undetermined
        raise ValueError("F(t) cannot be fitted: the data does not start near switch-on (time_s is the "
                         f"operating time; its first valid sample is at {stack.uptime_s.min():.0f} s); "
                         "fit model (3), or give the time since switch-on")
    return max(TAU_MAX_FRACTION * span, 2 * TAU_MIN_S)


def _best_warmup(stack: _Stack, frames: list[pd.DataFrame],
                 processing: Processing) -> tuple[Warmup, dict[str, float], str]:
    """F(t) form and tau: the form by leave-one-run-out when two runs or more allow (and the
    offsets are not per segment), else by least in-sample residual; tau always on all the data."""
    tau_max = _tau_max(stack, frames)
    search = _Search(stack)
    runs = list(range(len(frames)))
    fitted = {form: search.best_tau(form, runs, tau_max) for form in WARMUP_FORMS}
    held_out = ({form: search.held_out_rss(form, tau_max) for form in WARMUP_FORMS}
                if len(frames) >= 2 and processing.omega0 == "given" else None)
    rss_by_form = {form: rss for form, (_, rss) in fitted.items()}
    if held_out is not None:
        form = min(held_out, key=held_out.get)
        how = (f"leave-one-run-out over {len(frames)} runs (held-out residual sum of squares "
               + ", ".join(f"{f} {v:.4g}" for f, v in held_out.items()) + " (deg/h)^2)")
    else:
        form = min(rss_by_form, key=rss_by_form.get)
        how = "least in-sample residual (one run, or offsets per segment: no run to hold out)"
    tau = fitted[form][0]
    if tau >= TAU_AT_BOUND * tau_max:
        warnings.warn(WarmupBoundWarning(
            f"F(t) {form}: tau {tau:.0f} s is at the bound ({TAU_MAX_FRACTION:g} x the longest run, "
            f"{tau_max:.0f} s): the warm-up does not end within the data; F(t) then acts as a trend"),
            stacklevel=4)
    how += f"; tau searched {TAU_MIN_S:g} s .. {tau_max:.0f} s ({TAU_MAX_FRACTION:g} x the longest run)"
    return Warmup(form, tau), rss_by_form, how


def fit(frames: pd.DataFrame | list[pd.DataFrame], model: str = "4",
        processing: Processing = Processing()) -> Fit:
    """Fit model "1", "3" or "4" on one run or several runs stacked."""
    frames = [frames] if isinstance(frames, pd.DataFrame) else list(frames)
    # the fit's matrix products are a few columns wide (memory-bound): OpenBLAS threads gain little
    # on them and spin-wait, costing more CPU than the products (seen: 5x on a loaded 2-core machine)
    with threadpool_limits(1, user_api="blas"):
        return _fit(frames, MODELS[model], processing)


def _fit(frames: list[pd.DataFrame], spec: Model, processing: Processing) -> Fit:
    model = spec.name
    stack = _stack(frames, spec, processing)
    if len(stack.target) <= len(spec.terms) + stack.dummies.shape[1]:
        raise ValueError(f"only {len(stack.target)} valid samples: too few to fit model ({model})")
    warmup, warmup_rss, chosen_by = (_best_warmup(stack, frames, processing) if spec.has_warmup
                                     else (None, {}, ""))
    coef, cov, rss, cond = _solve(_design(stack, warmup, in_place=True), stack.target, stack.block_rows)
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if cond > COLLINEARITY_LIMIT:
        warnings.warn(CollinearityWarning(
            f"model ({model}): condition number {cond:.3g} of the normalized design exceeds "
            f"{COLLINEARITY_LIMIT:g}; the inputs are nearly collinear, coefficients are uncertain"),
            stacklevel=3)
    n = len(spec.terms)   # the per-segment offsets (omega0 "segment") follow the model's terms
    coefficients = tuple(Coefficient(t.coefficient, t.regressor, float(v), float(e), t.unit)
                         for t, v, e in zip(spec.terms, coef[:n], err[:n], strict=True))
    return Fit(model=spec, coefficients=coefficients, processing=processing, warmup=warmup,
               warmup_rss=warmup_rss, condition_number=cond, n_samples=len(stack.target),
               residual_rms_dph=float(np.sqrt(rss / len(stack.target))), covariance=cov[:n, :n],
               warmup_chosen_by=chosen_by)


def unusable_reasons(fitted: Fit, frames: pd.DataFrame | list[pd.DataFrame]) -> list[str]:
    """Why `fitted` (fitted on `frames`) is numerically meaningless; empty when it is usable."""
    frames = [frames] if isinstance(frames, pd.DataFrame) else list(frames)
    reasons = []
    cutoff_s = fitted.processing.lowpass.cutoff_period_s
    valid_s = sum(int(valid_rows(f).sum()) * sample_interval(f["time_s"].to_numpy(dtype=np.float64))
                  for f in frames)
    if valid_s < MIN_CUTOFF_PERIODS * cutoff_s:
        reasons.append(f"only {fitted.n_samples} valid samples ({valid_s:g} s), fewer than "
                       f"{MIN_CUTOFF_PERIODS:g} low-pass cutoff periods ({MIN_CUTOFF_PERIODS * cutoff_s:g} s "
                       f"at {cutoff_s:g} s)")
    if not fitted.condition_number <= CONDITION_HARD_LIMIT:
        reasons.append(f"condition number {fitted.condition_number:.3g} of model ({fitted.model.name})'s "
                       f"normalized design exceeds {CONDITION_HARD_LIMIT:g}: its terms cannot be told "
                       "apart in this data")
    return reasons
