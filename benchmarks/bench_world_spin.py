"""The twin's world stepped through 1000 bench s of a table spinning at 300 deg/s (a scale factor
plateau) against the same 1000 s at rest (the yardstick): CPU s of the physics per bench time.

Usage: .venv/bin/python benchmarks/bench_world_spin.py [--rate-hz 10] [--dps 300]
"""

import argparse
import time

from drivers.sim.gyro_physics import GyroPhysics
from drivers.sim.offline import SteppedClock
from drivers.sim.table_motion import TableMotion
from drivers.sim.world import World
from drivers.sim.world_params import WorldParams

SPAN_S = 1000.0   # bench s
STEP_S = 0.7      # bench s between syncs, as the servers sync


def cpu_s_for(world: World, clock: SteppedClock) -> float:
    start, t = time.process_time(), clock.now()
    while clock.now() < t + SPAN_S:
        clock.set(clock.now() + STEP_S)
        world.sync()
    world.gyro.take_samples()
    return time.process_time() - start


def main() -> None:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--rate-hz", type=float, default=10.0, help="gyro samples per bench s")
    args.add_argument("--dps", type=float, default=300.0, help="table rate, deg/s")
    a = args.parse_args()
    params, clock = WorldParams(), SteppedClock()
    world = World(clock, table=TableMotion(params.table_outer, params.table_inner),
                  gyro=GyroPhysics(params.gyro, seed=1, sample_rate_hz=a.rate_hz))
    world.gyro.switch_on()
    world.table.close_interlock()
    world.table.inner.command_position(-55.0)
    clock.set(30.0)
    world.sync()
    rest = cpu_s_for(world, clock)
    world.table.outer.command_rate(a.dps)
    clock.set(clock.now() + 60.0)
    world.sync()
    spin = cpu_s_for(world, clock)
    print(f"{SPAN_S:.0f} bench s at {a.rate_hz:g} Hz: at rest {rest:.3f} CPU s, spinning at {a.dps:g} deg/s "
          f"{spin:.3f} CPU s ({spin / rest:.1f}x rest); at speed 1000 the spin takes {100 * spin:.0f} % of a core")


if __name__ == "__main__":
    main()
