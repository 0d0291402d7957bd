"""An ASCII line instrument of the twin on a loopback TCP port: a firmware's replies to each line.

A firmware has a `terminator` and `handle(line) -> reply line or None` (a SCPI command answers
nothing; a query answers one line). Shared by the table controller and the SCPI data-acquisition
logger; pyserial reaches it as `socket://127.0.0.1:PORT`, pyvisa as `TCPIP::127.0.0.1::PORT::SOCKET`.
A command that raises (a bug, or `faults.crash`) is reported to the bench's `Watch` under the
instrument's name and its connection closed, never silently.
"""

import socket
import socketserver
import threading
from typing import Protocol

from drivers.sim.watch import Watch

_MAX_LINE = 256  # bytes; longer lines are a client bug, not a command


class LineFirmware(Protocol):
    terminator: bytes

    def handle(self, line: str) -> str | None: ...


def serve_lines(firmware: LineFirmware, pending: bytes, chunk: bytes) -> tuple[bytes, bytes]:
    """Answer every complete command line in `pending + chunk`: (the replies, what is left over)."""
    pending += chunk
    replies = b""
    end = firmware.terminator
    while end in pending:
        raw, pending = pending.split(end, 1)
        reply = firmware.handle(raw.decode("ascii", "replace"))
        if reply is not None:
            replies += reply.encode("ascii") + end
    return replies, pending[-_MAX_LINE:]


class _LineHandler(socketserver.BaseRequestHandler):
    def handle(self) -> None:
        self.server.clients.add(self.request)
        pending = b""
        try:
            while chunk := self.request.recv(1024):
                replies, pending = serve_lines(self.server.firmware, pending, chunk)
                if replies:
                    self.request.sendall(replies)
        except OSError:
            pass  # client went away, or stop() closed the socket under us
        except Exception as exc:   # the firmware failed: the instrument is dead, not just this connection
            self.server.watch.died(self.server.instrument, exc)
        finally:
            self.server.clients.discard(self.request)


class _ThreadingServer(socketserver.ThreadingTCPServer):
    allow_reuse_address = True   # a restarted server takes its port back at once
    daemon_threads = True


class LineServer:
    """A line firmware on a loopback TCP port (port 0: the OS picks one; see `.port`)."""

    instrument = ""   # its name for the Watch and thread names: "table", "logger"

    def __init__(self, firmware: LineFirmware, host: str, port: int, watch: Watch | None = None):
        self.firmware = firmware
        self.watch = watch or Watch()
        self._address = (host, port)
        self._server: _ThreadingServer | None = None
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self._server.server_address[1] if self._server else self._address[1]

    @property
    def url(self) -> str:
        return f"socket://{self._address[0]}:{self.port}"

    def start(self) -> None:
        """Listen (already accepting when this returns) and serve in a background thread."""
        self._server = _ThreadingServer(self._address, _LineHandler)
        self._server.firmware = self.firmware
        self._server.watch = self.watch
        self._server.instrument = self.instrument
        self._server.clients = set()
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        name=f"{self.instrument}-server:{self.port}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop listening and drop every client, as an instrument switched off would."""
        if self._server is None:
            return
        self._address = (self._address[0], self.port)
        self._server.shutdown()
        for client in list(self._server.clients):
            try:
                client.shutdown(socket.SHUT_RDWR)  # wakes the handler blocked in recv
            except OSError:
                pass  # already gone
            client.close()
        self._server.server_close()
        self._thread.join(timeout=2.0)
        self._server = self._thread = None

    def __enter__(self) -> "LineServer":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
