"""Wall time of one SCPI DAQ logger poll (READ? and its SYST:ERR? drain) against the twin's DAQ
through pyvisa-py's raw socket on loopback, for 8 and 20 channels, and of the connect (the scan
configuration). The bench polls the logger once per bench second, at least 0.05 wall s apart.

    .venv/bin/python benchmarks/bench_daq_read.py [POLLS]
"""

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drivers.logger_scpi import ScpiDaqDriver, ScpiDaqSettings  # noqa: E402
from drivers.sim.daq_server import DaqServer  # noqa: E402
from drivers.sim.gyro_physics import GyroParams, GyroPhysics  # noqa: E402
from drivers.sim.logger_spots import LoggerParams, LoggerSpots  # noqa: E402
from drivers.sim.offline import SteppedClock  # noqa: E402
from drivers.sim.world import World  # noqa: E402


def measure(channels: int, polls: int) -> None:
    clock = SteppedClock()
    world = World(clock, gyro=GyroPhysics(GyroParams(), seed=1), logger=LoggerSpots(LoggerParams(), seed=2))
    wired = [{"name": f"ch{n}", "input": 100 + n} for n in range(1, channels + 1)]
    with DaqServer(world, port=0) as server:
        driver = ScpiDaqDriver(ScpiDaqSettings(kind="scpi_daq", resource=server.visa_resource, channels=wired))
        start = time.perf_counter()
        driver.connect()
        connect_s = time.perf_counter() - start
        times = []
        for k in range(polls):
            clock.set(float(k + 1))
            start = time.perf_counter()
            driver.read()
            times.append(time.perf_counter() - start)
        driver.close()
    times.sort()
    print(f"{channels:2d} channels: connect {connect_s * 1e3:.2f} ms; poll over {polls}: median "
          f"{statistics.median(times) * 1e3:.2f} ms, p95 {times[int(0.95 * len(times))] * 1e3:.2f} ms, "
          f"max {times[-1] * 1e3:.2f} ms")


if __name__ == "__main__":
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 500
    for n in (8, 20):
        measure(n, count)
