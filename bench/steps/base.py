"""What every step kind declares: its parameters, limit check, duration estimate, run, and resume.

Adding a step kind is one module here plus its line in the registry (`bench/steps/__init__.py`):
the compiler, `bench validate`, the runner and resume all read the kind from there.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:
    from bench.config import BenchConfig
    from bench.engine.context import RunContext
    from bench.procedure.model import Step


MAX_STEP_MIN = 7 * 24 * 60   # bench min: a step longer than a week is a typo (the nightly's longest is 4 h)
MAX_NAME_CHARS = 200         # a label or segment name; loops copy it into every step they unroll


class StepParams(BaseModel):
    """Fields every step takes; each kind adds its own (validated when the procedure compiles).
    Strict: `true` is not a number and "20" not a temperature; inf and nan are no durations."""
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)
    segment: str = Field("", max_length=MAX_NAME_CHARS,
                         description="tag this step's span as a named segment of the recording")
    label: str = Field("", max_length=MAX_NAME_CHARS, description="what the progress display and log call this step")


@dataclass
class PlanState:
    """Where the bench is expected to be while a procedure is planned (bench s, degC, deg)."""
    now_s: float = 0.0
    air_c: float = 20.0
    ramp_end_s: float = 0.0
    angles: tuple[float, float] = (0.0, 0.0)
    outer_rate_dps: float = 0.0   # deg/s, a rate step's spin (a move leaves it for the estimate)
    duration_scale: float = 1.0


class StepKind:
    """One kind of procedure step. Subclasses set `name` and `params` and override what applies."""
    name: ClassVar[str]
    params: ClassVar[type[StepParams]]
    # Redone on resume, lowest first, from the last completed step of the kind (None: never).
    restore_rank: ClassVar[int | None] = None
    # Hold name -> action run every tick of that hold to help it clear (e.g. re-close an interlock).
    rearm: ClassVar[dict[str, Callable[["RunContext"], None]]] = {}   # keyed by HoldKind

    def limit_problems(self, p: dict, config: "BenchConfig") -> list[tuple[str, str]]:
        """(field, what is wrong) for every value the bench cannot take; checked before anything runs."""
        return []

    def estimate_s(self, p: dict, plan: PlanState, config: "BenchConfig") -> float:
        """Expected bench seconds; may move `plan` on (a set point, a table position)."""
        return 0.0

    def dwell_s(self, p: dict, duration_scale: float) -> float | None:
        """Bench seconds of good data the step is planned to record (holds excluded), as the journal's
        plan states it for the report's coverage check; None where the bench decides (a soak)."""
        return None

    def run(self, ctx: "RunContext", p: dict) -> None:
        raise NotImplementedError(f"step kind {self.name} has no run()")

    def restore_needed(self, step: "Step", last: dict[str, "Step"]) -> bool:
        """Whether this kind's last completed step must be redone on resume, given the others'."""
        return True
