"""The results history: storage that survives a kill, what moved since the last calibration, CSV."""

import csv
import signal
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

from bench.cli import main as cli_main
from bench.nightly import history as H

REPO = Path(__file__).resolve().parent.parent
# Model (4) coefficient names and units as the compensation writes them (deg/h per regressor unit).
UNITS = {"K1": "deg/h/degC", "K2": "deg/h/(degC/s)", "K3": "deg/h/degC^2", "K4": "deg/h/degC", "K5": "deg/h"}


def night(day: int, verdict: str = "PASS", *, k1: float = 0.06, k1_err: float = 0.001, comp_drift: float = 0.03,
          promoted: bool | None = None, requirements: int = 2) -> H.NightRecord:
    coefs = tuple(H.CoefficientRecord(name, k1 if name == "K1" else 0.01 * i, k1_err if name == "K1" else 0.0005,
                                      unit) for i, (name, unit) in enumerate(UNITS.items(), 1))
    promoted = verdict == "PASS" if promoted is None else promoted
    return H.NightRecord(
        unit="RL16-0042", unit_type="RL-16", station="bench-1", started_utc=f"2026-01-{day:02d}T22:00:00Z",
        ended_utc=f"2026-01-{day + 1:02d}T06:00:00Z", verdict=verdict, message=f"report AR-{day}: {verdict}",
        night_dir=f"nightly/RL16-0042/202601{day:02d}T220000Z",
        runs=(H.RunRecord(f"runs/RL16-0042/202601{day:02d}T220001Z_nightly", "nightly", "completed", "30 steps done"),),
        calibration=H.CalibrationRecord(f"nightly/RL16-0042/202601{day:02d}T220000Z/calibration.json", "ab" * 32, "4",
                                        promoted, 0.4, comp_drift, coefs),
        report_path="report.pdf", report_id=f"AR-{day}",
        requirements=tuple(H.RequirementRecord(f"drift {i}", 0.05, comp_drift, verdict) for i in range(requirements)))


def test_a_stored_night_reads_back_as_it_was_written(tmp_path):
    with H.History(tmp_path / "h.sqlite") as h:
        written = night(1)
        night_id = h.record_night(written)
        [read] = h.nights("RL16-0042")
    assert read == H.NightRecord(**{**written.__dict__, "id": night_id})


def test_the_database_is_in_wal_mode_so_readers_never_block_the_nightly(tmp_path):
    path = tmp_path / "h.sqlite"
    with H.History(path) as h:
        h.record_night(night(1))
        reader = sqlite3.connect(path)
        reader.execute("BEGIN")
        reader.execute("SELECT count(*) FROM nights").fetchone()   # a reader mid-transaction
        h.record_night(night(2))                                     # the writer still commits
        reader.close()
        assert [n.started_utc[:10] for n in h.nights("RL16-0042")] == ["2026-01-01", "2026-01-02"]
    assert sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0] == "wal"


WRITER = textwrap.dedent("""\
    import sys
    sys.path.insert(0, {tests!r})
    from test_history import night
    from bench.nightly.history import History
    h = History({db!r})
    for n in range(1, 100000):
        h.record_night(night(n % 27 + 1, requirements=400))
        print(n, flush=True)
""")


def test_a_night_killed_in_the_middle_of_a_write_leaves_every_committed_night_whole(tmp_path):
    db = tmp_path / "h.sqlite"
    writer = subprocess.Popen([sys.executable, "-c", WRITER.format(tests=str(REPO / "tests"), db=str(db))],
                              cwd=REPO, stdout=subprocess.PIPE, text=True)
    committed = 0
    for line in writer.stdout:
        committed = int(line)
        if committed >= 15:
            break
    writer.send_signal(signal.SIGKILL)   # lands in a transaction: writing is all the loop does
    writer.communicate()
    assert sqlite3.connect(db).execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with H.History(db) as h:
        stored = h.nights("RL16-0042")
    assert len(stored) >= committed
    assert all(len(n.requirements) == 400 and len(n.calibration.coefficients) == 5 for n in stored)


def test_a_coefficient_that_moved_beyond_the_threshold_is_flagged():
    nights = [night(1), night(2, k1=0.09)]
    nights = [H.NightRecord(**{**n.__dict__, "id": i}) for i, n in enumerate(nights, 1)]
    [change] = H.changes(nights, H.Thresholds(coefficient_rel=0.2))
    assert (change.night_id, change.quantity, change.previous, change.current) == (2, "K1", 0.06, 0.09)


def test_a_coefficient_change_within_its_standard_errors_is_not_flagged():
    nights = [night(1, k1_err=0.02), night(2, k1=0.09, k1_err=0.02)]   # 0.03 apart, 3 sigma = 0.085
    assert H.changes(nights, H.Thresholds(coefficient_rel=0.2, coefficient_sigma=3.0)) == []


def test_a_drift_that_moved_beyond_the_threshold_is_flagged():
    nights = [night(1, comp_drift=0.02), night(2, comp_drift=0.045)]
    assert [c.quantity for c in H.changes(nights, H.Thresholds(drift_dph=0.01))] == ["compensated drift"]


def test_changes_are_measured_from_the_last_promoted_calibration_not_a_failed_night():
    nights = [night(1, k1=0.06), night(2, "FAIL", k1=0.2), night(3, k1=0.065)]
    nights = [H.NightRecord(**{**n.__dict__, "id": i}) for i, n in enumerate(nights, 1)]
    assert [(c.night_id, c.quantity) for c in H.changes(nights, H.Thresholds(drift_dph=1.0))] == [(2, "K1")]


def test_bench_history_prints_the_units_nights_coefficients_and_what_moved(tmp_path, capsys):
    db = tmp_path / "h.sqlite"
    with H.History(db) as h:
        h.record_night(night(1))
        h.record_night(night(2, "FAIL", k1=0.12))
    assert cli_main(["history", "RL16-0042", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "unit RL16-0042 (RL-16): 2 night(s)" in out
    assert "K1 [deg/h/degC]" in out and "0.12" in out
    assert "MOVED: K1 0.06 -> 0.12 (since 2026-01-01T22:00:00Z)" in out
    assert "nightly:completed" in out


def test_bench_history_of_an_unknown_unit_names_the_units_it_knows(tmp_path, capsys):
    db = tmp_path / "h.sqlite"
    with H.History(db) as h:
        h.record_night(night(1))
    assert cli_main(["history", "RL16-9999", "--db", str(db)]) == 2   # bad input: a serial the history does not know
    assert "known units: RL16-0042" in capsys.readouterr().err


def test_the_csv_export_has_one_row_per_night_with_coefficients_verdicts_and_flags(tmp_path, capsys):
    db, out = tmp_path / "h.sqlite", tmp_path / "history.csv"
    with H.History(db) as h:
        h.record_night(night(1))
        h.record_night(night(2, k1=0.12))
    assert cli_main(["history", "RL16-0042", "--db", str(db), "--csv", str(out)]) == 0
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["verdict"] for r in rows] == ["PASS", "PASS"]
    assert [float(r["K1 [deg/h/degC]"]) for r in rows] == [0.06, 0.12]
    assert rows[0]["flags"] == "" and rows[1]["flags"].startswith("K1 0.06 -> 0.12")
    assert float(rows[1]["comp_drift_dph"]) == 0.03


def _with_sheet(n: H.NightRecord, night_id: int, repeatability: float, u: float | None) -> H.NightRecord:
    sheet = (H.DataSheetRecord("turn_on_repeatability_dph", "turn-on repeatability", repeatability, "deg/h", u,
                               "1-sigma of settled biases across switch-ons"),)
    return H.NightRecord(**{**n.__dict__, "datasheet": sheet, "id": night_id})


def test_a_nights_data_sheet_is_stored_and_read_back(tmp_path):
    with H.History(tmp_path / "h.sqlite") as h:
        written = _with_sheet(night(1), None, 0.004, None)
        night_id = h.record_night(written)
        [read] = h.nights("RL16-0042")
    assert read.datasheet == written.datasheet and night_id == read.id


def test_a_data_sheet_parameter_that_moved_by_more_than_the_combined_uncertainty_is_flagged():
    nights = [_with_sheet(night(1), 1, 0.004, 0.001), _with_sheet(night(2), 2, 0.0052, 0.001),   # 1.2e-3 < 1.41e-3
              _with_sheet(night(3), 3, 0.0080, 0.001)]                                          # 2.8e-3 > 1.41e-3
    moved = [c for c in H.changes(nights, H.Thresholds()) if c.quantity.startswith("data sheet")]
    assert [(c.night_id, c.previous, c.current) for c in moved] == [(3, 0.0052, 0.0080)]


def test_bench_history_shows_the_data_sheet_night_by_night_and_what_moved(tmp_path, capsys):
    db = tmp_path / "h.sqlite"
    with H.History(db) as h:
        h.record_night(_with_sheet(night(1), None, 0.004, 0.001))
        h.record_night(_with_sheet(night(2), None, 0.009, 0.001))
    assert cli_main(["history", "RL16-0042", "--db", str(db), "--csv", str(tmp_path / "t.csv")]) == 0
    out = capsys.readouterr().out
    assert "data sheet: turn_on_repeatability_dph 0.004 ± 0.001 deg/h" in out
    assert "MOVED: data sheet: turn-on repeatability 0.004 -> 0.009 (since 2026-01-01T22:00:00Z)" in out
    header = (tmp_path / "t.csv").read_text().splitlines()[0]
    assert "datasheet turn_on_repeatability_dph [deg/h]" in header
    assert "datasheet turn_on_repeatability_dph U [deg/h]" in header


def test_a_schema_2_history_gains_the_data_sheet_table_on_open(tmp_path):
    import sqlite3
    path = tmp_path / "h.sqlite"
    with H.History(path) as h:
        h.record_night(night(1))
    db = sqlite3.connect(path)
    db.executescript("DROP TABLE datasheet; PRAGMA user_version=2;")
    db.close()
    with H.History(path) as h:
        h.record_night(_with_sheet(night(2), None, 0.004, 0.001))
        assert [len(n.datasheet) for n in h.nights("RL16-0042")] == [0, 1]
