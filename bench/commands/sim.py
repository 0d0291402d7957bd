"""`bench sim`: serve the simulated bench standalone on loopback until Ctrl-C.

Chamber on Modbus TCP, table on an ASCII line port (`socket://`), gyro as CAN frames over
python-can's serial framing on a TCP port: connect with config/bench_loopback.yaml, exactly as
to hardware. The gyro is powered at start so `bench check` shows live values. If one of the
simulated instruments dies (its thread raised), the whole simulated bench stops, logging one line
that names the instrument and the error, exit code 6: clients see their links go down.
"""

import argparse
import signal
import sys
import threading
from pathlib import Path

from bench.exit_codes import ExitCode

DEATH_POLL_S = 0.25   # wall s: how often the wait for Ctrl-C or SIGTERM looks for a dead front end


def add_parser(sub) -> None:
    p = sub.add_parser("sim", help="serve the simulated bench on loopback until stopped",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, help="bench config giving ports and world (default: config/bench.yaml)")
    p.add_argument("--speed", type=float, default=1.0, help="clock acceleration (default 1: real time)")
    p.add_argument("--ports", type=int, nargs=3, metavar=("CHAMBER", "TABLE", "GYRO"),
                   help="TCP ports (default 15020 15021 15022, or the config's)")
    p.add_argument("--gyro-link", choices=("can", "rs422"), default="can",
                   help="gyro frames as CAN over python-can's serial framing (default) or RS-422-style "
                        "binary frames (drivers/gyro_serial.py)")
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.config import load_bench_config
    from drivers.clock import BenchClock
    from drivers.logger_scpi import ScpiDaqSettings
    from drivers.sim.simulated_bench import SimulatedBench
    from drivers.sim.world_params import load_world_params

    loaded = load_bench_config(args.config)
    cfg = loaded.config
    sim_cfg = cfg.simulator
    if sim_cfg is None:
        print(f"{loaded.path}: no simulator section: this config describes real instruments", file=sys.stderr)
        return ExitCode.BAD_INPUT
    ports = tuple(args.ports or (cfg.chamber.port, _port_of(cfg.table.url, 15021), _port_of(cfg.gyro.channel, 15022)))
    try:
        world = load_world_params(loaded.resolve(sim_cfg.world))
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        bench = SimulatedBench(world, BenchClock(speed=args.speed),
                               seed=sim_cfg.seed, gyro_serial=sim_cfg.gyro_serial,
                               sample_rate_hz=sim_cfg.sample_rate_hz, latitude_deg=cfg.site.latitude_deg,
                               fixture_tilt_deg=cfg.site.fixture_tilt_deg, chamber_profile=cfg.chamber.profile,
                               table_dialect=cfg.table.dialect, gyro_layout=cfg.gyro.layout, ports=ports,
                               gyro_over_serial=args.gyro_link == "can",
                               gyro_rs422=args.gyro_link == "rs422",
                               logger_profile=getattr(cfg.logger, "profile", None),
                               logger_port=_logger_port(cfg.logger),
                               logger_scpi=isinstance(cfg.logger, ScpiDaqSettings))
    except ValueError as exc:   # a dialect or layout plugin the twin cannot simulate
        print(f"{loaded.path}: simulator: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        ends = bench.start()
    except OSError as exc:
        print(f"bench sim: cannot listen: {exc} (is another `bench sim` running? use --ports)", file=sys.stderr)
        return ExitCode.FAULT
    with bench.world.lock:
        bench.world.gyro.switch_on()
    print(f"chamber  Modbus TCP   127.0.0.1:{ends.chamber_port}  ({cfg.chamber.profile} register map)")
    print(f"table    ASCII lines  {ends.table_url}  ({cfg.table.dialect} dialect; VISA {ends.table_visa})")
    framing = "CAN (python-can serial framing)" if args.gyro_link == "can" else "RS-422-style frames"
    print(f"gyro     {framing}  {ends.gyro_channel}  serial {sim_cfg.gyro_serial}")
    if ends.logger_visa is not None:
        print(f"logger   SCPI lines   {ends.logger_visa}  (DAQ with a 20-channel card, "
              f"{len(bench.world.logger.params.spots)} spots on channels 101 ...)")
    elif ends.logger_port is not None:
        print(f"logger   Modbus TCP   127.0.0.1:{ends.logger_port}  ({cfg.logger.profile} register map, "
              f"{len(bench.world.logger.params.spots)} spots)")
    print(f"speed {args.speed:g}x; Ctrl-C to stop", flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    return serve(bench, stop)


def serve(bench, stop: threading.Event) -> int:
    """Serve a started drivers.sim SimulatedBench until `stop` is set or Ctrl-C (exit 0), or until one
    of its front ends dies (the bench logs which and why in one line): exit 6, its software failed."""
    death = None
    try:
        while not stop.is_set() and (death := bench.wait_death(DEATH_POLL_S)) is None:
            pass
    except KeyboardInterrupt:
        pass
    finally:
        bench.stop()
    print("simulated bench stopped")
    return ExitCode.OK if death is None else ExitCode.ERROR


def _logger_port(logger) -> int:
    """The port the twin's logger serves on: the Modbus module's `port`, or the port of the SCPI
    DAQ's socket resource (TCPIP::127.0.0.1::15024::SOCKET); 0 without a logger."""
    if logger is None:
        return 0
    if hasattr(logger, "port"):
        return logger.port
    parts = logger.resource.split("::")
    return int(parts[2]) if len(parts) == 4 and parts[2].isdigit() else 15024


def _port_of(url: str, default: int) -> int:
    tail = url.rsplit(":", 1)[-1]
    return int(tail) if tail.isdigit() else default
