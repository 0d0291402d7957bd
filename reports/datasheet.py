"""The report's data sheet (IEEE Std 647): every parameter the unit's runs characterize, each with
its expanded uncertainty, the unit type's limit where it specifies one, and its conformity to that
limit by the spec's decision rule.

The data sheet characterizes the unit; the acceptance verdict stays the spec's requirements alone,
so a new characterization can never move a verdict without a new spec version. A characterization
that cannot give its parameters from the runs at hand says why in a note instead.
"""

import math
from dataclasses import dataclass

from compensation.characterize import characterize_each
from compensation.datasheet import CharacterizedRun, Parameter
from reports.runs import Run
from reports.unit_types import DataSheetLimit, UnitType
from reports.verdict import UNIT_ORDER, Verdict, judge

NOT_SPECIFIED = "reported, not specified"


@dataclass(frozen=True)
class DataSheetRow:
    parameter: Parameter
    limit: DataSheetLimit | None
    conformity: Verdict | None        # None: the unit type specifies no limit for it

    @property
    def conformity_text(self) -> str:
        return NOT_SPECIFIED if self.conformity is None else str(self.conformity)

    def as_dict(self) -> dict:
        """The row as the report's summary and `bench datasheet --json` write it."""
        return {**self.parameter.as_dict(), "limit": self.limit.describe() if self.limit else None,
                "conformity": self.conformity_text}


@dataclass(frozen=True)
class DataSheet:
    rows: tuple[DataSheetRow, ...]
    notes: tuple[str, ...]            # characterizations that could not give their parameters, and why


def data_sheet(runs: list[Run], spec: UnitType) -> DataSheet:
    """The unit's data sheet from every run whose procedure declares a characterization."""
    tagged = [(CharacterizedRun(r.name, r.procedure.get("name", "?"), r.frame), r.characterization)
              for r in runs if r.characterization]
    parameters, notes = characterize_each(tagged)
    rows = tuple(DataSheetRow(p, spec.datasheet.get(p.key), conformity(p, spec.datasheet.get(p.key),
                                                                        spec.decision_rule.rule))
                 for p in parameters)
    return DataSheet(rows, tuple(notes))


def conformity(p: Parameter, limit: DataSheetLimit | None, rule: str) -> Verdict | None:
    """The parameter against its limit under the decision rule; the worst side of a range decides."""
    if limit is None:
        return None
    if p.upper_bound:   # the bound shows value <= bound: it conforms to an upper limit it is below, no more
        upper = limit.max_abs if limit.max_abs is not None else limit.max
        return Verdict.PASS if upper is not None and limit.min is None and p.value <= upper else Verdict.INCOMPLETE
    if limit.max_abs is not None:
        return judge(abs(p.value), p.u_k2, limit.max_abs, rule)
    sides = []
    if limit.max is not None:
        sides.append(judge(p.value, p.u_k2, limit.max, rule))
    if limit.min is not None:   # value >= min is -value <= -min
        sides.append(judge(-p.value, p.u_k2, -limit.min, rule))
    return next((v for v in UNIT_ORDER if v in sides), Verdict.PASS)



def value_text(p: Parameter) -> str:
    """The value to the decimal place of its U's second significant digit (GUM 7.2.6), an upper
    bound as `< bound`."""
    if p.upper_bound:
        return f"< {p.value:.3g}"
    if not (math.isfinite(p.u_k2) and p.u_k2 > 0):
        return f"{p.value:.6g}"
    decimals = min(12, max(0, 1 - math.floor(math.log10(p.u_k2))))
    return f"{p.value:.{decimals}f}"


def u_text(p: Parameter) -> str:
    if p.upper_bound:
        return "upper bound"
    return "n/a" if math.isnan(p.u_k2) else f"{p.u_k2:.2g}"
