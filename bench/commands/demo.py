"""`bench demo`: the whole job on the simulated bench, as a user would do it by hand.

Calibrate, then verify on independent runs (DESIGN.md, acceptance): runs the shipped
procedures/thermal_sweep.yaml for unit RL16-0042 (unattended), then, each after its own switch-on,
procedures/short_sweep.yaml and procedures/orientation_4x4.yaml; fits the compensation on the
sweep alone and validates it on the short sweep, a profile it was not fitted on (`bench fit SWEEP
--validate SHORT`: the validated residual with its U); the unit is judged on the two verification
runs (`bench report`); the fitted sweep is shown in the report but never judged. Last,
procedures/scale_factor.yaml on the rate table: with the 4+4's noise model it fills the report's data
sheet (IEEE Std 647). Runs go to the station folder's runs/ (see `bench --help`).
Prints where everything is.

`bench demo --revision`: PAPER.md's experiment 3 instead: procedures/design_revision.yaml on the
unit of the bench config (before) and on the revised unit of config/bench_revised.yaml beside it
(after, its world's drift cut by a known 3x), then `bench compare` of the two.

`bench demo --placement`: PAPER.md's experiment 2 instead: three static runs of
procedures/sensor_placement.yaml on the bench with the temperature logger (config/bench_logger.yaml
beside the bench config, else the shipped one), each its own switch-on, then `bench sensors`: which
logger channels compensate best and how many are needed, with the placement report (PDF).
"""

import argparse
import shlex
import sys
import time
from pathlib import Path

from bench.commands.run import positive_float


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="calibration sweep, verification runs, scale factor, fit, PDF report",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--unit", default="RL16-0042", help="unit serial (the simulated gyro reports RL16-0042)")
    p.add_argument("--runs-dir", type=Path, help="where run folders go (default: the bench config's, the "
                                                 "station folder's runs/)")
    p.add_argument("--speed", type=positive_float, help="clock acceleration (default: the bench config's, 1000)")
    p.add_argument("--config", type=Path, help="bench config (default: the station's config/bench.yaml, simulated)")
    p.add_argument("--duration-scale", type=positive_float, default=1.0, metavar="F",
                   help="shorten record/soak-hold durations (e.g. 0.2 for a quick look; the report then says "
                        "INCOMPLETE: a shortened run is not the procedure as written)")
    p.add_argument("--serve", action="store_true", help="show the status page (bench serve, on loopback at the "
                                                        "bench config's serve.port) while the demo runs")
    experiment = p.add_mutually_exclusive_group()
    experiment.add_argument("--revision", action="store_true",
                            help="experiment 3: a unit before and after a design revision, and their comparison "
                                 "report")
    experiment.add_argument("--placement", action="store_true",
                            help="experiment 2: three static runs with the temperature logger, then the sensor "
                                 "ranking and its placement report")
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.commands import invoke
    from bench.config import load_bench_config
    from bench.engine.runner import RunStatus
    from bench.engine.start import start_run
    from bench.exit_codes import ExitCode
    from bench.shipped import procedures_dir

    loaded = load_bench_config(args.config, speed=args.speed)
    if not loaded.config.simulated:
        print(f"bench demo runs on the simulated bench only; {loaded.path} has real instruments", file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.serve:
        from bench.commands.serve import station_app
        from bench.web.server import serve_beside
        port = loaded.config.serve.port
        serve_beside(station_app(loaded, runs_dir=args.runs_dir), "127.0.0.1", port)
        print(f"status page: http://127.0.0.1:{port}/ (while the demo runs)", file=sys.stderr)
    t0 = time.monotonic()

    def record(name: str, on=loaded, unit: str = args.unit):
        print(f"== bench run procedures/{name}.yaml --unit {unit}" + ("" if on is loaded else f" --config {on.path}"))
        # every run where the bench config's go: the revised unit's config may be the shipped one
        outcome = start_run(on, procedures_dir() / f"{name}.yaml", unit, speed=args.speed,
                            unattended=True, duration_scale=args.duration_scale,
                            runs_dir=args.runs_dir or loaded.runs_dir)
        print(f"   {outcome.status}: {outcome.message} ({time.monotonic() - t0:.0f} s so far)")
        return outcome

    if args.revision:
        return revision(args, loaded, record, t0)
    if args.placement:
        return placement(args, loaded, record, t0)
    folders = []
    for name in CALIBRATION + VERIFICATION + CHARACTERIZATION:
        outcome = record(name)
        if outcome.status != RunStatus.COMPLETED:
            return outcome.exit_code
        folders.append(outcome.run_dir)
    status = fit(folders, invoke)
    if status != ExitCode.OK:
        return status
    calibration, report = calibration_path(folders), folders[-1] / "report.pdf"
    runs = [str(f) for f in folders]
    print(f"== bench report {' '.join(runs)} --calibration {calibration}")
    status = invoke("report", [*runs, "--calibration", str(calibration), "--out", str(report)])
    listed = "\n              ".join(runs)
    print(f"\ndemo done in {time.monotonic() - t0:.0f} s wall\n  recordings  {listed}\n"
          f"  calibration {calibration} (fitted on the first, validated on the second; the others verify)\n"
          f"  report      {report}")
    return status


def beside(loaded, name: str, speed: float | None):
    """The bench config `name` beside the bench config in use, else the shipped one."""
    from bench.config import load_bench_config
    from bench.shipped import config_dir

    path = loaded.path.parent / name
    return load_bench_config(path if path.exists() else config_dir() / name, speed=speed)


def placement(args, loaded, record, t0: float) -> int:
    """Experiment 2: PLACEMENT_RUNS static runs on the logger bench, then `bench sensors`."""
    from bench.commands import invoke
    from bench.engine.runner import RunStatus

    logger_bench = beside(loaded, LOGGER_BENCH, args.speed)
    folders = []
    for _ in range(PLACEMENT_RUNS):
        outcome = record(PLACEMENT, logger_bench, logger_bench.config.simulator.gyro_serial)
        if outcome.status != RunStatus.COMPLETED:
            return outcome.exit_code
        folders.append(outcome.run_dir)
    pdf, ranking = folders[-1] / "sensors.pdf", folders[-1] / "sensors.json"
    runs = [str(f) for f in folders]
    print(f"== bench sensors {' '.join(runs)} --pdf {pdf} --json {ranking}")
    status = invoke("sensors", [*runs, "--pdf", str(pdf), "--json", str(ranking)])
    listed = "\n              ".join(runs)
    print(f"\ndemo done in {time.monotonic() - t0:.0f} s wall\n  recordings  {listed}\n"
          f"  placement   {pdf} (ranking also in {ranking})")
    return status


def revision(args, loaded, record, t0: float) -> int:
    """Experiment 3: the design_revision procedure on the unit before and after, then `bench compare`."""
    from bench.commands import invoke
    from bench.engine.runner import RunStatus

    revised = beside(loaded, REVISED_BENCH, args.speed)
    folders = []
    for on in (loaded, revised):
        outcome = record(REVISION, on, on.config.simulator.gyro_serial)
        if outcome.status != RunStatus.COMPLETED:
            return outcome.exit_code
        folders.append(outcome.run_dir)
    out = folders[-1] / "comparison.pdf"
    labels = ["--label", "before the revision", "--label", "after the revision"]
    print(f"== bench compare {folders[0]} --vs {folders[1]} {shlex.join(labels)}")
    status = invoke("compare", [str(folders[0]), "--vs", str(folders[1]), *labels, "--out", str(out)])
    print(f"\ndemo done in {time.monotonic() - t0:.0f} s wall\n  before      {folders[0]}\n"
          f"  after       {folders[1]}\n  comparison  {out}")
    return status


REVISION = "design_revision"
REVISED_BENCH = "bench_revised.yaml"   # beside the bench config, else the shipped one
PLACEMENT = "sensor_placement"
LOGGER_BENCH = "bench_logger.yaml"     # beside the bench config, else the shipped one
PLACEMENT_RUNS = 3                     # leave-one-run-out validates each choice on two others' fit
CALIBRATION = ("thermal_sweep",)                  # fitted
VERIFICATION = ("short_sweep", "orientation_4x4")  # judged, each from its own switch-on
CHARACTERIZATION = ("scale_factor",)              # the data sheet's (with the 4+4's noise model)


def calibration_path(folders: list[Path]) -> Path:
    return folders[0] / "calibration.json"


def fit(folders, invoke) -> int:
    """Fit on the calibration runs, validate on the first verification run (a profile not fitted)."""
    runs = [str(f) for f in folders[:len(CALIBRATION)]]
    held_out = str(folders[len(CALIBRATION)])
    print(f"== bench fit {' '.join(runs)} --validate {held_out}")
    status = invoke("fit", [*runs, "--model", "all", "--validate", held_out,
                            "--out", str(calibration_path(folders))])
    if status != 0:
        print(f"fit failed (exit {status})", file=sys.stderr)
    return status
