"""Continuous acquisition: gyro blocks, temperatures and instrument states into the recording.

The temperature logger, when the bench has one, is polled with the chamber and table.

Runs in its own thread for the whole procedure (the recording is continuous; steps only add
events). Gyro data is drained every few wall milliseconds; the chamber and table are polled every
`poll_interval_s` of bench time but no faster than MIN_POLL_WALL_S of wall time, so an accelerated
clock does not flood the Modbus link. A read that fails marks its link down in the live values (the
runner holds on it, `holds.LinkLost`) and is retried with backoff; one log line says the link is
lost, one that it is back. What was recorded stays.
"""

import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from bench.engine.live import LinkDown, LiveValues
from bench.engine.rate_window import RateWindow
from bench.recording.recorder import RecordingFailed
from drivers.errors import InstrumentError
from drivers.gyro_frames import STATUS_POWERED

log = logging.getLogger(__name__)

DRAIN_WALL_S = 0.02      # wall s between gyro drains
MIN_POLL_WALL_S = 0.05   # wall s, the fastest chamber/table polling
FINAL_DRAIN_WALL_S = 1.0  # wall s the last drain waits for samples still on their way at the stop
RETRY_FIRST_WALL_S = 0.1  # wall s before a lost link is tried again; doubles per failed try
RETRY_MAX_WALL_S = 1.0    # wall s between tries at most: a link that is back is seen within a second
POLLED = ("chamber", "table", "logger")   # the instruments whose links the polls prove good again


def consecutive_runs(block, dt_s: float):
    """Split a drained gyro block where samples are missing (or a power cycle restarted the count), so
    each recorded block is consecutive as the schema says: (t_s, uptime_s, pulses, dt_s, counter, lost)."""
    numbers = np.rint(block.uptime_s / dt_s).astype(np.int64)   # sample number since switch-on
    breaks = np.flatnonzero(np.diff(numbers) != 1) + 1
    starts = np.concatenate(([0], breaks))
    ends = np.concatenate((breaks, [len(numbers)]))
    gaps = [max(0, int(numbers[a] - numbers[a - 1] - 1)) for a in breaks]  # 0 at a power cycle
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        # block.lost counts every missing sample since the last drain; the gaps inside are placed
        lost = max(0, block.lost - sum(gaps)) if i == 0 else gaps[i - 1]
        yield (block.t_s[a:b], block.uptime_s[a:b], block.pulses[a:b], dt_s, int(numbers[a]) % 65536, lost)


class Acquisition:
    def __init__(self, session, recorder, poll_interval_s: float):
        self.session = session
        self.recorder = recorder
        self.poll_interval_s = poll_interval_s
        self.live = LiveValues()
        self._rate = RateWindow(session.gyro.pulse_weight_arcsec, session.gyro.sample_interval_s)
        self.live.rate_window_s = self._rate.window_s
        self.fault: Exception | None = None   # acquisition itself broke (the recorder failed): the run ends
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="acquisition", daemon=True)
        self._links = threading.Lock()          # the runner thread reports links lost in steps too
        self._retry: dict[str, tuple[float, float]] = {}   # lost link -> (next try, delay), wall s
        self._last_poll_bench = -1e18
        self._last_poll_wall = -1e18
        self._last_temp_t: float | None = None
        self._last_health_bench = -1e18
        self.after_drain: Callable[[], None] | None = None   # called in this thread after each gyro drain

    def start(self) -> None:
        """Record what the gyro holds now (its latest temperatures), then acquire continuously."""
        self._guard("gyro", self._drain_gyro)
        self._thread.start()

    def stop(self) -> None:
        stopped_s = self.session.clock.now()
        self._stop.set()
        self._thread.join(timeout=10)
        if not self.recorder.failed:
            self._drain_until(stopped_s)

    def _drain_until(self, t_s: float) -> None:
        """What arrived meanwhile, and what is still on its way, belongs to this segment: drain until
        the samples reach `t_s`, at most FINAL_DRAIN_WALL_S (a gyro off or silent has none coming).
        One drain left the last bench seconds of a run unrecorded on an accelerated twin (seen: the
        last 2 min dwell of a nightly at 2000x 107 s valid of the 108 its coverage needs)."""
        deadline = time.monotonic() + FINAL_DRAIN_WALL_S
        while True:
            self._guard("gyro", self._drain_gyro)
            reached = self.live.sample_t is not None and self.live.sample_t >= t_s - self.session.gyro.sample_interval_s
            if reached or not self.live.gyro_powered or time.monotonic() > deadline:
                return
            time.sleep(DRAIN_WALL_S)

    def _loop(self) -> None:
        try:
            self._acquire()
        except RecordingFailed as exc:   # the disk filled or failed: the runner says so in one line
            log.error("acquisition stopped: %s", exc)
            self.fault = exc
        except Exception as exc:   # a bug: no data is being taken any more
            log.exception("acquisition stopped")
            self.fault = exc

    def _acquire(self) -> None:
        while not self._stop.wait(DRAIN_WALL_S):
            self._guard("gyro", self._drain_gyro)
            if self.after_drain is not None:
                self.after_drain()
            now, wall = self.session.clock.now(), time.monotonic()
            if (now - self._last_poll_bench >= self.poll_interval_s
                    and wall - self._last_poll_wall >= MIN_POLL_WALL_S):
                self._last_poll_bench, self._last_poll_wall = now, wall
                self._guard("chamber", self._poll_chamber)
                self._guard("table", self.poll_table)
                if self.session.logger is not None:
                    self._guard("logger", self._poll_logger)

    def _guard(self, name: str, read) -> None:
        attempted = time.monotonic()   # a failing read can take its retries' timeouts: count from here
        if name in self._retry and attempted < self._retry[name][0]:
            return   # backing off a lost link
        try:
            self.session.check_twin(name)
            read()
        except InstrumentError as exc:
            self.link_failed(name, exc, attempted)
            return
        if name in self.live.links_down:
            self._link_restored(name, attempted)

    def link_failed(self, name: str, error: InstrumentError, attempted_wall_s: float) -> None:
        """Mark `name`'s link down (from this thread or a step's); only the first failure is logged.
        On a twin that died the death is the cause, whatever symptom the read met first."""
        error = self.session.twin_down(name) or error
        with self._links:
            down = self.live.links_down.get(name)
            if down is None:
                log.warning("%s link lost: %s; the run holds while it is retried", name, error)
                since, delay = attempted_wall_s, RETRY_FIRST_WALL_S
            else:
                since, delay = down.since_wall_s, min(2 * self._retry[name][1], RETRY_MAX_WALL_S)
            self._retry[name] = (time.monotonic() + delay, delay)
            self.live.links_down = {**self.live.links_down, name: LinkDown(since, str(error))}

    def _link_restored(self, name: str, attempted_wall_s: float) -> None:
        with self._links:
            down = self.live.links_down[name]
            if attempted_wall_s < down.since_wall_s:
                return   # this read began before the failure a step just reported: no proof either way
            log.info("%s link restored after %.1f s", name, time.monotonic() - down.since_wall_s)
            self._retry.pop(name, None)
            self.live.links_down = {k: v for k, v in self.live.links_down.items() if k != name}

    def _drain_gyro(self) -> None:
        gyro = self.session.gyro
        block = gyro.read_block()
        if len(block.pulses):
            for piece in consecutive_runs(block, gyro.sample_interval_s):
                self.recorder.gyro_samples(*piece)
            self.live.samples += len(block.pulses)
            self.live.sample_t = float(block.t_s[-1])
            self._rate.add(block.pulses)
        temps = gyro.latest_temperatures()
        if temps is not None and temps.t_s != self._last_temp_t:
            self._last_temp_t = temps.t_s
            self.live.temperatures = temps
            self.recorder.message("/gyro/temperature", temps.t_s, {
                "t": temps.t_s, "uptime_s": temps.uptime_s, "t1_c": temps.t1_c,
                "t2_c": temps.t2_c, "housing_c": temps.housing_c})
        stats = gyro.stats()
        self.live.lost, self.live.corrupt = stats.lost, stats.corrupt
        self.live.gyro_powered = bool(stats.status & STATUS_POWERED)
        if not self.live.gyro_powered:
            self._rate.clear()   # no stale rate from before a switch-off
        self.live.rate_dph = self._rate.rate_dph
        self.live.gyro_frame_age_s = stats.last_frame_age_s
        now = self.session.clock.now()
        if now - self._last_health_bench >= 10.0:
            self._last_health_bench = now
            self.recorder.message("/gyro/health", now, {
                "t": now, "frames": stats.frames, "lost": stats.lost, "corrupt": stats.corrupt,
                "status": stats.status})

    def _poll_chamber(self) -> None:
        asked = self.session.clock.now()
        state = self.session.chamber.read_state()
        t = self.session.clock.now()
        self.live.chamber, self.live.chamber_asked_s = state, asked   # in this order: see ChamberSetpointChanged
        self.recorder.message("/chamber/state", t, {
            "t": t, "air_c": state.air_c, "setpoint_c": state.setpoint_c,
            "ramp_c_per_min": state.ramp_c_per_min, "running": state.running, "alarm": state.alarm.active})

    def _poll_logger(self) -> None:
        reading = self.session.logger.read()
        t = self.session.clock.now()
        self.live.logger = reading
        self.recorder.message("/logger/temperatures", t, {
            "t": t, "temperature_c": reading.temperatures(),
            "state": {c.name: c.state.value for c in reading.channels}})

    def poll_table(self) -> None:
        """Read and record the table state now (also called by a move step on arrival)."""
        state = self.session.table.read_state()
        t = self.session.clock.now()
        self.live.table = state
        self.recorder.message("/table/state", t, {
            "t": t, "outer_deg": state.outer_deg, "inner_deg": state.inner_deg,
            "outer_rate_dps": state.outer_rate_dps, "inner_rate_dps": state.inner_rate_dps,
            "interlock_closed": state.interlock_closed, "orientation": self.live.orientation})
