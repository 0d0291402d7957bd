"""The fit's stack built block by block (compensation.stack) against the stack of whole frames: the
same rows bit for bit, so the same fit whatever the blocks, and a CSV fitted from disk as loaded."""

import tempfile
from pathlib import Path

import numpy as np
import pytest

import compensation as comp
from compensation.csv_blocks import CsvBlocks
from compensation.inputs import model_inputs, segments, valid_rows
from compensation.models import MODELS
from compensation.stack import stack_rows, stacked, warm_column
from compensation.streamed_inputs import FrameBlocks
from tests.test_streamed_apply import run_with_everything


@pytest.fixture(scope="module")
def runs():
    return [run_with_everything(seed) for seed in (1, 2, 3)]


@pytest.mark.parametrize("omega0", ["given", "segment"])
@pytest.mark.parametrize("model", ["1", "3", "4"])
def test_the_stack_built_block_by_block_is_the_in_memory_stack(runs, model, omega0) -> None:
    processing = comp.Processing(omega0=omega0)
    spec = MODELS[model]
    whole = [stack_rows(spec, processing, model_inputs(f, processing), f, valid_rows(f), warm_column(spec))
             for f in runs]   # each whole frame's rows, its inputs filtered in one piece
    with tempfile.TemporaryDirectory() as tmp:
        got, files = stacked([FrameBlocks(f, rows=7777) for f in runs], spec, processing, Path(tmp))
        try:
            for i, name in enumerate(("fixed", "target", "uptime_s")):
                assert np.array_equal(getattr(got, name)[:], np.concatenate([w[i] for w in whole])), name
            if omega0 == "segment":   # (run, segment) numbered as they first appear
                keys = [(run, s) for run, f in enumerate(runs) for s in segments(f)[valid_rows(f)]]
                number = {k: i for i, k in enumerate(dict.fromkeys(keys))}
                assert np.array_equal(got.offset[:], [number[k] for k in keys])
                assert got.offsets == len(number) == 12
            else:
                assert got.offset is None and got.offsets == 0
            ends = np.cumsum([0] + [int(valid_rows(f).sum()) for f in runs])
            assert got.run_rows == tuple(slice(a, b) for a, b in zip(ends[:-1], ends[1:], strict=True))
            assert got.run_spans_s == tuple(float(np.ptp(f["time_s"])) for f in runs)
            assert got.block_rows == 1800   # the 1800 s cutoff period at 1 s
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
def test_the_fit_does_not_depend_on_the_blocks_the_runs_are_read_in(runs, model, omega0) -> None:
    processing = comp.Processing(omega0=omega0)
    _same_fit(comp.fit([FrameBlocks(f, rows=7777) for f in runs], model, processing),
              comp.fit(runs, model, processing))


def test_a_csv_fitted_from_disk_is_the_loaded_csv_fitted(tmp_path) -> None:
    path = tmp_path / "run.csv"
    run_with_everything(4).to_csv(path, index=False)
    _same_fit(comp.fit([CsvBlocks(path, rows=5000)], "4"), comp.fit(comp.load_csv(path), "4"))


def test_non_finite_model_inputs_are_refused_with_their_count(runs) -> None:
    frame = runs[0].copy()
    frame.attrs = runs[0].attrs
    frame.loc[10000:10004, "t1_c"] = 1e150   # model (1)'s T^3 of its low-pass overflows
    with pytest.raises(ValueError, match=r"^\d+ valid rows have non-finite model inputs"):
        comp.fit([FrameBlocks(frame, rows=7777)], "1")
    with pytest.raises(ValueError, match="no temperature column housing_c"):
        comp.fit([FrameBlocks(frame.drop(columns="housing_c"))], "4")


def test_a_run_with_no_valid_rows_beside_others_adds_nothing_and_alone_is_refused(runs) -> None:
    empty = runs[1].assign(valid=False)
    empty.attrs = runs[1].attrs
    _same_fit(comp.fit([runs[0], empty], "3"), comp.fit([runs[0]], "3"))
    with pytest.raises(ValueError, match=r"only 0 valid samples: too few to fit model \(3\)"):
        comp.fit([empty], "3")


def test_a_csv_read_in_blocks_given_alone_is_one_run_and_a_one_shot_iterator_is_refused(tmp_path) -> None:
    path = tmp_path / "run.csv"
    run_with_everything(5).to_csv(path, index=False)
    _same_fit(comp.fit(CsvBlocks(path, rows=5000), "3"), comp.fit([CsvBlocks(path)], "3"))
    with pytest.raises(TypeError, match="must be re-iterable"):
        comp.fit([iter(CsvBlocks(path, rows=5000))], "3")
