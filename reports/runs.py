"""A run folder as the report sees it: identity, files with their hashes, data, test dates, progress.

Everything recorded comes from one pass over the recording (compensation.recording_blocks: the
canonical frame by row blocks, with the MCAP metadata records and the chamber air profile in its
attrs), so a long run is analysed without being held; what needs every row at once (a judged run's
measurands, a data sheet's characterization) takes the whole frame, made once from those blocks.
The test dates, how the run ended and the steps it was planned to do come from the journal, which a
cut or corrupt recording leaves intact.
A recording cut by a crash still reports: the loader reads it up to its last whole chunk, and the
coverage check (reports/coverage.py) holds what was loaded against the journal's plan.
"""

import functools
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml
from mcap.exceptions import McapError
from pydantic import BaseModel, ConfigDict, Field, ValidationError

import compensation as comp
from compensation.load import ChamberProfile, recording_of, sha256
from compensation.measurands import SetupUncertainty
from compensation.recording_blocks import RecordingBlocks
from compensation.run_folder import CONFIG_COPY, JOURNAL, PROCEDURE_COPY, read_journal, recording_files
from compensation.schema import META_BENCH, META_PROCEDURE
from compensation.streamed_inputs import FrameBlocks
from compensation.thermal_images import THERMAL_IMAGES, ImageError, ThermalImage, read_images


class RunFolderError(ValueError):
    """A run folder the report cannot use (message names the folder and what is wrong)."""


@dataclass(frozen=True)
class TracedFile:
    role: str      # recording, procedure, bench config, journal, calibration, unit types
    path: Path
    sha256: str


class PlannedStep(BaseModel):
    """One step of the journal's plan (the runner's run_start record)."""
    model_config = ConfigDict(frozen=True)

    index: int = Field(ge=0)
    kind: str
    segment: str = ""
    dwell_s: float | None = Field(None, ge=0, allow_inf_nan=False)   # good bench s planned; None: bench decides

    def describe(self) -> str:
        """`11 record [plateau_+50]`: numbered from 1, as the runner's log numbers steps."""
        return f"{self.index + 1} {self.kind}" + (f" [{self.segment}]" if self.segment else "")


@dataclass(frozen=True)
class Progress:
    """How far the run got, from its journal (what was planned, done, and how it ended)."""
    journal: bool                          # the folder has a journal at all
    steps: int | None                      # steps the procedure compiled to (run_start), None if not recorded
    plan: tuple[PlannedStep, ...] | None   # None: a journal from before the runner recorded its plan
    done: frozenset[int]                   # indexes of the steps journalled done, over every resume
    status: str                            # the last run_end's status ("completed", "aborted", ...); "" if none
    message: str                           # and its message


@dataclass(frozen=True, eq=False)
class Run:
    folder: Path
    acceptance: tuple[str, ...]           # scopes the procedure declares: sweep, orientation
    files: tuple[TracedFile, ...]
    blocks: RecordingBlocks | FrameBlocks  # the canonical frame's rows by blocks, metadata and chamber in attrs
    started_s: float                      # bench time of the first and last journal records, s since epoch
    ended_s: float
    notes: tuple[str, ...]                # loader warnings (gaps, lost frames, truncated file)
    duration_scale: float                 # record/soak-hold durations run x this; 1.0 = the procedure as written
    progress: Progress
    setup: SetupUncertainty               # standard uncertainties of the setup, for the acceptance budgets
    setup_recorded: tuple[str, ...]       # the fields of `setup` the recording states (the rest: defaults)
    images: tuple[ThermalImage, ...] = ()  # thermal camera images attached to the run (bench attach)
    characterization: tuple[str, ...] = ()  # data-sheet tags the procedure declares: scale_factor, noise, ...

    @property
    def name(self) -> str:
        return self.folder.name

    @functools.cached_property
    def frame(self) -> pd.DataFrame:
        """The whole canonical frame (as compensation.load gives it), made on first use and kept."""
        return self.blocks.frame()

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """MCAP metadata records (the first recording's, where segments repeat them)."""
        return self.blocks.attrs["metadata"]

    @property
    def recordings(self) -> frozenset[str]:
        """SHA-256 of every recording segment the frame was loaded from."""
        return frozenset(source["sha256"] for source in self.blocks.attrs["sources"])

    @property
    def chamber(self) -> ChamberProfile:
        return self.blocks.attrs["chamber"]

    @property
    def segment_labels(self) -> dict[int, str]:
        """Segment number -> label (a segment split by a resume has one number per piece)."""
        return {int(k): str(v) for k, v in self.blocks.attrs.get("segment_labels", {}).items()}

    @property
    def procedure(self) -> dict[str, str]:
        return self.metadata.get(META_PROCEDURE, {})


def read_run(folder: Path) -> Run:
    """Everything the report needs from one run folder."""
    folder = Path(folder)
    if not (folder.is_dir() and recording_files(folder)):
        raise RunFolderError(f"{folder}: not a run folder (no recording.mcap)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", comp.LoadWarning)
        try:
            recording, name = recording_of(folder)
            blocks = RecordingBlocks(recording, name=name)
        except comp.LoadError as e:
            raise RunFolderError(str(e)) from None
    attrs = blocks.attrs
    files = [TracedFile("recording", Path(s["path"]), s["sha256"]) for s in attrs["sources"]]
    files += [TracedFile(role, folder / name, sha256(folder / name))
              for role, name in (("procedure", PROCEDURE_COPY), ("bench config", CONFIG_COPY),
                                 ("journal", JOURNAL), ("thermal images", THERMAL_IMAGES)) if (folder / name).exists()]
    try:
        images = read_images(folder)
    except (ImageError, OSError, McapError) as e:
        raise RunFolderError(f"{folder / THERMAL_IMAGES}: cannot be read: {e}") from None
    records = read_journal(folder / JOURNAL) if (folder / JOURNAL).exists() else []
    started, ended = _journal_span(records)
    try:
        setup, recorded = SetupUncertainty.from_bench_metadata(attrs["metadata"].get(META_BENCH, {}))
    except ValueError as e:
        raise RunFolderError(f"{folder}: metadata record bench: {e}") from None
    metadata = attrs["metadata"]
    return Run(folder=folder, acceptance=_declared(folder, metadata, "acceptance"),
               characterization=_declared(folder, metadata, "characterization"), files=tuple(files),
               blocks=blocks, started_s=started, ended_s=ended, duration_scale=_duration_scale(folder, metadata),
               progress=_progress(folder / JOURNAL, records), setup=setup, setup_recorded=recorded, images=images,
               notes=tuple(str(w.message) for w in caught if issubclass(w.category, comp.LoadWarning)))


def _declared(folder: Path, metadata: dict, key: str) -> tuple[str, ...]:
    """A list the procedure header declares (`acceptance` scopes, `characterization` tags), from the
    recording's procedure record, else from the procedure copy in the folder."""
    declared = metadata.get(META_PROCEDURE, {}).get(key)
    if declared is None and (folder / PROCEDURE_COPY).exists():
        header = (yaml.safe_load((folder / PROCEDURE_COPY).read_text()) or {}).get("procedure", {})
        declared = ",".join(header.get(key, []))
    return tuple(s.strip() for s in (declared or "").split(",") if s.strip())


def _duration_scale(folder: Path, metadata: dict) -> float:
    """The runner's duration scale from the `bench` record; recordings made before it was recorded ran 1.0."""
    text = metadata.get(META_BENCH, {}).get("duration_scale", "1.0")
    try:
        scale = float(text)
    except ValueError:
        scale = math.nan
    if not (math.isfinite(scale) and scale > 0):
        raise RunFolderError(f"{folder}: metadata record bench: duration_scale {text!r} is not a positive number")
    return scale


def _progress(journal: Path, records: list[dict]) -> Progress:
    """The journal's plan, completed steps and last ending; a plan that does not parse is bad input."""
    start = next((r for r in records if r.get("event") == "run_start"), {})
    ends = [r for r in records if r.get("event") == "run_end"]
    plan = None if "plan" not in start else _plan(journal, start["plan"])
    steps = start.get("steps")
    done = frozenset(r["index"] for r in records if r.get("event") == "step_done" and isinstance(r.get("index"), int))
    return Progress(journal=bool(records), steps=steps if isinstance(steps, int) else None, plan=plan, done=done,
                    status=str(ends[-1].get("status", "")) if ends else "",
                    message=str(ends[-1].get("message", "")) if ends else "")


def _plan(journal: Path, entries: object) -> tuple[PlannedStep, ...]:
    if not isinstance(entries, list):
        raise RunFolderError(f"{journal}: run_start record: plan: expected a list of steps")
    plan = []
    for n, entry in enumerate(entries):
        try:
            plan.append(PlannedStep.model_validate(entry))
        except ValidationError as e:
            first = e.errors()[0]
            field = "".join(f".{x}" for x in first["loc"])
            raise RunFolderError(f"{journal}: run_start record: plan[{n}]{field}: {first['msg']}") from None
    return tuple(plan)


def _journal_span(records: list[dict]) -> tuple[float, float]:
    """Bench times of the first and last step records, s since epoch (NaN without a journal)."""
    stamps = [float(t) for t in (r.get("t") for r in records) if isinstance(t, (int, float)) and math.isfinite(t)]
    return (min(stamps), max(stamps)) if stamps else (math.nan, math.nan)
