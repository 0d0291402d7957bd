"""The simulated bench: one world model behind the protocol front ends, on loopback (chamber, table,
gyro, and the temperature logger when the bench config has one).

`bench sim` serves it standalone on the configured ports; `bench run` on the default config embeds
it in-process on ports the OS picks (so runs and tests never collide), with the gyro on a private
python-can `virtual` channel. The drivers reach it exactly as they reach hardware.
With `gyro_rs422` the gyro speaks the RS-422-style serial framing (drivers.gyro_serial) on its
loopback TCP port instead of CAN.
`continue_world` makes a twin started for a resumed run continue the physical world of the run.
A front end whose thread dies stops the whole twin (drivers.sim.watch): `death` says which and why,
`wait_death` waits for one.
"""

import itertools
import threading
from dataclasses import dataclass

from drivers.clock import BenchClock
from drivers.gyro_link import RS422
from drivers.gyro_link import gyro_layout as frame_layout
from drivers.sim.chamber_physics import ChamberPhysics
from drivers.sim.chamber_server import ChamberServer
from drivers.sim.daq_server import DaqServer
from drivers.sim.gyro_physics import GyroPhysics
from drivers.sim.gyro_server import GyroServer
from drivers.sim.logger_server import LoggerServer
from drivers.sim.logger_spots import LoggerSpots
from drivers.sim.table_motion import TableMotion
from drivers.sim.table_server import TableServer
from drivers.sim.watch import Death, Watch
from drivers.sim.world import World
from drivers.sim.world_params import WorldParams

_channels = itertools.count(1)


@dataclass(frozen=True)
class Endpoints:
    chamber_port: int
    table_url: str       # pyserial URL of the table controller
    table_visa: str      # the same controller as a VISA resource (pyvisa-py's raw socket)
    gyro_interface: str
    gyro_channel: str
    logger_port: int | None = None   # the temperature logger's port (None: the bench has none)
    logger_visa: str | None = None   # the same as a VISA resource, when the logger is the SCPI DAQ


class SimulatedBench:
    def __init__(self, params: WorldParams, clock: BenchClock, *, seed: int, gyro_serial: str,
                 sample_rate_hz: float, latitude_deg: float, fixture_tilt_deg: float,
                 chamber_profile: str = "watlow_f4t", host: str = "127.0.0.1",
                 ports: tuple[int, int, int] = (0, 0, 0), gyro_over_serial: bool = False,
                 gyro_rs422: bool = False, table_dialect: str = "acutrol", gyro_layout: str = "rl16",
                 logger_profile: str | None = None, logger_port: int = 0, logger_scpi: bool = False):
        """`table_dialect` and `gyro_layout`: what the bench config's table and gyro speak (the table
        controller of each shipped dialect is simulated; a layout must be installed). `logger_profile`:
        the temperature logger's register map when the bench has a Modbus one; `logger_scpi`: the bench
        has the SCPI DAQ instead (either reads the spots of params.logger)."""
        layout = frame_layout(gyro_layout)
        self.world = World(
            clock,
            chamber=ChamberPhysics(params.chamber, seed=seed),
            table=TableMotion(params.table_outer, params.table_inner),
            gyro=GyroPhysics(params.gyro, seed=seed, serial=gyro_serial, sample_rate_hz=sample_rate_hz),
            logger=LoggerSpots(params.logger, seed=seed + 1) if logger_profile or logger_scpi else None,
            latitude_deg=latitude_deg, fixture_tilt_deg=fixture_tilt_deg, alignment=params.table_alignment)
        self.watch = Watch(on_death=self._died)
        self._stopping = threading.Lock()
        self.chamber = ChamberServer(self.world, chamber_profile, host=host, port=ports[0], watch=self.watch)
        self.table = TableServer(self.world, host=host, port=ports[1], dialect=table_dialect, watch=self.watch)
        if gyro_rs422 or gyro_over_serial:
            self.gyro = GyroServer(self.world, interface=RS422 if gyro_rs422 else "serial",
                                   host=host, port=ports[2], layout=layout, watch=self.watch)
        else:
            self.gyro = GyroServer(self.world, interface="virtual", channel=f"gyrobench-sim-{next(_channels)}",
                                   layout=layout, watch=self.watch)
        if logger_scpi:
            self.logger = DaqServer(self.world, host=host, port=logger_port, watch=self.watch)
        elif logger_profile is not None:
            self.logger = LoggerServer(self.world, logger_profile, host=host, port=logger_port, watch=self.watch)
        else:
            self.logger = None
        self._host = host

    @property
    def _servers(self) -> tuple:
        return tuple(s for s in (self.chamber, self.table, self.gyro, self.logger) if s is not None)

    @property
    def faults(self):
        return self.world.faults

    @property
    def death(self) -> Death | None:
        """The front end whose thread died, and why (None while all are alive)."""
        return self.watch.death

    def wait_death(self, timeout_s: float | None = None) -> Death | None:
        return self.watch.wait(timeout_s)

    def _died(self, death: Death) -> None:
        # from the dying front end's own thread, which stop() joins: stop from another one
        threading.Thread(target=self.stop, name="sim-stop", daemon=True).start()

    def continue_world(self, state: dict) -> None:
        """Before start(): take back a `World.snapshot()` of a run killed earlier and let the physics
        run on, unobserved, to the clock's now (where the run's data ends), as the real instruments
        would have. ValueError if it does not fit."""
        self.world.restore(state)
        self.world.catch_up(self.world.clock.now())

    def start(self) -> Endpoints:
        """Start the front ends; if one cannot listen, the ones already up are stopped again."""
        started = []
        try:
            for server in self._servers:
                server.start()
                started.append(server)
        except Exception:
            for server in reversed(started):
                server.stop()
            raise
        return self.endpoints

    @property
    def endpoints(self) -> Endpoints:
        if self.gyro.interface == "virtual":
            gyro = ("virtual", self.gyro.channel)
        else:
            gyro = (self.gyro.interface, f"socket://{self._host}:{self.gyro.port}")
        return Endpoints(chamber_port=self.chamber.port, table_url=f"socket://{self._host}:{self.table.port}",
                         table_visa=f"TCPIP::{self._host}::{self.table.port}::SOCKET",
                         gyro_interface=gyro[0], gyro_channel=gyro[1],
                         logger_port=None if self.logger is None else self.logger.port,
                         logger_visa=self.logger.visa_resource if isinstance(self.logger, DaqServer) else None)

    def stop(self) -> None:
        with self._stopping:   # a dead front end's stop and the owner's may overlap
            for server in reversed(self._servers):
                server.stop()

    def __enter__(self) -> "SimulatedBench":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
