"""A bench session: the clock, the connected drivers (chamber, table, gyro, and the temperature logger
when the config has one) and, on the default config, the twin.

The only place that knows whether the bench is simulated: with a `simulator` section the world
model is started in-process and the drivers' addresses point at it; everything above this module
(runner, steps, holds) is the same code that drives real instruments.
A resumed run's session starts its clock where the run's data ends (bench/engine/resume_point.py)
and, on the twin, continues the world the run left.
"""

import logging
import time
import zlib

from bench.config import LoadedConfig
from bench.engine.resume_point import ResumePoint
from bench.yamlfile import InputError
from drivers.chamber import ChamberDriver
from drivers.clock import BenchClock
from drivers.errors import InstrumentError, InstrumentUnreachable
from drivers.gyro import open_gyro
from drivers.identity import InstrumentIdentity
from drivers.logger import LoggerDriver
from drivers.logger_scpi import ScpiDaqDriver, ScpiDaqSettings
from drivers.table import TableDriver
from drivers.visa_link import is_visa_resource

log = logging.getLogger(__name__)


def twin_seed(seed: int, run: str) -> int:
    """The twin's seed for one run: the config's seed mixed with the run's name, so two runs (a
    calibration and its verification) see two switch-ons and two noise records, reproducibly."""
    return int(zlib.crc32(f"{seed}:{run}".encode()))


def open_logger(settings) -> LoggerDriver | ScpiDaqDriver | None:
    """The driver of the logger kind the bench config names (None: the bench has no logger)."""
    if settings is None:
        return None
    return ScpiDaqDriver(settings) if isinstance(settings, ScpiDaqSettings) else LoggerDriver(settings)


class BenchSession:
    def __init__(self, loaded: LoadedConfig, run: str = "", resume: ResumePoint | None = None):
        """`run` names the run this session serves (the twin's seed depends on it); `resume`: where
        a resumed run's data ends."""
        self.run = run
        self.loaded = loaded
        self.config = loaded.config
        self.resume = resume or ResumePoint(t_s=None, twin=None)
        self.clock = self._clock()
        self.sim = None
        self.identities: dict[str, InstrumentIdentity] = {}
        self.failures: dict[str, InstrumentError] = {}
        self.chamber = self.table = self.gyro = None
        self.logger: LoggerDriver | ScpiDaqDriver | None = None   # the bench config has no logger section: none

    def _clock(self) -> BenchClock:
        """The twin's time continues from the run's end; wall time may not go back behind it either."""
        end_s = self.resume.t_s
        if self.config.simulated:   # held at the run's end until the resumed run records (Runner)
            return BenchClock(speed=self.config.speed, start_s=end_s, held=end_s is not None)
        if end_s is not None and time.time() < end_s:
            log.warning("the computer's clock reads %.0f s before the run's last data; bench time "
                        "continues from the run's end instead", end_s - time.time())
            return BenchClock(start_s=end_s)
        return BenchClock()

    def twin_state(self) -> dict | None:
        """The simulated world's state now (kept for a resume), None on real instruments."""
        return self.sim.world.snapshot() if self.sim is not None else None

    def twin_demands(self) -> tuple | None:
        """What the simulated instruments were last told to do, None on real instruments."""
        return self.sim.world.demands() if self.sim is not None else None

    def check_twin(self, instrument: str) -> None:
        """Raise `twin_down(instrument)` if there is one: nothing on real instruments."""
        if (down := self.twin_down(instrument)) is not None:
            raise down

    def twin_down(self, instrument: str) -> InstrumentUnreachable | None:
        """Once a front end of the twin died and took the twin down (drivers.sim.watch), every instrument
        is unreachable: a link fault that holds the run and then times out as a real one does, saying why."""
        death = self.sim.death if self.sim is not None else None
        return None if death is None else InstrumentUnreachable(instrument, f"the simulated bench stopped ({death})")

    def open(self, tolerate_unreachable: bool = False) -> "BenchSession":
        """Start the twin if configured and connect every driver. With `tolerate_unreachable`, an
        instrument that cannot be reached is noted in `failures` instead of ending the session."""
        cfg = self.config
        chamber_cfg, table_cfg, gyro_cfg, logger_cfg = cfg.chamber, cfg.table, cfg.gyro, cfg.logger
        try:
            if cfg.simulated:
                chamber_cfg, table_cfg, gyro_cfg, logger_cfg = self._start_twin(chamber_cfg, table_cfg, gyro_cfg,
                                                                                logger_cfg)
            self.chamber = ChamberDriver(chamber_cfg)
            self.table = TableDriver(table_cfg, self.clock)
            self.gyro = open_gyro(gyro_cfg, self.clock)
            self.logger = open_logger(logger_cfg)
            drivers = (("chamber", self.chamber), ("table", self.table), ("gyro", self.gyro), ("logger", self.logger))
            for name, driver in ((name, driver) for name, driver in drivers if driver is not None):
                try:
                    self.check_twin(name)
                    driver.connect()
                    self.identities[name] = driver.identity()
                except InstrumentError as exc:
                    failure = self.twin_down(name) or exc   # the twin's death is the cause, a timeout its symptom
                    if not tolerate_unreachable:
                        raise failure from None
                    self.failures[name] = failure
        except Exception:
            self.close()
            raise
        return self

    def _start_twin(self, chamber_cfg, table_cfg, gyro_cfg, logger_cfg):
        """Start the simulated bench and point the drivers' settings at its loopback endpoints."""
        from drivers.sim.simulated_bench import SimulatedBench
        from drivers.sim.world_params import load_world_params
        cfg, s = self.config, self.config.simulator
        try:
            world = load_world_params(self.loaded.resolve(s.world))
        except ValueError as exc:
            raise InputError(str(exc)) from None
        try:
            sim = SimulatedBench(
                world, self.clock, seed=twin_seed(s.seed, self.run) if self.run else s.seed,
                gyro_serial=s.gyro_serial, sample_rate_hz=s.sample_rate_hz,
                latitude_deg=cfg.site.latitude_deg, fixture_tilt_deg=cfg.site.fixture_tilt_deg,
                chamber_profile=chamber_cfg.profile, table_dialect=table_cfg.dialect, gyro_layout=gyro_cfg.layout,
                gyro_rs422=gyro_cfg.interface == "rs422",   # the twin speaks the link the config asks for
                logger_profile=getattr(logger_cfg, "profile", None),
                logger_scpi=isinstance(logger_cfg, ScpiDaqSettings))
        except ValueError as exc:   # a dialect or layout plugin the twin cannot simulate
            raise InputError(f"{self.loaded.path}: simulator: {exc}") from None
        if self.resume.twin is not None:
            try:
                sim.continue_world(self.resume.twin)
            except ValueError as exc:
                raise InputError(f"{self.resume.twin_file}: {exc}; expected the simulated world's state as "
                                 "this bench wrote it (move the file away to resume with a fresh world)") from None
        ends = sim.start()
        self.sim = sim
        log.info("simulated bench on loopback: chamber port %d, table %s, gyro %s %s",
                 ends.chamber_port, ends.table_url, ends.gyro_interface, ends.gyro_channel)
        return (chamber_cfg.model_copy(update={"transport": "tcp", "host": "127.0.0.1", "port": ends.chamber_port}),
                # a VISA resource in the config: the twin's table is reached through pyvisa too
                table_cfg.model_copy(update={"url": ends.table_visa if is_visa_resource(table_cfg.url)
                                             else ends.table_url}),
                # the simulated unit's own scale factor: one source for what the twin emits and what is recorded
                gyro_cfg.model_copy(update={"interface": ends.gyro_interface, "channel": ends.gyro_channel,
                                            "pulse_weight_arcsec": world.gyro.pulse_weight_arcsec}),
                self._twin_logger(logger_cfg, ends))

    @staticmethod
    def _twin_logger(logger_cfg, ends):
        """The logger's settings pointed at the twin's: the Modbus module's TCP port, or the SCPI
        DAQ's raw socket through pyvisa-py."""
        if logger_cfg is None:
            return None
        if isinstance(logger_cfg, ScpiDaqSettings):
            return logger_cfg.model_copy(update={"resource": ends.logger_visa, "visa_library": "@py"})
        return logger_cfg.model_copy(update={"transport": "tcp", "host": "127.0.0.1", "port": ends.logger_port})

    def close(self) -> None:
        for driver in (self.logger, self.gyro, self.table, self.chamber):
            if driver is not None:
                try:
                    driver.close()
                except Exception as exc:  # teardown must not hide the error that brought us here
                    log.warning("closing %s: %s", type(driver).__name__, exc)
        if self.sim is not None:
            self.sim.stop()
            self.sim = None

    def __enter__(self) -> "BenchSession":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()
