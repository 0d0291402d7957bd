"""The step kinds a procedure can use: one module per kind, listed once here.

Each kind (a `StepKind`) holds everything about itself: parameters with their limits, limit check,
duration estimate, execution, and what resume restores. `loop` is not a kind: the compiler unrolls it.
"""

from bench.steps.base import PlanState, StepKind, StepParams
from bench.steps.dwell import Record, Wait
from bench.steps.move import Move
from bench.steps.power_gyro import PowerGyro
from bench.steps.prompt import Prompt
from bench.steps.rate import Rate
from bench.steps.set_temperature import SetTemperature
from bench.steps.soak import Soak

KINDS: dict[str, StepKind] = {kind.name: kind() for kind in (
    PowerGyro, SetTemperature, Soak, Move, Rate, Record, Wait, Prompt,
)}

__all__ = ["KINDS", "PlanState", "StepKind", "StepParams"]
