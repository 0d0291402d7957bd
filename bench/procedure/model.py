"""The procedure as data: its header and the flat, serializable list of compiled steps.

A procedure is data, not code (Bluesky's lesson): `bench validate` shows every step, checks every
limit and estimates the duration before hours of chamber time are committed, and the runner's
journal can name the position in it by a single index.
"""

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class Header(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    version: str
    description: str = ""
    unit_type: str = "RL-16"
    acceptance: list[Literal["sweep", "orientation", "warmup"]] = Field(
        default_factory=list,
        description="which acceptance limits of the unit type apply to this procedure's data")
    characterization: list[Literal["scale_factor", "noise", "bias_temperature", "warmup", "repeatability",
                                   "thermal_model"]] = Field(
        default_factory=list,
        description="which data-sheet parameters (IEEE Std 647) this procedure's data measures")


class ProcedureFile(BaseModel):
    """The file as written: the header and the step list (step bodies are checked per kind)."""
    model_config = ConfigDict(extra="forbid")
    procedure: Header
    steps: list[dict[str, Any]] = Field(min_length=1)


@dataclass(frozen=True)
class Step:
    """One compiled step: what the runner executes and the journal names by `index`."""
    index: int
    kind: str
    params: dict
    segment: str
    label: str
    loop: dict = field(default_factory=dict)   # loop variable -> value, for the log
    line: int | str = "?"                       # where it stands in the file

    def to_dict(self) -> dict:
        return asdict(self)

    def describe(self) -> str:
        shown = {k: v for k, v in self.params.items() if v is not None and k not in ("segment", "label")}
        text = " ".join(f"{k}={v}" for k, v in shown.items())
        tag = f" [{self.segment}]" if self.segment else ""
        return f"{self.kind} {text}{tag}".strip()


@dataclass(frozen=True)
class Procedure:
    header: Header
    steps: tuple[Step, ...]
    path: Path
    sha256: str

    def to_json(self) -> str:
        return json.dumps({"procedure": self.header.model_dump(),
                           "steps": [s.to_dict() for s in self.steps]}, indent=1)
