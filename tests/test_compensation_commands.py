"""`bench fit` and `bench apply` through their argparse entry points, on CSV files and a run folder."""

import argparse
import json

import numpy as np
import pandas as pd
import pytest

from bench.commands import apply as apply_command
from bench.commands import fit as fit_command
from compensation.synthetic import model4_run
from tests.support.full_scratch import bench_with_full_tmpdir
from tests.support.recorded_runs import write_calibration_from, write_sweep


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="bench")
    sub = parser.add_subparsers(dest="command", required=True)
    fit_command.add_parser(sub)
    apply_command.add_parser(sub)
    return parser.parse_args([str(a) for a in argv])


@pytest.fixture(scope="module")
def csvs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data")
    paths = []
    for seed, name in ((1, "fit.csv"), (2, "check.csv")):
        model4_run(seed=seed, duration_s=20000.0).to_csv(folder / name, index=False)
        paths.append(folder / name)
    return paths


@pytest.fixture(scope="module")
def calibration(csvs, tmp_path_factory):
    out = tmp_path_factory.mktemp("cal") / "calibration.json"
    args = parse("fit", csvs[0], "--validate", csvs[1], "--out", out)
    assert args.func(args) == 0
    return out


def test_fit_prints_every_model_beside_raw(csvs, tmp_path, capsys) -> None:
    args = parse("fit", csvs[0], "--validate", csvs[1], "--out", tmp_path / "c.json")
    assert args.func(args) == 0
    text = capsys.readouterr().out
    for row in ("raw", "(1)", "(3)", "(4)", "valid.", "cutoff period 1800 s"):
        assert row in text


def test_fit_writes_the_calibration_file_contract(calibration, csvs) -> None:
    record = json.loads(calibration.read_text())
    assert record["model"] == "4"
    assert record["coefficients"]["K1"].keys() >= {"value", "stderr", "unit"}
    assert record["warmup"]["form"] in ("exponential", "logarithmic") and record["warmup"]["tau_s"] > 0
    for section in ("fit", "validation"):
        for side in ("raw", "compensated"):
            assert record["metrics"][section][side].keys() >= {
                "drift_pp_dph", "bias_stability_100s_dph", "arw_dpsh", "bias_instability_dph"}
    assert [i["role"] for i in record["inputs"]] == ["fit", "validation"]
    assert all(len(i["sha256"]) == 64 for i in record["inputs"])
    assert record["software"]["name"] == "gyrobench"


def test_apply_writes_the_compensated_rate_per_sample(calibration, csvs, tmp_path) -> None:
    out = tmp_path / "compensated.csv"
    args = parse("apply", calibration, csvs[1], "--out", out)
    assert args.func(args) == 0
    table = pd.read_csv(out)
    assert list(table.columns[:5]) == ["time_s", "rate_dph", "omega0_dph", "bias_tc_dph", "rate_comp_dph"]
    np.testing.assert_allclose(table.rate_comp_dph, table.rate_dph - table.omega0_dph - table.bias_tc_dph,
                               atol=3e-6)
    assert table.rate_comp_dph.rolling(1800).mean().dropna().abs().max() < 0.02


def test_fit_with_a_missing_column_exits_2_naming_it(tmp_path, capsys) -> None:
    model4_run(seed=3, duration_s=3000.0).drop(columns="t2_c").to_csv(tmp_path / "bad.csv", index=False)
    args = parse("fit", tmp_path / "bad.csv", "--out", tmp_path / "c.json")
    assert args.func(args) == 2
    assert "missing column(s) t2_c" in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()


@pytest.fixture(scope="module")
def short_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("short") / "short.csv"
    model4_run(seed=4, duration_s=50.0).to_csv(path, index=False)
    return path


def test_fit_refuses_to_write_a_meaningless_calibration(short_csv, tmp_path, capsys) -> None:
    args = parse("fit", short_csv, "--model", "4", "--out", tmp_path / "c.json")
    assert args.func(args) == 2
    text = capsys.readouterr().err
    assert f"not writing {tmp_path / 'c.json'}" in text and str(short_csv) in text
    assert "condition number" in text and "50 valid samples" in text
    assert "longer runs" in text and "--model 1" in text and "--force" in text
    assert not (tmp_path / "c.json").exists()


def test_fit_with_force_writes_a_meaningless_calibration_anyway(short_csv, tmp_path, capsys) -> None:
    args = parse("fit", short_csv, "--model", "4", "--force", "--out", tmp_path / "c.json")
    assert args.func(args) == 0
    assert "warning: --force" in capsys.readouterr().err
    assert json.loads((tmp_path / "c.json").read_text())["fit_quality"]["condition_number"] > 1e8


@pytest.mark.parametrize(("option", "value", "message"), [
    ("--rate-hz", "0", "argument --rate-hz: must be a positive number of Hz, got '0'"),
    ("--lowpass-s", "-5", "argument --lowpass-s: must be a positive number of s, got '-5'"),
    ("--sensor", "t9_c", "argument --sensor: invalid choice: 't9_c'"),
])
def test_bad_processing_option_is_refused_naming_it(csvs, option, value, message, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        parse("fit", csvs[0], "--model", "1", option, value)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_apply_names_each_rows_segment_beside_its_number(tmp_path) -> None:
    sweep = write_sweep(tmp_path / "runs", hours=2.0)
    calibration = write_calibration_from(sweep, tmp_path / "calibration.json")
    out = tmp_path / "compensated.csv"
    args = parse("apply", calibration, sweep, "--out", out)
    assert args.func(args) == 0
    table = pd.read_csv(out, keep_default_na=False)
    assert list(table.columns).index("segment_name") == list(table.columns).index("segment") + 1
    names = table.groupby("segment")["segment_name"].unique().map(list).to_dict()
    assert names[0] == ["warmup_+20"] and names[4] == ["plateau_+50"]


def test_apply_streams_a_csv_to_the_in_memory_result(calibration, csvs, tmp_path, monkeypatch) -> None:
    import compensation as comp
    from compensation import streamed_residuals
    monkeypatch.setattr(streamed_residuals, "BLOCK_ROWS", 4096)   # the filtered residuals read back
    monkeypatch.setattr(apply_command, "CSV_BLOCK_ROWS", 3001)   # blocks that do not divide the run
    out = tmp_path / "compensated.csv"
    args = parse("apply", calibration, csvs[1], "--out", out)
    assert args.func(args) == 0
    expected = comp.apply(comp.read_calibration(calibration), comp.load(csvs[1]))
    table = pd.read_csv(out)
    assert len(table) == len(expected)
    for column in expected.columns:
        np.testing.assert_allclose(table[column], expected[column], atol=5e-7, err_msg=column)   # %.6f


def test_apply_refuses_a_bad_cell_in_a_late_block_and_leaves_no_output(calibration, csvs, tmp_path, monkeypatch,
                                                                       capsys) -> None:
    monkeypatch.setattr(apply_command, "CSV_BLOCK_ROWS", 1000)
    lines = csvs[1].read_text().splitlines()
    row = 15_000                                                   # data row 15000: file line 15002
    cells = lines[row + 1].split(",")
    cells[1] = "12..5"
    lines[row + 1] = ",".join(cells)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "compensated.csv"
    out.write_text("an earlier result\n")
    args = parse("apply", calibration, csvs[1], bad, "--out", out)
    assert args.func(args) == 2
    assert f"{bad}, row {row + 2}, column 'rate_dph': '12..5' is not a number" in capsys.readouterr().err
    assert out.read_text() == "an earlier result\n"               # not overwritten by a half result
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "compensated.csv"]   # no .partial left


def test_apply_of_several_runs_names_each_rows_run(calibration, csvs, tmp_path) -> None:
    out = tmp_path / "compensated.csv"
    args = parse("apply", calibration, *csvs, "--out", out)
    assert args.func(args) == 0
    table = pd.read_csv(out)
    assert table.groupby("run", sort=False).size().to_dict() == {"fit": 20000, "check": 20000}
    assert list(table.columns) == ["time_s", "rate_dph", "omega0_dph", "bias_tc_dph", "rate_comp_dph", "run"]


def test_the_output_csv_is_the_text_pandas_writes(tmp_path) -> None:
    rng = np.random.default_rng(7)
    n = 500
    block = pd.DataFrame({c: rng.normal(0.0, 1e3, n) for c in ("time_s", "rate_dph", "omega0_dph", "bias_tc_dph")})
    block.loc[3, "rate_dph"], block.loc[4, "omega0_dph"], block.loc[5, "bias_tc_dph"] = np.nan, -0.0, 1e20
    block["segment"] = rng.integers(-1, 3, n)
    names = {-1: "", 0: "cold, soak", 1: 'the "hot" one', 2: "back"}   # quoted where CSV needs it
    block["segment_name"] = block.segment.map(names).astype("category")
    block["valid"] = rng.random(n) > 0.2
    columns = ["time_s", "rate_dph", "omega0_dph", "bias_tc_dph", "rate_comp_dph", "segment", "segment_name",
               "valid", "run"]      # rate_comp_dph missing from this run: empty cells
    out = apply_command.CompensatedCsv(tmp_path / "out.csv", columns)
    out.writer("run 1")(block)
    out.writer("run 2")(block.iloc[:0])
    out.commit()
    expected = block.assign(run="run 1").reindex(columns=columns).to_csv(index=False, float_format="%.6f")
    assert (tmp_path / "out.csv").read_text() == expected
    assert out.rows == n and not out.partial.exists()


def test_an_interrupted_apply_leaves_no_half_file(calibration, csvs, tmp_path, monkeypatch) -> None:
    from compensation import streamed_apply

    def interrupted(fit, blocks, write, name):   # Ctrl-C once the output's header is written
        raise KeyboardInterrupt
    monkeypatch.setattr(streamed_apply, "apply_streamed", interrupted)
    args = parse("apply", calibration, csvs[1], "--out", tmp_path / "compensated.csv")
    with pytest.raises(KeyboardInterrupt):
        args.func(args)
    assert list(tmp_path.iterdir()) == []


def test_fit_with_the_temporary_folder_full_exits_6_naming_it_and_tmpdir(csvs, tmp_path) -> None:
    """The fit keeps its stacked rows in TMPDIR: a folder that refuses them (here a 128 KiB file size
    limit, as a full disk refuses a write) is named in one error line, not a crash."""
    done = bench_with_full_tmpdir(["fit", csvs[0], "--model", "3", "--out", tmp_path / "c.json"], tmp_path)
    assert done.returncode == 6, done.stderr
    assert "error: " in done.stderr and "cannot write the rows kept on disk" in done.stderr
    assert "set TMPDIR to a folder with room" in done.stderr and "software error" not in done.stderr
    assert not (tmp_path / "c.json").exists()
    assert [p.name for p in tmp_path.iterdir()] == []   # the fit's temporary folder went with the error


def test_apply_of_a_recording_with_the_temporary_folder_full_exits_6_naming_tmpdir(tmp_path) -> None:
    """A recording's bins and readings wait in TMPDIR while it is read: a folder that refuses them
    (a 128 KiB file size limit) is named in one error line, and neither output nor scratch is left."""
    run = write_sweep(tmp_path / "runs", hours=2.0)
    calibration = write_calibration_from(run, tmp_path / "calibration.json", model="3")
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    done = bench_with_full_tmpdir(["apply", calibration, run, "--out", tmp_path / "out.csv"], scratch)
    assert done.returncode == 6, done.stderr
    assert "set TMPDIR to a folder with room" in done.stderr and "software error" not in done.stderr
    assert not (tmp_path / "out.csv").exists() and list(scratch.iterdir()) == []
