"""The bench configuration: instruments, addresses, limits, site, holds, safe state.

Validated like QCoDeS's station YAML (pydantic models; `bench validate --config-schema` prints
the JSON Schema for editors). The same file shape drives the simulated bench and real instruments; only
the `simulator` section and the addresses differ. Any real instrument forces clock speed 1.
"""

import hashlib
import os
from pathlib import Path
from typing import Annotated
from urllib.parse import parse_qs, urlsplit

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator

from bench import station
from bench.yamlfile import InputError, YamlDoc
from compensation.earth import ORIENTATIONS_4X4
from drivers.chamber import ChamberSettings
from drivers.gyro import GyroSettings
from drivers.gyro_frames import SLOWEST_RATE_HZ, pulse_count_problem, sample_rate_problem, serial_problem
from drivers.logger import LoggerSettings
from drivers.logger_scpi import ScpiDaqSettings
from drivers.modbus_map import is_profile_path
from drivers.table import TableSettings
from reports.unit_types import DEFAULT_UNIT_TYPES, UnitTypeError, load_unit_types


class UnknownOrientation(ValueError):
    """A move names an orientation the bench config does not define."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Site(_Section):
    latitude_deg: float = Field(50.45, ge=-90, le=90, description="site latitude, deg (north +)")
    fixture_tilt_deg: float = Field(55.0, ge=0, le=90,
                                    description="sensitive axis tilt from the mount normal, deg")
    # Standard uncertainties (type B, from the lab's survey and alignment records) of what Omega_0 and
    # B_TC are computed from; every judged value's budget carries them (compensation/measurands.py).
    latitude_u_deg: float = Field(0.005, ge=0, description="standard uncertainty of the latitude, deg")
    fixture_tilt_u_deg: float = Field(0.02, ge=0, description="standard uncertainty of the fixture tilt, deg")
    table_azimuth_u_deg: float = Field(0.02, ge=0,
                                       description="standard uncertainty of the table zero's azimuth, deg")
    temperature_u_c: float = Field(0.1, ge=0, description="standard uncertainty of each gyro temperature sensor, degC")


class Simulator(_Section):
    """The digital twin, started in-process on loopback ports chosen by the OS."""
    world: str = Field("world_sim.yaml", description="world-model parameters, relative to this file")
    seed: int = 42
    gyro_serial: str = "RL16-0042"
    sample_rate_hz: float = Field(10.0, description="gyro samples per bench second")

    # The twin announces both in its identity frame: what the frame cannot carry would crash it mid-run.
    @field_validator("gyro_serial")
    @classmethod
    def _serial_fits_the_identity_frame(cls, value: str) -> str:
        if problem := serial_problem(value):
            raise ValueError(problem)
        return value

    @field_validator("sample_rate_hz")
    @classmethod
    def _rate_fits_the_identity_frame(cls, value: float) -> float:
        if problem := sample_rate_problem(value):
            raise ValueError(problem)
        return value


class Holds(_Section):
    chamber_band_c: float = Field(2.0, gt=0, description="after a soak, air must stay this close to the set point")
    settle_s: float = Field(120.0, ge=0, description="bench s a condition must stay good before resuming")
    disk_min_mb: float = Field(200.0, ge=0, description="free space under which recording holds")
    timeout_min: float = Field(60.0, gt=0, description="a hold longer than this (bench min) aborts the run")
    link_timeout_s: float = Field(
        120.0, gt=0, description="wall s an instrument link may stay down, the run holding, before the run ends "
                                 "as an instrument fault. Wall, not bench, time: it is how long the bench is "
                                 "left unsupervised (the chamber on its last set point, the table where it "
                                 "stopped) and how long a switch or gateway takes to come back, whatever "
                                 "the clock speed")


class SafeState(_Section):
    chamber_setpoint_c: float = Field(20.0, description="set point sent on abort or persistent fault")
    ramp_c_per_min: float = Field(1.0, gt=0)


class Store(_Section):
    """The lab's shared results store (docs/decisions/0018-outbox-sync.md). Credentials never live here:
    PostgreSQL's come from libpq (PGPASSWORD, or a PGPASSFILE / ~/.pgpass outside the repo), the object
    store's from boto3's chain (AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY, or a shared credentials file)."""
    url: str = Field(description="postgresql://USER@HOST[:PORT]/DATABASE, without a password")
    bucket: str = Field(description="S3 bucket of recordings, reports and calibrations (keyed by SHA-256)")
    endpoint: str | None = Field(None, description="S3-compatible endpoint URL (MinIO, Ceph); empty: AWS")
    region: str | None = Field(None, description="S3 region; empty: boto3's default")
    profile: str | None = Field(None, description="profile of the shared credentials file; empty: the default")

    @field_validator("url")
    @classmethod
    def _no_password_in_the_url(cls, value: str) -> str:
        if problem := store_url_problem(value):
            raise ValueError(problem)
        return value


def store_url_problem(url: str) -> str | None:
    """Why a store URL cannot be used, or None."""
    parts = urlsplit(url)
    if parts.scheme not in ("postgresql", "postgres"):
        return f"expected a postgresql:// URL, got {parts.scheme or 'no'} scheme"
    if parts.password or "password" in parse_qs(parts.query):
        return ("the URL carries a password: a bench config is copied into every run folder and read by "
                "everyone; give the password in PGPASSWORD or a PGPASSFILE (~/.pgpass) outside the "
                "repository, and the URL as postgresql://USER@HOST/DATABASE")
    return None


class Serve(_Section):
    """`bench serve`, the status page: who may act on the bench from it. The token is never written
    here (a bench config is copied into every run folder and read by everyone): it comes from an
    environment variable or from a file outside the repository."""
    token_env: str = Field("GYROBENCH_SERVE_TOKEN", min_length=1,
                           description="environment variable holding the operator token")
    token_file: str | None = Field(None, description="file holding the operator token (used when the variable "
                                                     "is unset), relative to this file; keep it outside the repo")
    port: int = Field(8750, ge=1, le=65535, description="TCP port of the status page")


class Alerts(_Section):
    """Where alerts go: apprise URLs (mailto://, msteams://, slack://, json://, ... see apprise's docs).
    A URL that carries a password or a webhook key goes in `urls_file`, outside the repository, not
    here: a bench config is copied into every run folder."""
    urls: list[str] = Field(default_factory=list, description="notification URLs without secrets")
    urls_file: str | None = Field(None, description="file of further URLs, one a line (# comments), relative to "
                                                    "this file; keep it outside the repo")
    hold_repeat_min: float = Field(30.0, gt=0, description="wall min before the same hold is told again")


LOGGER_KINDS = ("modbus", "scpi_daq")   # drivers.logger.LoggerSettings, drivers.logger_scpi.ScpiDaqSettings


def _logger_kind(value) -> str:
    """Which logger a `logger` section describes: its `kind`, else the Modbus module (the first kind,
    which configs written before there were two do not name)."""
    kind = value.get("kind", "modbus") if isinstance(value, dict) else getattr(value, "kind", "modbus")
    return str(kind)


LoggerSection = Annotated[Annotated[LoggerSettings, Tag("modbus")] | Annotated[ScpiDaqSettings, Tag("scpi_daq")],
                          Discriminator(_logger_kind, custom_error_type="logger_kind",
                                        custom_error_message=f"kind must be one of {', '.join(LOGGER_KINDS)}")]


class BenchConfig(_Section):
    station: str = "bench-1"
    speed: float = Field(1.0, gt=0, description="clock acceleration; forced to 1 with real instruments")
    site: Site = Site()
    simulator: Simulator | None = Field(None, description="present: run against the embedded digital twin")
    chamber: ChamberSettings = ChamberSettings()
    table: TableSettings = TableSettings()
    gyro: GyroSettings = GyroSettings()
    logger: LoggerSection | None = Field(
        None, description="a multi-channel temperature logger on the unit (channels named and placed); "
                          "empty: the bench has none")
    orientations: dict[str, tuple[float, float]] = Field(
        default_factory=lambda: dict(ORIENTATIONS_4X4),
        description="named table positions: name -> [outer_deg, inner_deg]")
    holds: Holds = Holds()
    safe_state: SafeState = SafeState()
    poll_interval_s: float = Field(1.0, gt=0, description="bench s between chamber/table polls")
    runs_dir: str = Field("../runs", description="where run folders go, relative to this file "
                                                 "(../runs: the station folder's runs/)")
    unit_types: str = Field("unit_types.yaml", description="acceptance limits per unit type")
    store: Store | None = Field(None, description="the lab's shared results store; empty: this bench's history only")
    serve: Serve = Serve()
    alerts: Alerts = Alerts()

    @model_validator(mode="after")
    def _real_instruments_run_in_real_time(self):
        if self.simulator is None and self.speed != 1.0:
            raise ValueError(f"speed {self.speed} needs the simulator section: real instruments run at speed 1")
        return self

    def safe_state_problems(self) -> list[tuple[tuple, str]]:
        """(field path, why) if the chamber would refuse the safe state: an abort would leave it where it was."""
        names = {"setpoint_c": "chamber_setpoint_c", "ramp_c_per_min": "ramp_c_per_min"}
        s = self.safe_state
        return [(("safe_state", names[field]), f"{message} (the chamber section's limits)")
                for field, message in self.chamber.demand_problems(s.chamber_setpoint_c, s.ramp_c_per_min)]

    def pulse_count_problems(self) -> list[tuple[tuple, str]]:
        """(field path, why) if the gyro's pulses over one sample at the table's top rate could overflow
        the rate frame: at the twin's sample rate, or on real instruments the slowest one the gyro may report."""
        rate_hz = self.simulator.sample_rate_hz if self.simulator is not None else SLOWEST_RATE_HZ
        problem = pulse_count_problem(self.table.max_rate_dps, self.gyro.pulse_weight_arcsec, rate_hz)
        if problem is None:
            return []
        return [(("table", "max_rate_dps"), f"{problem} (table.max_rate_dps, gyro.pulse_weight_arcsec)")]

    def orientation_angles(self, name: str) -> tuple[float, float]:
        """(outer_deg, inner_deg) of a named orientation: the one place orientation names resolve."""
        if name not in self.orientations:
            raise UnknownOrientation(f"{name!r} is not in the bench config (known: {', '.join(self.orientations)})")
        outer, inner = self.orientations[name]
        return float(outer), float(inner)

    @property
    def simulated(self) -> bool:
        return self.simulator is not None


class LoadedConfig:
    """A validated config with where it came from (recorded in every run)."""

    def __init__(self, path: Path, config: BenchConfig, text: str, shipped: bool = False):
        self.path = path
        self.config = config
        self.text = text
        self.sha256 = hashlib.sha256(text.encode()).hexdigest()
        self.shipped = shipped   # the shipped default: no station folder to write in

    def resolve(self, relative: str) -> Path:
        return (self.path.parent / relative).resolve()

    @property
    def runs_dir(self) -> Path:
        """Where run folders go: the config's runs_dir, relative to the config file (never the working
        directory); InputError on the shipped default, whose folder is the installed package's."""
        if self.shipped:
            raise station.no_station("a run")
        return self.resolve(self.config.runs_dir)

    @property
    def unit_types_path(self) -> Path:
        """The unit-types file the config names, or the shipped one when there is no such file."""
        named = self.resolve(self.config.unit_types)
        return named if named.exists() else DEFAULT_UNIT_TYPES

    def operator_token(self) -> str | None:
        """The status page's operator token (serve.token_env, else serve.token_file), None if neither
        gives one: then the page refuses every action. InputError if the named file cannot be read."""
        serve = self.config.serve
        if token := os.environ.get(serve.token_env, "").strip():
            return token
        if serve.token_file is None:
            return None
        path = self.resolve(serve.token_file)
        try:
            token = path.read_text().strip()
        except OSError as exc:
            raise InputError(f"{self.path}: serve.token_file: cannot read {path}: {exc.strerror or exc}") from None
        if not token:
            raise InputError(f"{self.path}: serve.token_file: {path} is empty; expected the operator token")
        return token

    def alert_urls(self) -> list[str]:
        """alerts.urls and the lines of alerts.urls_file; InputError if the named file cannot be read."""
        alerts = self.config.alerts
        urls = list(alerts.urls)
        if alerts.urls_file is not None:
            path = self.resolve(alerts.urls_file)
            try:
                lines = path.read_text().splitlines()
            except OSError as exc:
                raise InputError(f"{self.path}: alerts.urls_file: cannot read {path}: {exc.strerror or exc}") from None
            urls += [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]
        return urls

    def unit_type_names(self) -> set[str]:
        """The unit types this bench can judge; InputError if their file cannot be used."""
        try:
            return set(load_unit_types(self.unit_types_path))
        except UnitTypeError as exc:
            raise InputError(str(exc)) from None


def load_bench_config(path: Path | str | None = None, *, speed: float | None = None) -> LoadedConfig:
    """Read and validate a bench config (None: the station's, bench/station.py); `speed` overrides the
    file's (still checked)."""
    found = station.find_config("bench.yaml", path)
    path = found.path
    doc = YamlDoc(path)
    if not isinstance(doc.data, dict | None):
        raise doc.error((), f"expected a mapping of config sections (station, simulator, chamber, table, ...), "
                            f"got {type(doc.data).__name__}")
    data = _profile_beside_the_file(dict(doc.data or {}), path.resolve().parent)
    if speed is not None:
        data["speed"] = speed
    logger = data.get("logger")
    if isinstance(logger, dict) and logger.get("kind", "modbus") not in LOGGER_KINDS:
        raise doc.error(("logger", "kind"), f"expected one of {', '.join(LOGGER_KINDS)}, got {logger['kind']!r}")
    config = doc.validate(BenchConfig, data, tags=frozenset(LOGGER_KINDS))
    problems = config.safe_state_problems() + config.pulse_count_problems()
    if problems:
        raise InputError("\n".join(str(doc.error(field, message)) for field, message in problems))
    return LoadedConfig(path.resolve(), config, doc.text, shipped=found.shipped)


def _profile_beside_the_file(data: dict, folder: Path) -> dict:
    """A chamber or logger profile given as a relative path is relative to the config file, like every
    path in it."""
    for section in ("chamber", "logger"):
        settings = data.get(section)
        if isinstance(settings, dict) and isinstance(settings.get("profile"), str):
            named = settings["profile"]
            if is_profile_path(named) and not Path(named).is_absolute():
                data[section] = {**settings, "profile": str(folder / named)}
    return data
