"""Least-squares fit of a bias model over one or more runs, with standard errors.

The target is the unfiltered rate minus Omega_0 on valid rows; the regressors are built from
low-pass-filtered temperatures, so the quantization noise stays in the residual. The residual is
not white (bias wander, model mismatch over the filter's scale), so the covariance is the sandwich
estimator over blocks of one low-pass cutoff period (cluster-robust: each block's score is summed
before its outer product), not the white-noise OLS one, which would be optimistic. Several runs are
stacked into one system, each with its own F(t) from its own switch-on, so a sweep can be fitted
together with a static warm-up. The F(t) form is chosen by leave-one-run-out when there are two
runs or more; its time constant is bounded by the data's length (beyond it exp(-t/tau) is a line).
Every pass over the stacked rows reads them by row blocks, so a stack whose columns are on disk
(`fit_stack`) costs the fit a few blocks, per-block sums and the coarse rows of long data.
"""

import tempfile
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cache, partial
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import optimize
from threadpoolctl import threadpool_limits

from compensation.filters import sample_interval
from compensation.inputs import Processing, model_inputs, valid_rows
from compensation.models import MODELS, WARMUP_FORMS, Model, ModelInputs, Warmup, warmup_columns
from compensation.stack import Stack, stacked
from compensation.streamed_inputs import FrameBlocks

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
SUM_BLOCK = 1 << 16         # rows per block of the passes that sum normal equations, residuals and scores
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


def _spans(rows: slice, size: int) -> list[slice]:
    """`rows` cut in consecutive blocks of `size` rows (the last one shorter)."""
    return [slice(a, min(a + size, rows.stop)) for a in range(rows.start, rows.stop, size)]


def _sum_blocks(stack: Stack, runs: list[int]) -> list[slice]:
    """The row blocks of the sum passes over `runs`' rows."""
    return [block for r in runs for block in _spans(stack.run_rows[r], SUM_BLOCK)]


def _block_design(stack: Stack, block: slice, warmup: Warmup | None) -> np.ndarray:
    """Rows `block` of the design: every term (F(t) at `warmup`; zero without one), then the
    per-segment offsets one-hot. A fresh array, column-major as the passes read it by columns; the
    stack's own columns are never written."""
    fixed = stack.fixed[block]
    terms = fixed.shape[1]
    x = np.empty((len(fixed), terms + stack.offsets), order="F")
    x[:, :terms] = fixed
    if warmup is not None:
        x[:, stack.warm_col] = warmup(stack.uptime_s[block])
    if stack.offsets:
        x[:, terms:] = 0.0
        x[np.arange(len(x)), terms + stack.offset[block].astype(np.intp)] = 1.0
    return x


def _normal_sums(stack: Stack, warmup: Warmup | None, blocks: list[slice]) -> tuple[np.ndarray, np.ndarray]:
    """X^T X and X^T y of the design over `blocks` (its column norms are the root of the diagonal)."""
    gram, rhs = 0.0, 0.0
    for block in blocks:
        x = _block_design(stack, block, warmup)
        gram, rhs = gram + x.T @ x, rhs + x.T @ stack.target[block]
    return gram, rhs


def _scaled_design(stack: Stack, warmup: Warmup | None, columns: np.ndarray, scale: np.ndarray,
                   block: slice, out: np.ndarray | None = None) -> np.ndarray:
    """Rows `block` of the design's `columns`, each divided by its `scale` (its norm), into `out`'s
    first columns when given. Column by column: numpy's column gather of an F-ordered array is 10x
    slower."""
    x = _block_design(stack, block, warmup)
    out = np.empty((len(x), len(columns)), order="F") if out is None else out
    for k, (j, norm) in enumerate(zip(columns, scale, strict=True)):
        np.divide(x[:, j], norm, out=out[:, k])
    return out[:, :len(columns)]


def _residual_pass(stack: Stack, blocks: list[slice], design: Callable[[slice], np.ndarray], coef: np.ndarray,
                   block_rows: int | None = None) -> tuple[np.ndarray, float, np.ndarray | None]:
    """Over `blocks`, with r = y - design @ coef: design^T r, r^T r and, given `block_rows`, each
    covariance block's score (design^T r over its rows; the blocks run over the stacked rows from row 0
    in steps of block_rows, across run boundaries)."""
    total, rss = np.zeros(len(coef)), 0.0
    scores = None if block_rows is None else np.zeros((-(-len(stack.target) // block_rows), len(coef)))
    for block in blocks:
        x = design(block)
        resid = stack.target[block] - x @ coef
        total += x.T @ resid
        rss += float(resid @ resid)
        if scores is not None:
            first = block.start // block_rows
            cuts = np.arange((first + 1) * block_rows, block.stop, block_rows) - block.start
            parts = np.add.reduceat(x * resid[:, None], np.concatenate([[0], cuts]), axis=0)
            scores[first:first + len(parts)] += parts
    return total, rss, scores


def _blockwise_lstsq(pieces: Iterable[tuple[np.ndarray, np.ndarray]], columns: int,
                     rows: int) -> tuple[np.ndarray, float, np.ndarray]:
    """Minimum-norm least squares of y on x fed by row blocks, never stacking the rows: R of [x | y]
    accumulated by QR of [R so far; next block], then the SVD of R's x part (the same singular values
    and minimizers as x itself), singular values under lstsq's own cut-off for `rows` rows left out.
    (coefficients, condition number of x, pinv(x^T x) from those singular values: the covariance's
    bread to eps x cond(x), where pinv of the Gram matrix loses eps x cond(x)^2 and at a condition
    number of 5e7 gave standard errors hundreds of times too small)."""
    r = np.empty((0, columns + 1))
    for x, y in pieces:
        r = np.linalg.qr(np.vstack([r, np.column_stack([x, y])]), mode="r")
    r = np.pad(r, ((0, max(0, columns + 1 - len(r))), (0, 0)))   # fewer rows than columns
    u, s, vt = np.linalg.svd(r[:columns, :columns])
    kept = s > np.finfo(np.float64).eps * max(rows, columns) * s[0]
    coef = vt[kept].T @ ((u[:, kept].T @ r[:columns, columns]) / s[kept])
    bread = (vt[kept].T / s[kept] ** 2) @ vt[kept]
    return coef, float(s[0] / s[-1]) if s[-1] > 0 else float("inf"), bread


def _solve(stack: Stack, warmup: Warmup | None, runs: list[int],
           block_rows: int | None = None) -> tuple[np.ndarray, np.ndarray | None, float, float]:
    """Coefficients, their covariance (block sandwich; None without `block_rows`), residual sum of
    squares and condition number of the column-normalized design over `runs`' rows, by passes of row
    blocks. Normal equations with one step of iterative refinement while their condition is within
    NORMAL_CONDITION_LIMIT; beyond it a blockwise QR and lstsq of its R (minimum norm)."""
    blocks = _sum_blocks(stack, runs)
    sums, rhs = _normal_sums(stack, warmup, blocks)
    norms = np.sqrt(np.diag(sums))
    used = np.flatnonzero(norms > 0)
    scale = norms[used]
    design = partial(_scaled_design, stack, warmup, used, scale)
    gram = sums[np.ix_(used, used)] / np.outer(scale, scale)
    eig = np.linalg.eigvalsh(gram)
    if eig[0] > 0 and eig[-1] / eig[0] <= NORMAL_CONDITION_LIMIT:
        coef_s = np.linalg.solve(gram, rhs[used] / scale)
        coef_s += np.linalg.solve(gram, _residual_pass(stack, blocks, design, coef_s)[0])   # lstsq's digits
        cond = float(np.sqrt(eig[-1] / eig[0]))
        bread = np.linalg.pinv(gram)   # within the guard it loses under 1e-6
    else:
        pieces = ((design(block), stack.target[block]) for block in blocks)
        coef_s, cond, bread = _blockwise_lstsq(pieces, len(used), sum(b.stop - b.start for b in blocks))
    _, rss, scores = _residual_pass(stack, blocks, design, coef_s, block_rows)
    coef = np.zeros(len(norms))
    coef[used] = coef_s / scale
    if scores is None:
        return coef, None, rss, cond
    meat = scores.T @ scores * (len(scores) / max(len(scores) - 1, 1))   # cluster-robust small-sample factor
    cov = np.zeros((len(norms), len(norms)))
    cov[np.ix_(used, used)] = bread @ meat @ bread / np.outer(scale, scale)
    return coef, cov, rss, cond


class _LogMoments:
    """Per row block (on first use), the products of [fixed | r0] with the basis 1, l, v, v^2 .. v^K
    and that basis' Gram matrix, where l = ln t less the block's mean ln t and v = (block's least t) / t.
    Far past tau, ln(1 + t/tau) is d + l + sum_k (-1)^(k+1)/k (rho v)^k with d = mean ln t - ln tau and
    rho = tau / least t: a trial's products over the block are then the moments times its
    coefficients, with no logarithm of the block's rows."""

    def __init__(self):
        self._of: dict[int, tuple[float, float, np.ndarray, np.ndarray]] = {}   # block start: moments

    def _moments(self, block: slice, rows: Callable[[], tuple[np.ndarray, np.ndarray]]
                 ) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(least t, mean ln t, products with [fixed | r0], Gram matrix) of the basis over `block`,
        whose [fixed | r0] and clipped uptime `rows()` reads when they are not made yet."""
        if block.start not in self._of:
            m, t = rows()
            least, ln_t = float(t.min()), np.log(t)
            basis = np.empty((len(t), LOG_SERIES_TERMS + 2))
            basis[:, 0] = 1.0
            basis[:, 1] = ln_t - ln_t.mean()
            np.divide(least, t, out=basis[:, 2])
            for k in range(3, LOG_SERIES_TERMS + 2):   # v^k by products: a power per element costs 10x
                np.multiply(basis[:, k - 1], basis[:, 2], out=basis[:, k])
            self._of[block.start] = (least, float(ln_t.mean()), m.T @ basis, basis.T @ basis)
        return self._of[block.start]

    def products(self, block: slice, taus_s: np.ndarray,
                 rows: Callable[[], tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """ln(1 + t/tau)'s products with [fixed | r0] ((q+1) x taus) and with itself (taus) over
        `block`, for taus of at most its least t / LOG_SERIES_RATIO."""
        least, mean_ln, products, gram = self._moments(block, rows)
        k = np.arange(1, LOG_SERIES_TERMS + 1)[:, None]
        c = np.vstack([mean_ln - np.log(taus_s), np.ones(len(taus_s)), (-1.0) ** (k + 1) / k * (taus_s / least) ** k])
        return products @ c, np.einsum("ij,ij->j", c, gram @ c)


class _Factored:
    """The fixed columns (every term but F(t), and the per-segment offsets) reduced once to
    normal-equation sums per run, taken about r0, the all-runs residual of the fixed columns alone
    (so the sums stay at the residual's scale, not the rate's). A trial F(t) column only adds its
    products with those columns, r0 and itself: one pass over the rows per trial (a batch of trials
    shares it), and any set of runs (leave-one-run-out) is solved from its runs' sums. Each small
    system is guarded: beyond NORMAL_CONDITION_LIMIT the trial is solved on its rows instead (_exact).
    No [fixed | r0] of all rows is kept: each pass makes it per row block from the stack."""

    def __init__(self, stack: Stack):
        self.stack = stack
        everything = _sum_blocks(stack, list(range(len(stack.run_rows))))
        sums, rhs = _normal_sums(stack, None, everything)
        norms = np.sqrt(np.diag(sums))
        self.columns = np.array([j for j in np.flatnonzero(norms > 0) if j != stack.warm_col], dtype=np.intp)
        self.norms = norms[self.columns]
        self.q = len(self.columns)
        gram = sums[np.ix_(self.columns, self.columns)] / np.outer(self.norms, self.norms)
        self.b0 = np.linalg.lstsq(gram, rhs[self.columns] / self.norms, rcond=None)[0]
        correction = sum(m[:, :self.q].T @ m[:, self.q] for m in map(self._fixed_r0, everything))
        self.b0 = self.b0 + np.linalg.lstsq(gram, correction, rcond=None)[0]   # one refinement step
        self.sums = np.stack([sum(m.T @ m for m in map(self._fixed_r0, _spans(rows, SUM_BLOCK)))
                              for rows in stack.run_rows])   # per run, (q+1) x (q+1)
        # per run: its first uptime, and each row block's start and least uptime (computed once: the
        # exponential's trials skip a block by it)
        self.blocks = []
        for rows in stack.run_rows:
            least = np.array([self._uptime(block).min() for block in _spans(rows, ROW_BLOCK)])
            self.blocks.append((least.min(), np.arange(rows.start, rows.stop, ROW_BLOCK), least))
        self._trials: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}
        self._far = _LogMoments()

    def _uptime(self, block: slice) -> np.ndarray:
        """Uptime on `block`'s rows, clipped at 0 as F(t) clips it, s."""
        return np.maximum(self.stack.uptime_s[block], 0.0)

    def _fixed_r0(self, block: slice) -> np.ndarray:
        """[normalized fixed columns | r0] on `block`'s rows (r0 about the current b0)."""
        m = np.empty((block.stop - block.start, self.q + 1), order="F")
        fixed = _scaled_design(self.stack, None, self.columns, self.norms, block, out=m)
        np.subtract(self.stack.target[block], fixed @ self.b0, out=m[:, self.q])
        return m

    def _rows(self, block: slice) -> tuple[np.ndarray, np.ndarray]:
        """What a trial reads of `block`: [fixed | r0] and the clipped uptime."""
        return self._fixed_r0(block), self._uptime(block)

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
                    read = cache(partial(self._rows, block))   # the block's rows, read once if at all
                    if form == "exponential":
                        # exp(-t/tau) is negligible where t/tau > EXP_NEGLIGIBLE past the run's first row
                        live = new * EXP_NEGLIGIBLE >= block_s - first_s
                    else:   # far past tau, ln(1 + t/tau) comes from the block's moments
                        live = new * LOG_SERIES_RATIO > block_s
                        if not live.all():
                            products, squares = self._far.products(block, new[~live], read)
                            mf[run][:, ~live] += products
                            ff[run][~live] += squares
                    if not live.any():
                        continue
                    m, uptime_s = read()
                    shape = (block.stop - block.start, int(live.sum()))
                    f = warmup_columns(form, uptime_s, new[live], buffer[: shape[0] * shape[1]].reshape(shape))
                    mf[run][:, live] += m.T @ f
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


def _exact(stack: Stack, runs: list[int], warmup: Warmup) -> tuple[np.ndarray, float]:
    """Coefficients and residual sum of squares on the runs' rows by _solve (the guard's way out)."""
    coef, _, rss, _ = _solve(stack, warmup, runs)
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


def _coarse(stack: Stack) -> Stack | None:
    """Each run's rows averaged in blocks of COARSE_STEP (the scan's rows on long data; means, not
    every COARSE_STEP-th row: a quantized rate's noise is high-pass and averages out, while picking rows
    would alias it onto the slow regressors); None for shorter data. One pass of row blocks; the result
    is in memory (1/COARSE_STEP of the rows), the per-segment offsets' means (no longer one-hot) as
    dense columns after the terms' (rows / COARSE_STEP x offsets)."""
    if len(stack.target) < COARSE_STEP * COARSE_MIN_ROWS:
        return None
    size = max(1, SUM_BLOCK // COARSE_STEP) * COARSE_STEP   # pass blocks hold whole groups of a run
    fixed, uptime, target, ends = [], [], [], [0]
    for rows in stack.run_rows:
        for block in _spans(rows, size):
            starts = np.arange(0, block.stop - block.start, COARSE_STEP)
            counts = np.diff(np.append(starts, block.stop - block.start))
            fixed.append(np.add.reduceat(_block_design(stack, block, None), starts, axis=0) / counts[:, None])
            uptime.append(np.add.reduceat(np.maximum(stack.uptime_s[block], 0.0), starts) / counts)
            target.append(np.add.reduceat(stack.target[block], starts) / counts)
        ends.append(sum(len(t) for t in target))
    return Stack(np.vstack(fixed), stack.warm_col, np.concatenate(uptime), np.concatenate(target), None, 0,
                  stack.block_rows, tuple(slice(a, b) for a, b in zip(ends[:-1], ends[1:], strict=True)),
                  stack.run_spans_s)


class _Search:
    """The warm-up search's sums: of all rows, and of the coarse rows that scan long data."""

    def __init__(self, stack: Stack):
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
        stack = factored.stack
        runs = list(range(len(stack.run_rows)))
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
            coef, _ = _exact(stack, train, warmup)
            design = partial(_block_design, stack, warmup=warmup)
            total += _residual_pass(stack, _sum_blocks(stack, [i]), design, coef)[1]
        return total


def _tau_max(stack: Stack) -> float:
    """Longest tau searched: a fraction of the longest run's operating time (uptime span), s."""
    span = max(stack.run_spans_s)
    first_s = min(float(np.min(stack.uptime_s[block])) for block in _sum_blocks(stack, range(len(stack.run_rows))))
    if first_s > span:   # F(t) would be flat over the data: K5 undetermined
        raise ValueError("F(t) cannot be fitted: the data does not start near switch-on (time_s is the "
                         f"operating time; its first valid sample is at {first_s:.0f} s); "
                         "fit model (3), or give the time since switch-on")
    return max(TAU_MAX_FRACTION * span, 2 * TAU_MIN_S)


def _best_warmup(stack: Stack, processing: Processing) -> tuple[Warmup, dict[str, float], str]:
    """F(t) form and tau: the form by leave-one-run-out when two runs or more allow (and the
    offsets are not per segment), else by least in-sample residual; tau always on all the data."""
    tau_max = _tau_max(stack)
    search = _Search(stack)
    runs = list(range(len(stack.run_rows)))
    fitted = {form: search.best_tau(form, runs, tau_max) for form in WARMUP_FORMS}
    held_out = ({form: search.held_out_rss(form, tau_max) for form in WARMUP_FORMS}
                if len(runs) >= 2 and processing.omega0 == "given" else None)
    rss_by_form = {form: rss for form, (_, rss) in fitted.items()}
    if held_out is not None:
        form = min(held_out, key=held_out.get)
        how = (f"leave-one-run-out over {len(runs)} runs (held-out residual sum of squares "
               + ", ".join(f"{f} {v:.4g}" for f, v in held_out.items()) + " (deg/h)^2)")
    else:
        form = min(rss_by_form, key=rss_by_form.get)
        how = "least in-sample residual (one run, or offsets per segment: no run to hold out)"
    tau = fitted[form][0]
    if tau >= TAU_AT_BOUND * tau_max:
        warnings.warn(WarmupBoundWarning(
            f"F(t) {form}: tau {tau:.0f} s is at the bound ({TAU_MAX_FRACTION:g} x the longest run, "
            f"{tau_max:.0f} s): the warm-up does not end within the data; F(t) then acts as a trend"),
            stacklevel=5)
    how += f"; tau searched {TAU_MIN_S:g} s .. {tau_max:.0f} s ({TAU_MAX_FRACTION:g} x the longest run)"
    return Warmup(form, tau), rss_by_form, how


def fit(runs: pd.DataFrame | Iterable[pd.DataFrame] | list[pd.DataFrame | Iterable[pd.DataFrame]], model: str = "4",
        processing: Processing = Processing()) -> Fit:
    """Fit model "1", "3" or "4" on one run or a list of runs stacked. A run is a frame, or re-iterable
    row blocks (compensation.csv_blocks.CsvBlocks: a CSV never loaded whole); either way its rows
    are stacked onto disk block by block (compensation.stack), so no run need be held for the fit."""
    runs = list(runs) if isinstance(runs, list | tuple) else [runs]   # blocks iterate too: one run
    spec = MODELS[model]
    with tempfile.TemporaryDirectory(prefix="gyrobench-fit-") as tmp:
        stack, files = stacked([FrameBlocks(r) if isinstance(r, pd.DataFrame) else r for r in runs], spec,
                               processing, Path(tmp))
        try:
            return fit_stack(stack, spec, processing)
        finally:
            for f in files:
                f.close()


def fit_stack(stack: Stack, spec: Model, processing: Processing) -> Fit:
    """Fit `spec` on stacked rows (in memory, or on disk from a streamed build): every pass reads
    the stack by row blocks, so the fit's own memory is a few blocks, per-block sums and the coarse
    rows of long data."""
    # the fit's matrix products are a few columns wide (memory-bound): OpenBLAS threads gain little
    # on them and spin-wait, costing more CPU than the products (seen: 5x on a loaded 2-core machine)
    with threadpool_limits(1, user_api="blas"):
        return _fit_stack(stack, spec, processing)


def _fit_stack(stack: Stack, spec: Model, processing: Processing) -> Fit:
    model = spec.name
    rows = len(stack.target)
    if rows <= len(spec.terms) + stack.offsets:
        raise ValueError(f"only {rows} valid samples: too few to fit model ({model})")
    warmup, warmup_rss, chosen_by = (_best_warmup(stack, processing) if spec.has_warmup else (None, {}, ""))
    coef, cov, rss, cond = _solve(stack, warmup, list(range(len(stack.run_rows))), stack.block_rows)
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if cond > COLLINEARITY_LIMIT:
        warnings.warn(CollinearityWarning(
            f"model ({model}): condition number {cond:.3g} of the normalized design exceeds "
            f"{COLLINEARITY_LIMIT:g}; the inputs are nearly collinear, coefficients are uncertain"),
            stacklevel=4)
    n = len(spec.terms)   # the per-segment offsets (omega0 "segment") follow the model's terms
    coefficients = tuple(Coefficient(t.coefficient, t.regressor, float(v), float(e), t.unit)
                         for t, v, e in zip(spec.terms, coef[:n], err[:n], strict=True))
    return Fit(model=spec, coefficients=coefficients, processing=processing, warmup=warmup,
               warmup_rss=warmup_rss, condition_number=cond, n_samples=rows,
               residual_rms_dph=float(np.sqrt(rss / rows)), covariance=cov[:n, :n],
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
