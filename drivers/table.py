"""Driver for the two-axis motion simulator (the table) over a serial ASCII line.

The link is any pyserial URL (a device path, `socket://127.0.0.1:15021`, `rfc2217://...`) or a VISA
resource string for a table on GPIB or LAN (`GPIB0::7::INSTR`, `TCPIP::10.0.0.5::5025::SOCKET`;
drivers.visa_link); the command set is a dialect plugin (`drivers.table_dialect`). Every demand is checked against the
bench's limits before a byte is sent; every exchange has a wall-clock timeout; every command is
followed by an error-queue query, so a fault the controller noticed between commands surfaces at
once. Commands are idempotent (absolute demands), so a link found dropped is reopened and the
exchange repeated once (drivers/line_link.py, shared with the SCPI data-acquisition logger).
"""

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from drivers.clock import BenchClock
from drivers.errors import InstrumentError, InstrumentTimeout, LimitViolation
from drivers.identity import InstrumentIdentity
from drivers.line_link import LineInstrument, LineLink
from drivers.plugins import PluginError
from drivers.table_dialect import Axis, AxisMode, AxisStatus, ReplyError, table_dialect

log = logging.getLogger(__name__)

INSTRUMENT = "table"
# deg: a continuous axis reaches every angle, so a demand beyond one turn either way is a typo (1e9)
CONTINUOUS_TURN_DEG = 360.0


class TableSettings(BaseModel):
    """How to reach the table and the bench's limits for it."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    url: str = "socket://127.0.0.1:15021"          # pyserial URL or VISA resource string
    visa_library: str = "@py"                      # for a VISA url: "@py" (pyvisa-py), "" (NI-VISA), "f.yaml@sim"
    baudrate: int = Field(115200, gt=0)
    timeout_s: float = Field(1.0, gt=0)             # wall s, per exchange
    dialect: str = "acutrol"
    outer_min_deg: float | None = None              # deg; None, None: continuous (slip rings)
    outer_max_deg: float | None = None
    inner_min_deg: float | None = -180.0            # deg
    inner_max_deg: float | None = 180.0
    max_rate_dps: float = Field(20.0, gt=0)         # deg/s, either axis
    max_accel_dps2: float = Field(10.0, gt=0)       # deg/s^2, sent to the controller on connect
    position_tolerance_deg: float = Field(0.01, gt=0)  # deg
    rate_tolerance_dps: float = Field(0.01, gt=0)   # deg/s
    settle_s: float = Field(2.0, ge=0)              # bench s in tolerance before "in position"
    move_timeout_s: float = Field(120.0, gt=0)      # bench s
    poll_s: float = Field(0.1, gt=0)                # bench s between read-backs while moving

    def position_problems(self, axis: str, deg: float, rate_dps: float | None = None) -> list[str]:
        """Why a position demand on `axis` ("outer"/"inner") is outside the bench limits (empty: fine).
        The driver refuses on these before sending; `bench validate` lists them for a procedure."""
        low, high = getattr(self, f"{axis}_min_deg"), getattr(self, f"{axis}_max_deg")
        if low is None:   # continuous (slip rings): any angle, named within one turn either way
            low, high = -CONTINUOUS_TURN_DEG, CONTINUOUS_TURN_DEG
        problems = []
        if not low <= deg <= high:
            problems.append(f"{axis} axis demand {deg} deg outside the bench limits [{low}, {high}] deg")
        if rate_dps is not None and not 0.0 < rate_dps <= self.max_rate_dps:
            problems.append(f"move rate {rate_dps} deg/s outside (0, {self.max_rate_dps}] deg/s")
        return problems

    @field_validator("dialect")
    @classmethod
    def _dialect_loads(cls, value: str) -> str:
        """A misspelt or broken dialect plugin is a config error, found before any run folder is made."""
        try:
            table_dialect(value)
        except PluginError as exc:
            raise ValueError(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _check(self) -> "TableSettings":
        for name in ("outer", "inner"):
            low, high = getattr(self, f"{name}_min_deg"), getattr(self, f"{name}_max_deg")
            if (low is None) != (high is None):
                raise ValueError(f"{name} axis: give both min and max, or neither (continuous)")
            if low is not None and low >= high:
                raise ValueError(f"{name} axis: min {low} deg must be below max {high} deg")
        return self


@dataclass(frozen=True)
class TableReading:
    outer_deg: float
    inner_deg: float
    outer_rate_dps: float
    inner_rate_dps: float
    interlock_closed: bool


class TableDriver(LineInstrument):
    """Client of one two-axis table controller."""

    def __init__(self, settings: TableSettings, clock: BenchClock):
        self.settings = settings
        self.clock = clock
        self._dialect = table_dialect(settings.dialect)
        s = settings
        self._link = LineLink(INSTRUMENT, s.url, visa_library=s.visa_library, timeout_s=s.timeout_s,
                              baudrate=s.baudrate, terminator=self._dialect.terminator, on_open=self._set_limits,
                              encode=self._dialect.encode, decode=self._dialect.decode)
        self._lock = threading.RLock()  # one exchange (and its error check) at a time

    # --- operations -----------------------------------------------------------------------
    def identity(self) -> InstrumentIdentity:
        found = self._parse(self._dialect.parse_identity, self._query(self._dialect.identity()))
        return InstrumentIdentity(kind=INSTRUMENT, model=f"{found.maker} {found.model}",
                                  serial=found.serial, firmware=found.firmware, link=self.settings.url)

    def close_interlock(self) -> None:
        self._command(self._dialect.interlock(True))

    def open_interlock(self) -> None:
        self._command(self._dialect.interlock(False))

    def interlock_closed(self) -> bool:
        return self._parse(self._dialect.parse_interlock, self._query(self._dialect.interlock_query()))

    def set_mode(self, axis: Axis | int, mode: AxisMode | str) -> None:
        self._command(self._dialect.mode(Axis(axis), AxisMode(mode)))

    def command_position(self, axis: Axis | int, deg: float, rate_dps: float | None = None) -> None:
        """Position demand, deg, optionally at most `rate_dps` deg/s (axis in position mode)."""
        axis = Axis(axis)
        self._check_position(axis, deg, rate_dps)
        self._command(self._dialect.position_demand(axis, deg, rate_dps))

    def command_rate(self, axis: Axis | int, dps: float) -> None:
        """Rate demand, deg/s (axis in rate mode)."""
        self._check_rate(dps)
        self._command(self._dialect.rate_demand(Axis(axis), dps))

    def read_position(self, axis: Axis | int) -> float:
        return self._number(self._dialect.position_query(Axis(axis)))

    def read_rate(self, axis: Axis | int) -> float:
        return self._number(self._dialect.rate_query(Axis(axis)))

    def read_status(self, axis: Axis | int) -> AxisStatus:
        return self._parse(self._dialect.parse_status, self._query(self._dialect.status_query(Axis(axis))))

    def read_state(self) -> TableReading:
        with self._lock:
            return TableReading(
                outer_deg=self.read_position(Axis.OUTER), inner_deg=self.read_position(Axis.INNER),
                outer_rate_dps=self.read_rate(Axis.OUTER), inner_rate_dps=self.read_rate(Axis.INNER),
                interlock_closed=self.interlock_closed())

    def stop(self) -> None:
        """All axes decelerate to rest and hold. Errors already queued (say, the interlock trip that
        made the runner stop the table) are logged, not raised: the stop itself was accepted."""
        self._command(self._dialect.stop(), queued_are_history=True)

    def move_to(self, outer_deg: float, inner_deg: float, rate_dps: float | None = None,
                stop_if: Callable[[], bool] | None = None) -> TableReading:
        """Drive both axes to the angles (deg) and return once settled there.

        In position means position error and rate within tolerance for `settle_s` bench seconds;
        InstrumentTimeout when still out of position after `move_timeout_s` bench seconds,
        InstrumentError if the interlock opens.
        `stop_if` is asked at every read-back; when it says so the table is stopped where it is and the
        reading returned at once (an operator abort must not wait for a move to finish).
        """
        self._check_position(Axis.OUTER, outer_deg, rate_dps)
        self._check_position(Axis.INNER, inner_deg, rate_dps)
        for axis, deg in ((Axis.OUTER, outer_deg), (Axis.INNER, inner_deg)):
            self.set_mode(axis, AxisMode.POSITION)
            self.command_position(axis, deg, rate_dps)
        return self._settle(outer_deg, inner_deg, stop_if or (lambda: False))

    # --- waiting --------------------------------------------------------------------------
    def _settle(self, outer_deg: float, inner_deg: float, stop_if: Callable[[], bool]) -> TableReading:
        start = self.clock.now()
        settled_since = None
        while True:
            reading = self.read_state()
            if stop_if():
                self.stop()
                return reading
            now = self.clock.now()
            if not reading.interlock_closed:
                raise InstrumentError(INSTRUMENT, f"interlock opened while moving to "
                                      f"({outer_deg}, {inner_deg}) deg")
            if self.in_position(reading, outer_deg, inner_deg):
                settled_since = now if settled_since is None else settled_since
                if now - settled_since >= self.settings.settle_s:
                    return reading
            else:
                settled_since = None
                # only a table out of position times out: one that arrived just before the timeout
                # (or whose read-backs a stalled host spaced out) is let settle
                if now - start > self.settings.move_timeout_s:
                    raise InstrumentTimeout(INSTRUMENT, f"not in position at ({outer_deg}, {inner_deg}) deg "
                                            f"after {self.settings.move_timeout_s} s; at "
                                            f"({reading.outer_deg:.4f}, {reading.inner_deg:.4f}) deg")
            self.clock.sleep(self.settings.poll_s)

    def in_position(self, reading: TableReading, outer_deg: float, inner_deg: float) -> bool:
        """Whether the reading is at the angles (deg) within the position and rate tolerances."""
        s = self.settings
        outer_error = reading.outer_deg - outer_deg
        if s.outer_min_deg is None:
            outer_error = (outer_error + 180.0) % 360.0 - 180.0  # continuous axis reads in [0, 360)
        return (abs(outer_error) <= s.position_tolerance_deg
                and abs(reading.inner_deg - inner_deg) <= s.position_tolerance_deg
                and abs(reading.outer_rate_dps) <= s.rate_tolerance_dps
                and abs(reading.inner_rate_dps) <= s.rate_tolerance_dps)

    # --- limits ---------------------------------------------------------------------------
    def _check_position(self, axis: Axis, deg: float, rate_dps: float | None) -> None:
        problems = self.settings.position_problems(axis.name.lower(), deg, rate_dps)
        if problems:
            raise LimitViolation(INSTRUMENT, problems[0])

    def _check_rate(self, dps: float) -> None:
        if not math.isfinite(dps) or abs(dps) > self.settings.max_rate_dps:
            raise LimitViolation(INSTRUMENT, f"rate demand {dps} deg/s beyond the bench limit "
                                 f"+-{self.settings.max_rate_dps} deg/s")

    # --- exchanges ------------------------------------------------------------------------
    def _command(self, command: str, queued_are_history: bool = False) -> None:
        """A demand: expects the acknowledgement, then an empty error queue."""
        with self._lock:
            reply = self._query(command)
            if not self._dialect.is_ack(reply):
                raise InstrumentError(INSTRUMENT, f"unexpected reply to {command!r}", reply)
            queued = self._queued_errors()
        if queued and queued_are_history:
            log.warning("table: errors queued around %r: %s", command, "; ".join(queued))
        elif queued:
            raise InstrumentError(INSTRUMENT, f"error reported after {command!r}", "; ".join(queued))

    def _number(self, command: str) -> float:
        return self._parse(self._dialect.parse_number, self._query(command))

    def _parse(self, parse, reply: str):
        try:
            return parse(reply)
        except ReplyError as exc:
            raise InstrumentError(INSTRUMENT, f"unreadable reply: {exc}", reply) from None

    def _query(self, command: str) -> str:
        """One exchange; a refusal raises InstrumentError with the device's text.

        The error queue is drained with it, so what the refusal already told the caller (an
        interlock trip, say) is not raised again by the next, valid command.
        """
        with self._lock:
            reply = self._transact(command)
            refusal = self._dialect.refusal(reply)
            if refusal is not None:
                raise InstrumentError(INSTRUMENT, f"refused {command!r}",
                                      "; ".join([refusal, *self._queued_errors()]))
        return reply

    def _queued_errors(self) -> list[str]:
        """Drain the controller's error queue: its entries, oldest first."""
        return self._link.queued_errors(self._dialect.error_query(),
                                        lambda reply: self._parse(self._dialect.parse_error, reply))

    def _transact(self, command: str) -> str:
        """Send one line, return the reply line, opening (or once reopening) the link as needed."""
        return self._link.transact(command)

    def _set_limits(self) -> None:
        """On every (re)open: the bench's acceleration limit on both axes."""
        for axis in Axis:
            command = self._dialect.accel_limit(axis, self.settings.max_accel_dps2)
            reply = self._link.exchange(command)
            if not self._dialect.is_ack(reply):
                raise InstrumentError(INSTRUMENT, f"refused {command!r}", self._dialect.refusal(reply) or reply)
