"""The procedure runner: executes a compiled step list against a bench session.

Small on purpose (STYLE.md): the loop runs steps through their handlers, writes step events to the
recording and one journal line per completed step (once its samples are on disk), and on abort or
a persistent fault puts the bench in its safe state before the recording is closed. Resume replays
what the step kinds say must be redone (their `restore_rank`), then continues after the last
completed step.
"""

import json
import logging
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from bench.engine import holds as H
from bench.engine import run_folder
from bench.engine.acquisition import Acquisition
from bench.engine.context import Aborted, RunContext, Signals, StepFailed
from bench.engine.journal import Journal, JournalFailed
from bench.engine.step_log import StepLog
from bench.engine.twin_state import TwinKeeper
from bench.exit_codes import ExitCode
from bench.procedure.model import Procedure, Step
from bench.recording.recorder import Recorder, RecordingFailed, chunk_age_s
from bench.steps import KINDS
from compensation import schema
from compensation.calibration import software_version
from drivers.errors import InstrumentError

log = logging.getLogger(__name__)

# The run folder could not be written (disk full, I/O error): an ERROR of storing, told in one line.
STORAGE_FAILURES = (RecordingFailed, JournalFailed)


class RunStatus(StrEnum):
    """How a run ended; written to the journal's run_end line and the recording's last event."""
    COMPLETED = "completed"
    FAILED = "failed"     # a step could not do its job (soak timeout, operator said no)
    ABORTED = "aborted"   # Ctrl-C, SIGTERM, the operator: the bench is in its safe state
    FAULT = "fault"       # an instrument link stayed down
    ERROR = "error"       # a software error; the bench was made safe all the same

    @property
    def exit_code(self) -> ExitCode:
        return _RUN_EXIT[self]


_RUN_EXIT = {RunStatus.COMPLETED: ExitCode.OK, RunStatus.FAILED: ExitCode.FAIL,
             RunStatus.ABORTED: ExitCode.INCOMPLETE, RunStatus.FAULT: ExitCode.FAULT,
             RunStatus.ERROR: ExitCode.ERROR}


@dataclass(frozen=True)
class RunOutcome:
    status: RunStatus
    message: str
    run_dir: Path

    @property
    def exit_code(self) -> ExitCode:
        return self.status.exit_code


class Runner:
    def __init__(self, session, procedure: Procedure, run_dir: Path, unit: str, *,
                 unattended: bool = False, duration_scale: float = 1.0, ask=None,
                 signals: Signals | None = None):
        self.session = session
        self.config = session.config
        self.procedure = procedure
        self.run_dir = Path(run_dir)
        self.unit = unit
        self.unattended = unattended
        self.duration_scale = duration_scale
        self.ask = ask
        self.signals = signals or Signals()
        self.journal = Journal(self.run_dir / run_folder.JOURNAL)
        self.context: RunContext | None = None
        self.step_log: StepLog | None = None
        self.listeners: list = []   # called with each event of the run (bench/engine/alerts.py)
        self.tee = None             # gets every recorded message but the sample blocks (foxglove_live.py)

    # --- metadata ----------------------------------------------------------------------------

    def _metadata(self) -> dict[str, dict[str, str]]:
        cfg = self.config
        ids = self.session.identities
        return {
            schema.META_UNIT: {"serial_cli": self.unit, "serial_reported": self.session.gyro.serial_number,
                               "unit_type": self.procedure.header.unit_type},
            schema.META_PROCEDURE: {"name": self.procedure.header.name,
                                    "version": self.procedure.header.version,
                                    "sha256": self.procedure.sha256, "file": str(self.procedure.path),
                                    "acceptance": ",".join(self.procedure.header.acceptance),
                                    "characterization": ",".join(self.procedure.header.characterization)},
            schema.META_BENCH: {"station": cfg.station, "config_sha256": self.session.loaded.sha256,
                                "site_latitude_deg": str(cfg.site.latitude_deg),
                                "fixture_tilt_deg": str(cfg.site.fixture_tilt_deg),
                                "site_latitude_u_deg": str(cfg.site.latitude_u_deg),
                                "fixture_tilt_u_deg": str(cfg.site.fixture_tilt_u_deg),
                                "table_azimuth_u_deg": str(cfg.site.table_azimuth_u_deg),
                                "temperature_u_c": str(cfg.site.temperature_u_c),
                                "speed": str(self.session.clock.speed), "simulated": str(cfg.simulated),
                                "duration_scale": str(self.duration_scale),
                                "config_file": str(self.session.loaded.path)},
            schema.META_SOFTWARE: {"name": "gyrobench", "version": software_version()},
            schema.META_INSTRUMENTS: {kind: str(identity) for kind, identity in ids.items()},
            schema.META_GYRO: {"pulse_weight_arcsec": str(self.session.gyro.pulse_weight_arcsec),
                               "sample_rate_hz": str(1.0 / self.session.gyro.sample_interval_s)},
        } | self._logger_metadata()

    def _logger_metadata(self) -> dict:
        """Where each logger channel sits and what it is, for the placement analysis and its map."""
        if self.config.logger is None:
            return {}
        return {schema.META_LOGGER: {c.name: json.dumps(c.model_dump(exclude={"name"}, mode="json"))
                                     for c in self.config.logger.channels}}

    def _holds(self) -> dict[H.HoldKind, H.Hold]:
        h = self.config.holds
        holds = (H.ChamberOutOfBand(band_c=h.chamber_band_c), H.ChamberAlarm(armed=True), H.TableInterlock(),
                 H.GyroSilent(silent_after_s=self.config.gyro.silent_after_s),
                 H.DiskLow(armed=True, folder=self.run_dir, min_free_mb=h.disk_min_mb),
                 H.ChamberSetpointChanged(), H.LinkLost(armed=True, timeout_s=h.link_timeout_s),
                 H.LoggerSensorBroken(armed=self.config.logger is not None))
        return {hold.kind: hold for hold in holds}

    # --- the run -----------------------------------------------------------------------------

    def start(self) -> RunOutcome:
        self.journal.append({"event": "run_start", "unit": self.unit, "procedure": self.procedure.header.name,
                             "procedure_sha256": self.procedure.sha256,
                             "config_sha256": self.session.loaded.sha256,
                             "config_path": str(self.session.loaded.path),
                             "steps": len(self.procedure.steps), "software": software_version(),
                             "duration_scale": self.duration_scale, "unattended": self.unattended,
                             "plan": self._plan()})
        return self._execute(first=0, restore=())

    def _plan(self) -> list[dict]:
        """Every step with its segment and planned good-data seconds: what the report's coverage
        check holds the recorded data against (reports/coverage.py), even when the recording is cut."""
        return [{"index": s.index, "kind": s.kind, "segment": s.segment,
                 "dwell_s": KINDS[s.kind].dwell_s(s.params, self.duration_scale)} for s in self.procedure.steps]

    def resume(self) -> RunOutcome:
        state = self.journal.read()
        if state.end is not None and state.end.get("status") == RunStatus.COMPLETED:
            return RunOutcome(RunStatus.COMPLETED, "run had already completed; nothing to resume", self.run_dir)
        done = set(state.completed)
        restore = _restore_steps(self.procedure.steps, state.next_step, done)
        self.journal.append({"event": "resume", "from_step": state.next_step,
                             "restore": [s.index for s in restore]})
        return self._execute(first=state.next_step, restore=restore)

    def _execute(self, first: int, restore: tuple[Step, ...]) -> RunOutcome:
        path = run_folder.next_recording(self.run_dir)
        attachments = [self.run_dir / run_folder.PROCEDURE_COPY, self.run_dir / run_folder.CONFIG_COPY]
        with Recorder(path, metadata=self._metadata(), attachments=attachments, tee=self.tee,
                      chunk_age_s=chunk_age_s(self.session.clock.speed)) as recorder:
            acquisition = Acquisition(self.session, recorder, self.config.poll_interval_s)
            self.step_log = StepLog(self.journal, acquisition, recorder)
            twin = TwinKeeper(self.session, self.run_dir)

            def after_drain() -> None:
                self.step_log.write_due()
                twin.save_if_due()
            acquisition.after_drain = after_drain
            ctx = self.context = RunContext(
                session=self.session, recorder=recorder, acquisition=acquisition, holds=self._holds(),
                signals=self.signals, unattended=self.unattended, duration_scale=self.duration_scale,
                config=self.config, hold_settle_s=self.config.holds.settle_s,
                hold_timeout_s=self.config.holds.timeout_min * 60, ask=self.ask,
                rearm={hold: action for kind in KINDS.values() for hold, action in kind.rearm.items()},
                listeners=self.listeners)
            acquisition.start()
            self.session.clock.release()   # a resumed twin's time runs on only now that it is recorded
            ctx.event("run_start", label=self.procedure.header.name,
                      detail=f"from step {first + 1} of {len(self.procedure.steps)}; recording {path.name}")
            try:
                for step in restore:
                    self._run_step(ctx, step, restoring=True)
                for step in self.procedure.steps[first:]:
                    self._run_step(ctx, step)
                outcome = RunOutcome(RunStatus.COMPLETED, f"{len(self.procedure.steps)} steps done", self.run_dir)
            except Aborted as exc:
                outcome = RunOutcome(RunStatus.ABORTED, str(exc), self.run_dir)
            except StepFailed as exc:
                outcome = RunOutcome(RunStatus.FAILED, f"step {ctx.step_index + 1}: {exc}", self.run_dir)
            except InstrumentError as exc:
                outcome = RunOutcome(RunStatus.FAULT, f"step {ctx.step_index + 1}: {exc}", self.run_dir)
            except STORAGE_FAILURES as exc:
                outcome = RunOutcome(RunStatus.ERROR, f"step {ctx.step_index + 1}: {exc}", self.run_dir)
            except Exception as exc:   # a bug: the bench is made safe all the same
                log.exception("run stopped by an unexpected error")
                outcome = RunOutcome(RunStatus.ERROR, f"step {ctx.step_index + 1}: {type(exc).__name__}: {exc}",
                                     self.run_dir)
            if outcome.status != RunStatus.COMPLETED:
                _note(ctx, "abort" if outcome.status == RunStatus.ABORTED else "fault", detail=outcome.message)
                self._safe_state(ctx)
            _note(ctx, "run_end", label=outcome.status, detail=outcome.message)
            try:
                acquisition.stop()
            except Exception:
                log.exception("acquisition did not stop cleanly")
            try:
                self.step_log.write_all()
            except Exception:   # those steps are done again on resume
                log.exception("could not journal the last completed steps")
            closed = _closed(recorder, outcome)
            if closed is not outcome:   # the steps were done, but the recording could not be finished
                self._safe_state(ctx)
                outcome = closed
        try:
            self.journal.append({"event": "run_end", "status": outcome.status, "message": outcome.message,
                                 "recording": path.name})
        except JournalFailed as exc:   # the steps done are in it: a resume still knows where to go on
            log.error("%s", exc)
        log.info("run %s: %s", outcome.status, outcome.message)
        return outcome

    def _run_step(self, ctx: RunContext, step: Step, restoring: bool = False) -> None:
        ctx.step_index = step.index   # first: a hold that ends the run before the step names this step
        ctx.checkpoint()
        what = "restore" if restoring else "step"
        log.info("%s %d/%d: %s", what, step.index + 1, len(self.procedure.steps), step.describe())
        ctx.event("step_start", label=step.label, detail=("restore: " if restoring else "") + step.describe())
        if step.segment and not restoring:
            ctx.event("segment_start", label=step.label, segment=step.segment)
        ctx.through_link_loss(lambda: KINDS[step.kind].run(ctx, step.params))
        ended = ctx.now()
        if step.segment and not restoring:
            ctx.event("segment_end", label=step.label, segment=step.segment)
        ctx.event("step_end", label=step.label)
        if not restoring:   # journaled once its samples are on disk (step_log.py)
            self.step_log.done({"event": "step_done", "index": step.index, "kind": step.kind, "t": ended},
                               until_s=ended)

    def _safe_state(self, ctx: RunContext) -> None:
        """Table stopped, chamber to the configured safe set point; each call bounded by its timeout.
        The event says what could not be done: a recording must not claim a safe state it lacks."""
        safe = self.config.safe_state
        failed = []
        for what, action in (("table stop", self.session.table.stop),
                             ("chamber ramp", lambda: self.session.chamber.write_ramp_rate(safe.ramp_c_per_min)),
                             ("chamber safe set point",
                              lambda: self.session.chamber.write_setpoint(safe.chamber_setpoint_c))):
            try:
                action()
                log.info("safe state: %s done", what)
            except Exception as exc:   # every action is tried, whatever became of the one before
                log.error("safe state: %s failed: %s", what, exc)
                failed.append(f"{what} failed: {exc}")
        _note(ctx, "abort", label="safe_state",
              detail="; ".join(failed) or f"table stopped, chamber set point {safe.chamber_setpoint_c} degC")


def _note(ctx: RunContext, kind: str, **fields) -> None:
    """An event on the way out of a run: if the recorder itself is what failed, log it instead, so
    the safe state and the journal's run_end still happen."""
    try:
        ctx.event(kind, **fields)
    except RecordingFailed:
        log.warning("not recorded (the recording failed): %s %s", kind, fields)
    except Exception:
        log.exception("could not record %s event %s", kind, fields)


def _closed(recorder: Recorder, outcome: RunOutcome) -> RunOutcome:
    """Close the recording; one that could not be finished (its footer did not fit on the disk) turns
    a completed run into an ERROR: its data is kept, but it is not the finished file the run claims."""
    try:
        recorder.close()
    except RecordingFailed as exc:
        if outcome.status == RunStatus.COMPLETED:
            return RunOutcome(RunStatus.ERROR, f"after the last step: {exc}", outcome.run_dir)
        if str(exc) not in outcome.message:
            log.error("%s", exc)
    return outcome


def _restore_steps(steps: tuple[Step, ...], first: int, done: set[int]) -> tuple[Step, ...]:
    """The last completed step of each restorable kind before `first`, in the kinds' restore order,
    where the kind says it must be redone (e.g. the soak only after the last set point)."""
    last: dict[str, Step] = {}
    for step in steps[:first]:
        if step.index in done and KINDS[step.kind].restore_rank is not None:
            last[step.kind] = step
    needed = [step for step in last.values() if KINDS[step.kind].restore_needed(step, last)]
    return tuple(sorted(needed, key=lambda step: KINDS[step.kind].restore_rank))
