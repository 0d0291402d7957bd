"""The nightly job's configuration (config/nightly.yaml): what to run, how to fit, where results go."""

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from bench import station
from bench.nightly import history as H
from bench.yamlfile import YamlDoc


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FitSettings(_Section):
    model: Literal["1", "3", "4"] = "4"
    omega0: Literal["given", "segment"] = Field("given", description="Omega_0 from table angles, or a mean per segment")
    lowpass_cutoff_period_s: float = Field(1800.0, gt=0, description="low-pass of residuals and temperatures, s")


class HistorySettings(_Section):
    database: str = Field("../nightly/history.sqlite", description="SQLite file, relative to this file")
    coefficient_rel: float = Field(0.2, gt=0, description="flag a coefficient that moved by this fraction")
    coefficient_sigma: float = Field(3.0, ge=0, description="... and by more than this many standard errors")
    drift_dph: float = Field(0.01, gt=0, description="flag a drift that moved by this much, deg/h")

    def thresholds(self) -> H.Thresholds:
        return H.Thresholds(self.coefficient_rel, self.coefficient_sigma, self.drift_dph)


class NightlyConfig(_Section):
    bench_config: str = Field("bench.yaml", description="bench config, relative to this file")
    unit: str | None = Field(None, description="serial of the mounted unit; empty: the serial the gyro reports")
    calibration: list[str] = Field(["../procedures/nightly_calibration.yaml"], min_length=1,
                                   description="procedures run first and fitted together, relative to this file")
    verification: list[str] = Field(
        ["../procedures/short_sweep.yaml", "../procedures/orientation_4x4.yaml"],
        description="procedures run after the fit, each from its own switch-on: the unit is judged on "
                    "these only (never on fitted data); empty: the report is INCOMPLETE")
    characterization: list[str] = Field(
        [], description="procedures run last, each from its own switch-on, for the report's data sheet (scale "
                        "factor, turn-on repeatability, ...): never fitted, judged only where they declare an "
                        "acceptance scope")

    @property
    def procedures(self) -> list[str]:
        """Every procedure of the night, in the order they run."""
        return self.calibration + self.verification + self.characterization
    speed: float | None = Field(None, gt=0, description="clock acceleration override (simulated bench only)")
    duration_scale: float = Field(1.0, gt=0, description="scale record/soak-hold durations (tests, dry runs)")
    results_dir: str = Field("../nightly", description="status file, summary, nights and calibrations")
    runs_dir: str | None = Field(None, description="run folders; empty: the bench config's runs_dir")
    operator: str = "nightly job (unattended)"
    live_port: int | None = Field(None, ge=0, le=65535, description="stream each run for Foxglove / Lichtblick "
                                                                    "on ws://127.0.0.1:PORT; empty: no stream")
    fit: FitSettings = FitSettings()
    history: HistorySettings = HistorySettings()


@dataclass(frozen=True)
class LoadedNightly:
    path: Path
    config: NightlyConfig
    shipped: bool = False   # the shipped default: no station folder to keep results and history in

    def resolve(self, relative: str) -> Path:
        return (self.path.parent / relative).resolve()

    @property
    def results_dir(self) -> Path:
        return self._stored(self.config.results_dir)

    @property
    def database(self) -> Path:
        return self._stored(self.config.history.database)

    def _stored(self, relative: str) -> Path:
        if self.shipped:
            raise station.no_station("the nightly results and history")
        return self.resolve(relative)


def load_nightly_config(path: Path | str | None = None) -> LoadedNightly:
    """Read and validate a nightly config (None: the station's, bench/station.py)."""
    found = station.find_config("nightly.yaml", path)
    doc = YamlDoc(found.path)
    return LoadedNightly(found.path.resolve(), doc.validate(NightlyConfig, doc.data or {}), found.shipped)
