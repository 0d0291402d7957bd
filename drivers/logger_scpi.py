"""The temperature logger as a SCPI data-acquisition unit with a multiplexer card, over VISA.

The second logger kind beside the Modbus module (drivers/logger.py), with the same interface the
bench uses (connect, identity, read -> LoggerReading): a DAQ in the style of a Keysight DAQ970A or
34970A with a 20-channel card, written from how such instruments behave, not from a vendor manual.
Channels are the DAQ's own numbers (slot x 100 + channel: 101 ... 120 for slot 1). On every (re)open
the driver clears the status, configures each sensor type's channels (`CONF:TEMP TC,T,(@101:108)`),
turns the open-thermocouple check on and sets the scan list; a poll is one `READ?` that answers
every scanned channel, in channel order, as comma-separated numbers. An open sensor reads the
instrument's overload value +9.9E+37, reported as burnout, never as a temperature. After every
exchange the error queue (`SYST:ERR?`) is drained, as the table driver does. The line framing,
timeouts and reopen-once policy are the table's (drivers/line_link.py).
"""

import re
import threading
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from drivers.errors import InstrumentError
from drivers.identity import InstrumentIdentity
from drivers.line_link import LineInstrument, LineLink
from drivers.logger import INSTRUMENT, ChannelReading, LoggerChannel, LoggerReading, SensorState, wiring_problem
from drivers.visa_link import is_visa_resource

# What CONF:TEMP calls each sensor type (its probe type and the type or value that goes with it).
TRANSDUCERS = {"thermocouple_k": "TC,K", "thermocouple_t": "TC,T", "thermocouple_j": "TC,J",
               "pt100": "FRTD,85", "ntc": "THER,10000"}
SLOTS = (1, 2, 3)              # the mainframe's card slots
CARD_CHANNELS = 20             # channels per multiplexer card
OVERLOAD = 9.9e37              # what the instrument reads for an overload (an open sensor)
_OVERLOAD_BAND = 1e36          # a reading this close to +-OVERLOAD is the overload, not a number
TERMINATOR = b"\n"
_ERROR_ENTRY = re.compile(r'^([+-]?\d+),"(.*)"$')


def channel_list(channels) -> str:
    """SCPI channel list of channel numbers, runs of consecutive ones as ranges: (@101:104,107)."""
    numbers = sorted(channels)
    runs, start = [], numbers[0]
    for previous, number in zip(numbers, [*numbers[1:], None], strict=True):
        if number != previous + 1:
            runs.append(f"{start}" if start == previous else f"{start}:{previous}")
            start = number
    return "(@" + ",".join(runs) + ")"


def parse_error_entry(reply: str) -> tuple[int, str]:
    """A `SYST:ERR?` reply, `-113,"Undefined header"`: (code, text); code 0 is an empty queue."""
    match = _ERROR_ENTRY.match(reply)
    if match is None:
        raise InstrumentError(INSTRUMENT, 'unreadable reply to SYST:ERR? (expected code,"text")', reply)
    return int(match.group(1)), match.group(2)


class DaqChannel(LoggerChannel):
    """A logger channel on a DAQ's card: `input` is the DAQ's channel number, the sensor one it configures."""

    @field_validator("input")
    @classmethod
    def _on_a_card(cls, value: int) -> int:
        slot, number = divmod(value, 100)
        if slot not in SLOTS or not 1 <= number <= CARD_CHANNELS:
            raise ValueError(f"input {value} is no DAQ channel (slot x 100 + channel: 101 ... 120, "
                             f"201 ... 220 or 301 ... 320)")
        return value

    @field_validator("sensor")
    @classmethod
    def _configurable(cls, value: str) -> str:
        if value not in TRANSDUCERS:
            raise ValueError(f"sensor {value} is not configured on a SCPI DAQ (it configures "
                             f"{', '.join(TRANSDUCERS)})")
        return value


class ScpiDaqSettings(BaseModel):
    """How to reach a SCPI data-acquisition unit and what is wired to which of its channels."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    kind: Literal["scpi_daq"]
    resource: str = Field(description="VISA resource, e.g. TCPIP::192.168.1.20::5025::SOCKET or GPIB0::9::INSTR")
    visa_library: str = "@py"            # "@py" (pyvisa-py), "" (NI-VISA), "file.yaml@sim" (pyvisa-sim)
    timeout_s: float = Field(2.0, gt=0)  # wall s per exchange: a scan of 20 thermocouples takes ~0.5 s
    baudrate: int = Field(9600, gt=0)    # an ASRL resource only (a mainframe's RS-232 port): set the DAQ's
    channels: tuple[DaqChannel, ...] = Field(min_length=1)

    @field_validator("resource")
    @classmethod
    def _visa(cls, value: str) -> str:
        if not is_visa_resource(value):
            raise ValueError(f"expected a VISA resource string such as TCPIP::127.0.0.1::5025::SOCKET "
                             f"or GPIB0::9::INSTR, got {value!r}")
        return value

    @model_validator(mode="after")
    def _wired(self) -> "ScpiDaqSettings":
        if (problem := wiring_problem(self.channels)) is not None:
            raise ValueError(problem)
        return self


def channel_state(value: float) -> SensorState:
    """What one reading says: +9.9E+37 (overload) is an open sensor; -9.9E+37 or the instrument's
    not-a-number (9.91E+37) is a conversion it could not make."""
    if abs(value - OVERLOAD) < _OVERLOAD_BAND / 100:
        return SensorState.BURNOUT
    if abs(value) >= OVERLOAD - _OVERLOAD_BAND:
        return SensorState.FAULT
    return SensorState.OK


class ScpiDaqDriver(LineInstrument):
    """One SCPI DAQ; safe to share between the poller and `bench check`."""

    def __init__(self, settings: ScpiDaqSettings):
        self.settings = settings
        self._scanned = sorted(settings.channels, key=lambda c: c.input)   # READ? answers in this order
        self._lock = threading.RLock()   # one exchange and its error-queue drain at a time
        self._link = LineLink(INSTRUMENT, settings.resource, visa_library=settings.visa_library,
                              timeout_s=settings.timeout_s, baudrate=settings.baudrate, terminator=TERMINATOR,
                              on_open=self._configure)

    def identity(self) -> InstrumentIdentity:
        reply = self._query("*IDN?")
        fields = [f.strip() for f in reply.split(",")]
        if len(fields) != 4:
            raise InstrumentError(INSTRUMENT, "unreadable reply to *IDN? (expected maker,model,serial,firmware)",
                                  reply)
        maker, model, serial, firmware = fields
        return InstrumentIdentity(kind=INSTRUMENT, model=f"{maker} {model}", serial=serial, firmware=firmware,
                                  link=self.settings.resource)

    def read(self) -> LoggerReading:
        """One scan of every configured channel: its temperature, or why there is none."""
        reply = self._query("READ?")
        words = reply.split(",")
        if len(words) != len(self._scanned):
            raise InstrumentError(INSTRUMENT, f"READ? answered {len(words)} values for "
                                  f"{len(self._scanned)} scanned channels", reply)
        by_name = {}
        for channel, word in zip(self._scanned, words, strict=True):
            try:
                value = float(word)
            except ValueError:
                raise InstrumentError(INSTRUMENT, f"READ?: channel {channel.input} is not a number",
                                      reply) from None
            state = channel_state(value)
            by_name[channel.name] = ChannelReading(channel.name, value if state is SensorState.OK else None,
                                                   state, 0, word.strip())
        return LoggerReading(tuple(by_name[c.name] for c in self.settings.channels))

    # --- exchanges ------------------------------------------------------------------------
    def _query(self, command: str) -> str:
        """A query and the error-queue drain after it: what the instrument queued is raised."""
        with self._lock:
            reply = self._link.transact(command)
            queued = self._link.queued_errors("SYST:ERR?", parse_error_entry)
        if queued:
            raise InstrumentError(INSTRUMENT, f"error reported after {command!r}", "; ".join(queued))
        return reply

    def _configure(self) -> None:
        """On every (re)open: each sensor type's channels, the open-thermocouple check, the scan
        list; then the error queue must be empty (a channel the card lacks is refused here)."""
        link = self._link
        link.exchange("*CLS", reply=False)
        by_type: dict[str, list[int]] = {}
        for c in self._scanned:
            by_type.setdefault(c.sensor, []).append(c.input)
        for sensor, inputs in by_type.items():
            link.exchange(f"CONF:TEMP {TRANSDUCERS[sensor]},{channel_list(inputs)}", reply=False)
        thermocouples = [c.input for c in self._scanned if TRANSDUCERS[c.sensor].startswith("TC,")]
        if thermocouples:
            link.exchange(f"TEMP:TRAN:TC:CHEC ON,{channel_list(thermocouples)}", reply=False)
        link.exchange(f"ROUT:SCAN {channel_list(c.input for c in self._scanned)}", reply=False)
        queued = link.queued_errors("SYST:ERR?", parse_error_entry, reopen=False)
        if queued:
            raise InstrumentError(INSTRUMENT, "refused the scan configuration", "; ".join(queued))
