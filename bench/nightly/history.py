"""The results history: an embedded SQLite database of units, nights, runs, calibrations and verdicts.

WAL journal, synchronous=FULL and one short transaction per night: a reader (`bench history`) never
blocks the nightly, a committed night survives a power cut, and a kill in the middle of a write
leaves no half-written night (SQLite rolls the torn transaction back on the next open).
"""

import csv
import math
import sqlite3
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

SCHEMA_VERSION = 3   # 2: signatures of conditional results; 3: data sheets (created on open; older migrate in place)
SCHEMA = """
CREATE TABLE IF NOT EXISTS units (
    serial TEXT PRIMARY KEY, unit_type TEXT NOT NULL, first_seen_utc TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS nights (
    id INTEGER PRIMARY KEY, unit TEXT NOT NULL REFERENCES units(serial), station TEXT NOT NULL,
    started_utc TEXT NOT NULL, ended_utc TEXT NOT NULL, verdict TEXT NOT NULL, message TEXT NOT NULL,
    night_dir TEXT NOT NULL, report_path TEXT, report_id TEXT);
CREATE INDEX IF NOT EXISTS nights_by_unit ON nights(unit, started_utc);
CREATE TABLE IF NOT EXISTS runs (
    night_id INTEGER NOT NULL REFERENCES nights(id), run_dir TEXT NOT NULL, procedure TEXT NOT NULL,
    status TEXT NOT NULL, message TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS calibrations (
    id INTEGER PRIMARY KEY, night_id INTEGER NOT NULL UNIQUE REFERENCES nights(id), path TEXT NOT NULL,
    sha256 TEXT NOT NULL, model TEXT NOT NULL, promoted INTEGER NOT NULL,
    raw_drift_dph REAL, comp_drift_dph REAL);
CREATE TABLE IF NOT EXISTS coefficients (
    calibration_id INTEGER NOT NULL REFERENCES calibrations(id), name TEXT NOT NULL, value REAL NOT NULL,
    stderr REAL, unit TEXT NOT NULL, PRIMARY KEY (calibration_id, name));
CREATE TABLE IF NOT EXISTS requirements (
    night_id INTEGER NOT NULL REFERENCES nights(id), name TEXT NOT NULL, limit_value REAL,
    measured REAL, verdict TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS datasheet (
    night_id INTEGER NOT NULL REFERENCES nights(id), key TEXT NOT NULL, name TEXT NOT NULL, value REAL NOT NULL,
    unit TEXT NOT NULL, u_k2 REAL, method TEXT NOT NULL, PRIMARY KEY (night_id, key));
CREATE TABLE IF NOT EXISTS signatures (
    report_id TEXT PRIMARY KEY, verdict TEXT NOT NULL, decision TEXT NOT NULL, signed_by TEXT NOT NULL,
    signed_utc TEXT NOT NULL, reason TEXT NOT NULL, summary_sha256 TEXT NOT NULL);
"""


@dataclass(frozen=True)
class RunRecord:
    run_dir: str
    procedure: str
    status: str          # the runner's: completed | failed | aborted | fault
    message: str


@dataclass(frozen=True)
class CoefficientRecord:
    name: str
    value: float
    stderr: float | None
    unit: str


@dataclass(frozen=True)
class CalibrationRecord:
    path: str
    sha256: str
    model: str
    promoted: bool                  # became the unit's current calibration
    raw_drift_dph: float | None     # worst raw drift (peak-to-peak, filtered) over the fitted runs, deg/h
    comp_drift_dph: float | None    # the same after compensation, deg/h
    coefficients: tuple[CoefficientRecord, ...]


@dataclass(frozen=True)
class RequirementRecord:
    name: str
    limit: float | None
    measured: float | None
    verdict: str


@dataclass(frozen=True)
class DataSheetRecord:
    key: str
    name: str
    value: float
    unit: str
    u_k2: float | None              # expanded uncertainty (k = 2); None: not evaluated
    method: str


@dataclass(frozen=True)
class NightRecord:
    """One nightly calibration of one unit, as stored."""

    unit: str
    unit_type: str
    station: str
    started_utc: str
    ended_utc: str
    verdict: str                    # a reports.verdict.Verdict value
    message: str
    night_dir: str
    runs: tuple[RunRecord, ...] = ()
    calibration: CalibrationRecord | None = None
    report_path: str | None = None
    report_id: str | None = None
    requirements: tuple[RequirementRecord, ...] = ()
    datasheet: tuple[DataSheetRecord, ...] = ()
    id: int | None = None           # set when read back


@dataclass(frozen=True)
class Signature:
    """A person's decision on a conditional result (ILAC-G8): never taken by the software."""

    report_id: str
    verdict: str                    # the conditional verdict signed
    decision: str                   # accept | reject
    signed_by: str
    signed_utc: str
    reason: str
    summary_sha256: str             # of the report summary the person read


@dataclass(frozen=True)
class Thresholds:
    """When a night's result counts as moved since the unit's last promoted calibration."""

    coefficient_rel: float = 0.2    # fraction of the previous value
    coefficient_sigma: float = 3.0  # ... and more than this many combined standard errors
    drift_dph: float = 0.01         # raw or compensated drift change, deg/h


@dataclass(frozen=True)
class Change:
    night_id: int
    quantity: str                   # coefficient name, "raw drift", "compensated drift" or a data-sheet parameter
    previous: float
    current: float
    since_utc: str                  # when the compared calibration (data sheet: the earlier night) was made

    def describe(self) -> str:
        return f"{self.quantity} {self.previous:.4g} -> {self.current:.4g} (since {self.since_utc})"


class History:
    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # isolation_level=None: no implicit transactions; each write opens its own, short one.
        self._db = sqlite3.connect(self.path, timeout=10.0, isolation_level=None)
        # Readers open the file while others write (two `bench sync` at once, a sync beside the nightly):
        # the journal mode and schema are written only when they change, and under BEGIN IMMEDIATE, which
        # waits out the timeout; a deferred BEGIN upgraded to a write fails at once ("database is locked").
        if self._db.execute("PRAGMA journal_mode").fetchone()[0] != "wal":
            self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")   # a committed night survives a power cut
        self._db.execute("PRAGMA foreign_keys=ON")
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        if not 0 <= version <= SCHEMA_VERSION:   # every older schema is this one's tables minus some
            raise RuntimeError(f"{self.path}: history schema version {version}, this software knows {SCHEMA_VERSION}")
        if version != SCHEMA_VERSION:
            self._db.executescript(f"BEGIN IMMEDIATE; {SCHEMA} PRAGMA user_version={SCHEMA_VERSION}; COMMIT;")

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "History":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def _transaction(self):
        """BEGIN IMMEDIATE ... COMMIT, rolled back on any failure: a night is stored whole or not at all."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def record_night(self, night: NightRecord) -> int:
        """Store a whole night in one transaction; returns its id."""
        with self._transaction() as db:
            db.execute("INSERT INTO units VALUES (?, ?, ?) ON CONFLICT(serial) DO NOTHING",
                       (night.unit, night.unit_type, night.started_utc))
            night_id = db.execute(
                "INSERT INTO nights (unit, station, started_utc, ended_utc, verdict, message, night_dir,"
                " report_path, report_id) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (night.unit, night.station, night.started_utc, night.ended_utc, night.verdict, night.message,
                 night.night_dir, night.report_path, night.report_id)).lastrowid
            db.executemany("INSERT INTO runs VALUES (?, ?, ?, ?, ?)",
                           [(night_id, r.run_dir, r.procedure, r.status, r.message) for r in night.runs])
            db.executemany("INSERT INTO requirements VALUES (?, ?, ?, ?, ?)",
                           [(night_id, q.name, metric_or_none(q.limit), metric_or_none(q.measured), q.verdict)
                            for q in night.requirements])
            db.executemany("INSERT INTO datasheet VALUES (?, ?, ?, ?, ?, ?, ?)",
                           [(night_id, d.key, d.name, d.value, d.unit, metric_or_none(d.u_k2), d.method)
                            for d in night.datasheet])
            cal = night.calibration
            if cal is not None:
                cal_id = db.execute(
                    "INSERT INTO calibrations (night_id, path, sha256, model, promoted, raw_drift_dph,"
                    " comp_drift_dph) VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (night_id, cal.path, cal.sha256, cal.model, int(cal.promoted), metric_or_none(cal.raw_drift_dph),
                     metric_or_none(cal.comp_drift_dph))).lastrowid
                db.executemany("INSERT INTO coefficients VALUES (?, ?, ?, ?, ?)",
                               [(cal_id, c.name, c.value, metric_or_none(c.stderr), c.unit) for c in cal.coefficients])
        return night_id

    def amend(self, night_id: int, verdict: str, message: str, promoted: bool) -> None:
        """Correct a stored night (a promotion that failed after the night was stored)."""
        with self._transaction() as db:
            db.execute("UPDATE nights SET verdict = ?, message = ? WHERE id = ?", (verdict, message, night_id))
            db.execute("UPDATE calibrations SET promoted = ? WHERE night_id = ?", (int(promoted), night_id))

    def record_signature(self, signature: Signature) -> None:
        """Store a decision; a report is signed once (sqlite3.IntegrityError on a second)."""
        with self._transaction() as db:
            db.execute("INSERT INTO signatures VALUES (?, ?, ?, ?, ?, ?, ?)",
                       (signature.report_id, signature.verdict, signature.decision, signature.signed_by,
                        signature.signed_utc, signature.reason, signature.summary_sha256))

    def signature(self, report_id: str) -> Signature | None:
        row = self._db.execute("SELECT * FROM signatures WHERE report_id = ?", (report_id,)).fetchone()
        return Signature(*row) if row else None

    def signatures(self) -> list[Signature]:
        return [Signature(*row) for row in self._db.execute("SELECT * FROM signatures ORDER BY signed_utc")]

    def night_of_report(self, report_id: str) -> NightRecord | None:
        """The night whose report this is (None: not a nightly report of this history)."""
        row = self._db.execute("SELECT unit FROM nights WHERE report_id = ?", (report_id,)).fetchone()
        if row is None:
            return None
        return next(n for n in self.nights(row[0]) if n.report_id == report_id)

    def units(self) -> list[str]:
        return [r[0] for r in self._db.execute("SELECT serial FROM units ORDER BY serial")]

    def nights(self, unit: str) -> list[NightRecord]:
        """The unit's nights, oldest first."""
        db = self._db
        out = []
        for row in db.execute("SELECT n.id, n.unit, u.unit_type, n.station, n.started_utc, n.ended_utc,"
                              " n.verdict, n.message, n.night_dir, n.report_path, n.report_id"
                              " FROM nights n JOIN units u ON u.serial = n.unit"
                              " WHERE n.unit = ? ORDER BY n.started_utc, n.id", (unit,)).fetchall():
            night_id = row[0]
            runs = tuple(RunRecord(*r) for r in db.execute(
                "SELECT run_dir, procedure, status, message FROM runs WHERE night_id = ? ORDER BY rowid",
                (night_id,)))
            reqs = tuple(RequirementRecord(*r) for r in db.execute(
                "SELECT name, limit_value, measured, verdict FROM requirements WHERE night_id = ?"
                " ORDER BY rowid", (night_id,)))
            sheet = tuple(DataSheetRecord(*r) for r in db.execute(
                "SELECT key, name, value, unit, u_k2, method FROM datasheet WHERE night_id = ? ORDER BY rowid",
                (night_id,)))
            cal = None
            c = db.execute("SELECT id, path, sha256, model, promoted, raw_drift_dph, comp_drift_dph"
                           " FROM calibrations WHERE night_id = ?", (night_id,)).fetchone()
            if c is not None:
                coefs = tuple(CoefficientRecord(*k) for k in db.execute(
                    "SELECT name, value, stderr, unit FROM coefficients WHERE calibration_id = ? ORDER BY name",
                    (c[0],)))
                cal = CalibrationRecord(c[1], c[2], c[3], bool(c[4]), c[5], c[6], coefs)
            out.append(NightRecord(unit=row[1], unit_type=row[2], station=row[3], started_utc=row[4],
                                   ended_utc=row[5], verdict=row[6], message=row[7], night_dir=row[8],
                                   runs=runs, calibration=cal, report_path=row[9], report_id=row[10],
                                   requirements=reqs, datasheet=sheet, id=night_id))
        return out


def metric_or_none(value) -> float | None:
    """A metric as a plain float; undefined (NaN, missing) as None, which JSON and SQLite store as null."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def changes(nights: list[NightRecord], thresholds: Thresholds) -> list[Change]:
    """Coefficients and drifts of each calibrated night that moved beyond `thresholds` since the
    last promoted calibration before it (the one in force when the night ran), and data-sheet
    parameters that moved since the night before by more than their combined uncertainty."""
    out: list[Change] = datasheet_moves(nights)
    in_force: NightRecord | None = None
    for night in nights:
        cal = night.calibration
        if cal is None:
            continue
        if in_force is not None:
            out.extend(_moved(night, in_force, thresholds))
        if cal.promoted:
            in_force = night
    return out


def _moved(night: NightRecord, before: NightRecord, th: Thresholds) -> list[Change]:
    now, was = night.calibration, before.calibration
    found = []
    previous = {c.name: c for c in was.coefficients} if was.model == now.model else {}
    for c in now.coefficients:
        p = previous.get(c.name)
        if p is None:
            continue
        delta = abs(c.value - p.value)
        noise = th.coefficient_sigma * math.hypot(c.stderr or 0.0, p.stderr or 0.0)
        if delta > th.coefficient_rel * abs(p.value) and delta > noise:
            found.append(Change(night.id, c.name, p.value, c.value, before.started_utc))
    for label, a, b in (("raw drift", was.raw_drift_dph, now.raw_drift_dph),
                        ("compensated drift", was.comp_drift_dph, now.comp_drift_dph)):
        if a is not None and b is not None and abs(b - a) > th.drift_dph:
            found.append(Change(night.id, label, a, b, before.started_utc))
    return found


def datasheet_moves(nights: list[NightRecord]) -> list[Change]:
    """Each data-sheet parameter against its last earlier night: moved when the difference exceeds
    the combined expanded uncertainty of the two (sqrt(U1^2 + U2^2), k = 2). A parameter without U
    cannot be said to have moved."""
    found, last = [], {}
    for night in nights:
        for d in night.datasheet:
            before = last.get(d.key)
            if before is not None and d.u_k2 is not None and before[1].u_k2 is not None:
                if abs(d.value - before[1].value) > math.hypot(d.u_k2, before[1].u_k2):
                    found.append(Change(night.id, f"data sheet: {d.name}", before[1].value, d.value, before[0]))
            last[d.key] = (night.started_utc, d)
    return found


DATASHEET_PREFIX = "datasheet "   # the timeline's data-sheet columns: "datasheet KEY [unit]", "... U [unit]"


def timeline(nights: list[NightRecord], found: list[Change]) -> list[dict[str, object]]:
    """One row per night: what `bench history` prints and the CSV export holds."""
    names = sorted({(c.name, c.unit) for n in nights if n.calibration for c in n.calibration.coefficients})
    sheet_keys = list(dict.fromkeys((d.key, d.unit) for n in nights for d in n.datasheet))
    rows = []
    for night in nights:
        cal = night.calibration
        coefs = {c.name: c for c in cal.coefficients} if cal else {}
        row: dict[str, object] = {
            "started_utc": night.started_utc, "verdict": night.verdict, "station": night.station,
            "runs": "; ".join(f"{r.procedure}:{r.status}" for r in night.runs),
            "model": cal.model if cal else "", "promoted": ("yes" if cal.promoted else "no") if cal else "",
            "raw_drift_dph": cal.raw_drift_dph if cal else None,
            "comp_drift_dph": cal.comp_drift_dph if cal else None}
        for name, unit in names:
            c = coefs.get(name)
            row[f"{name} [{unit}]"] = c.value if c else None
            row[f"{name} stderr [{unit}]"] = c.stderr if c else None
        sheet = {d.key: d for d in night.datasheet}
        for key, unit in sheet_keys:
            d = sheet.get(key)
            row[f"{DATASHEET_PREFIX}{key} [{unit}]"] = d.value if d else None
            row[f"{DATASHEET_PREFIX}{key} U [{unit}]"] = d.u_k2 if d else None
        row["flags"] = "; ".join(ch.describe() for ch in found if ch.night_id == night.id)
        row["report_id"] = night.report_id or ""
        row["message"] = night.message
        rows.append(row)
    return rows


def write_csv(rows: list[dict[str, object]], path: Path | str) -> None:
    """The timeline for spreadsheets: one header line, empty cells where a value is undefined."""
    if not rows:
        Path(path).write_text("")
        return
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
