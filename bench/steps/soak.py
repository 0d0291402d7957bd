"""`soak`: wait until the chamber (and, if asked, the gyro housing) is stable at the set point."""

from pydantic import Field, model_validator

from bench.engine.context import StepFailed
from bench.engine.holds import HoldKind
from bench.steps.base import MAX_STEP_MIN, StepKind, StepParams

AIR_LAG_S = 15 * 60   # bench s the air typically lags behind the end of a ramp (for the estimate)


HOUSING_RATE_WINDOW_S = 300.0   # bench s the housing's rate is read over: 0.01 degC resolution is 0.002 degC/min


class HousingRate:
    """The housing temperature's rate of change, degC/min, over the last HOUSING_RATE_WINDOW_S: from
    two consecutive readings a sensor of 0.01 degC resolution steps 0.6 degC/min, so a limit like
    0.01 degC/min would never pass. None until the window is covered."""

    def __init__(self) -> None:
        self._readings: list[tuple[float, float]] = []   # (bench s, degC), oldest first

    def add(self, t_s: float, housing_c: float | None) -> float | None:
        if housing_c is not None and (not self._readings or t_s > self._readings[-1][0]):
            self._readings.append((t_s, housing_c))
        while len(self._readings) > 1 and self._readings[1][0] <= self._readings[-1][0] - HOUSING_RATE_WINDOW_S:
            self._readings.pop(0)
        if not self._readings or self._readings[-1][0] - self._readings[0][0] < HOUSING_RATE_WINDOW_S:
            return None
        (t0, c0), (t1, c1) = self._readings[0], self._readings[-1]
        return abs(c1 - c0) / (t1 - t0) * 60.0


class SoakParams(StepParams):
    """Wait until the chamber air is within tolerance of its set point (and, if asked, the gyro housing
    changes slower than max_rate_c_per_min) for hold_min; fail after timeout_min."""
    tolerance_c: float = Field(0.5, gt=0)
    hold_min: float = Field(30.0, ge=0, le=MAX_STEP_MIN)
    timeout_min: float = Field(240.0, gt=0, le=MAX_STEP_MIN)
    housing_max_rate_c_per_min: float | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _hold_fits_in_the_timeout(self) -> "SoakParams":
        if self.hold_min >= self.timeout_min:
            raise ValueError(f"hold_min {self.hold_min:g} must be shorter than timeout_min {self.timeout_min:g}: "
                             "the soak could never finish")
        return self


class Soak(StepKind):
    name = "soak"
    params = SoakParams
    restore_rank = 3   # last on resume: the chamber must be stable again before data counts

    def estimate_s(self, p: dict, plan, config) -> float:
        return max(0.0, plan.ramp_end_s - plan.now_s) + AIR_LAG_S + p["hold_min"] * 60 * plan.duration_scale

    def run(self, ctx, p: dict) -> None:
        """Stable = air within tolerance (and housing changing slowly, if asked) for hold_min."""
        setpoint = ctx.state.get("setpoint", {}).get("setpoint_c")
        if setpoint is None:
            raise StepFailed("soak without a set point: put a set_temperature step before it")
        hold_s, timeout_s = p["hold_min"] * 60 * ctx.duration_scale, p["timeout_min"] * 60
        start = ctx.now()
        stable_since = None
        housing = HousingRate()
        while True:
            ctx.checkpoint()
            now, live = ctx.now(), ctx.live
            ok = live.chamber is not None and abs(live.chamber.air_c - setpoint) <= p["tolerance_c"]
            if p["housing_max_rate_c_per_min"]:
                rate = housing.add(now, live.temperatures.housing_c if live.temperatures is not None else None)
                ok = ok and rate is not None and rate <= p["housing_max_rate_c_per_min"]
            stable_since = (stable_since or now) if ok else None
            if stable_since is not None and now - stable_since >= hold_s:
                break
            if now - start > timeout_s:
                air = f"{live.chamber.air_c:.2f}" if live.chamber else "unknown"
                raise StepFailed(f"not stable within {p['timeout_min']} min: air {air} degC, "
                                 f"set point {setpoint} degC, tolerance {p['tolerance_c']} degC")
            ctx.tick()
        band = ctx.holds[HoldKind.CHAMBER_BAND]
        band.armed, band.setpoint_c = True, setpoint

    def restore_needed(self, step, last) -> bool:
        """Only the soak that followed the last set point: an earlier one soaked at another temperature."""
        set_point = last.get("set_temperature")
        return set_point is None or step.index > set_point.index
