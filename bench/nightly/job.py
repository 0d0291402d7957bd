"""The nightly calibration: calibration runs, fit, verification runs, report, store, promote.

The unit is judged on the verification runs only, each recorded after its own switch-on and never
fitted (independent verification); a conditional result is not promoted: a person signs it.

Holds the bench lock for the whole night. Every phase is written to a status file first, so after
a crash or power cut the next invocation knows which runs are done and resumes the interrupted one.
A failure in fitting, reporting or storing is ERROR, never PASS; the unit's current calibration is
replaced only by the calibration of a PASS night (or a conditional one a person accepted), atomically.
"""

import hashlib
import json
import logging
import os
import re
import shutil
import time
import warnings
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from bench.config import LoadedConfig, load_bench_config
from bench.engine import run_folder
from bench.engine.alerts import tell_night
from bench.engine.journal import Journal
from bench.engine.lock import BenchLock
from bench.engine.logfile import log_to
from bench.engine.runner import RunStatus
from bench.exit_codes import ExitCode, of_verdict
from bench.nightly import history as H
from bench.nightly.config import LoadedNightly
from bench.nightly.status import Night, morning_summary, promote_calibration, utc_stamp, write_atomically
from bench.yamlfile import InputError
from reports.verdict import Verdict

log = logging.getLogger(__name__)

PROMOTED_VERDICTS = (Verdict.PASS,)   # a conditional result waits for `bench sign`
RESUMABLE = (None, RunStatus.ABORTED, RunStatus.FAULT)   # run_end status after which a run can continue (None: crashed)
STATUS = "status.json"
SUMMARY = "morning-summary.txt"
CURRENT_CALIBRATION = "calibration.json"


@dataclass(frozen=True)
class NightOutcome:
    verdict: Verdict
    message: str
    exit_code: int
    night_dir: Path | None
    status_path: Path
    summary_path: Path


class NightlyJob:
    """One invocation of `bench nightly`."""

    def __init__(self, loaded: LoadedNightly):
        self.loaded = loaded
        self.cfg = loaded.config
        self.results = loaded.results_dir
        self.status_path = self.results / STATUS
        self.night: Night | None = None
        self.unit_type = ""          # from the first procedure's header, once checked
        self.bench: LoadedConfig | None = None   # the bench config, once loaded (its alert URLs)

    # --- the whole night ---------------------------------------------------------------------

    def run(self) -> NightOutcome:
        """Raises BenchBusy (nothing touched, status file left to its owner)."""
        self.results.mkdir(parents=True, exist_ok=True)
        try:
            bench = load_bench_config(self.loaded.resolve(self.cfg.bench_config), speed=self.cfg.speed)
        except InputError as exc:
            return self._never_started(f"bad input, nothing was touched: {exc}", ExitCode.BAD_INPUT)
        self.bench = bench
        lock = BenchLock(bench.config.station)
        lock.acquire(f"nightly, status {self.status_path}")
        try:
            try:
                procedures = [self._check(bench, self.loaded.resolve(p)) for p in self.cfg.procedures]
            except InputError as exc:
                return self._never_started(f"bad input, nothing was touched: {exc}", ExitCode.BAD_INPUT)
            self.unit_type = procedures[0][1].header.unit_type
            return self._hold_the_night(bench, procedures, lock)
        finally:
            lock.release()

    def _hold_the_night(self, bench: LoadedConfig, procedures: list, lock: BenchLock) -> NightOutcome:
        try:
            history = H.History(self.loaded.database)   # a store that cannot open fails before the bench runs
        except Exception as exc:
            return self._never_started(f"history database {self.loaded.database}: {exc}", ExitCode.ERROR)
        logs = ExitStack()
        try:
            unit = self.cfg.unit or _mounted_serial(bench)
            self.night = self._resumable(unit, procedures) or self._new_night(unit, bench, procedures)
            self.night.night_dir.mkdir(parents=True, exist_ok=True)
            logs.enter_context(log_to(self.night.night_dir / "nightly.log"))
            self._save()
            self._finish(*self._work(bench, procedures, lock, history))
        except Exception as exc:
            log.error("nightly: %s", exc, exc_info=True)
            if self.night is None:
                return self._never_started(f"{type(exc).__name__}: {exc}", ExitCode.ERROR)
            message = f"{self.night.phase}: {type(exc).__name__}: {exc}"
            self._store_error(history, message)
            self._finish(Verdict.ERROR, message)
        finally:
            history.close()
            logs.close()
        return self._outcome()

    def _work(self, bench: LoadedConfig, procedures: list, lock: BenchLock,
              history: H.History) -> tuple[str, str]:
        """The phases in order; returns (verdict, message). Exceptions mean ERROR."""
        night = self.night
        fitted = len(self.cfg.calibration)
        ended = self._runs(bench, procedures, fitted, lock, history)
        if ended:
            return ended
        self._phase("fit")
        fit, evaluation, candidate = self._fit([Path(r["run_dir"]) for r in night.runs[:fitted]])
        ended = self._runs(bench, procedures, len(procedures), lock, history)
        if ended:
            return ended
        run_dirs = [Path(r["run_dir"]) for r in night.runs]
        self._phase("report")
        report = self._report(run_dirs, candidate, bench)
        verdict = report.verdict
        self._phase("store")
        promote = verdict in PROMOTED_VERDICTS
        record = self._record(verdict, f"report {report.report_id}: {verdict}",
                              _calibration_record(candidate, fit, evaluation, promote), report)
        night.flags = [c.describe() for c in H.changes(history.nights(night.unit) + [record],
                                                       self.cfg.history.thresholds()) if c.night_id is None]
        night_id = history.record_night(record)
        if verdict in (Verdict.CONDITIONAL_PASS, Verdict.CONDITIONAL_FAIL):
            return verdict, (f"report verdict {verdict}: a person decides it (bench sign {report.path} "
                             "--decision accept|reject --by NAME); the unit's current calibration was kept")
        if not promote:
            return verdict, f"report verdict {verdict}; the unit's current calibration was kept"
        self._phase("promote")
        current = self.results / run_folder.unit_folder_name(night.unit) / CURRENT_CALIBRATION
        try:
            promote_calibration(candidate, current)
        except OSError as exc:
            history.amend(night_id, Verdict.ERROR, f"promotion failed: {exc}", promoted=False)
            raise
        night.calibration["current"] = str(current)
        night.calibration["promoted"] = True
        return verdict, f"report verdict {verdict}; calibration promoted to {current}"

    # --- phases ------------------------------------------------------------------------------

    def _runs(self, bench: LoadedConfig, procedures: list, stop: int, lock: BenchLock,
              history: H.History) -> tuple[str, str] | None:
        """Run the night's procedures not yet completed, up to index `stop`; (verdict, message) if
        one could not complete (the night ends there), else None."""
        night = self.night
        for path, procedure in procedures[len(night.runs):stop]:
            outcome = self._one_run(bench, path, procedure.header.name, lock)
            if outcome.status != RunStatus.COMPLETED:
                message = f"run {procedure.header.name} {outcome.status}: {outcome.message}"
                verdict = Verdict.ERROR if outcome.status in (RunStatus.FAULT, RunStatus.ERROR) else Verdict.INCOMPLETE
                if outcome.status == RunStatus.ABORTED:
                    night.state = "interrupted"   # SIGTERM/shutdown: the next invocation resumes it
                else:
                    self._phase("store")
                    history.record_night(self._record(verdict, message))
                return verdict, message
        return None

    def _one_run(self, bench: LoadedConfig, path: Path, name: str, lock: BenchLock):
        from bench.engine.start import resume_run, start_run
        night = self.night
        runs_dir = self._runs_dir(bench)
        interrupted = _interrupted_run(runs_dir, night.unit, name, night.current) if night.current else None
        kwargs = dict(unattended=True, duration_scale=self.cfg.duration_scale, speed=self.cfg.speed, lock=lock,
                      live_port=self.cfg.live_port)
        if interrupted is not None:
            self._phase(f"resume {name}")
            log.info("resuming interrupted run %s", interrupted)
            outcome = resume_run(interrupted, **kwargs)
        else:
            night.current = {"procedure": name, "since": time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())}
            self._phase(f"run {name}")
            outcome = start_run(bench, path, night.unit, runs_dir=runs_dir, **kwargs)
        run = {"procedure": name, "run_dir": str(outcome.run_dir), "status": outcome.status,
               "message": outcome.message}
        if outcome.status == RunStatus.COMPLETED:
            night.runs.append(run)
            night.current = None
        else:
            night.current.update(run)
        self._save()
        return outcome

    def _fit(self, run_dirs: list[Path]):
        import compensation as comp
        f = self.cfg.fit
        processing = comp.Processing(lowpass=comp.LowPass(cutoff_period_s=f.lowpass_cutoff_period_s), omega0=f.omega0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            frames = [comp.load(d) for d in run_dirs]
            fit = comp.fit(frames, model=f.model, processing=processing)
            evaluation = comp.evaluate(fit, frames)
        self.night.notes.extend(str(w.message) for w in caught)
        # `bench fit` refuses such a fit; the night keeps it for its report but says so in the morning
        self.night.notes.extend(f"calibration of doubtful value: {reason}"
                                for reason in comp.unusable_reasons(fit, frames))
        candidate = self.night.night_dir / "calibration.json"
        comp.write_calibration(candidate, comp.calibration_record(
            fit, evaluation, [s for frame in frames for s in frame.attrs["sources"]]))
        worst = evaluation.worst
        self.night.calibration = {"candidate": str(candidate), "model": f.model, "promoted": False,
                                  "raw_drift_dph": H.metric_or_none(worst.raw.drift_pp_dph),
                                  "comp_drift_dph": H.metric_or_none(worst.compensated.drift_pp_dph)}
        return fit, evaluation, candidate

    def _report(self, run_dirs: list[Path], candidate: Path, bench: LoadedConfig):
        from reports.acceptance import write_report
        from reports.summary import write_summary
        report = write_report(run_dirs, candidate, self.night.night_dir / "report.pdf",
                              unit_types=bench.unit_types_path,
                              operator=self.cfg.operator, station=bench.config.station)
        write_summary(report)   # what `bench sign` reads and `bench sync` takes the measurands from
        self.night.report = {"path": str(report.path), "report_id": report.report_id, "verdict": report.verdict,
                             "pages": report.pages, "missing": list(report.missing),
                             "requirements": [[str(n), H.metric_or_none(lim), H.metric_or_none(meas), str(v)]
                                              for n, lim, meas, v in report.requirements]}
        return report

    def _record(self, verdict: str, message: str, cal: H.CalibrationRecord | None = None,
                report=None) -> H.NightRecord:
        night = self.night
        runs = night.runs + ([night.current] if night.current and "run_dir" in night.current else [])
        return H.NightRecord(
            unit=night.unit, unit_type=self.unit_type, station=night.station, started_utc=night.started_utc,
            ended_utc=utc_stamp(), verdict=verdict, message=message, night_dir=str(night.night_dir),
            runs=tuple(H.RunRecord(r["run_dir"], r["procedure"], r["status"], r["message"]) for r in runs),
            calibration=cal, report_path=str(report.path) if report else None,
            report_id=report.report_id if report else None,
            requirements=tuple(H.RequirementRecord(str(n), H.metric_or_none(lim), H.metric_or_none(meas), str(v))
                               for n, lim, meas, v in (report.requirements if report else ())),
            datasheet=tuple(H.DataSheetRecord(r.parameter.key, r.parameter.name, r.parameter.value, r.parameter.unit,
                                              H.metric_or_none(r.parameter.u_k2), r.parameter.method)
                            for r in (report.datasheet.rows if report else ())))

    def _store_error(self, history: H.History, message: str) -> None:
        """Best effort: an ERROR night still belongs in the history (a failed promotion amended it)."""
        if self.night.phase == "promote":
            return
        try:
            history.record_night(self._record(Verdict.ERROR, message))
        except Exception as exc:
            self.night.notes.append(f"could not store the ERROR night in the history: {exc}")

    # --- night bookkeeping -------------------------------------------------------------------

    def _check(self, bench: LoadedConfig, path: Path):
        """(path, compiled procedure), limits checked against the bench: before any instrument is touched."""
        from bench.engine.start import prepare
        _, procedure = prepare(bench.path, path, self.cfg.speed)
        return path, procedure

    def _runs_dir(self, bench: LoadedConfig) -> Path:
        return self.loaded.resolve(self.cfg.runs_dir) if self.cfg.runs_dir else bench.runs_dir

    def _resumable(self, unit: str, procedures: list) -> Night | None:
        """The previous night, if it died or was stopped before its end, for the same unit and plan."""
        try:
            previous = Night.from_dict(json.loads(self.status_path.read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if (previous.state == "done" or previous.unit != unit
                or previous.procedures != [p.header.name for _, p in procedures]):
            return None
        log.info("resuming the night started %s (stopped in phase %s)", previous.started_utc, previous.phase)
        previous.state = "running"
        previous.resumes += 1
        return previous

    def _new_night(self, unit: str, bench: LoadedConfig, procedures: list) -> Night:
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        night_dir = self.results / run_folder.unit_folder_name(unit) / stamp
        n = 1
        while night_dir.exists():
            n += 1
            night_dir = self.results / run_folder.unit_folder_name(unit) / f"{stamp}-{n}"
        return Night(unit=unit, station=bench.config.station, night_dir=night_dir,
                     procedures=[p.header.name for _, p in procedures])

    def _phase(self, phase: str) -> None:
        self.night.phase = phase
        log.info("nightly: %s", phase)
        self._save()

    def _save(self) -> None:
        data = (json.dumps(self.night.as_dict(), indent=2, allow_nan=False) + "\n").encode()
        write_atomically(self.status_path, data)

    def _finish(self, verdict: str, message: str) -> None:
        night = self.night
        night.verdict, night.message, night.exit_code = verdict, message, of_verdict(verdict)
        night.ended_utc = utc_stamp()
        if night.state != "interrupted":
            night.state = "done"
        night.phase = "done"
        self._save()
        summary = morning_summary(night.as_dict())
        write_atomically(self.results / SUMMARY, summary.encode())
        shutil.copyfile(self.status_path, night.night_dir / STATUS)
        (night.night_dir / "summary.txt").write_text(summary)
        log.info("nightly %s: %s", verdict, message)
        if self.bench is not None:
            try:
                tell_night(self.bench.alert_urls(), night.station, night.unit, verdict, message, self.results / SUMMARY)
            except InputError as exc:   # the file was there when the night began
                log.warning("alerts: %s", exc)

    def _never_started(self, message: str, code: int) -> NightOutcome:
        """Leave a status a person will read, unless a night is in progress or waits to be resumed:
        its status file is what lets the next invocation continue it, so it is never overwritten."""
        try:
            previous = json.loads(self.status_path.read_text())
        except (OSError, ValueError):
            previous = {}
        if previous.get("state", "done") == "done":
            status = {"state": "done", "phase": "start", "verdict": Verdict.ERROR, "exit_code": code,
                      "message": message, "updated_utc": utc_stamp(), "pid": os.getpid()}
            write_atomically(self.status_path, (json.dumps(status, indent=2) + "\n").encode())
            write_atomically(self.results / SUMMARY, morning_summary(status).encode())
        else:
            log.error("nightly not started (%s); the status of the night in %s was kept", message,
                      previous.get("night_dir"))
        return NightOutcome(Verdict.ERROR, message, code, None, self.status_path, self.results / SUMMARY)

    def _outcome(self) -> NightOutcome:
        n = self.night
        return NightOutcome(n.verdict, n.message, n.exit_code, n.night_dir, self.status_path, self.results / SUMMARY)


def run_nightly(loaded: LoadedNightly) -> NightOutcome:
    return NightlyJob(loaded).run()


def _mounted_serial(bench: LoadedConfig) -> str:
    from bench.engine.session import BenchSession
    with BenchSession(bench) as session:
        serial = session.gyro.serial_number
    if not serial:
        raise RuntimeError("the mounted gyro reports no serial number; set `unit:` in the nightly config")
    return serial


def _interrupted_run(runs_dir: Path, unit: str, procedure: str, current: dict) -> Path | None:
    """The run of `procedure` that stopped the night, if it can continue: the folder the runner
    returned, or after a crash the newest folder of that procedure created since `current["since"]`."""
    if current.get("procedure") != procedure:
        return None
    if "run_dir" in current:
        candidates = [Path(current["run_dir"])]
    else:
        name = re.compile(rf"(\d{{8}}T\d{{6}}Z)_{re.escape(procedure)}(-\d+)?")
        candidates = sorted((f for f in (Path(runs_dir) / run_folder.unit_folder_name(unit)).glob("*_*")
                             if (m := name.fullmatch(f.name)) and m.group(1) >= current["since"]), reverse=True)
    for folder in candidates:
        try:
            state = Journal(folder / run_folder.JOURNAL).read()
        except (OSError, ValueError):
            continue
        if (state.end or {}).get("status") in RESUMABLE:
            return folder
    return None


def _calibration_record(path: Path, fit, evaluation, promoted: bool) -> H.CalibrationRecord:
    worst = evaluation.worst
    return H.CalibrationRecord(
        path=str(path), sha256=hashlib.sha256(path.read_bytes()).hexdigest(), model=fit.model.name,
        promoted=promoted, raw_drift_dph=worst.raw.drift_pp_dph, comp_drift_dph=worst.compensated.drift_pp_dph,
        coefficients=tuple(H.CoefficientRecord(c.name, c.value, c.stderr, c.unit) for c in fit.coefficients))
