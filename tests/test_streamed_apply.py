"""A run applied block by block (`apply_streamed`) gives the in-memory `apply` and `evaluate_run`."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

import compensation as comp
from compensation.evaluate import evaluate_run
from compensation.streamed_apply import apply_streamed
from compensation.streamed_inputs import FrameBlocks
from compensation.synthetic import model4_run

METRICS = ("drift_pp_dph", "bias_stability_100s_dph", "arw_dpsh", "bias_instability_dph", "duration_s")


def run_with_everything(seed: int) -> pd.DataFrame:
    """A quantized model (4) run with segments (one interrupted and resumed), holds, a gap in time,
    missing temperature cells, and rows outside segments."""
    frame = model4_run(seed, duration_s=40000.0, quantized=True)
    n = len(frame)
    seg = np.full(n, -1)
    seg[2000:15000], seg[15000:30000], seg[31000:39000], seg[36000:37000] = 0, 1, 2, 1
    valid = np.ones(n, dtype=bool)
    valid[5000:5100] = valid[20000:20500] = valid[31000:31050] = False
    frame = frame.assign(segment=seg, valid=valid)
    frame.loc[7000:7010, "t2_c"] = np.nan
    frame = frame.drop(index=range(25000, 25300)).reset_index(drop=True)
    frame.attrs.update(name=f"run{seed}", segment_labels={0: "cold", 1: "hot", 2: "back"})
    return frame


@pytest.fixture(scope="module")
def fitted() -> comp.Fit:
    return comp.fit([run_with_everything(1)], "4")


def streamed(fit: comp.Fit, frame: pd.DataFrame, rows: int):
    blocks = []
    evaluation = apply_streamed(fit, FrameBlocks(frame, rows=rows), blocks.append, frame.attrs["name"])
    return pd.concat(blocks, ignore_index=True), evaluation


@pytest.mark.parametrize("omega0", ["given", "segment"])
@pytest.mark.parametrize("rows", [7777, 1 << 18])
def test_a_run_applied_block_by_block_gives_the_in_memory_rows(fitted, omega0, rows) -> None:
    fit = dataclasses.replace(fitted, processing=dataclasses.replace(fitted.processing, omega0=omega0))
    frame = run_with_everything(2)
    table, _ = streamed(fit, frame, rows)
    expected = comp.apply(fit, frame)
    assert list(table.columns) == list(expected.columns)
    for column in ("time_s", "rate_dph", "bias_tc_dph", "segment", "valid"):
        np.testing.assert_array_equal(table[column], expected[column], err_msg=column)
    for column in ("omega0_dph", "rate_comp_dph"):   # a per-segment mean sums blockwise: rounding apart
        np.testing.assert_allclose(table[column], expected[column], rtol=0, atol=1e-12, err_msg=column)
    assert list(table.segment_name) == list(expected.segment_name)


@pytest.mark.parametrize("omega0", ["given", "segment"])
def test_a_run_measured_block_by_block_gives_the_in_memory_metrics(fitted, omega0) -> None:
    fit = dataclasses.replace(fitted, processing=dataclasses.replace(fitted.processing, omega0=omega0))
    frame = run_with_everything(2)
    _, evaluation = streamed(fit, frame, 7777)
    expected = evaluate_run(frame, fit, fit.processing, "run2")
    assert [c.label for c in evaluation.segments] == [c.label for c in expected.segments] == ["cold", "hot", "back"]
    for got, want in zip((evaluation.whole, *evaluation.segments), (expected.whole, *expected.segments), strict=True):
        for side in ("raw", "compensated"):
            for metric in METRICS:
                np.testing.assert_allclose(getattr(getattr(got, side), metric), getattr(getattr(want, side), metric),
                                           rtol=1e-9, err_msg=f"{got.label} {side} {metric}")


def test_a_run_with_too_few_valid_rows_is_refused_before_anything_is_written(fitted) -> None:
    frame = run_with_everything(2).assign(valid=False)
    written = []
    with pytest.raises(ValueError, match="need at least two increasing time stamps"):
        apply_streamed(fitted, FrameBlocks(frame), written.append, "run2")
    assert written == []


def test_a_missing_sensor_column_is_named(fitted) -> None:
    frame = run_with_everything(2).drop(columns="housing_c")
    with pytest.raises(ValueError, match="no temperature column housing_c"):
        apply_streamed(fitted, FrameBlocks(frame), [].append, "run2")
