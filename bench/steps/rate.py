"""`rate`: spin the table's outer axis at a constant rate (rate mode) and record while it holds.

The scale factor plateaus of IEEE Std 647: the sensitive axis stands on the outer axis (a move to
R0 first, ADR 0001), so the gyro sees the whole table rate. The spin-up lies inside the step's
segment (the analysis reads the plateau where the gyro output stands still); the read-backs
recorded while it settles and at its end give the rate the table turned at. The table keeps
turning at the end: the next rate or move step takes it from there, so no spin-down is recorded
as if it were the plateau.
"""

from typing import Literal

from pydantic import Field

from bench.engine.context import StepFailed
from bench.steps.base import MAX_STEP_MIN, StepKind, StepParams
from drivers.table_dialect import Axis, AxisMode

LATE_READ_BACKS = 3   # unsteady read-backs past the timeout before the step fails


class RateParams(StepParams):
    """Turn the outer axis at dps deg/s (signed) and record for duration_min once it is steady."""
    axis: Literal["outer"] = "outer"   # the inner axis is never seen by the sensitive axis (ADR 0001)
    dps: float
    duration_min: float = Field(gt=0, le=MAX_STEP_MIN)


def rate_problems(dps: float, config) -> list[str]:
    """Why a rate demand is beyond the bench limit (empty: fine)."""
    limit = config.table.max_rate_dps
    return [] if abs(dps) <= limit else [f"rate {dps} deg/s beyond the bench limit +-{limit} deg/s "
                                         "(table.max_rate_dps)"]


class Rate(StepKind):
    name = "rate"
    params = RateParams

    def limit_problems(self, p: dict, config) -> list[tuple[str, str]]:
        return [("dps", msg) for msg in rate_problems(p["dps"], config)]

    def estimate_s(self, p: dict, plan, config) -> float:
        change_s = abs(p["dps"] - plan.outer_rate_dps) / config.table.max_accel_dps2
        plan.outer_rate_dps = p["dps"]
        return change_s + config.table.settle_s + self.dwell_s(p, plan.duration_scale)

    def dwell_s(self, p: dict, duration_scale: float) -> float:
        return p["duration_min"] * 60 * duration_scale

    def run(self, ctx, p: dict) -> None:
        table, settings = ctx.session.table, ctx.config.table
        if not table.interlock_closed():
            table.close_interlock()
        change_s = abs(p["dps"] - table.read_rate(Axis.OUTER)) / settings.max_accel_dps2
        table.set_mode(Axis.OUTER, AxisMode.RATE)
        table.command_rate(Axis.OUTER, p["dps"])
        ctx.live.orientation = f"spinning {p['dps']:+g} deg/s"
        _until_steady(ctx, p["dps"], settings, settings.move_timeout_s + change_s)
        ctx.event("rate_steady", label=p["label"], detail=f"outer_rate_dps={p['dps']:g}")
        ctx.dwell(self.dwell_s(p, ctx.duration_scale))
        ctx.acquisition.poll_table()   # the read-back at the plateau's end closes the steady span


def _until_steady(ctx, dps: float, settings, timeout_s: float) -> None:
    """Poll (and record) the read-back until the outer rate has held within the bench's rate
    tolerance of `dps` for settle_s; StepFailed once LATE_READ_BACKS read-backs after timeout_s
    (bench s, holds not counted) show it unsteady: at 2000x one read-back can take 80 bench s."""
    start, steady_since, late = ctx.now(), None, 0
    while True:
        held_s = ctx.checkpoint()
        if held_s > 0:   # a hold: the timeout starts again and the rate must prove steady anew
            start, steady_since = start + held_s, None
        ctx.acquisition.poll_table()
        now, reading = ctx.now(), ctx.live.table
        if abs(reading.outer_rate_dps - dps) <= settings.rate_tolerance_dps:
            steady_since = now if steady_since is None else steady_since
            if now - steady_since >= settings.settle_s:
                return
        else:
            steady_since = None
            late += now - start > timeout_s
        if late >= LATE_READ_BACKS:
            raise StepFailed(f"outer axis not steady at {dps:g} deg/s after {now - start:.0f} s; "
                             f"reads {reading.outer_rate_dps:.4f} deg/s")
        ctx.clock.sleep(settings.poll_s)
