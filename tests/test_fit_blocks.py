"""The fit reads its stacked rows by blocks: a stack on disk fits as the same stack in memory, block
sizes that do not divide the rows change nothing, and the ill-conditioned way out (a blockwise QR)
is numpy's lstsq."""

import dataclasses
import sys

import numpy as np
import pytest

import compensation as comp
from compensation.models import MODELS
from compensation.row_file import RowFile, RowsFile
from compensation.stack import Stack, stacked
from compensation.streamed_inputs import FrameBlocks
from compensation.synthetic import model4_run

fit_module = sys.modules["compensation.fit"]
APPEND_ROWS = 4321   # rows per write of a stack put on disk: not a divisor of the runs' rows
WHOLE = 1 << 16      # rows per block holding any of these runs whole


@pytest.fixture
def small_blocks(monkeypatch) -> None:
    """Row blocks that divide neither the runs nor each other; long-data coarse scan switched on."""
    monkeypatch.setattr(fit_module, "SUM_BLOCK", 1000)
    monkeypatch.setattr(fit_module, "ROW_BLOCK", 777)
    monkeypatch.setattr(fit_module, "COARSE_MIN_ROWS", 1000)


def runs_of(count: int, omega0: str) -> list:
    """`count` model (4) runs of unequal, odd lengths; per-segment offsets when omega0 is 'segment'."""
    frames = [model4_run(seed=50 + i, duration_s=12345.0 + 2000.0 * i, quantized=i == 1) for i in range(count)]
    if omega0 == "segment":
        frames = [f.drop(columns="omega0_dph").assign(segment=(f["time_s"] // 4000).astype(int)) for f in frames]
    return frames


def in_memory(frames: list, model: str, processing: comp.Processing, workdir) -> Stack:
    """The runs' stack (built block by block onto disk) with every column read into memory."""
    stack, files = stacked([FrameBlocks(f) for f in frames], MODELS[model], processing, workdir)
    try:
        return dataclasses.replace(stack, fixed=stack.fixed[:], uptime_s=stack.uptime_s[:], target=stack.target[:],
                                   offset=None if stack.offset is None else stack.offset[:])
    finally:
        for f in files:
            f.close()


def column_on_disk(workdir, values: np.ndarray | None) -> RowFile | None:
    if values is None:
        return None
    column = RowFile(workdir)
    for a in range(0, len(values), APPEND_ROWS):
        column.append(values[a:a + APPEND_ROWS])
    return column


def on_disk(stack, workdir):
    """The same stack with every column in a file (the design row-major in one RowsFile)."""
    fixed = RowsFile(workdir, stack.fixed.shape[1])
    for a in range(0, len(stack.fixed), APPEND_ROWS):
        fixed.append(stack.fixed[a:a + APPEND_ROWS])
    return dataclasses.replace(stack, fixed=fixed, uptime_s=column_on_disk(workdir, stack.uptime_s),
                               target=column_on_disk(workdir, stack.target),
                               offset=column_on_disk(workdir, stack.offset))


def summary(fitted: comp.Fit) -> tuple:
    return (fitted.warmup, fitted.warmup_chosen_by, [c.value for c in fitted.coefficients],
            [c.stderr for c in fitted.coefficients], fitted.covariance.tolist(), fitted.warmup_rss,
            fitted.condition_number, fitted.residual_rms_dph, fitted.n_samples)


@pytest.mark.parametrize(("model", "omega0", "runs", "guard"), [
    ("1", "given", 1, 1e10), ("3", "given", 3, 1e10), ("4", "given", 1, 1e10), ("4", "given", 3, 1e10),
    ("4", "segment", 1, 1e10), ("4", "segment", 3, 1e10), ("3", "segment", 3, 1e10), ("4", "given", 3, 1.0)])
def test_a_stack_on_disk_fits_bit_for_bit_as_the_same_stack_in_memory(small_blocks, monkeypatch, tmp_path, model,
                                                                      omega0, runs, guard) -> None:
    """Guard 1.0: every trial and held-out run is solved on its rows (the blockwise QR)."""
    monkeypatch.setattr(fit_module, "NORMAL_CONDITION_LIMIT", guard)
    processing = comp.Processing(omega0=omega0)
    stack = in_memory(runs_of(runs, omega0), model, processing, tmp_path)
    from_memory = fit_module.fit_stack(stack, MODELS[model], processing)
    from_disk = fit_module.fit_stack(on_disk(stack, tmp_path), MODELS[model], processing)
    assert summary(from_disk) == summary(from_memory)


@pytest.mark.parametrize("omega0", ["given", "segment"])
def test_row_blocks_that_do_not_divide_the_rows_give_the_fit_of_whole_arrays(monkeypatch, omega0) -> None:
    """Blocks of 1000 and 777 rows (and the coarse scan's means made block by block) against blocks
    holding each run whole: the same fit to rounding."""
    frames = runs_of(3, omega0)
    processing = comp.Processing(omega0=omega0)
    monkeypatch.setattr(fit_module, "COARSE_MIN_ROWS", 1000)
    monkeypatch.setattr(fit_module, "SUM_BLOCK", WHOLE)
    monkeypatch.setattr(fit_module, "ROW_BLOCK", WHOLE)
    whole = comp.fit(frames, "4", processing)
    monkeypatch.setattr(fit_module, "SUM_BLOCK", 1000)
    monkeypatch.setattr(fit_module, "ROW_BLOCK", 777)
    blocks = comp.fit(frames, "4", processing)
    assert (blocks.warmup.form, blocks.warmup_chosen_by[:40]) == (whole.warmup.form, whole.warmup_chosen_by[:40])
    assert blocks.warmup.tau_s == pytest.approx(whole.warmup.tau_s, rel=1e-9)
    np.testing.assert_allclose(blocks.covariance, whole.covariance, rtol=1e-9)
    np.testing.assert_allclose([c.value for c in blocks.coefficients], [c.value for c in whole.coefficients],
                               rtol=1e-9)
    assert blocks.residual_rms_dph == pytest.approx(whole.residual_rms_dph, rel=1e-12)


def test_the_covariance_is_the_block_sandwich_of_the_whole_design(monkeypatch, tmp_path) -> None:
    """Covariance blocks of one cutoff period from row 0 across run boundaries, the pass blocks
    (1000 rows) cutting through them: the sandwich of the whole normalized design."""
    monkeypatch.setattr(fit_module, "SUM_BLOCK", 1000)
    frames = runs_of(2, "given")
    stack = in_memory(frames, "3", comp.Processing(), tmp_path)
    fitted = fit_module.fit_stack(stack, MODELS["3"], comp.Processing())
    x, y = np.asarray(stack.fixed), np.asarray(stack.target)
    norms = np.linalg.norm(x, axis=0)
    coef = np.array([c.value for c in fitted.coefficients])
    resid = y - x @ coef
    scores = np.add.reduceat((x / norms) * resid[:, None], np.arange(0, len(y), stack.block_rows), axis=0)
    bread = np.linalg.inv((x / norms).T @ (x / norms))
    blocks = len(scores)
    expected = bread @ (scores.T @ scores) @ bread * blocks / (blocks - 1) / np.outer(norms, norms)
    np.testing.assert_allclose(fitted.covariance, expected, rtol=1e-9)


def ill_conditioned_stack(rows: int, columns: int, seed: int, apart: float = 1e-5):
    """A stack of random columns, the second one the first plus `apart` x noise (0: repeated), with
    three per-segment offsets, no F(t)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(rows, columns))
    x[:, 1] = x[:, 0] + apart * x[:, 1]
    offset = np.repeat(np.arange(3.0), -(-rows // 3))[:rows]
    y = x @ rng.normal(size=columns) + rng.normal(size=rows) + offset
    return Stack(x, None, np.arange(float(rows)), y, offset, 3, 50, (slice(0, rows),), (float(rows),))


def reference_lstsq(stack) -> tuple[np.ndarray, float, float]:
    """numpy's lstsq on the whole column-normalized design (terms, then the offsets one-hot)."""
    x = np.column_stack([stack.fixed, np.eye(stack.offsets)[stack.offset.astype(int)]])
    norms = np.linalg.norm(x, axis=0)
    coef, _, _, sv = np.linalg.lstsq(x / norms, stack.target, rcond=None)
    resid = stack.target - (x / norms) @ coef
    return coef / norms, float(resid @ resid), float(sv[0] / sv[-1])


@pytest.mark.parametrize("sum_block", [7, 1000])
def test_the_qr_way_out_gives_lstsq_on_an_ill_conditioned_design(monkeypatch, sum_block) -> None:
    """Beyond the guard (forced: any condition exceeds 1), R of [x | y] is accumulated block by block,
    here also of 7 rows, fewer than the design's 8 columns."""
    monkeypatch.setattr(fit_module, "NORMAL_CONDITION_LIMIT", 1.0)
    monkeypatch.setattr(fit_module, "SUM_BLOCK", sum_block)
    stack = ill_conditioned_stack(rows=5003, columns=5, seed=3)
    coef, _, rss, cond = fit_module._solve(stack, None, [0])
    expected, expected_rss, expected_cond = reference_lstsq(stack)
    assert expected_cond > 1e4
    np.testing.assert_allclose(coef, expected, rtol=1e-9)
    assert rss == pytest.approx(expected_rss, rel=1e-9)
    assert cond == pytest.approx(expected_cond, rel=1e-9)


@pytest.mark.parametrize("apart", [0.0, 1e-13])
def test_the_qr_way_out_gives_lstsqs_minimum_norm_solution_of_a_rank_deficient_design(monkeypatch, apart) -> None:
    """A repeated column, and one apart by 1e-13: its singular value is below lstsq's cut-off for the
    design's 5003 rows (eps x rows x the largest) though above the one for R's 8 rows, so the lstsq
    of R takes the design's cut-off."""
    monkeypatch.setattr(fit_module, "SUM_BLOCK", 1000)
    stack = ill_conditioned_stack(rows=5003, columns=5, seed=4, apart=apart)
    coef, _, rss, _ = fit_module._solve(stack, None, [0])   # the guard itself refuses this design
    expected, expected_rss, _ = reference_lstsq(stack)
    np.testing.assert_allclose(coef, expected, rtol=1e-9)
    assert coef[0] == pytest.approx(coef[1], rel=1e-9)   # the repeated column's weight shared equally
    assert rss == pytest.approx(expected_rss, rel=1e-9)


def test_a_rows_file_reads_back_the_row_blocks_it_was_given(tmp_path) -> None:
    rows = np.random.default_rng(5).normal(size=(1001, 3))
    on_disk = RowsFile(tmp_path, 3)
    on_disk.append(rows[:600])
    on_disk.append(rows[600:])
    assert (len(on_disk), on_disk.shape) == (1001, (1001, 3))
    assert np.array_equal(on_disk[0:1001], rows) and np.array_equal(on_disk[599:602], rows[599:602])
    assert on_disk[990:2000].shape == (11, 3)
    with pytest.raises(ValueError, match="rows of 3 values"):
        on_disk.append(rows[:, :2])
    on_disk.close()
    assert not on_disk.path.exists()


@pytest.mark.parametrize(("swing_c", "condition", "within"), [(0.3, 1.5e7, 0.1), (0.2, 5.2e7, 0.5)])
def test_an_ill_conditioned_fits_standard_errors_are_the_sandwich_of_its_designs_svd(tmp_path, swing_c, condition,
                                                                                     within) -> None:
    """Model (1) on a nearly constant temperature (condition numbers beyond the normal equations'
    guard, under the hard limit): the covariance's bread from the QR's R, not pinv(X^T X), whose
    cond^2 left the standard errors 400 to 1200 times too small at 5.2e7. What remains apart from the
    reference is the coefficients' own indeterminacy at that conditioning (3 % at 1.5e7, 30 % at 5.2e7)."""
    frames = []
    for seed in (40, 41):
        f = model4_run(seed, duration_s=20000.0)
        f["t1_c"] = (20.0 + swing_c * np.sin(f["time_s"] / 4000.0)
                     + 0.001 * np.random.default_rng(seed).normal(size=len(f)))
        frames.append(f)
    fitted = comp.fit(frames, "1")
    assert fitted.condition_number == pytest.approx(condition, rel=0.05)
    stack = in_memory(frames, "1", comp.Processing(), tmp_path)
    x, y = stack.fixed, stack.target
    norms = np.linalg.norm(x, axis=0)
    u, s, vt = np.linalg.svd(x / norms, full_matrices=False)
    resid = y - (x / norms) @ (vt.T @ ((u.T @ y) / s))
    scores = np.add.reduceat((x / norms) * resid[:, None], np.arange(0, len(y), stack.block_rows), axis=0)
    bread = (vt.T / s ** 2) @ vt
    blocks = len(scores)
    expected = np.sqrt(np.diag(bread @ (scores.T @ scores) @ bread) * blocks / (blocks - 1)) / norms
    np.testing.assert_allclose([c.stderr for c in fitted.coefficients], expected, rtol=within)
