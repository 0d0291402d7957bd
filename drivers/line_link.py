"""One instrument's ASCII line link: a command line out, a reply line back, over pyserial or VISA.

Shared by the table driver and the SCPI data-acquisition logger, so the part that took the most
care is written once: every exchange has a wall-clock timeout; a reply that does not end in the
terminator drops the link (a late reply would answer the next command); a link found broken is
reopened and the exchange repeated once (callers send idempotent lines); an error queue is drained
with one query at a time. The address is any pyserial URL or a VISA resource (drivers.visa_link).
Callers hold their own lock around an exchange and what it implies (its error-queue check).
"""

from collections.abc import Callable

import serial

from drivers.errors import InstrumentError, InstrumentTimeout, InstrumentUnreachable
from drivers.visa_link import VisaLink, is_visa_resource

MAX_REPLY = 256   # bytes: a longer "line" is noise, not a reply
MAX_QUEUED = 16   # error-queue entries read at most in one drain (SCPI instruments keep 10 ... 20)


class LinkLost(Exception):
    """The link broke under an exchange (peer closed, device unplugged)."""


class LineLink:
    """The link to one line instrument; `on_open` runs right after each (re)open, e.g. to set limits
    or configure a scan: a LinkLost in it means the instrument closed the link at once."""

    def __init__(self, instrument: str, url: str, *, visa_library: str, timeout_s: float, baudrate: int,
                 terminator: bytes, max_reply: int = MAX_REPLY, on_open: Callable[[], None] | None = None,
                 encode: Callable[[str], bytes] | None = None, decode: Callable[[bytes], str] | None = None):
        """`encode`/`decode`: a line's bytes from its text and back (default: ASCII, the terminator
        added and stripped; a table dialect may frame its lines otherwise)."""
        self.instrument = instrument
        self.url = url
        self.terminator = terminator
        self._visa_library = visa_library
        self._timeout_s = timeout_s
        self._baudrate = baudrate
        self._max_reply = max_reply
        self._on_open = on_open
        self._encode = encode or (lambda command: command.encode("ascii") + terminator)
        self._decode = decode or (lambda line: line.decode("ascii", "replace").rstrip("\r\n"))
        self._link: serial.SerialBase | VisaLink | None = None

    @property
    def is_open(self) -> bool:
        return self._link is not None

    def open(self) -> None:
        try:
            if is_visa_resource(self.url):
                self._link = VisaLink(self.url, self._visa_library, self._timeout_s, self._baudrate)
            else:
                self._link = serial.serial_for_url(self.url, baudrate=self._baudrate, timeout=self._timeout_s,
                                                   write_timeout=self._timeout_s)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise InstrumentUnreachable(self.instrument, f"cannot open {self.url}", str(exc)) from None
        if self._on_open is None:
            return
        try:
            self._on_open()
        except LinkLost as exc:
            self.drop()
            raise InstrumentUnreachable(self.instrument, f"{self.url} opened, then closed at once",
                                        str(exc)) from None
        except InstrumentError:
            self.drop()
            raise

    def transact(self, command: str, *, reply: bool = True) -> str:
        """Send one line and return the reply line (without terminator; "" when `reply` is False: a
        SCPI command answers nothing), opening or once reopening the link as needed."""
        if self._link is None:
            self.open()
        try:
            return self.exchange(command, reply=reply)
        except LinkLost:
            self.drop()
            self.open()
            try:
                return self.exchange(command, reply=reply)
            except LinkLost as exc:
                self.drop()
                raise InstrumentError(self.instrument, f"link lost during {command!r}", str(exc)) from None

    def exchange(self, command: str, *, reply: bool = True) -> str:
        """One line out and, with `reply`, its reply line back, on the open link; LinkLost if it broke."""
        try:
            self._link.write(self._encode(command))
            line = self._link.read_until(self.terminator, self._max_reply) if reply else self.terminator
        except serial.SerialTimeoutException:
            self.drop()
            raise InstrumentTimeout(self.instrument, f"could not send {command!r} within "
                                    f"{self._timeout_s} s") from None
        except (serial.SerialException, OSError) as exc:
            raise LinkLost(str(exc)) from None
        if not line.endswith(self.terminator):
            self.drop()  # a late reply would answer the next command: start clean
            raise InstrumentTimeout(self.instrument, f"no complete reply to {command!r} within "
                                    f"{self._timeout_s} s", line.decode("ascii", "replace") or None)
        return self._decode(line)

    def queued_errors(self, query: str, parse: Callable[[str], tuple[int, str]], *, reopen: bool = True) -> list[str]:
        """Drain the instrument's error queue with `query`: its entries as `code,"text"`, oldest first
        (`parse` gives (code, text) of one reply, code 0 meaning the queue is empty). In `on_open`,
        `reopen=False`: the link being opened is not reopened from inside its own opening."""
        entries = []
        for _ in range(MAX_QUEUED):
            code, text = parse(self.transact(query) if reopen else self.exchange(query))
            if code == 0:
                break
            entries.append(f'{code},"{text}"')
        return entries

    def drop(self) -> None:
        link, self._link = self._link, None
        if link is not None:
            try:
                link.close()
            except (serial.SerialException, OSError):
                pass  # closing a broken link: nothing more to lose


class LineInstrument:
    """What a driver over one LineLink does the same whatever the instrument: open on connect (the
    link's `on_open` then configures it), drop on close, and `with`. The driver sets `_link` and
    `_lock` (the lock every exchange holds)."""

    _link: LineLink

    def connect(self) -> None:
        with self._lock:
            if not self._link.is_open:
                self._link.open()

    def close(self) -> None:
        with self._lock:
            self._link.drop()

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

