"""The fit of runs read block by block (compensation.streamed_fit) against the in-memory fit: the
same stack row for row, the same coefficients, whatever the blocks."""

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import compensation as comp
from compensation.csv_blocks import CsvBlocks
from compensation.models import MODELS
from compensation.streamed_apply import FrameBlocks
from compensation.streamed_fit import fit_blocks, stacked
from tests.test_streamed_apply import run_with_everything

fit_module = sys.modules["compensation.fit"]   # the package's `fit` is the function


@pytest.fixture(scope="module")
def runs():
    return [run_with_everything(seed) for seed in (1, 2, 3)]


@pytest.mark.parametrize("omega0", ["given", "segment"])
@pytest.mark.parametrize("model", ["1", "3", "4"])
def test_the_stack_built_block_by_block_is_the_in_memory_stack(runs, model, omega0) -> None:
    processing = comp.Processing(omega0=omega0)
    ref = fit_module._stack(runs, MODELS[model], processing)
    with tempfile.TemporaryDirectory() as tmp:
        got, files = stacked([FrameBlocks(f, rows=7777) for f in runs], MODELS[model], processing, Path(tmp))
        try:
            for name in ("fixed", "uptime_s", "target"):
                assert np.array_equal(getattr(got, name)[:], getattr(ref, name)[:]), name
            assert (got.offset is None) == (ref.offset is None)
            if got.offset is not None:
                assert np.array_equal(got.offset[:], ref.offset[:])
            assert (got.offsets, got.block_rows, got.run_rows, got.run_spans_s) == \
                (ref.offsets, ref.block_rows, ref.run_rows, ref.run_spans_s)
        finally:
            for f in files:
                f.close()


def _same_fit(a: comp.Fit, b: comp.Fit) -> None:
    assert a.warmup == b.warmup
    for ca, cb in zip(a.coefficients, b.coefficients, strict=True):
        assert ca.value == pytest.approx(cb.value, rel=1e-12, abs=1e-15)
        assert ca.stderr == pytest.approx(cb.stderr, rel=1e-9)
    assert a.n_samples == b.n_samples
    assert a.condition_number == pytest.approx(b.condition_number, rel=1e-9)


@pytest.mark.parametrize("omega0", ["given", "segment"])
@pytest.mark.parametrize("model", ["3", "4"])
def test_a_fit_of_runs_read_block_by_block_is_the_in_memory_fit(runs, model, omega0) -> None:
    processing = comp.Processing(omega0=omega0)
    _same_fit(fit_blocks([FrameBlocks(f, rows=7777) for f in runs], model, processing),
              comp.fit(runs, model, processing))


def test_a_csv_fitted_from_disk_is_the_loaded_csv_fitted(tmp_path) -> None:
    path = tmp_path / "run.csv"
    run_with_everything(4).to_csv(path, index=False)
    _same_fit(fit_blocks([CsvBlocks(path, rows=5000)], "4"), comp.fit(comp.load_csv(path), "4"))


def test_non_finite_model_inputs_are_refused_with_their_count(runs) -> None:
    frame = runs[0].copy()
    frame.attrs = runs[0].attrs
    frame.loc[10000:10004, "t1_c"] = 1e150   # model (1)'s T^3 of its low-pass overflows
    with pytest.raises(ValueError, match=r"^\d+ valid rows have non-finite model inputs"):
        fit_blocks([FrameBlocks(frame, rows=7777)], "1")
    with pytest.raises(ValueError, match="no temperature column housing_c"):
        fit_blocks([FrameBlocks(frame.drop(columns="housing_c"))], "4")
