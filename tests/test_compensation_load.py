"""Loading recordings (through the real recorder) and CSV files into the canonical frame."""

import importlib
import json

import numpy as np
import pandas as pd
import pytest

import compensation as comp
from bench.recording.recorder import Recorder
from compensation import earth
from compensation.load import _json_message, count_at_or_below, load_mcap
from compensation.recording_blocks import RecordingBlocks
from compensation.schema import META_BENCH, META_GYRO, META_UNIT
from compensation.synthetic import model4_run
from tests.support.recorded_runs import write_orientation

T0 = 1.7e9            # bench time of switch-on, s since epoch
HZ = 10               # gyro samples per s
LAT, TILT = 50.45, 55.0
META = {META_UNIT: {"serial_cli": "RL16-0042"},
        META_BENCH: {"site_latitude_deg": str(LAT), "fixture_tilt_deg": str(TILT)},
        META_GYRO: {"pulse_weight_arcsec": "1.0", "sample_rate_hz": str(HZ)}}


def pulses_for(rate_dph: np.ndarray) -> np.ndarray:
    """10 Hz pulse counts whose running angle follows `rate_dph` (1 s values), carry kept."""
    angle = np.cumsum(np.repeat(rate_dph, HZ) / HZ)   # deg/h * s = arcsec at 1 arcsec per pulse
    return np.diff(np.floor(angle), prepend=0.0).astype(np.int64)


def record(path, truth: pd.DataFrame, *, events=(), table=((0.0, 0.0, 0.0, 0.0, 0.0),),
           start_s: float = 0.0, logger: dict[str, float] | None = None) -> np.ndarray:
    """Write `truth` (1 s rows, time_s from switch-on) as a recording; returns the pulses.
    `table` rows: (time_s, outer_deg, inner_deg, outer_rate_dps, inner_rate_dps); `logger`: each
    channel's reading, polled with every temperature."""
    pulses = pulses_for(truth["rate_dph"].to_numpy())
    uptime = start_s + np.arange(1, len(pulses) + 1) / HZ
    chunk_s = 300                     # interleave topics as a live recording does
    with Recorder(path, metadata=META, attachments=[], gyro_block_samples=500, start_s=T0) as rec:
        for t, outer, inner, outer_rate, inner_rate in table:
            rec.message("/table/state", T0 + t, {"outer_deg": outer, "inner_deg": inner,
                                                 "outer_rate_dps": outer_rate, "inner_rate_dps": inner_rate,
                                                 "interlock_closed": True, "orientation": ""})
        for a in range(0, len(truth), chunk_s):
            s = slice(a * HZ, (a + chunk_s) * HZ)
            rec.gyro_samples(T0 + uptime[s], uptime[s], pulses[s], 1 / HZ, (a * HZ) % 65536, 0)
            for row in truth.iloc[a:a + chunk_s].itertuples():
                rec.message("/gyro/temperature", T0 + row.time_s, {"uptime_s": row.time_s, "t1_c": row.t1_c,
                                                                   "t2_c": row.t2_c, "housing_c": row.housing_c})
                if logger:
                    rec.message("/logger/temperatures", T0 + row.time_s,
                                {"temperature_c": logger, "state": dict.fromkeys(logger, "ok")})
            rec.flush()
        for t, kind, segment in events:
            rec.event(T0 + t, kind, segment=segment, label=segment)
    return pulses


@pytest.fixture(scope="module")
def truth() -> pd.DataFrame:
    return model4_run(seed=1, duration_s=3600.0, omega0_dph=float(earth.earth_rate_projection(0, 0, LAT, TILT)))


def test_rate_is_the_pulse_sum_of_each_second(tmp_path, truth) -> None:
    pulses = record(tmp_path / "recording.mcap", truth)
    frame = comp.load(tmp_path)
    np.testing.assert_array_equal(frame["rate_dph"], pulses.reshape(-1, HZ).sum(axis=1))
    np.testing.assert_allclose(frame["time_s"], np.arange(len(truth)) + 0.5)


def test_temperatures_are_interpolated_at_each_bin(tmp_path, truth) -> None:
    record(tmp_path / "recording.mcap", truth)
    frame = comp.load(tmp_path / "recording.mcap")
    expected = np.interp(frame["time_s"], truth["time_s"], truth["t1_c"], left=np.nan)
    np.testing.assert_allclose(frame["t1_c"][1:], expected[1:])


def test_omega0_follows_table_angles_site_latitude_and_tilt(tmp_path, truth) -> None:
    record(tmp_path / "recording.mcap", truth,
           table=[(0.0, 0.0, 0.0, 0.0, 0.0), (1800.0, 90.0, 0.0, 0.0, 0.0)])
    frame = comp.load(tmp_path)
    late = frame["time_s"] > 1800.0
    assert frame.loc[~late, "omega0_dph"].iloc[5] == pytest.approx(earth.earth_rate_projection(0, 0, LAT, TILT))
    assert frame.loc[late, "omega0_dph"].iloc[5] == pytest.approx(earth.earth_rate_projection(90, 0, LAT, TILT))


def test_table_read_backs_of_one_time_stamp_are_ordered_by_their_values(tmp_path, truth) -> None:
    # the load sorts each topic's messages as tuples (bench time, then the values): of two read-backs
    # stamped alike the greater angle is the later one, held from there on, whatever the arrival order
    record(tmp_path / "recording.mcap", truth,
           table=[(0.0, 0.0, 0.0, 0.0, 0.0), (1800.0, 90.0, 0.0, 0.0, 0.0), (1800.0, 0.0, 0.0, 0.0, 0.0)])
    frame = comp.load(tmp_path)
    assert frame.loc[frame["time_s"] > 1800.0, "outer_deg"].eq(90.0).all()


def test_segments_come_from_segment_events(tmp_path, truth) -> None:
    record(tmp_path / "recording.mcap", truth, events=[
        (100.0, "segment_start", "N"), (1000.0, "segment_end", "N"),
        (1200.0, "segment_start", "E"), (3000.0, "segment_end", "E")])
    frame = comp.load(tmp_path)
    assert frame.attrs["segment_labels"] == {0: "N", 1: "E"}
    assert frame.loc[frame.time_s.between(101, 999), "segment"].eq(0).all()
    assert frame.loc[frame.time_s.between(1201, 2999), "segment"].eq(1).all()
    assert frame.loc[frame.time_s.between(1001, 1199), "segment"].eq(-1).all()


def test_holds_and_table_moves_are_excluded(tmp_path, truth) -> None:
    record(tmp_path / "recording.mcap", truth, events=[(500.0, "hold", "chamber_band"), (700.0, "resume", "")],
           table=[(0.0, 0.0, 0.0, 0.0, 0.0), (2000.0, 10.0, 0.0, 10.0, 0.0), (2010.0, 90.0, 0.0, 0.0, 0.0)])
    frame = comp.load(tmp_path)
    invalid = frame.loc[~frame["valid"], "time_s"]
    assert invalid.between(500, 700).sum() == 200
    assert invalid.between(1990, 2020).sum() > 20
    assert frame["valid"].sum() > len(frame) - 260


def test_segments_of_a_resumed_run_are_joined(tmp_path, truth) -> None:
    first, second = truth.iloc[:1800], truth.iloc[1800:]
    record(tmp_path / "recording.mcap", first)
    record(tmp_path / "recording-001.mcap", second.assign(time_s=second.time_s), start_s=1800.0)
    frame = comp.load(tmp_path)
    assert len(frame) == len(truth)
    assert len(frame.attrs["sources"]) == 2
    assert all(len(s["sha256"]) == 64 for s in frame.attrs["sources"])


def test_files_with_other_logger_channels_join_as_pandas_concatenates_them(tmp_path, truth) -> None:
    first, second = truth.iloc[:1800], truth.iloc[1800:]
    record(tmp_path / "recording.mcap", first, logger={"ch101": 21.5})
    record(tmp_path / "recording-001.mcap", second, start_s=1800.0, table=((1800.0, 0.0, 0.0, 0.0, 0.0),),
           logger={"ch102": 22.5, "ch101": 21.0})
    frame = load_mcap([tmp_path / "recording.mcap", tmp_path / "recording-001.mcap"])
    alone = [load_mcap([tmp_path / name]) for name in ("recording.mcap", "recording-001.mcap")]
    pd.testing.assert_frame_equal(frame, pd.concat(alone, ignore_index=True), check_exact=True)
    assert frame["logger.ch102"].iloc[:1700].isna().all() and frame["logger.ch102"].iloc[-100:].eq(22.5).all()


def test_a_hold_cut_by_a_crash_ends_where_the_resumed_run_starts(tmp_path, truth) -> None:
    first, second = truth.iloc[:1800], truth.iloc[1800:]
    record(tmp_path / "recording.mcap", first,
           events=[(0.0, "run_start", ""), (600.0, "segment_start", "N"), (1000.0, "hold", "chamber_alarm")])
    record(tmp_path / "recording-001.mcap", second, start_s=1800.0,
           events=[(1800.0, "run_start", ""), (1810.0, "segment_start", "N"), (3500.0, "segment_end", "N")])
    frame = comp.load(tmp_path)
    resumed = frame[frame["time_s"] > 1810]
    assert resumed["valid"].mean() > 0.99          # the kill's open hold does not swallow the resumed data
    assert not frame.loc[frame["time_s"].between(1000, 1799), "valid"].any()
    cut = frame.loc[frame["time_s"].between(1500, 1799), "segment"]
    assert (cut == cut.iloc[0]).all() and cut.iloc[0] >= 0   # the cut segment keeps its data up to the crash


def test_a_crashed_recording_without_footer_still_loads(tmp_path, truth) -> None:
    path = tmp_path / "recording.mcap"
    record(path, truth)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.warns(comp.LoadWarning, match="ends early"):
        frame = comp.load(tmp_path)
    assert 600 < len(frame) < len(truth)


def test_the_frame_does_not_depend_on_how_the_loader_batches_samples_and_rows(tmp_path, monkeypatch) -> None:
    # 3 Hz: a 2000-sample block ends inside a 1 s bin, so a flush after every block splits that bin's
    # sums in two; the table moves before each orientation, so row chunks of 100 cut through moves
    run = write_orientation(tmp_path, dwell_s=300.0, sample_rate_hz=3.0)
    whole = comp.load(run)
    loader = importlib.import_module("compensation.load")   # `compensation.load` the attribute is load()
    monkeypatch.setattr(loader, "_FLUSH_SAMPLES", 777)
    monkeypatch.setattr(loader, "_FRAME_CHUNK_ROWS", 100)
    batched = comp.load(run)
    assert (~whole["valid"]).sum() > 8 * 10   # the moves are there to be found
    pd.testing.assert_frame_equal(batched, whole, check_exact=True)
    assert batched.attrs["segment_labels"] == whole.attrs["segment_labels"]


def test_a_recording_loads_and_fits_to_the_true_coefficients(tmp_path) -> None:
    run = model4_run(seed=2, duration_s=14400.0, omega0_dph=float(earth.earth_rate_projection(0, 0, LAT, TILT)))
    record(tmp_path / "recording.mcap", run)
    fitted = comp.fit(comp.load(tmp_path), "4")
    assert {c.name: c.value for c in fitted.coefficients}["K1"] == pytest.approx(0.08, rel=0.05)


# --- read by blocks (compensation.recording_blocks) --------------------------------------------------

def joined_blocks(files, rows: int) -> tuple[RecordingBlocks, pd.DataFrame]:
    blocks = RecordingBlocks(files, rows=rows)
    pieces = list(blocks)
    assert all(len(b) <= rows for b in pieces)
    joined = pd.concat(pieces)
    pd.testing.assert_frame_equal(blocks.frame(), joined, check_exact=True)   # the whole frame, made at once
    return blocks, joined


def test_a_recording_read_by_blocks_is_the_loaded_frame_bit_for_bit(tmp_path, truth) -> None:
    # holds, moves read back and announced, segments, two read-backs stamped alike, a logger channel
    # and one whose sensor reads null throughout
    record(tmp_path / "recording.mcap", truth, logger={"ch101": 21.5, "ch103": None},
           events=[(100.0, "segment_start", "N"), (900.0, "hold", "chamber_band"), (950.0, "resume", ""),
                   (1000.0, "segment_end", "N"), (1990.0, "move_start", ""), (2030.0, "orientation", "E"),
                   (2100.0, "segment_start", "E")],
           table=[(0.0, 0.0, 0.0, 0.0, 0.0), (2000.0, 10.0, 0.0, 10.0, 0.0), (2010.0, 90.0, 0.0, 0.0, 0.0),
                  (2010.0, 0.0, 0.0, 0.0, 0.0), (2600.0, 90.0, 0.0, 0.0, 0.0)])
    whole = load_mcap([tmp_path / "recording.mcap"])
    for rows in (7, 500, 10 ** 6):   # 7: the window moves by a few rows at a time
        blocks, joined = joined_blocks([tmp_path / "recording.mcap"], rows)
        assert blocks.streamed and blocks.columns == list(whole.columns)
        pd.testing.assert_frame_equal(joined, whole, check_exact=True)
    assert list(blocks) and pd.concat(blocks).equals(joined)   # read anew, the same rows
    attrs = blocks.frame().attrs
    assert {k: attrs[k] for k in attrs if k != "chamber"} == {k: whole.attrs[k] for k in whole.attrs if k != "chamber"}
    assert np.array_equal(attrs["chamber"].air_c, whole.attrs["chamber"].air_c)
    assert (~whole["valid"]).sum() > 50 and whole.attrs["segment_labels"] == {0: "N", 1: "E"}


def test_temperatures_stamped_alike_are_read_by_blocks_as_the_load_sorts_them(tmp_path, truth) -> None:
    # twenty readings a stamp, 20 s apart: a block's window ends inside a tie, which it must take whole
    record(tmp_path / "recording.mcap", truth.assign(time_s=np.floor(truth["time_s"] / 20.0) * 20.0))
    whole = load_mcap([tmp_path / "recording.mcap"])
    pd.testing.assert_frame_equal(joined_blocks([tmp_path / "recording.mcap"], 7)[1], whole, check_exact=True)


def test_a_resumed_run_read_by_blocks_joins_its_files_as_the_load_does(tmp_path, truth) -> None:
    first, second = truth.iloc[:1800], truth.iloc[1800:]
    record(tmp_path / "recording.mcap", first, logger={"ch101": 21.5},
           events=[(600.0, "segment_start", "N"), (1000.0, "hold", "chamber_alarm")])
    record(tmp_path / "recording-001.mcap", second, start_s=1800.0, table=((1800.0, 0.0, 0.0, 0.0, 0.0),),
           logger={"ch102": 22.5, "ch101": 21.0}, events=[(1810.0, "segment_start", "N")])
    files = [tmp_path / "recording.mcap", tmp_path / "recording-001.mcap"]
    whole = load_mcap(files)
    blocks, joined = joined_blocks(files, 1000)
    pd.testing.assert_frame_equal(joined, whole, check_exact=True)
    assert [len(b) for b in blocks] == [1000, 800, 1000, 800]   # a block never spans two files
    assert next(iter(blocks)).attrs["segment_labels"] == whole.attrs["segment_labels"] == {0: "N", 1: "N"}


def test_a_resumed_file_without_read_backs_read_by_blocks_holds_the_table_of_the_file_before(tmp_path, truth) -> None:
    first, second = truth.iloc[:1800], truth.iloc[1800:]
    record(tmp_path / "recording.mcap", first, table=[(0.0, 0.0, 0.0, 0.0, 0.0), (1700.0, 90.0, 0.0, 0.0, 0.0)])
    record(tmp_path / "recording-001.mcap", second, start_s=1800.0, table=())
    files = [tmp_path / "recording.mcap", tmp_path / "recording-001.mcap"]
    whole = load_mcap(files)
    blocks, joined = joined_blocks(files, 600)
    assert blocks.streamed
    pd.testing.assert_frame_equal(joined, whole, check_exact=True)
    assert whole["outer_deg"].iloc[-1] == 90.0


def record_switch_ons(path, periods: list[tuple[float, np.ndarray]]) -> None:
    """A file of several switch-ons, each (bench s of its first sample, uptimes of its samples at HZ)
    with one pulse a sample, and a temperature a second throughout."""
    with Recorder(path, metadata=META, attachments=[], gyro_block_samples=500, start_s=T0) as rec:
        rec.message("/table/state", T0, {"outer_deg": 0.0, "inner_deg": 0.0, "outer_rate_dps": 0.0,
                                         "inner_rate_dps": 0.0, "interlock_closed": True, "orientation": ""})
        counter = 0
        for start, uptime in periods:
            rec.gyro_samples(T0 + start + uptime - uptime[0], uptime, np.ones(len(uptime), np.int64), 1 / HZ,
                             counter % 65536, 0)
            counter += len(uptime) + 7   # not contiguous: a new block
        end = max(start + uptime[-1] - uptime[0] for start, uptime in periods)
        for t in np.arange(0.0, end + 2.0):
            rec.message("/gyro/temperature", T0 + t, {"uptime_s": t, "t1_c": 20.0 + t / 1e3, "t2_c": 21.0,
                                                      "housing_c": 22.0})


def test_several_switch_ons_read_by_blocks_with_small_flushes_are_the_loaded_frame(tmp_path, monkeypatch) -> None:
    # the streamed binner hands bins on after every flush of 777 samples, mid-block and mid-period;
    # the first period's first bin (0 .. 1 s, samples from 0.6 s) lies before its first head, each
    # period's last bins after its last head
    periods = [(0.0, np.arange(1, 12001) / HZ + 0.5), (1500.0, np.arange(1, 9001) / HZ),
               (2600.0, np.arange(1, 4001) / HZ + 0.07)]
    record_switch_ons(tmp_path / "recording.mcap", periods)
    monkeypatch.setattr(importlib.import_module("compensation.load"), "_FLUSH_SAMPLES", 777)
    whole = load_mcap([tmp_path / "recording.mcap"])
    assert (np.diff(whole["time_s"]) < 0).sum() == 2   # three switch-ons
    for rows in (7, 10 ** 6):
        blocks, joined = joined_blocks([tmp_path / "recording.mcap"], rows)
        assert blocks.streamed
        pd.testing.assert_frame_equal(joined, whole, check_exact=True)


def test_gyro_blocks_out_of_uptime_order_are_loaded_whole_and_still_read_by_blocks(tmp_path) -> None:
    # a one-sample block, then one that starts 0.04 s before it: the same switch-on, out of order
    uptime = np.arange(1, 1002) / HZ
    record_switch_ons(tmp_path / "recording.mcap", [(0.0, uptime[:1000]), (100.0, uptime[1000:1001]),
                                                    (100.06, 100.06 + np.arange(2000) / HZ)])
    blocks, joined = joined_blocks([tmp_path / "recording.mcap"], 500)
    assert not blocks.streamed
    pd.testing.assert_frame_equal(joined, load_mcap([tmp_path / "recording.mcap"]), check_exact=True)


def test_readings_out_of_bench_time_order_are_loaded_whole_and_still_read_by_blocks(tmp_path, truth) -> None:
    record(tmp_path / "recording.mcap", truth,
           table=[(0.0, 0.0, 0.0, 0.0, 0.0), (2600.0, 90.0, 0.0, 0.0, 0.0), (1800.0, 45.0, 0.0, 0.0, 0.0)])
    blocks, joined = joined_blocks([tmp_path / "recording.mcap"], 700)
    assert not blocks.streamed
    pd.testing.assert_frame_equal(joined, load_mcap([tmp_path / "recording.mcap"]), check_exact=True)


def test_a_recording_read_by_blocks_is_refused_and_warned_of_as_the_load_does(tmp_path, truth) -> None:
    path = tmp_path / "recording.mcap"
    record(path, truth)
    path.write_bytes(path.read_bytes()[: int(path.stat().st_size * 0.6)])
    with pytest.warns(comp.LoadWarning, match="ends early"):
        RecordingBlocks([path])
    with Recorder(tmp_path / "empty.mcap", metadata=META, attachments=[], start_s=T0):
        pass
    with pytest.raises(comp.LoadError, match="no /gyro/samples messages"):
        RecordingBlocks([tmp_path / "empty.mcap"])


# --- CSV -------------------------------------------------------------------------------------------

def write_csv(path, frame: pd.DataFrame) -> None:
    frame.to_csv(path, index=False)


def test_csv_with_canonical_columns_loads(tmp_path, truth) -> None:
    write_csv(tmp_path / "run.csv", truth)
    frame = comp.load(tmp_path / "run.csv")
    np.testing.assert_allclose(frame["rate_dph"], truth["rate_dph"])
    assert frame.attrs["sources"][0]["path"].endswith("run.csv")


def test_column_map_renames_other_benches_columns(tmp_path, truth) -> None:
    write_csv(tmp_path / "other.csv", truth.rename(columns={"rate_dph": "w", "t1_c": "temp_a"}))
    frame = comp.load(tmp_path / "other.csv", column_map=comp.parse_column_map("rate_dph=w,t1_c=temp_a"))
    np.testing.assert_allclose(frame["t1_c"], truth["t1_c"])


def test_missing_column_is_named(tmp_path, truth) -> None:
    write_csv(tmp_path / "run.csv", truth.drop(columns="housing_c"))
    with pytest.raises(comp.LoadError, match=r"run\.csv: missing column\(s\) housing_c"):
        comp.load(tmp_path / "run.csv")


def test_non_numeric_cell_names_file_row_and_column(tmp_path, truth) -> None:
    bad = truth.astype({"t2_c": object})
    bad.loc[41, "t2_c"] = "n/a?"
    write_csv(tmp_path / "run.csv", bad)
    with pytest.raises(comp.LoadError, match=r"run\.csv, row 43, column 't2_c': 'n/a\?' is not a number"):
        comp.load(tmp_path / "run.csv")


def test_time_going_backwards_is_an_error_with_its_row(tmp_path, truth) -> None:
    bad = truth.copy()
    bad.loc[100, "time_s"] = 50.0
    write_csv(tmp_path / "run.csv", bad)
    with pytest.raises(comp.LoadError, match=r"row 102, column 'time_s'"):
        comp.load(tmp_path / "run.csv")


def test_gap_in_time_is_a_warning_with_its_row(tmp_path, truth) -> None:
    write_csv(tmp_path / "run.csv", truth.drop(index=range(200, 260)))
    with pytest.warns(comp.LoadWarning, match=r"gap\(s\) in time_s; first at row 202: 61 s"):
        comp.load(tmp_path / "run.csv")


def test_unknown_canonical_name_in_map_is_rejected() -> None:
    with pytest.raises(comp.LoadError, match="unknown canonical column"):
        comp.parse_column_map("rate=w")


def test_badly_indented_map_file_names_file_and_line(tmp_path) -> None:
    (tmp_path / "badmap.yaml").write_text("rate_dph: w\n  t1_c: temp_a\n")
    with pytest.raises(comp.LoadError, match=r"badmap\.yaml:2: column map is not valid YAML"):
        comp.parse_column_map(str(tmp_path / "badmap.yaml"))


def test_missing_map_file_is_named(tmp_path) -> None:
    with pytest.raises(comp.LoadError, match=r"nosuchmap\.yaml: cannot read the column map file: No such file"):
        comp.parse_column_map(str(tmp_path / "nosuchmap.yaml"))


def test_a_non_positive_frame_rate_is_refused_naming_it(tmp_path) -> None:
    with pytest.raises(ValueError, match="rate_hz .* must be a positive number, got 0"):
        load_mcap([tmp_path / "recording.mcap"], rate_hz=0.0)


@pytest.mark.parametrize("data", [
    b'{"t":1765540800.123456,"t1_c":25.000000000000004,"t2_c":-0.0,"housing_c":1e-7,"kind":"hold"}',
    b'{"t":5e-324,"temperature_c":{"ch101":null,"ch102":21.5}}', b'{"t":1,"air_c":NaN}', b'{"t":-Infinity}',
    b'{"t":1e400}', b'{"label":"\\ud800"}', b'{"a":1,"b":2,"a":3}', b'{"t":18446744073709551615}'])
def test_a_json_message_is_read_as_json_loads_reads_it(data) -> None:
    assert repr(_json_message(data)) == repr(json.loads(data))


@pytest.mark.parametrize("seed", range(4))
def test_each_bin_finds_the_read_back_before_it_as_a_search_row_by_row_would(seed):
    """The loader looks each bin up among the table's read-backs by merging the two time lines when
    the bins are in order: the counts are np.searchsorted's, ties and bins outside the read-backs
    included, and bins out of order (or NaN) are searched row by row."""
    rng = np.random.default_rng(seed)
    for _ in range(300):
        edges = np.sort(rng.choice(np.arange(40.0), rng.integers(0, 60)))
        bins = np.sort(rng.choice(np.arange(-5.0, 45.0, 0.5), rng.integers(0, 80)))
        for x in (bins, bins[::-1], np.where(np.arange(len(bins)) == len(bins) // 2, np.nan, bins)):
            got = count_at_or_below(edges, x)
            assert got.dtype == np.intp and np.array_equal(got, np.searchsorted(edges, x, side="right")), (edges, x)
