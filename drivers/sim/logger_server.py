"""Modbus TCP front end of the simulated temperature logger: the module's register map on loopback.

The wire side is drivers/sim/modbus_server.py; this module says what each channel's value and
status registers read: spot k of the twin (drivers/sim/logger_spots.py) on input k, unwired inputs
as open thermocouples (burnout), as a real module shows them. Like the modules it stands for, it
answers no Modbus device identification (function 43): its identity is its firmware register. Faults (world.faults):
`logger_burnout` lists inputs whose thermocouple is broken now; `logger_silent` leaves every
request unanswered while set (a lost link); `modbus_delay_s` delays its replies as the chamber's.
"""

from drivers.logger_map import LoggerProfile, load_logger_profile
from drivers.sim.modbus_server import ModbusDeviceServer
from drivers.sim.watch import Watch
from drivers.sim.world import World

SIM_FIRMWARE = 104          # firmware word the simulated module reports
OPEN_CIRCUIT_C = 3276.7     # degC: what an open input's value register holds (int16 full scale)


class LoggerServer(ModbusDeviceServer):
    """A simulated thermocouple input module listening on loopback."""

    instrument = "logger"

    def __init__(self, world: World, profile: LoggerProfile | str, host: str = "127.0.0.1",
                 port: int = 15021, *, watch: Watch | None = None):
        super().__init__(world, profile if isinstance(profile, LoggerProfile) else load_logger_profile(profile),
                         host, port, device_identification=False, watch=watch)

    def _value_of(self, name: str) -> float:
        if name == "identity.firmware":
            return SIM_FIRMWARE
        kind, _, number = name.partition(".")
        value = self.world.logger_input_c(int(number), int(number))   # spot k on input k
        if kind == "status":
            return self.profile.status.burnout_mask if value is None else 0
        return OPEN_CIRCUIT_C if value is None else value

    def _drop_reply(self) -> bool:
        return self.world.faults.logger_silent or super()._drop_reply()
