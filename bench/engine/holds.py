"""Holds (Bluesky's suspenders): conditions that pause a run until the bench is fit again.

Each hold looks at the latest live values, trips with a justification, and clears with
hysteresis; the runner adds the settle time and writes every hold and resume into the recording
so the fit can leave those spans out. Holds are checked when armed and before every step.
"""

import math
import shutil
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import ClassVar

from bench.engine.live import LiveValues
from drivers.errors import InstrumentUnreachable


class HoldKind(StrEnum):
    """The holds a run has; the name recorded in hold and resume events."""
    CHAMBER_BAND = "chamber_band"
    CHAMBER_ALARM = "chamber_alarm"
    TABLE_INTERLOCK = "table_interlock"
    GYRO_SILENT = "gyro_silent"
    DISK = "disk"
    CHAMBER_SETPOINT = "chamber_setpoint"
    LINK = "link"
    LOGGER_SENSOR = "logger_sensor"


class LinkTimedOut(InstrumentUnreachable):
    """A link stayed down longer than the bench config's holds.link_timeout_s: the run ends as a fault."""


@dataclass
class Hold(ABC):
    kind: ClassVar[HoldKind]
    own_timeout: ClassVar[bool] = False   # ends the run by `gave_up`, not after holds.timeout_min
    armed: bool = False

    @abstractmethod
    def tripped(self, live: LiveValues) -> str | None:
        """Why the bench is not fit to go on, or None."""

    def cleared(self, live: LiveValues) -> bool:
        return self.tripped(live) is None

    def gave_up(self, live: LiveValues) -> Exception | None:
        """The error that ends the run now, for a hold with its own timeout."""
        return None


@dataclass
class ChamberOutOfBand(Hold):
    """After a soak, the air must stay near the set point (hysteresis: clears at half the band)."""
    kind = HoldKind.CHAMBER_BAND
    band_c: float = 2.0
    setpoint_c: float | None = None

    def _error(self, live: LiveValues) -> float | None:
        if self.setpoint_c is None or live.chamber is None:
            return None
        return abs(live.chamber.air_c - self.setpoint_c)

    def tripped(self, live):
        err = self._error(live)
        if err is not None and err > self.band_c:
            return f"chamber air {live.chamber.air_c:.2f} degC is {err:.2f} degC from set point {self.setpoint_c:.2f}"
        return None

    def cleared(self, live):
        err = self._error(live)
        return err is None or err < self.band_c / 2


@dataclass
class LinkLost(Hold):
    """An instrument link stopped answering (the acquisition retries it with backoff). The run holds:
    the chamber controller keeps its set point and the table its position on their own, and the gyro
    goes on recording. Down longer than `timeout_s` wall s, it is an instrument fault (safe state)."""
    kind = HoldKind.LINK
    own_timeout = True
    timeout_s: float = 120.0   # wall s

    def tripped(self, live):
        now = time.monotonic()
        return "; ".join(f"{name} link down for {now - down.since_wall_s:.1f} s ({down.error})"
                         for name, down in live.links_down.items()) or None

    def gave_up(self, live):
        now = time.monotonic()
        for name, down in live.links_down.items():
            if now - down.since_wall_s > self.timeout_s:
                return LinkTimedOut(name, f"link down for over {self.timeout_s:g} s (holds.link_timeout_s); "
                                          f"last: {down.error.removeprefix(f'{name}: ')}")
        return None


@dataclass
class ChamberAlarm(Hold):
    kind = HoldKind.CHAMBER_ALARM

    def tripped(self, live):
        if live.chamber is not None and live.chamber.alarm.active:
            return "chamber controller reports an alarm"
        return None


@dataclass
class LoggerSensorBroken(Hold):
    """A logger channel reads burnout (an open thermocouple or RTD lead) or out of range: its
    temperature is missing from the data until someone fixes the sensor, so the run holds."""
    kind = HoldKind.LOGGER_SENSOR

    def tripped(self, live):
        if live.logger is None or not (broken := live.logger.broken()):
            return None
        return "logger sensor " + ", ".join(f"{c.name} reads {c.state.value} ({c.evidence})"
                                            for c in broken)


@dataclass
class TableInterlock(Hold):
    kind = HoldKind.TABLE_INTERLOCK

    def tripped(self, live):
        if live.table is not None and not live.table.interlock_closed:
            return "table interlock is open"
        return None


@dataclass
class GyroSilent(Hold):
    kind = HoldKind.GYRO_SILENT
    silent_after_s: float = 2.0

    def tripped(self, live):
        if live.gyro_frame_age_s is not None and live.gyro_frame_age_s > self.silent_after_s:
            return f"no gyro frames for {live.gyro_frame_age_s:.1f} s"
        return None


@dataclass
class DiskLow(Hold):
    kind = HoldKind.DISK
    folder: Path = Path(".")
    min_free_mb: float = 200.0

    def tripped(self, live):
        free_mb = shutil.disk_usage(self.folder).free / 1e6
        if free_mb < self.min_free_mb:
            return (f"only {size_text(free_mb * 1e6)} free under {self.folder} "
                    f"(need {size_text(self.min_free_mb * 1e6)})")
        return None


@dataclass
class ChamberSetpointChanged(Hold):
    """The controller must keep the set point the bench commanded: another Modbus client, or a hand at
    the panel, changing it would spoil the run while every other hold still looks fine. Only readings
    asked for after the command count (one in flight may still show the previous set point); it
    clears when the controller shows the commanded value again (the bench does not fight a person)."""
    kind = HoldKind.CHAMBER_SETPOINT
    commanded_c: float | None = None
    commanded_at_s: float = 0.0   # bench s when the set point was sent
    tolerance_c: float = 0.01     # degC: float32 registers and the controller's own rounding

    def command(self, setpoint_c: float, at_s: float) -> None:
        self.commanded_c, self.commanded_at_s, self.armed = setpoint_c, at_s, True

    def tripped(self, live):
        # The acquisition stores the reading, then when it was asked for: read in the other order, a
        # time at or after the command vouches for the reading that goes with it (or a later one).
        asked_s, reading = live.chamber_asked_s, live.chamber
        if self.commanded_c is None or reading is None or asked_s is None or asked_s < self.commanded_at_s:
            return None
        if abs(reading.setpoint_c - self.commanded_c) > self.tolerance_c:
            return (f"chamber set point reads {reading.setpoint_c:.2f} degC but the bench commanded "
                    f"{self.commanded_c:.2f} degC (changed by another Modbus client or at the panel?)")
        return None


def size_text(n_bytes: float) -> str:
    """A size in decimal units with three significant digits ("197 kB", "1.52 MB"), never "0 MB"."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            value = n_bytes / scale
            return f"{value:.{max(0, 2 - int(math.log10(value)))}f} {unit}"
    return f"{n_bytes:.0f} B"
