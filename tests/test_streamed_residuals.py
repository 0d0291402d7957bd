"""A run's residuals measured block by block (RunResiduals, the report's analysis) give what the
in-memory functions give on the whole run: filtered curves bit for bit, metrics to rounding."""

import dataclasses
import math

import numpy as np
import pytest

import compensation as comp
from compensation.evaluate import residuals
from compensation.filters import sample_interval
from compensation.inputs import filtered, omega0, segments, valid_rows, window_of
from compensation.metrics import residual_metrics
from compensation.streamed_inputs import FrameBlocks
from compensation.streamed_residuals import RunResiduals
from tests.test_streamed_apply import METRICS, run_with_everything

EXCLUDED = ("cold",)


@pytest.fixture(scope="module")
def fitted() -> comp.Fit:
    return comp.fit([run_with_everything(1)], "4")


def filtered_apart(time_s, values, window, lowpass):
    """The window's rows and the others low-passed each on its own (the report's curves)."""
    out = np.full(len(values), np.nan)
    for rows in (window, ~window):
        if rows.sum() > 1:
            out[rows] = filtered(time_s[rows], values[rows], lowpass)
    return out


def in_memory(frame, fit, processing, excluded):
    """The report's analysis as it was made on the whole frame."""
    bias = fit.bias_tc(frame) if fit is not None else np.zeros(len(frame))
    raw, comp_ = residuals(frame, processing, bias)
    mask = valid_rows(frame)
    time_s = frame["time_s"].to_numpy(dtype=np.float64)[mask]
    window = window_of(frame, excluded)
    lp = {"raw": filtered_apart(time_s, raw[mask], window, processing.lowpass),
          "compensated": filtered_apart(time_s, comp_[mask], window, processing.lowpass)}
    return dict(time_s=time_s, raw=raw[mask], compensated=comp_[mask], lp=lp, window=window,
                segment=segments(frame)[mask], dt_s=sample_interval(time_s),
                reference=omega0(frame, processing, bias), mask=mask)


def read_back(r: RunResiduals, rows: int):
    blocks = list(r.filtered(rows))
    assert all(len(b.time_s) <= rows for b in blocks)
    out = {key: np.concatenate([getattr(b, key) for b in blocks]) for key in ("time_s", "raw", "compensated")}
    out["segment"] = np.concatenate([np.full(len(b.time_s), b.segment) for b in blocks])
    out["in_window"] = np.concatenate([np.full(len(b.time_s), b.in_window) for b in blocks])
    return out


def close(got, want, what):
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-13, err_msg=what)


@pytest.mark.parametrize(("omega0_by", "excluded", "with_fit", "rows"), [
    ("given", EXCLUDED, True, 7777), ("segment", EXCLUDED, True, 1 << 18), ("given", (), True, 5000),
    ("given", EXCLUDED, False, 7777), ("segment", ("cold", "back"), False, 3001)])
def test_a_run_analysed_block_by_block_gives_the_whole_frames_analysis(fitted, omega0_by, excluded, with_fit, rows):
    frame = run_with_everything(2)
    processing = dataclasses.replace(fitted.processing, omega0=omega0_by)
    fit = fitted if with_fit else None
    want = in_memory(frame, fit, processing, excluded)
    with RunResiduals(FrameBlocks(frame, rows=rows), fit, processing, excluded, name="run2") as r:
        got = read_back(r, 4096)
        for key in ("time_s", "segment"):
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
        np.testing.assert_array_equal(got["in_window"], want["window"])
        for side in ("raw", "compensated"):
            # bit for bit where Omega_0 is given; a per-segment mean sums blockwise (rounding apart)
            if omega0_by == "given":
                np.testing.assert_array_equal(got[side], want["lp"][side], err_msg=side)
            else:
                np.testing.assert_allclose(got[side], want["lp"][side], rtol=0, atol=1e-12, err_msg=side)
            ad, ref = r.allan(side), comp.oadev(want[side], 1.0 / want["dt_s"])
            np.testing.assert_array_equal(ad.taus_s, ref.taus_s)
            close(ad.adev, ref.adev, f"{side} Allan deviation")
        assert r.rate_hz == 1.0 / want["dt_s"] and r.valid_rows == len(want["time_s"])
        labels = frame.attrs["segment_labels"]
        seg_all = segments(frame)
        for n, label in labels.items():
            use = (seg_all == n) & want["mask"]
            close(r.omega0_by_segment[label], np.nanmean(want["reference"][use]), f"Omega_0 {label}")
            assert r.segment_starts_s[label] == frame["time_s"][seg_all == n].iloc[0]
            assert r.valid_s_by_segment[label] == (want["segment"] == n).sum() / r.rate_hz
        assert r.valid_span_s == (want["time_s"].min(), want["time_s"].max())
        evaluation = r.evaluation
    dt_s = want["dt_s"]

    def expected(rows):
        return {side: residual_metrics(want[side][rows], want["lp"][side][rows], dt_s)
                for side in ("raw", "compensated")}

    left_out = [label for label in labels.values() if label in excluded]
    assert evaluation.run == "run2"
    assert evaluation.whole.label == "whole run" + "".join(f" less {s}" for s in left_out)
    assert [c.label for c in evaluation.segments] == ["cold", "hot", "back"]
    wanted = [expected(want["window"])] + [expected(want["segment"] == n) for n in (0, 1, 2)]
    for got_c, want_c in zip((evaluation.whole, *evaluation.segments), wanted, strict=True):
        for side in ("raw", "compensated"):
            for metric in METRICS:
                close(getattr(getattr(got_c, side), metric), getattr(want_c[side], metric),
                      f"{got_c.label} {side} {metric}")


def test_a_window_left_empty_by_the_exclusions_has_no_metrics_and_leaks_nothing(fitted):
    frame = run_with_everything(2)
    with RunResiduals(FrameBlocks(frame, rows=7777), fitted, fitted.processing, ("cold", "hot", "back")) as r:
        got = read_back(r, 1 << 18)
        assert not got["in_window"].any()
        assert math.isnan(r.evaluation.whole.compensated.drift_pp_dph)
        assert [c.label for c in r.evaluation.segments] == ["cold", "hot", "back"]


def test_a_run_without_two_valid_time_stamps_is_refused(fitted):
    frame = run_with_everything(2).assign(valid=False)
    with pytest.raises(ValueError, match="need at least two increasing time stamps"):
        RunResiduals(FrameBlocks(frame), fitted, fitted.processing)


def test_nothing_is_left_on_disk_after_the_analysis(fitted, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    with RunResiduals(FrameBlocks(run_with_everything(2)), fitted, fitted.processing, EXCLUDED) as r:
        assert list(tmp_path.iterdir())
        list(r.filtered())
    assert list(tmp_path.iterdir()) == []
