"""The running bench's live state, published into its run folder for the status page (bench serve).

Two files, written by one thread of the bench process a few times a second: `status.json`
(state, step, ETAs, holds, the latest values and events; replaced atomically, so a reader never
sees half of it) and `live.jsonl` (one line of values per poll interval of bench time, at most one per status file,
appended: the page's plots
of the last hours). Files rather than a socket: they outlive the bench process, so a resumed run,
which writes into the same folder, shows again, and a server started after the run still finds it
(docs/decisions/0019-web-status-page.md).
"""

import json
import logging
import os
import socket
import threading
import time
from pathlib import Path

from bench.engine.alerts import HOLD_ADVICE
from bench.engine.operator_inbox import OperatorInbox

log = logging.getLogger(__name__)

STATUS = "status.json"
LIVE = "live.jsonl"
PUBLISH_EVERY_S = 0.2   # wall s between two status files: the page's update latency is about this
EVENTS_SHOWN = 50       # the latest events in the status file


def live_row(ctx) -> dict:
    """The values the page plots, at bench time `t` (None where not read yet)."""
    live = ctx.live
    chamber, table, temps = live.chamber, live.table, live.temperatures
    return {"t": ctx.now(), "wall": time.time(),
            "air_c": getattr(chamber, "air_c", None), "setpoint_c": getattr(chamber, "setpoint_c", None),
            "t1_c": getattr(temps, "t1_c", None), "t2_c": getattr(temps, "t2_c", None),
            "housing_c": getattr(temps, "housing_c", None), "rate_dph": live.rate_dph,
            "outer_deg": getattr(table, "outer_deg", None), "inner_deg": getattr(table, "inner_deg", None),
            "logger_c": live.logger.temperatures() if live.logger is not None else None}


def run_state(ctx, signals) -> str:
    """starting, running, holding, paused (the pause question is open), asking (a prompt step), aborting."""
    if ctx is None or ctx.step_index < 0:
        return "starting"
    if signals.abort.is_set():
        return "aborting"
    if ctx.asking.is_set():
        return "paused" if signals.pause.is_set() else "asking"
    if signals.pause.is_set():
        return "pausing"
    return "holding" if ctx.holding else "running"


def _replace(path: Path, text: str) -> None:
    """Write beside, then rename over: a reader sees the old file or the new one, never a torn one.
    Not fsync'd (compensation.calibration.write_atomically is): a view rewritten five times a second
    must not load the disk the recording syncs to, and the next one replaces it anyway."""
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        part.write_text(text)
        os.replace(part, path)
    except OSError:
        part.unlink(missing_ok=True)   # a full disk: no torn .part left behind
        raise


def read_status(run_dir: Path) -> dict | None:
    """The run's last published status, None if it has none (yet) or it cannot be read."""
    try:
        return json.loads((Path(run_dir) / STATUS).read_text())
    except (OSError, ValueError):
        return None


class StatusPublisher:
    """Publishes a runner's state while it runs; `ended()` writes the outcome, the last status."""

    def __init__(self, runner, progress):
        self.runner = runner
        self.progress = progress
        self.run_dir = Path(runner.run_dir)
        self.inbox = OperatorInbox(self.run_dir, runner.signals, runner.session.clock.interrupt, runner.unattended)
        self.started_wall = time.time()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="status-publisher", daemon=True)
        self._last_row = 0.0
        # wall s between two lines of live values: one per bench poll (1 s at speed 1), none between two statuses
        self._row_every_s = max(PUBLISH_EVERY_S, runner.config.poll_interval_s / runner.session.clock.speed)

    def __enter__(self) -> "StatusPublisher":
        self.inbox.clear()   # an action left from before this process is not meant for it
        self._thread.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        if exc is not None:
            self.ended("error", f"{type(exc).__name__}: {exc}")

    def ended(self, status: str, message: str) -> None:
        """The last status; on a disk that refuses it (full, as the run that failed for it) the run's
        own outcome and message still stand: the page is a view, said once in the log."""
        self._stop.set()
        self._thread.join(timeout=2)
        try:
            self._publish(outcome={"status": str(status), "message": message, "wall": time.time()})
        except OSError as exc:
            log.warning("the status page cannot show the run's end: %s", exc)

    def _loop(self) -> None:
        while not self._stop.wait(PUBLISH_EVERY_S):
            try:
                self.inbox.deliver(self.runner.context)
                self._publish()
            except Exception:   # the page is a view: a failure to publish never stops the run
                log.debug("status not published", exc_info=True)

    def status(self, outcome: dict | None = None, row: dict | None = None) -> dict:
        runner, ctx = self.runner, self.runner.context
        now = time.time()
        status = {"station": runner.config.station, "unit": runner.unit,
                  "procedure": runner.procedure.header.name, "run_dir": str(self.run_dir),
                  "pid": os.getpid(), "host": socket.gethostname(), "started_wall": self.started_wall,
                  "updated_wall": now, "speed": runner.session.clock.speed, "unattended": runner.unattended,
                  "state": "ended" if outcome else run_state(ctx, runner.signals), "outcome": outcome,
                  "step": self.progress.eta(), "holds": {}, "question": None, "live": None, "events": []}
        if ctx is not None:
            status["holds"] = {name: {"why": why, "what_to_do": HOLD_ADVICE.get(name, "")}
                               for name, why in ctx.hold_reasons.items()}
            status["question"] = ctx.question if ctx.asking.is_set() else None
            live = ctx.live
            status["live"] = {**(row or live_row(ctx)), "orientation": live.orientation, "samples": live.samples,
                              "lost": live.lost, "gyro_powered": live.gyro_powered,
                              "links_down": {k: v.error for k, v in live.links_down.items()}}
            status["events"] = list(ctx.events)[-EVENTS_SHOWN:]
        return status

    def _publish(self, outcome: dict | None = None) -> None:
        ctx = self.runner.context
        row = live_row(ctx) if ctx is not None else None
        _replace(self.run_dir / STATUS, json.dumps(self.status(outcome, row), default=str))
        if row is not None and outcome is None and time.monotonic() - self._last_row >= self._row_every_s:
            self._last_row = time.monotonic()
            with open(self.run_dir / LIVE, "a") as f:
                f.write(json.dumps(row) + "\n")
