"""Motion physics of the simulated two-axis table: plain numbers, no protocol.

Each axis follows the time-optimal trapezoid of a servo with a rate limit and an acceleration
limit: accelerate, cruise, brake so as to arrive exactly, never overshooting a target it can still
reach. `advance(dt)` integrates phase by phase in closed form, so one 0.5 s step lands on exactly
the state that a hundred small steps reach. The outer (azimuth) axis is continuous and reads in
[0, 360) deg; position demands on it take the shorter way round.
"""

import math
from dataclasses import dataclass

AXIS_MODES = ("off", "position", "rate")
_EPS_DEG = 1e-9   # deg: closer than this to the target counts as there
_EPS_DPS = 1e-9   # deg/s: slower than this counts as at rest
_EPS_S = 1e-9     # s: arriving this close to the step's end counts as arriving in it
_BRAKE_SLACK = 1e-6  # relative: a braking need this far above max accel still counts as "exact arrival"


class OutOfRange(ValueError):
    """A demand beyond the axis's travel, rate or acceleration limits."""


class NotAllowed(RuntimeError):
    """A demand the table refuses in its present state (interlock open)."""


@dataclass(frozen=True)
class AxisParams:
    max_rate_dps: float = 20.0     # deg/s, rate mode and position moves given a rate limit
    move_rate_dps: float | None = None  # deg/s, position moves given none (None: max_rate_dps)
    max_accel_dps2: float = 10.0   # deg/s^2
    continuous: bool = False       # slip rings: no travel limits, angle wraps to [0, 360)
    min_deg: float = -180.0        # deg, travel limit (ignored when continuous)
    max_deg: float = 180.0         # deg


def _wrap360(deg: float) -> float:
    wrapped = deg % 360.0
    return 0.0 if wrapped >= 360.0 else wrapped  # -1e-17 % 360 rounds to 360.0


def _wrap180(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def _phase(dist: float, speed: float, max_rate: float, accel: float) -> tuple[float, float, bool]:
    """The profile's current phase: (acceleration toward the target, duration s, ends at target)."""
    if speed < 0.0:  # moving away: turn round
        return accel, -speed / accel, False
    if speed * speed / (2.0 * accel) >= dist - _EPS_DEG:  # time to brake
        if dist > _EPS_DEG and speed * speed / (2.0 * dist) <= accel * (1.0 + _BRAKE_SLACK):
            return -speed * speed / (2.0 * dist), 2.0 * dist / speed, True  # lands exactly
        return -accel, speed / accel, False  # too fast to stop in time (demand changed late)
    if speed > max_rate + _EPS_DPS:
        return -accel, (speed - max_rate) / accel, False
    if speed < max_rate - _EPS_DPS:
        to_max_rate = (max_rate - speed) / accel
        peak = math.sqrt(accel * dist + speed * speed / 2.0)  # triangle profile: brake point
        return accel, min(to_max_rate, (peak - speed) / accel), False
    return 0.0, (dist - speed * speed / (2.0 * accel)) / speed, False  # cruise to the brake point


def approach(offset_deg: float, rate_dps: float, max_rate_dps: float, accel_dps2: float,
             dt_s: float) -> tuple[float, float]:
    """Drive `offset_deg` (position minus target) to 0 for dt_s: returns (offset, rate) after it."""
    dist_signed, rate, left = -offset_deg, rate_dps, dt_s
    while left > 0.0:
        if abs(dist_signed) <= _EPS_DEG and abs(rate) <= _EPS_DPS:
            return 0.0, 0.0
        toward = math.copysign(1.0, dist_signed if abs(dist_signed) > _EPS_DEG else -rate)
        dist, speed = toward * dist_signed, toward * rate
        acc, duration, arrives = _phase(dist, speed, max_rate_dps, accel_dps2)
        if arrives and duration <= left + _EPS_S:
            return 0.0, 0.0
        tau = min(duration, left)
        dist -= speed * tau + 0.5 * acc * tau * tau
        speed += acc * tau
        dist_signed, rate, left = toward * dist, toward * speed, left - tau
    return -dist_signed, rate


def toward_rate(rate_dps: float, demand_dps: float, accel_dps2: float,
                dt_s: float) -> tuple[float, float]:
    """Ramp the rate to `demand_dps` for dt_s: returns (angle travelled deg, rate after)."""
    change = demand_dps - rate_dps
    tau = min(abs(change) / accel_dps2, dt_s)
    acc = math.copysign(accel_dps2, change)
    travelled = rate_dps * tau + 0.5 * acc * tau * tau + demand_dps * (dt_s - tau)
    return travelled, demand_dps if tau < dt_s else rate_dps + acc * tau


class AxisMotion:
    """One servo axis: mode, demands and the state they drive."""

    def __init__(self, params: AxisParams):
        self.params = params
        self.position_deg = 0.0
        self.rate_dps = 0.0
        self.mode = "off"
        self.position_demand_deg = 0.0
        self.rate_demand_dps = 0.0
        self.move_rate_dps = self.default_move_rate_dps   # rate limit of the present position move, deg/s
        self.accel_dps2 = params.max_accel_dps2    # acceleration limit in use, deg/s^2

    @property
    def default_move_rate_dps(self) -> float:
        """deg/s: a rate table spins far faster than it should swing a unit between positions."""
        p = self.params
        return p.max_rate_dps if p.move_rate_dps is None else min(p.move_rate_dps, p.max_rate_dps)

    @property
    def in_motion(self) -> bool:
        return abs(self.rate_dps) > _EPS_DPS or (
            self.mode == "position" and abs(self._offset(self.position_demand_deg)) > _EPS_DEG)

    @property
    def at_limit(self) -> bool:
        """Rate mode drove a bounded axis onto its travel limit (the axis status error bit)."""
        return (self.mode == "rate" and self.rate_demand_dps != 0.0 and not self.in_motion
                and not self.params.continuous
                and self.position_deg in (self.params.min_deg, self.params.max_deg))

    def set_mode(self, mode: str) -> None:
        """Switch mode; a new position mode holds where the axis can stop, a new rate mode holds 0."""
        if mode not in AXIS_MODES:
            raise OutOfRange(f"unknown mode {mode!r}")
        if mode == "position" and self.mode != "position":
            self.position_demand_deg = self._place(self.position_deg + self._stopping_offset())
            self.move_rate_dps = self.default_move_rate_dps
        if mode == "rate" and self.mode != "rate":
            self.rate_demand_dps = 0.0
        self.mode = mode

    def command_position(self, deg: float, rate_dps: float | None = None) -> None:
        """Move to `deg` (position mode), at most at `rate_dps` (default: the axis's move rate)."""
        rate = self.default_move_rate_dps if rate_dps is None else rate_dps
        if not 0.0 < rate <= self.params.max_rate_dps:
            raise OutOfRange(f"move rate {rate} deg/s outside (0, {self.params.max_rate_dps}]")
        if not self.params.continuous and not self.params.min_deg <= deg <= self.params.max_deg:
            raise OutOfRange(f"position {deg} deg outside [{self.params.min_deg}, "
                             f"{self.params.max_deg}]")
        self.set_mode("position")
        self.position_demand_deg = self._place(deg)
        self.move_rate_dps = rate

    def command_rate(self, dps: float) -> None:
        """Turn at `dps` (rate mode); a bounded axis brakes to rest on its travel limit."""
        if abs(dps) > self.params.max_rate_dps:
            raise OutOfRange(f"rate {dps} deg/s beyond +-{self.params.max_rate_dps}")
        self.set_mode("rate")
        self.rate_demand_dps = dps

    def set_accel(self, dps2: float) -> None:
        if not 0.0 < dps2 <= self.params.max_accel_dps2:
            raise OutOfRange(f"acceleration {dps2} deg/s^2 outside (0, {self.params.max_accel_dps2}]")
        self.accel_dps2 = dps2

    def stop(self) -> None:
        """Decelerate to rest and hold there, keeping the mode."""
        if self.mode == "position":
            self.position_demand_deg = self._place(self.position_deg + self._stopping_offset())
        self.rate_demand_dps = 0.0

    def advance(self, dt_s: float) -> None:
        accel = self.accel_dps2
        if self.mode == "position":
            target = self.position_demand_deg
            offset, self.rate_dps = approach(self._offset(target), self.rate_dps,
                                             self.move_rate_dps, accel, dt_s)
            self.position_deg = self._place(target + offset)
        elif self.mode == "rate" and self.rate_demand_dps != 0.0 and not self.params.continuous:
            limit = self.params.max_deg if self.rate_demand_dps > 0 else self.params.min_deg
            offset, self.rate_dps = approach(self.position_deg - limit, self.rate_dps,
                                             abs(self.rate_demand_dps), accel, dt_s)
            self.position_deg = limit + offset
        else:
            demand = self.rate_demand_dps if self.mode == "rate" else 0.0
            travelled, self.rate_dps = toward_rate(self.rate_dps, demand, accel, dt_s)
            self.position_deg = self._place(self.position_deg + travelled)

    _STATE = ("position_deg", "rate_dps", "mode", "position_demand_deg", "rate_demand_dps",
              "move_rate_dps", "accel_dps2")

    def snapshot(self) -> dict:
        return {name: getattr(self, name) for name in self._STATE}

    def restore(self, state: dict) -> None:
        if state["mode"] not in AXIS_MODES:
            raise ValueError(f"unknown axis mode {state['mode']!r}")
        for name in self._STATE:
            setattr(self, name, state[name] if name == "mode" else float(state[name]))

    def _offset(self, target_deg: float) -> float:
        offset = self.position_deg - target_deg
        return _wrap180(offset) if self.params.continuous else offset

    def _stopping_offset(self) -> float:
        return self.rate_dps * abs(self.rate_dps) / (2.0 * self.accel_dps2)  # deg

    def _place(self, deg: float) -> float:
        return _wrap360(deg) if self.params.continuous else deg


class TableMotion:
    """The two-axis table: outer (azimuth, vertical axis) carrying inner (horizontal axis)."""

    def __init__(self, outer: AxisParams, inner: AxisParams):
        self.outer = AxisMotion(outer)
        self.inner = AxisMotion(inner)
        self.interlock_closed = False   # set by commands; powers up open (safe)
        self.interlock_fault = False    # set by the world from the fault plan
        self.interlock_trips = 0        # times a fault opened a closed interlock

    @property
    def interlock_reads_closed(self) -> bool:
        return self.interlock_closed and not self.interlock_fault

    def axis(self, number: int) -> AxisMotion:
        """Axis 1 = outer, 2 = inner (the controller's numbering)."""
        if number not in (1, 2):
            raise OutOfRange(f"no axis {number}")
        return self.outer if number == 1 else self.inner

    def drive(self, number: int) -> AxisMotion:
        """The axis, for a demand that moves it: refused while the interlock reads open."""
        axis = self.axis(number)
        if not self.interlock_reads_closed:
            raise NotAllowed("interlock open")
        return axis

    def close_interlock(self) -> None:
        if self.interlock_fault:
            raise NotAllowed("interlock circuit open")
        self.interlock_closed = True

    def advance(self, dt_s: float) -> None:
        if self.interlock_fault and self.interlock_closed:
            self.interlock_closed = False  # latched: closing again is the operator's decision
            self.interlock_trips += 1
        if not self.interlock_reads_closed:
            for axis in (self.outer, self.inner):
                axis.set_mode("off")       # amplifiers disabled: brake to rest
        self.outer.advance(dt_s)
        self.inner.advance(dt_s)

    def snapshot(self) -> dict:
        """Both axes and the interlock as plain values (see World.snapshot)."""
        return {"outer": self.outer.snapshot(), "inner": self.inner.snapshot(),
                "interlock_closed": self.interlock_closed, "interlock_trips": self.interlock_trips}

    def restore(self, state: dict) -> None:
        self.outer.restore(state["outer"])
        self.inner.restore(state["inner"])
        self.interlock_closed = bool(state["interlock_closed"])
        self.interlock_trips = int(state["interlock_trips"])

    def positions(self) -> tuple[float, float]:
        return self.outer.position_deg, self.inner.position_deg

    def rates(self) -> tuple[float, float]:
        return self.outer.rate_dps, self.inner.rate_dps
