"""Fault injection for the simulated bench: how reliability is tested without breaking hardware.

One mutable `Faults` object is shared by the world and the three protocol front ends; tests flip
its fields while a run is going. Counters (`*_next`) are consumed one per reply or
frame, so a test can ask for exactly N lost frames.
"""

import threading
from dataclasses import dataclass, field

from drivers.sim.watch import InjectedCrash


@dataclass
class Faults:
    modbus_delay_s: float = 0.0        # wall seconds added before every Modbus reply
    modbus_drop_next: int = 0          # the next N Modbus requests get no reply at all
    chamber_alarm_code: int = 0        # non-zero: the chamber controller reports this alarm
    table_error_next: str = ""         # the next table command is answered with this error text
    table_interlock_open: bool = False  # the table's interlock opens (axes stop, moves refused)
    gyro_drop_next: int = 0            # the next N gyro rate frames are not sent (counter gap)
    gyro_corrupt_next: int = 0         # the next N gyro rate frames go out with a bad checksum
    gyro_silent: bool = False          # the gyro sends nothing while set
    logger_burnout: tuple[int, ...] = ()  # logger inputs (as the config numbers them) whose sensor is open now
    logger_silent: bool = False        # the logger answers no request while set (its link is lost)
    crash: str = ""                    # "chamber", "table", "gyro" or "logger": its front end raises at its next
                                       # request or round, as a bug in the twin would (drivers.sim.watch)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def take(self, name: str) -> bool:
        """Consume one count of a `*_next` counter; True if a fault is due now."""
        with self._lock:
            left = getattr(self, name)
            if left > 0:
                setattr(self, name, left - 1)
                return True
            return False

    def crash_due(self, instrument: str) -> None:
        """Raise InjectedCrash, once, if `crash` names this instrument."""
        with self._lock:
            due = self.crash == instrument
            if due:
                self.crash = ""
        if due:
            raise InjectedCrash(f"fault injected by Faults.crash = {instrument!r}")

    def take_text(self, name: str) -> str:
        """Consume a one-shot text fault (empty string: none due)."""
        with self._lock:
            text = getattr(self, name)
            setattr(self, name, "")
            return text
