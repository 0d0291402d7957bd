"""Multi-channel temperature logger client over Modbus (thermocouples/RTDs taped to the unit).

The module family is a register map (drivers/logger_map.py); the bench config names and places
each channel (what it measures, where it sits on the unit, which sensor), so the recording and the
sensor-placement analysis speak of "anode" and "mirror block 2", not input numbers. pymodbus stays
behind the link (drivers/modbus_link.py). A channel whose status word says burnout is reported as
such, never as a temperature: a broken thermocouple reads as a plausible number on many modules.
"""

from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from drivers.identity import InstrumentIdentity
from drivers.logger_map import LoggerProfile, StatusRegister, load_logger_profile
from drivers.modbus_link import ModbusLink, ModbusSettings
from drivers.modbus_map import ProfileError, decode

INSTRUMENT = "logger"
SENSOR_TYPES = ("thermocouple_k", "thermocouple_t", "thermocouple_j", "pt100", "pt1000", "ntc")


class LoggerChannel(BaseModel):
    """One sensor on the unit: its name in the data, the module input it is wired to, where it sits."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$", description="name in the recording, e.g. anode")
    input: int = Field(ge=0, description="module input number (0-based); on a SCPI DAQ its channel, e.g. 101")
    location: str = Field("", description="where on the unit, in words")
    sensor: Literal[SENSOR_TYPES] = "thermocouple_t"
    position_mm: tuple[float, float] = Field((0.0, 0.0), description="[x, y] on the unit's drawing, mm")


def wiring_problem(channels: tuple[LoggerChannel, ...]) -> str | None:
    """Why a channel list cannot be wired (a name or an input given twice), for either logger kind."""
    names, wired = set(), set()
    for channel in channels:
        if channel.name in names:
            return f"channel name {channel.name!r} given twice"
        if channel.input in wired:
            return f"input {channel.input} wired to two channels"
        names.add(channel.name)
        wired.add(channel.input)
    return None


class LoggerSettings(ModbusSettings):
    """How to reach a Modbus logger module and what is wired to it."""

    kind: Literal["modbus"] = "modbus"    # the other kind: drivers.logger_scpi (a SCPI DAQ over VISA)
    port: int = Field(default=15023, ge=1, le=65535)   # bench sim: chamber 15020, table 15021, gyro 15022
    baudrate: int = 9600
    profile: str = "adam_6018"            # shipped profile name or YAML path
    channels: tuple[LoggerChannel, ...] = Field(min_length=1)

    @field_validator("profile")
    @classmethod
    def _profile_loads(cls, value: str) -> str:
        try:
            load_logger_profile(value)
        except ProfileError as exc:
            raise ValueError(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _consistent(self) -> "LoggerSettings":
        if (problem := wiring_problem(self.channels)) is not None:
            raise ValueError(problem)
        inputs = load_logger_profile(self.profile).channels
        for channel in self.channels:
            if channel.input >= inputs:
                raise ValueError(f"channel {channel.name!r}: input {channel.input} does not exist "
                                 f"(profile {self.profile} has inputs 0 ... {inputs - 1})")
        return self


class SensorState(StrEnum):
    OK = "ok"
    BURNOUT = "burnout"      # open circuit: the sensor or its lead is broken
    FAULT = "fault"          # out of range or the conversion failed


@dataclass(frozen=True)
class ChannelReading:
    name: str
    temperature_c: float | None   # degC; None unless state is OK
    state: SensorState
    status_code: int              # raw status word (a SCPI DAQ has none: 0)
    reply: str | None = None      # a SCPI DAQ's reading as it sent it (its evidence of a burnout)

    @property
    def evidence(self) -> str:
        """What the instrument said, for a hold or `bench check`: the status word or the reading."""
        return f"status {self.status_code:#06x}" if self.reply is None else f"reading {self.reply}"


@dataclass(frozen=True)
class LoggerReading:
    channels: tuple[ChannelReading, ...]

    def temperatures(self) -> dict[str, float | None]:
        return {c.name: c.temperature_c for c in self.channels}

    def broken(self) -> tuple[ChannelReading, ...]:
        return tuple(c for c in self.channels if c.state is not SensorState.OK)


def sensor_state(reg: StatusRegister, raw: int) -> SensorState:
    """What a channel's status word says (burnout wins over the other fault bits)."""
    if raw & reg.burnout_mask:
        return SensorState.BURNOUT
    if raw & reg.fault_mask:
        return SensorState.FAULT
    return SensorState.OK


class LoggerDriver:
    """One temperature logger module; safe to share between the poller and `bench check`."""

    def __init__(self, settings: LoggerSettings):
        self.settings = settings
        self.profile: LoggerProfile = load_logger_profile(settings.profile)
        self._link = ModbusLink(INSTRUMENT, settings)
        self._names = tuple(q for c in settings.channels for q in (f"temperature.{c.input}", f"status.{c.input}"))

    def connect(self) -> None:
        self._link.connect()

    def close(self) -> None:
        self._link.close()

    def __enter__(self) -> "LoggerDriver":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def identity(self) -> InstrumentIdentity:
        """Modbus device identification if answered (most such modules do not), else identity registers."""
        return self._link.identity(self.profile)

    def read(self) -> LoggerReading:
        """Every configured channel's temperature and status, in as few transactions as the map allows."""
        regs = self.profile.quantities()
        words = self._link.read_blocks(self.profile, self._names)
        readings = []
        for channel in self.settings.channels:
            status_reg = self.profile.status_register(channel.input)
            raw = int(decode(status_reg, words[f"status.{channel.input}"]))
            state = sensor_state(status_reg, raw)
            value = decode(regs[f"temperature.{channel.input}"], words[f"temperature.{channel.input}"])
            readings.append(ChannelReading(channel.name, value if state is SensorState.OK else None, state, raw))
        return LoggerReading(tuple(readings))
