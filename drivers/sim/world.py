"""The world model: one physical state behind the three simulated instruments.

Chamber air drives the gyro's thermal nodes; the table's angles, turned by the table's real
alignment in the site frame, set the sensitive axis, hence the Earth-rate projection and the
direction of gravity in the gyro body (convection). The protocol front ends only translate; they
call `sync()` (with `lock` held) before they read or write, which advances the physics to the
clock's now in small sub-steps.

The temperature logger's spots (drivers/sim/logger_spots.py) are mixed from the gyro's thermal
nodes when read. Any part may be absent (None), so one instrument's front end can be tested alone.

A twin restarted in the middle of a run (the bench process was killed) continues the physical
world it had: `snapshot()` gives the state as plain JSON values, `restore()` takes it back and
`catch_up()` lets the physics run on, unobserved, to where the run's recording stopped, as a real
chamber, table and gyro go on while the bench software is down.
"""

import threading
from contextlib import contextmanager

import numpy as np

from drivers.clock import BenchClock
from drivers.sim import kinematics
from drivers.sim.faults import Faults

MAX_SUBSTEP_S = 0.5  # bench s; table moves at <= 20 deg/s stay resolved to 10 deg per step
CATCH_UP_CHUNK_S = 600.0  # bench s advanced between drains while catching up (bounds the gyro's queue)
_PARTS = ("chamber", "table", "gyro", "logger")


class World:
    def __init__(self, clock: BenchClock, *, chamber=None, table=None, gyro=None, logger=None,
                 latitude_deg: float = 50.45, fixture_tilt_deg: float = 55.0,
                 alignment: kinematics.TableAlignment = kinematics.ALIGNED,
                 faults: Faults | None = None):
        self.clock = clock
        self.chamber = chamber
        self.table = table
        self.gyro = gyro
        self.logger = logger      # drivers.sim.logger_spots.LoggerSpots: read, not stepped
        self.latitude_deg = latitude_deg
        self.fixture_tilt_deg = fixture_tilt_deg
        self.alignment = alignment
        self.faults = faults or Faults()
        self.lock = threading.RLock()
        self._t = clock.now()
        self._geometry_key: tuple[float, ...] | None = None
        self._geometry: tuple[float, np.ndarray] = (0.0, np.zeros(3))

    def sync(self) -> None:
        """Advance every part to the clock's now (callers hold `lock`)."""
        self._advance_to(self.clock.now())

    def _advance_to(self, t_s: float) -> None:
        held = []   # per sub-step: (dt s, air degC, table state) the gyro sees
        while t_s - self._t > 1e-6:
            dt = min(MAX_SUBSTEP_S, t_s - self._t)
            held.append(self._step(dt))
            self._t += dt
        if self.gyro is None or not held:
            return
        if all(state == self._geometry_key for _, _, state in held):   # the table holds still
            omega, up = self._geometry
            for dt, air_c, _ in held:
                self.gyro.advance(dt, air_c=air_c, omega_in_dph=omega, up_body=up)
            return
        omega_in, up_body = self._gyro_geometry(np.array([state for _, _, state in held]))
        for (dt, air_c, _), omega, up in zip(held, omega_in, up_body, strict=True):
            self.gyro.advance(dt, air_c=air_c, omega_in_dph=float(omega), up_body=up)

    def logger_readings(self) -> np.ndarray:
        """The logger's spot readings now, degC (callers hold `lock`; after `sync`). With no gyro the
        spots stand at the chamber air."""
        nodes = self.gyro.thermal_nodes() if self.gyro is not None else None
        if nodes is None:
            air_c = self.chamber.air_c if self.chamber is not None else 20.0
            nodes = np.array([air_c, air_c, air_c, 0.0, 0.0])
        return self.logger.read(self._t, nodes)

    def logger_input_c(self, spot: int, wired_as: int) -> float | None:
        """Spot `spot`'s reading (degC) on the logger input the bench config calls `wired_as`, for
        either logger kind's front end; None for an open circuit: no sensor at that spot, or
        `faults.logger_burnout` names the input (callers hold `lock`; after `sync`)."""
        if not 0 <= spot < len(self.logger.params.spots) or wired_as in self.faults.logger_burnout:
            return None
        return float(self.logger_readings()[spot])

    def snapshot(self) -> dict:
        """The whole physical state at the clock's now, as JSON values (generators included)."""
        with self.lock:
            self.sync()
            return {"t": self._t, **{name: getattr(self, name).snapshot()
                                     for name in _PARTS if getattr(self, name) is not None}}

    def demands(self) -> tuple:
        """What the instruments were told to do (set point, table demands, gyro power): a change
        is a command worth saving at once (see bench/engine/twin_state.py)."""
        demands: tuple = ()
        if self.chamber is not None:
            demands += (self.chamber.setpoint_c, self.chamber.ramp_c_per_min, self.chamber.running)
        if self.table is not None:
            for axis in (self.table.outer, self.table.inner):
                demands += (axis.mode, axis.position_demand_deg, axis.rate_demand_dps, axis.move_rate_dps)
            demands += (self.table.interlock_closed,)
        if self.gyro is not None:
            demands += (self.gyro.powered,)
        return demands

    def restore(self, state: dict) -> None:
        """Take back a snapshot: the physics stands at its time `t` (before the servers start).
        Raises ValueError when the state does not fit this world."""
        with self.lock:
            with _field("t"):
                t = float(state["t"])
            for name in _PARTS:
                if getattr(self, name) is not None:
                    with _field(name):
                        getattr(self, name).restore(state[name])
            self._t = t
            self._geometry_key = None

    def catch_up(self, until_s: float) -> None:
        """Run the physics on to `until_s` with nobody listening: what the gyro emits meanwhile is
        dropped, as frames on a bus no driver reads."""
        with self.lock:
            while until_s - self._t > 1e-6:
                self._advance_to(min(until_s, self._t + CATCH_UP_CHUNK_S))
                if self.gyro is not None:
                    self.gyro.take_samples()

    def _step(self, dt: float) -> tuple[float, float, tuple[float, float, float, float]]:
        """Chamber and table over dt; returns what the gyro sees over it: (dt, air degC, (outer deg,
        inner deg, mean outer rate deg/s, inner rate deg/s))."""
        if self.chamber is not None:
            self.chamber.alarm_code = self.faults.chamber_alarm_code
            self.chamber.advance(dt)
        air_c = self.chamber.air_c if self.chamber is not None else 20.0
        if self.table is None:
            return dt, air_c, (0.0, 0.0, 0.0, 0.0)
        outer_before, rate_before = self.table.positions()[0], self.table.rates()[0]
        self.table.interlock_fault = self.faults.table_interlock_open
        self.table.advance(dt)
        # the mean outer rate over the step: the gyro integrates the angle actually turned, counted
        # from what the mean of the rates says, so a spin of over half a turn per step keeps its turns
        (outer, inner), (outer_rate, inner_rate) = self.table.positions(), self.table.rates()
        expected_deg = 0.5 * (rate_before + outer_rate) * dt
        turned_deg = expected_deg + (outer - outer_before - expected_deg + 180.0) % 360.0 - 180.0
        return dt, air_c, (outer, inner, turned_deg / dt, inner_rate)

    def _gyro_geometry(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(true input rate deg/h, local vertical in the body) per sub-step for rows of (outer, inner,
        their rates): computed at once for the rows that differ from the one before (a spinning
        table), remembered while the table holds still, which is most of every run."""
        changed = np.ones(len(states), dtype=bool)
        changed[1:] = np.any(states[1:] != states[:-1], axis=1)
        changed[0] = self._geometry_key is None or tuple(states[0]) != self._geometry_key
        if changed.any():
            outer, inner, outer_rate, inner_rate = states[changed].T
            tilt, alignment = self.fixture_tilt_deg, self.alignment
            body = kinematics.body_to_enu(outer, inner, tilt, alignment)   # once for both (the cost)
            omega_new = (kinematics.earth_rate_on_axis(outer, inner, self.latitude_deg, tilt, alignment, body=body)
                         + kinematics.table_rate_on_axis(outer, inner, outer_rate, inner_rate, tilt))
            up_new = kinematics.up_in_body(outer, inner, tilt, alignment, body=body)
        else:
            omega_new, up_new = np.zeros(0), np.zeros((0, 3))
        # each sub-step takes the latest computed row at or before it (row -1: the remembered one)
        latest = np.cumsum(changed) - 1
        omega = np.concatenate(([self._geometry[0]], omega_new))[latest + 1]
        up = np.concatenate((np.asarray(self._geometry[1], float).reshape(1, 3), up_new))[latest + 1]
        self._geometry_key = tuple(states[-1])
        self._geometry = float(omega[-1]), up[-1]
        return omega, up


@contextmanager
def _field(name: str):
    """A state that does not fit this world names the field it failed in."""
    try:
        yield
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"field {name!r}: {type(exc).__name__}: {exc}") from None
