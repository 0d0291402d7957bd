"""CsvBlocks: a CSV read in blocks of rows gives load_csv's frame, errors and warnings, block by block."""

import warnings

import numpy as np
import pandas as pd
import pytest

from compensation import csv_blocks
from compensation.csv_blocks import CsvBlocks
from compensation.load import LoadError, LoadWarning, load_csv, sha256
from compensation.synthetic import model4_run

ROWS = 1500


@pytest.fixture(autouse=True)
def small_parse_blocks(monkeypatch) -> None:
    """pyarrow parses 8 KiB (about 90 rows) at a time, so its own blocks cut the test files too."""
    monkeypatch.setattr(csv_blocks, "PARSE_BLOCK_BYTES", 1 << 13)


@pytest.fixture(scope="module")
def run() -> pd.DataFrame:
    frame = model4_run(seed=3, duration_s=float(ROWS))
    frame["segment"] = np.repeat(np.arange(5.0), ROWS // 5)
    return frame


def gappy(run: pd.DataFrame) -> pd.DataFrame:
    """Time stamps with 0.1 ms jitter (every step distinct), a gap early and a longer one late, empty
    cells in two columns and in the segments."""
    frame = run.drop(index=[*range(200, 230), *range(1200, 1290)]).reset_index(drop=True)
    frame["time_s"] += np.random.default_rng(4).normal(0.0, 1e-4, len(frame))
    frame.loc[[17, 333, 1100], "t2_c"] = np.nan
    frame.loc[[900], "rate_dph"] = np.nan
    frame.loc[[5, 6, 700], "segment"] = np.nan
    return frame


def write(path, frame: pd.DataFrame):
    frame.to_csv(path, index=False)
    return path


def blocks_of(source: CsvBlocks) -> list[pd.DataFrame]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LoadWarning)
        return list(source)


def loaded(path, column_map=None) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LoadWarning)
        return load_csv(path, column_map=column_map)


def files(tmp_path, run) -> dict[str, tuple]:
    """(path, column map) of each file the equality is checked on."""
    other = run.rename(columns={"rate_dph": "w", "t1_c": "temp_a"}).drop(columns="omega0_dph")
    return {"canonical": (write(tmp_path / "canonical.csv", run), None),
            "gappy": (write(tmp_path / "gappy.csv", gappy(run)), None),
            # a mapped column, and one file column under two canonical names
            "mapped": (write(tmp_path / "mapped.csv", other), {"rate_dph": "w", "t1_c": "temp_a", "omega0_dph": "w"})}


@pytest.mark.parametrize(("name", "rows"), [("gappy", 1), *((name, rows) for name in ("canonical", "gappy", "mapped")
                                                            for rows in (7, 256, 1 << 18))])
def test_blocks_concatenated_are_load_csvs_frame(tmp_path, run, name, rows) -> None:
    path, column_map = files(tmp_path, run)[name]
    blocks = blocks_of(CsvBlocks(path, column_map, rows=rows))
    pd.testing.assert_frame_equal(pd.concat(blocks), loaded(path, column_map), check_exact=True)


def test_each_block_is_consecutive_rows_under_their_file_rows(tmp_path, run) -> None:
    path = write(tmp_path / "gappy.csv", gappy(run))
    source = CsvBlocks(path, rows=256)
    blocks = blocks_of(source)
    reference = loaded(path)
    assert [len(b) for b in blocks] == [256] * (len(reference) // 256) + [len(reference) % 256]
    for block, start in zip(blocks, range(0, len(reference), 256), strict=True):
        assert isinstance(block.index, pd.RangeIndex) and block.index.start == start
        assert list(block.columns) == list(reference.columns) == source.columns
        assert block.dtypes.equals(reference.dtypes)
        assert block["segment"].dtype == np.int64
        assert block.attrs["name"] == "gappy" == source.name and block.attrs["segment_labels"] == {}


def test_a_second_iteration_gives_the_same_blocks_and_the_sources(tmp_path, run) -> None:
    path = write(tmp_path / "gappy.csv", gappy(run))
    source = CsvBlocks(path, rows=300)
    first = blocks_of(source)
    assert source.sources == [{"path": str(path), "sha256": sha256(path)}] == loaded(path).attrs["sources"]
    second = blocks_of(source)
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        pd.testing.assert_frame_equal(a, b, check_exact=True)
        assert b.attrs["sources"] == source.sources
    assert first[0].attrs["sources"] == []   # not known before the file was read to its end


def test_an_iteration_left_early_leaves_the_next_whole(tmp_path, run) -> None:
    path = write(tmp_path / "gappy.csv", gappy(run))
    source = CsvBlocks(path, rows=100)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for block in source:
            if block.index.start == 300:
                break
    assert not caught and source.sources == [] and source.steps is None   # no warnings, no digest
    pd.testing.assert_frame_equal(pd.concat(blocks_of(source)), loaded(path), check_exact=True)
    assert source.sources == [{"path": str(path), "sha256": sha256(path)}]


def test_the_nominal_step_is_known_after_an_iteration(tmp_path, run) -> None:
    path = write(tmp_path / "gappy.csv", gappy(run))
    source = CsvBlocks(path, rows=100)
    assert source.steps is None
    blocks_of(source)
    assert source.steps.median() == np.median(np.diff(loaded(path)["time_s"])) != 1.0
    assert source.steps.rows == ROWS - 120


def warned(call) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    return [str(w.message) for w in caught if issubclass(w.category, LoadWarning)]


@pytest.mark.parametrize("rows", [7, 230, 1 << 18])
def test_warnings_are_load_csvs_issued_once_at_the_end(tmp_path, run, rows) -> None:
    path = write(tmp_path / "gappy.csv", gappy(run))
    expected = warned(lambda: load_csv(path))
    assert len(expected) == 4   # t2_c, rate_dph and segment empty cells, gaps
    assert "2 gap(s) in time_s; first at row 202: 30.9999 s after 200 s (nominal step 1 s)" in expected[-1]
    source = CsvBlocks(path, rows=rows)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in source:
            assert not caught   # nothing before the end of the file
        assert [str(w.message) for w in caught] == expected
    assert warned(lambda: list(source)) == expected   # and once again on the next iteration


def refusal(call) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LoadWarning)
        with pytest.raises(LoadError) as error:
            call()
    return str(error.value)


def edited(run: pd.DataFrame, column: str, row: int, cell) -> pd.DataFrame:
    frame = run.astype({column: object})
    frame.loc[row, column] = cell
    return frame


BAD_FILES = {
    "missing column": lambda run: run.drop(columns="housing_c"),
    "not a number, late": lambda run: edited(run, "t2_c", 1400, "n/a?"),
    "not a number, twice": lambda run: edited(edited(run, "t1_c", 1400, "x"), "t1_c", 1450, "y"),
    "infinite, late": lambda run: edited(run, "rate_dph", 1300, "inf"),
    "beyond float range": lambda run: edited(run, "housing_c", 700, "1e999"),
    "empty time stamp, late": lambda run: edited(run, "time_s", 1234, ""),
    "time reversal at a block boundary": lambda run: edited(run, "time_s", 1000, 999.0),
    "time standing at a block boundary": lambda run: edited(run, "time_s", 500, 500.0),
    "segment not an integer": lambda run: edited(run, "segment", 800, 2.5),
    "empty time stamp before a bad cell": lambda run: edited(edited(run, "time_s", 10, ""), "t1_c", 1400, "?"),
}


@pytest.mark.parametrize("rows", [7, 500, 1 << 18])   # 500: the reversal and the stand at a block's first row
@pytest.mark.parametrize("case", list(BAD_FILES))
def test_each_refusal_is_load_csvs_message(tmp_path, run, case, rows) -> None:
    path = write(tmp_path / "bad.csv", BAD_FILES[case](run))
    assert refusal(lambda: list(CsvBlocks(path, rows=rows))) == refusal(lambda: load_csv(path))


@pytest.mark.parametrize("rows", [100, 1 << 18])
def test_a_file_not_readable_as_csv_is_refused_as_by_load_csv(tmp_path, run, rows) -> None:
    lines = run.to_csv(index=False).encode().splitlines()
    lines[900] = lines[900].replace(b",", b",\xff\xfe", 1)   # not UTF-8, late in the file
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\n".join(lines) + b"\n")
    message = refusal(lambda: list(CsvBlocks(path, rows=rows)))
    assert message == refusal(lambda: load_csv(path)) and "not readable as CSV" in message
    (tmp_path / "empty.csv").write_bytes(b"")
    assert refusal(lambda: list(CsvBlocks(tmp_path / "empty.csv"))) == refusal(lambda: load_csv(tmp_path / "empty.csv"))


def test_a_bad_row_is_refused_at_its_block_after_the_good_ones(tmp_path, run) -> None:
    path = write(tmp_path / "bad.csv", edited(run, "time_s", 1000, 999.0))
    seen = []
    with pytest.raises(LoadError, match=r"row 1002, column 'time_s': time 999 s does not follow 1000 s"):
        for block in CsvBlocks(path, rows=500):
            seen.append(block.index.start)
    assert seen == [0, 500]   # the reversal is the first row of the third block


def test_a_file_pyarrow_refuses_but_pandas_reads_is_read_as_text(tmp_path, run) -> None:
    # blanks after the commas (the header's too) and a short row late in the file
    text = run.to_csv(index=False).replace(",", ", ").splitlines()
    text[1300] = text[1300].rsplit(",", 1)[0]   # its segment cell left out: empty
    path = tmp_path / "spaced.csv"
    path.write_text("\n".join(text) + "\n")
    blocks = blocks_of(CsvBlocks(path, rows=256))
    pd.testing.assert_frame_equal(pd.concat(blocks), loaded(path), check_exact=True)


def test_a_short_row_after_good_blocks_continues_as_text(tmp_path, run) -> None:
    text = run.to_csv(index=False).splitlines()
    text[1300] = text[1300].rsplit(",", 1)[0]
    path = tmp_path / "short.csv"
    path.write_text("\n".join(text) + "\n")
    source = CsvBlocks(path, rows=256)
    blocks = blocks_of(source)
    pd.testing.assert_frame_equal(pd.concat(blocks), loaded(path), check_exact=True)
    assert source.sources == [{"path": str(path), "sha256": sha256(path)}]


def test_a_bad_cell_read_as_text_leaves_no_file_open(tmp_path, run) -> None:
    import gc
    text = run.to_csv(index=False).splitlines()
    cells = text[1001].split(",")
    cells[1] = "12..5"
    text[1001] = ",".join(cells)
    path = tmp_path / "bad_cell.csv"
    path.write_text("\n".join(text) + "\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(LoadError, match=r"row 1002, column 'rate_dph': '12..5' is not a number"):
            list(CsvBlocks(path, rows=256))
        gc.collect()
    assert not [w for w in caught if issubclass(w.category, ResourceWarning)]   # bench apply printed it


@pytest.mark.parametrize("spaced", [False, True])
def test_a_row_with_more_cells_than_the_header_is_refused_naming_its_line(tmp_path, run, spaced) -> None:
    text = run.to_csv(index=False).splitlines()
    text[1400] = text[1400].replace(",", ",,", 1)   # a stray separator: every later cell one column over
    path = tmp_path / "shifted.csv"
    path.write_text("\n".join(t.replace(",", ", ") if spaced else t for t in text) + "\n")
    message = f"{path}: not readable as CSV: Error tokenizing data. C error: Expected 7 fields in line 1401, saw 8"
    for read in (lambda: load_csv(path), lambda: blocks_of(CsvBlocks(path, rows=256))):
        with pytest.raises(LoadError) as refused:
            read()
        assert str(refused.value) == message
