"""`bench`: the command line of the gyro calibration bench.

Each subcommand lives in its own module exposing `add_parser(subparsers)` and `run(args) -> int`;
heavy imports (pandas, matplotlib, the drivers) happen inside `run`, so `bench --help` is quick.
"""

import argparse
import importlib
import logging
import os
import sys

from bench.engine.lock import BenchBusy
from bench.engine.logfile import crash_log, log_to_terminal, logged_in, one_line
from bench.exit_codes import ExitCode
from bench.station import LOOKUP

# Subcommand modules, in the order a user meets them.
COMMANDS = (
    "bench.commands.init",
    "bench.commands.demo",
    "bench.commands.run",
    "bench.commands.serve",
    "bench.commands.validate",
    "bench.commands.check",
    "bench.commands.sim",
    "bench.commands.inspect",
    "bench.commands.recover",
    "bench.commands.fit",
    "bench.commands.sensors",
    "bench.commands.datasheet",
    "bench.commands.apply",
    "bench.commands.report",
    "bench.commands.compare",
    "bench.commands.attach",
    "bench.commands.nightly",
    "bench.commands.history",
    "bench.commands.sign",
    "bench.commands.sync", "bench.commands.db",   # the lab's shared store (bench/store/)
)

DESCRIPTION = """\
Ring laser gyro temperature calibration bench (RL-16).

Runs procedure files on the climatic chamber, the two-axis table and the gyro, records MCAP,
fits the temperature-drift compensation and writes the acceptance report. Without hardware the
default bench config (config/bench.yaml) runs a simulated bench on loopback.

typical use:
  bench init lab && cd lab
  bench validate procedures/thermal_sweep.yaml
  bench run procedures/thermal_sweep.yaml --unit RL16-0042
  bench fit runs/RL16-0042/*_thermal_sweep --validate runs/RL16-0042/*_orientation_4x4
  bench report runs/RL16-0042/*_thermal_sweep runs/RL16-0042/*_orientation_4x4

{LOOKUP}
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench", description=DESCRIPTION.format(LOOKUP=LOOKUP),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        try:
            return _command(argv)
        finally:   # --help too: a reader gone early (`bench history ... | head`) is caught here, not at exit
            sys.stdout.flush()
    except BrokenPipeError:
        # Python's docs (signal, "Note on SIGPIPE"): point stdout at devnull so the flush at exit
        # cannot raise again, and end as a process killed by SIGPIPE would.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return ExitCode.PIPE_CLOSED


def _command(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    log_to_terminal(logging.DEBUG if args.verbose else logging.INFO)
    for noisy in ("can", "matplotlib", "asyncio", "fontTools"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    # pymodbus logs every missed reply at ERROR with a frame dump; our drivers report them once, typed.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    from bench.yamlfile import InputError
    said = f"bench {args.command}:"
    try:
        return int(args.func(args))
    except InputError as exc:   # bad config or procedure: a person must fix the file; nothing was touched
        print(f"{said} {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except BenchBusy as exc:    # every command that takes the bench lock: run, demo, nightly, recover, check
        print(f"{said} {exc}", file=sys.stderr)
        return ExitCode.BUSY
    except KeyboardInterrupt:
        print(f"{said} interrupted", file=sys.stderr)
        return ExitCode.INCOMPLETE
    except BrokenPipeError:
        raise   # main's: the reader left, nothing went wrong here
    except Exception as exc:    # a bug or an unforeseen failure: never exit 1, which reads "the unit FAILED"
        where = logged_in(exc) or crash_log(exc, args.command)
        print(f"{said} software error: {one_line(exc)}; "
              + (f"traceback in {where}" if where else "no log file could be written"), file=sys.stderr)
        return ExitCode.ERROR


if __name__ == "__main__":
    sys.exit(main())
