"""The unit's data sheet (IEEE Std 647): each characterized parameter with its expanded
uncertainty, how it was measured and from which runs.

Every analysis that characterizes the unit (scale factor, noise model, bias parameters, thermal
model) returns `Parameter`s; the report prints them as one table and the results history keeps
them night by night, so a key, once shipped, names the same quantity in the same unit forever.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import pandas as pd


class CharacterizationError(ValueError):
    """The runs cannot give a characterization's parameters; the message names the run and what is
    missing (a data sheet never shows a made-up number). Here, beside the contract, so an analysis
    module can raise it without importing the registry that imports it."""


@dataclass(frozen=True)
class Parameter:
    key: str                 # stable id: unit_types.yaml limits and the history refer to it
    name: str                # as printed: "scale factor temperature coefficient"
    value: float
    unit: str                # "arcsec/pulse", "ppm/degC", "deg/h", "s", ...
    u_k2: float              # expanded uncertainty U (k = 2), same unit; nan: not evaluated
    method: str              # one line: what was computed from what, the standard's clause if any
    procedure: str           # procedure name(s) whose data it came from
    runs: tuple[str, ...]    # run folder names
    upper_bound: bool = False  # the data bound the parameter but did not resolve it: value is the bound

    def as_dict(self) -> dict:
        d = asdict(self)
        d["runs"] = list(self.runs)
        d["u_k2"] = None if math.isnan(self.u_k2) else self.u_k2
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Parameter":
        u = d.get("u_k2")
        return cls(**{**d, "u_k2": math.nan if u is None else float(u), "runs": tuple(d["runs"]),
                      "upper_bound": bool(d.get("upper_bound", False))})


@dataclass(frozen=True)
class CharacterizedRun:
    """What a characterization reads of one run: its name and canonical frame (compensation.load,
    metadata and chamber in attrs)."""
    name: str
    procedure: str
    frame: pd.DataFrame


# One characterization: the runs whose procedure declares its tag -> the parameters they measure.
Characterization = Callable[[Sequence[CharacterizedRun]], list[Parameter]]
