"""`move`: drive the table to a named orientation of the bench config, or to explicit angles."""

from pydantic import Field, model_validator

from bench.config import UnknownOrientation
from bench.engine.context import StepFailed
from bench.engine.holds import HoldKind
from bench.steps.base import StepKind, StepParams
from drivers.errors import InstrumentError

SETTLE_S = 10.0   # bench s of in-position settling per move (for the estimate)
MIN_RATE_DPS = 0.001   # deg/s: half a turn would take 50 h; slower is a typo (1e-320 overflows the estimate)


class MoveParams(StepParams):
    """Move the table to a named orientation of the bench config, or to explicit angles."""
    orientation: str | None = None
    outer_deg: float | None = None
    inner_deg: float | None = None
    rate_dps: float | None = Field(None, ge=MIN_RATE_DPS)

    @model_validator(mode="after")
    def _one_target(self) -> "MoveParams":
        if (self.orientation is None) == (self.outer_deg is None):
            raise ValueError("give either orientation or outer_deg/inner_deg")
        return self


def target(p: dict, config) -> tuple[str, float, float]:
    """(orientation name, outer deg, inner deg) of a move step; raises UnknownOrientation."""
    if p["orientation"] is not None:
        outer, inner = config.orientation_angles(p["orientation"])
        return p["orientation"], outer, inner
    outer, inner = p["outer_deg"], p["inner_deg"] or 0.0
    return f"outer {outer:g} inner {inner:g}", outer, inner


def rearm_table(ctx) -> None:
    """During a table interlock hold: the controller latches the interlock open after a trip, so
    the hold could never clear by itself. Close it once the circuit allows (the move step closes it
    the same way) and drive the table back to where the last move left it; while the circuit is
    still open the controller refuses and the hold goes on."""
    table = ctx.session.table
    try:
        table.close_interlock()
    except InstrumentError:
        pass   # refused while the circuit is open, or the trip's queued error: look at the state
    if not table.interlock_closed():
        return
    if "move" in ctx.state:
        _, outer, inner = target(ctx.state["move"], ctx.config)
        ctx.live.table = table.move_to(outer, inner, rate_dps=ctx.state["move"]["rate_dps"])
    else:
        ctx.live.table = table.read_state()


class Move(StepKind):
    name = "move"
    params = MoveParams
    restore_rank = 2   # after power and set point: the table goes back where the last move left it
    rearm = {HoldKind.TABLE_INTERLOCK: rearm_table}

    def limit_problems(self, p: dict, config) -> list[tuple[str, str]]:
        try:
            _, outer, inner = target(p, config)
        except UnknownOrientation as exc:
            return [("orientation", str(exc))]
        fields = ("orientation", "orientation") if p["orientation"] is not None else ("outer_deg", "inner_deg")
        return [(field, msg)
                for field, axis, deg, rate in ((fields[0], "outer", outer, p["rate_dps"]),
                                               (fields[1], "inner", inner, None))
                for msg in config.table.position_problems(axis, deg, rate)]

    def estimate_s(self, p: dict, plan, config) -> float:
        _, outer, inner = target(p, config)
        travel = max(abs(outer - plan.angles[0]) % 360, abs(inner - plan.angles[1]))
        plan.angles = (outer, inner)
        plan.outer_rate_dps = 0.0
        return min(travel, 360 - travel) / (p["rate_dps"] or config.table.max_rate_dps) + SETTLE_S

    def run(self, ctx, p: dict) -> None:
        try:
            name, outer, inner = target(p, ctx.config)
        except UnknownOrientation as exc:
            raise StepFailed(f"orientation {exc}") from None
        table = ctx.session.table
        if not table.interlock_closed():
            table.close_interlock()
        # A table already there does not move (a resume restoring the last move): no span of data
        # is marked as moving, which would cut the data the fit and the drift metric read.
        if not table.in_position(table.read_state(), outer, inner):
            ctx.live.orientation = "moving"
            ctx.event("move_start", label=name, detail=f"outer_deg={outer:g} inner_deg={inner:g}")
        table.move_to(outer, inner, rate_dps=p["rate_dps"], stop_if=ctx.signals.abort.is_set)
        ctx.checkpoint()   # an abort stopped the table mid-move: end here, before claiming the orientation
        ctx.live.orientation = name
        ctx.acquisition.poll_table()   # the read-back at arrival, so Omega_0 switches exactly here
        ctx.state["move"] = dict(p)
        ctx.holds[HoldKind.TABLE_INTERLOCK].armed = True
        ctx.event("orientation", label=name, detail=f"outer_deg={outer:g} inner_deg={inner:g}")
