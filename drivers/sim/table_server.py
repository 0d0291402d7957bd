"""The simulated table controller: an ASCII line server on loopback or a pty, in either dialect.

A firmware (`drivers.sim.table_firmware`: ACUTROL-style or Aero-style) is the controller's command
interpreter, one reply line per command line; `TableServer` serves it over TCP (drivers/sim/line_server.py),
which pyserial reaches as `socket://127.0.0.1:PORT` and pyvisa as `TCPIP::127.0.0.1::PORT::SOCKET`, and
`TablePty` on a pseudo-terminal that pyserial opens like a real serial port. A command that raises
(a bug, or `faults.crash`) is reported to the bench's `Watch` and its connection closed, never silently.
"""

import os
import select
import threading
import tty

from drivers.sim.acutrol_firmware import AcutrolFirmware
from drivers.sim.aero_firmware import AeroFirmware
from drivers.sim.line_server import LineServer, serve_lines
from drivers.sim.table_firmware import TableFirmware
from drivers.sim.watch import Watch
from drivers.sim.world import World

FIRMWARES: dict[str, type[TableFirmware]] = {f.dialect: f for f in (AcutrolFirmware, AeroFirmware)}


def table_firmware(world: World, dialect: str) -> TableFirmware:
    """The simulated controller that speaks `dialect` (the bench config's `table.dialect`)."""
    if dialect not in FIRMWARES:
        raise ValueError(f"the simulated bench has no table controller speaking {dialect!r} "
                         f"(it speaks {', '.join(sorted(FIRMWARES))}); use one of them, or real hardware")
    return FIRMWARES[dialect](world)


class TableServer(LineServer):
    """The controller on a loopback TCP port (port 0: the OS picks one; see `.port`)."""

    instrument = "table"

    def __init__(self, world: World, host: str = "127.0.0.1", port: int = 15021, dialect: str = "acutrol",
                 watch: Watch | None = None):
        super().__init__(table_firmware(world, dialect), host, port, watch)


class TablePty:
    """The controller on a pseudo-terminal: open `.device_path` with pyserial like a real port."""

    def __init__(self, world: World, dialect: str = "acutrol", watch: Watch | None = None):
        self.firmware = table_firmware(world, dialect)
        self.watch = watch or Watch()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no newline translation: bytes pass as on a real line
        self.device_path = os.ttyname(self._slave)
        self._running = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._running.set()
        self._thread = threading.Thread(target=self._serve, name="table-pty", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        os.close(self._master)
        os.close(self._slave)

    def _serve(self) -> None:
        try:
            self._serve_lines()
        except Exception as exc:   # the firmware failed: the table is dead
            self.watch.died("table", exc)

    def _serve_lines(self) -> None:
        pending = b""
        while self._running.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.05)  # s; how soon stop() is seen
            if not ready:
                continue
            replies, pending = serve_lines(self.firmware, pending, os.read(self._master, 1024))
            os.write(self._master, replies)

    def __enter__(self) -> "TablePty":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
