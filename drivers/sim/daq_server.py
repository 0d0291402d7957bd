"""The twin's SCPI data-acquisition unit: a DAQ970A-style mainframe with a 20-channel card in slot 1.

Written from the style of such instruments, not from a vendor manual (docs/decisions/0022). The
firmware parses one SCPI line at a time: commands (`*CLS`, `*RST`, `CONF:TEMP TC,T,(@101:108)`,
`TEMP:TRAN:TC:CHEC ON,(@...)`, `ROUT:SCAN (@...)`) answer nothing; queries (`*IDN?`, `READ?`,
`MEAS:TEMP? TC,T,(@...)`, `ROUT:SCAN?`, `SYST:ERR?`) answer one line. Anything else queues
-113 "Undefined header" and answers nothing, as such an instrument does, so a client waiting for a
reply times out and finds why in the error queue. Channel 1nn reads the twin's logger spot nn-1
(drivers/sim/logger_spots.py through `World.logger_input_c`, the physics the Modbus twin reads);
an open sensor reads the overload +9.9E+37. Faults (world.faults) as for the Modbus logger:
`logger_burnout` lists channels (101 ...) whose sensor is open, `logger_silent` answers nothing.
"""

import collections
import re

from drivers.sim.line_server import LineServer
from drivers.sim.watch import Watch
from drivers.sim.world import World

IDENTITY = "GYROBENCH,DAQ970-TWIN,SIM-DAQ-0001,1.0.0"
OVERLOAD = "+9.900000E+37"        # what an open input reads
SLOT, CARD_CHANNELS = 1, 20       # the one card the twin carries
TRANSDUCERS = ("TC,K", "TC,T", "TC,J", "FRTD,85", "THER,10000")
_CHANNELS = re.compile(r"^\(@([0-9:,]+)\)$")
_ERRORS = {-100: "Command error", -113: "Undefined header", -221: "Settings conflict",
           -222: "Data out of range", -224: "Illegal parameter value"}


class ScpiError(Exception):
    def __init__(self, code: int):
        self.code = code
        super().__init__(f'{code},"{_ERRORS[code]}"')


def parse_channels(text: str) -> list[int]:
    """(@101:103,105) -> [101, 102, 103, 105]; -222 for a channel the card does not have."""
    match = _CHANNELS.match(text.strip())
    if match is None:
        raise ScpiError(-100)
    numbers = []
    for part in match.group(1).split(","):
        first, _, last = part.partition(":")
        numbers += range(int(first), int(last or first) + 1)
    if any(divmod(n, 100)[0] != SLOT or not 1 <= n % 100 <= CARD_CHANNELS for n in numbers):
        raise ScpiError(-222)
    return numbers


class DaqFirmware:
    """The mainframe's command interpreter: one line in, one reply line or none out."""

    terminator = b"\n"

    def __init__(self, world: World):
        self.world = world
        self.errors: collections.deque[str] = collections.deque(maxlen=20)   # the error queue
        self.received: collections.deque[str] = collections.deque(maxlen=256)  # for tests and logs
        self.transducers: dict[int, str] = {}   # channel -> its CONF:TEMP type
        self.scan: list[int] = []

    def handle(self, line: str) -> str | None:
        with self.world.lock:
            self.world.faults.crash_due("logger")
            if self.world.faults.logger_silent:
                return None
            self.world.sync()
            command = line.strip()
            self.received.append(command)
            try:
                return self._interpret(command)
            except ScpiError as refused:
                self.errors.append(str(refused))
                return None

    def _interpret(self, command: str) -> str | None:
        header, _, argument = command.partition(" ")
        header = header.upper()
        if header == "*IDN?":
            return IDENTITY
        if header == "*CLS":
            self.errors.clear()
            return None
        if header == "*RST":
            self.transducers, self.scan = {}, []
            return None
        if header == "SYST:ERR?":
            return self.errors.popleft() if self.errors else '+0,"No error"'
        if header == "CONF:TEMP":
            self._configure(argument)
            return None
        if header == "MEAS:TEMP?":
            self.scan = self._configure(argument)
            return self._read()
        if header == "TEMP:TRAN:TC:CHEC":
            state, _, channels = argument.partition(",")
            if state.upper() not in ("ON", "OFF", "1", "0"):
                raise ScpiError(-224)
            parse_channels(channels)
            return None
        if header == "ROUT:SCAN":
            scan = parse_channels(argument)
            if any(n not in self.transducers for n in scan):
                raise ScpiError(-221)   # a channel scanned before it is configured
            self.scan = scan
            return None
        if header == "ROUT:SCAN?":
            return "(@" + ",".join(map(str, self.scan)) + ")"
        if header == "READ?":
            if not self.scan:
                raise ScpiError(-221)
            return self._read()
        raise ScpiError(-113)

    def _configure(self, argument: str) -> list[int]:
        """CONF:TEMP <type>,<param>,(@list): the channels' transducer."""
        kind, _, rest = argument.partition(",")
        parameter, _, channels = rest.partition(",")
        transducer = f"{kind.upper()},{parameter.upper()}"
        if transducer not in TRANSDUCERS:
            raise ScpiError(-224)
        numbers = parse_channels(channels)
        self.transducers.update(dict.fromkeys(numbers, transducer))
        return numbers

    def _read(self) -> str:
        """One scan: every scanned channel's reading, degC, in scan order."""
        words = []
        for channel in self.scan:
            value = self.world.logger_input_c(channel % 100 - 1, channel)
            words.append(OVERLOAD if value is None else f"{value:+.6E}")
        return ",".join(words)


class DaqServer(LineServer):
    """The simulated DAQ on a loopback TCP port, the raw SCPI socket pyvisa-py opens."""

    instrument = "logger"

    def __init__(self, world: World, host: str = "127.0.0.1", port: int = 15024, *, watch: Watch | None = None):
        super().__init__(DaqFirmware(world), host, port, watch)

    @property
    def visa_resource(self) -> str:
        return f"TCPIP::{self._address[0]}::{self.port}::SOCKET"
