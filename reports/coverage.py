"""Does a run's data cover what its procedure and the unit type's spec require? Asked before a
requirement is judged on it: a sweep aborted half-way or a recording cut short must not PASS on
whatever data happens to exist.

Two independent witnesses: the journal (fsync'd after every step, so a cut or corrupt recording
leaves it whole) says what was planned and done; the loaded data says what can be judged. Whatever
the loader recovers from a damaged file is held against the plan, so lost data shows up as a
segment short of its planned duration or a temperature never reached.
"""

import math
from dataclasses import dataclass

import numpy as np

from compensation.run_folder import JOURNAL
from reports.analysis import RunAnalysis
from reports.runs import PlannedStep, Run
from reports.unit_types import SENSOR_NAMES, Coverage

COMPLETED = "completed"   # the runner's RunStatus.COMPLETED, as the journal's run_end writes it
LISTED_STEPS = 12         # steps named one by one in a message; the rest are counted


@dataclass(frozen=True)
class Dwell:
    """A segment the procedure records (its record steps), planned against recorded."""
    segment: str
    steps: tuple[PlannedStep, ...]
    planned_s: float     # good bench s the steps were planned to record
    valid_s: float       # valid data (table still, no hold) loaded for the segment, s


@dataclass(frozen=True)
class Shortfall:
    """One thing the data lacks; `segment` is the segment it concerns, None for the whole run."""
    segment: str | None
    text: str


@dataclass(frozen=True, eq=False)
class RunCoverage:
    analysis: RunAnalysis
    dwells: tuple[Dwell, ...]   # empty when the journal has no plan

    @property
    def run(self) -> Run:
        return self.analysis.run

    def reached_c(self, sensor: str) -> tuple[float, float]:
        """Lowest and highest `sensor` temperature over the judged (valid) data, degC; NaN if none."""
        first_s, last_s = self.analysis.valid_span_s
        if not math.isfinite(first_s):
            return math.nan, math.nan
        if sensor != "chamber_air_c":
            return self.analysis.temperatures.reached_c[sensor]
        chamber = self.run.chamber
        values = chamber.air_c[(chamber.time_s >= first_s) & (chamber.time_s <= last_s)]
        values = values[np.isfinite(values)]
        return (float(values.min()), float(values.max())) if len(values) else (math.nan, math.nan)


def run_coverage(a: RunAnalysis) -> RunCoverage:
    """The run's planned dwells with the valid seconds loaded for each (segments matched by name:
    a segment split by a resume counts all its pieces)."""
    plan = a.run.progress.plan or ()
    by_segment: dict[str, list[PlannedStep]] = {}
    for step in plan:
        if step.segment and step.dwell_s is not None:
            by_segment.setdefault(step.segment, []).append(step)
    return RunCoverage(a, tuple(Dwell(segment, tuple(steps), sum(s.dwell_s for s in steps),
                                      a.valid_s_by_segment.get(segment, 0.0))
                                for segment, steps in by_segment.items()))


def shortfalls(c: RunCoverage, need: Coverage) -> list[Shortfall]:
    """Everything the run's data lacks against `need`, each naming the run and what is short."""
    run, progress = c.run.name, c.run.progress
    if not progress.journal:
        return [Shortfall(None, f"run {run}: no {JOURNAL}, so whether it completed cannot be established")]
    out = []
    if progress.status != COMPLETED:
        ending = (f"ends with run_end {progress.status!r}" + (f" ({progress.message})" if progress.message else "")
                  if progress.status else "has no run_end (the run was killed, or is still running)")
        out.append(Shortfall(None, f"run {run} did not complete: its journal {ending}"))
    if progress.steps is None:
        out.append(Shortfall(None, f"run {run}: its journal does not say how many steps the procedure has"))
    else:
        out += _steps_not_done(run, progress.steps, progress.done, {s.index: s for s in progress.plan or ()})
    if progress.plan is None:
        out.append(Shortfall(None, f"run {run}: its journal records no step plan (written before the runner "
                                   "recorded one), so its segments cannot be held against their planned durations"))
    for d in c.dwells:
        needed = need.needed_s(d.planned_s)
        if d.valid_s < needed:
            steps = ", ".join(str(s.index + 1) for s in d.steps)
            out.append(Shortfall(d.segment, f"run {run}: segment {d.segment} (step {steps}): {d.valid_s:.0f} s of "
                                            f"valid data, needs {needed:.0f} s ({need.min_valid_fraction * 100:g} % "
                                            f"of {d.planned_s:.0f} s planned)"))
    if need.temperature_c is not None:
        out += _temperatures(c, need)
    return out


def _steps_not_done(run: str, steps: int, done: frozenset[int], plan: dict[int, PlannedStep]) -> list[Shortfall]:
    missing = [i for i in range(steps) if i not in done]
    if not missing:
        return []
    named = [plan[i].describe() if i in plan else str(i + 1) for i in missing[:LISTED_STEPS]]
    more = f" and {len(missing) - LISTED_STEPS} more" if len(missing) > LISTED_STEPS else ""
    return [Shortfall(None, f"run {run}: {len(missing)} of {steps} steps not done: {', '.join(named)}{more}")]


def _temperatures(c: RunCoverage, need: Coverage) -> list[Shortfall]:
    low, high = need.temperature_c
    tol = need.temperature_tolerance_c
    lo, hi = c.reached_c(need.temperature_sensor)
    # NaN (no data) reaches nothing
    unreached = ([f"{low:+g} degC"] if not lo <= low + tol else []) + \
        ([f"{high:+g} degC"] if not hi >= high - tol else [])
    if not unreached:
        return []
    sensor = SENSOR_NAMES[need.temperature_sensor]
    seen = f"reached {lo:+.1f} to {hi:+.1f} degC" if math.isfinite(lo) else "has no values"
    return [Shortfall(None, f"run {c.run.name}: {sensor} {seen} in the judged data; {' and '.join(unreached)} "
                            f"not reached (within {tol:g} degC)")]
