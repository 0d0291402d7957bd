"""What the technician watches: step, ETAs and live bench values, refreshed a few times a second.

On a terminal this is one rich live panel (a bar for the step and one for the whole procedure,
ETAs, live values) kept at the bottom of the screen while log lines scroll above it: the panel
draws on the same Console the terminal log prints through (logfile.terminal(), ADR 0013).
Elsewhere (cron, CI, a pipe) a plain status line goes to the log every PLAIN_EVERY_S wall seconds,
so an unattended log stays readable.
"""

import logging
import sys
import threading
import time

from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.table import Table

from bench.engine.logfile import terminal
from bench.procedure.plan import PlannedStep

log = logging.getLogger(__name__)

PLAIN_EVERY_S = 10.0
BAR_WIDTH = 30


def _hms(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


def logger_text(reading) -> str:
    """`logger anode 20.31 cathode 20.12 mirror_1 burnout degC`: each channel by its name, a broken
    one by what its status word says (never a number)."""
    cells = [f"{c.name} {c.temperature_c:.2f}" if c.temperature_c is not None else f"{c.name} {c.state.value}"
             for c in reading.channels]
    return f"logger {' '.join(cells)} degC"


def rate_text(live) -> str | None:
    """The live rate with the window it is the mean of, e.g. "rate 9.87 deg/h (10 s)"."""
    if live.rate_window_s is None or (live.rate_dph is None and not live.gyro_powered):
        return None
    value = "filling" if live.rate_dph is None else f"{live.rate_dph:7.2f} deg/h"
    return f"rate {value} ({live.rate_window_s:g} s)"


class Progress:
    def __init__(self, runner, planned: list[PlannedStep], console: Console | None = None):
        self.runner = runner
        self.planned = planned
        self.total_s = sum(p.duration_s for p in planned) or 1.0
        self.console = console or terminal()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="progress", daemon=True)
        self._t_step = None
        self._step = None
        self._seen_s = None             # bench s of the last look (the step's clock stops while held)
        self._lock = threading.Lock()   # the panel and the status page both look

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=2)

    def eta(self) -> dict | None:
        """Where the run is, in numbers: step index, wall seconds left in the step and in the
        procedure, fractions done; None before the first step."""
        ctx = self.runner.context
        if ctx is None or ctx.step_index < 0:
            return None
        i, now = ctx.step_index, ctx.now()
        with self._lock:
            if i != self._step:
                self._step, self._t_step = i, now
            elif ctx.holding or ctx.asking.is_set():   # a hold or a question: the step waits, so does its ETA
                self._t_step += now - self._seen_s
            self._seen_s = now
            in_step = now - self._t_step
        plan = self.planned[i]
        left_step = max(0.0, plan.duration_s - in_step)
        left_total = left_step + sum(p.duration_s for p in self.planned[i + 1:])
        speed = ctx.clock.speed
        return {"index": i, "count": len(self.planned), "label": plan.step.label, "kind": plan.step.kind,
                "step_left_s": left_step / speed, "total_left_s": left_total / speed,
                "done": 1.0 - left_total / self.total_s,
                "step_done": 1.0 - left_step / plan.duration_s if plan.duration_s > 0 else 0.0}

    def status(self) -> dict:
        e = self.eta()
        if e is None:
            return {"step": "starting", "eta_total": "?", "eta_step": "?", "done": 0.0, "step_done": 0.0}
        return {"step": f"{e['index'] + 1}/{e['count']} {e['label']}",
                "eta_step": _hms(e["step_left_s"]), "eta_total": _hms(e["total_left_s"]),
                "done": e["done"], "step_done": e["step_done"], "holding": ", ".join(self.runner.context.holding)}

    def _values(self) -> str:
        ctx = self.runner.context
        if ctx is None:
            return ""
        live = ctx.live
        parts = []
        if live.chamber is not None:
            parts.append(f"chamber {live.chamber.air_c:7.2f} degC (sp {live.chamber.setpoint_c:g})")
        if live.temperatures is not None:
            t = live.temperatures
            parts.append(f"T1 {t.t1_c:6.2f} T2 {t.t2_c:6.2f} housing {t.housing_c:6.2f} degC")
        if live.logger is not None:
            parts.append(logger_text(live.logger))
        if (rate := rate_text(live)) is not None:
            parts.append(rate)
        if live.table is not None:
            parts.append(f"table {live.table.outer_deg:6.1f}/{live.table.inner_deg:5.1f} deg {live.orientation}")
        parts.append(f"samples {live.samples} lost {live.lost} corrupt {live.corrupt}")
        return " | ".join(parts)

    def render(self) -> Panel:
        """The live panel: the step's bar and ETA, the procedure's, holds, live values."""
        s = self.status()
        bars = Table.grid(padding=(0, 1))
        bars.add_row("[bold]step[/]", ProgressBar(total=1.0, completed=s["step_done"], width=BAR_WIDTH),
                     f"ETA {s['eta_step']}", s["step"])
        bars.add_row("[bold]procedure[/]", ProgressBar(total=1.0, completed=max(0.0, s["done"]), width=BAR_WIDTH),
                     f"ETA {s['eta_total']}", f"{100 * s['done']:5.1f} % (wall times)")
        rows = [bars]
        if s.get("holding"):
            rows.append(f"[bold red]HOLD[/] {s['holding']}")
        rows.append(self._values())
        return Panel(Group(*rows), title=self.runner.procedure.header.name, title_align="left")

    def _loop(self) -> None:
        if self.console.is_interactive and sys.stdin.isatty():
            self._panel()
            return
        last = 0.0
        while not self._stop.wait(0.5):
            if time.monotonic() - last >= PLAIN_EVERY_S:
                last = time.monotonic()
                s = self.status()
                log.info("progress %s | %.1f %% | ETA %s | %s", s["step"], 100 * s["done"], s["eta_total"],
                         self._values())

    def _panel(self) -> None:
        # stdout to a file stays results only; on the same terminal a stray print goes above the panel too
        with Live(self.render(), console=self.console, refresh_per_second=4, transient=True,
                  redirect_stdout=sys.stdout.isatty()) as live:
            while not self._stop.wait(0.1):
                ctx = self.runner.context
                if ctx is not None and ctx.asking.is_set():
                    live.stop()                      # leave the terminal to the prompt
                    ctx.display_quiet.set()
                    while ctx.asking.is_set() and not self._stop.wait(0.1):
                        pass
                    live.start()
                if ctx is not None:
                    ctx.display_quiet.clear()
                live.update(self.render())
