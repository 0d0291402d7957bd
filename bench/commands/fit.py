"""`bench fit FILE_OR_RUN...`: fit models (1), (3), (4), compare them, write the calibration file."""

import argparse
import contextlib
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

from bench.exit_codes import ExitCode

MODEL_CHOICES = ("1", "3", "4", "all")
SENSOR_CHOICES = ("t1_c", "t2_c", "housing_c")   # compensation.inputs.TEMPERATURE_COLUMNS, kept import-free
METRICS = (("drift_pp_dph", "drift pp", "{:.4f}"), ("bias_stability_100s_dph", "1σ 100s", "{:.4f}"),
           ("arw_dpsh", "ARW °/√h", "{:.4f}"), ("bias_instability_dph", "bias inst", "{:.4f}"))


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "fit", help="fit the temperature-drift models and write calibration.json",
        description="Fit models (1), (3), (4) on recordings (run folders, .mcap) or CSV files, print "
                    "raw vs compensated metrics side by side (fit and validation data) and write the "
                    "calibration file of the chosen model (with --model all: the one with the least "
                    "leave-one-run-out drift when two or more runs are fitted, else the least drift on "
                    "the fit data; the held-back --validate data is only reported, never used to choose).")
    parser.add_argument("inputs", nargs="+", type=Path, metavar="FILE_OR_RUN", help="data to fit on")
    parser.add_argument("--model", choices=MODEL_CHOICES, default="all", help="model to fit (default: all)")
    parser.add_argument("--validate", nargs="+", type=Path, default=[], metavar="FILE_OR_RUN",
                        help="held-back data to evaluate the fit on (e.g. a thermal profile not fitted); a "
                             "recording's validated residual, the acceptance's drift measurand with its U "
                             "(k=2), is printed and written into the calibration file")
    parser.add_argument("--unit-types", type=Path, default=None,
                        help="the unit type's measurand for the validated residual (default config/unit_types.yaml)")
    parser.add_argument("--leave-one-out", action="store_true",
                        help="also evaluate each fit run under a fit on the other runs (always done, and "
                             "used to choose the model, when two or more runs are fitted)")
    parser.add_argument("--out", type=Path, default=Path("calibration.json"),
                        help="calibration file to write (default: calibration.json)")
    parser.add_argument("--sensors", type=sensor_choice, default=None, metavar="T1,T2[,T_K]",
                        help="the calibration's sensors (as `bench sensors` chooses them): dT = T1 - T2, "
                             "model (1) on T1, and T_K (default housing_c); each a logger channel's name or "
                             f"one of {', '.join(SENSOR_CHOICES)}")
    parser.add_argument("--force", action="store_true",
                        help="write the calibration even when the fit is numerically meaningless "
                             "(condition number above 1e8, or less than 3 low-pass cutoff periods of data)")
    add_data_options(parser)
    parser.set_defaults(func=run)


def add_data_options(parser: argparse.ArgumentParser) -> None:
    """Options shared with `bench apply`: how inputs are read and processed."""
    parser.add_argument("--map", default=None, metavar="CANONICAL=SOURCE,...|FILE.yaml",
                        help="CSV column names, e.g. rate_dph=w,t1_c=temp_a (or a YAML mapping)")
    parser.add_argument("--rate-hz", type=positive("Hz"), default=1.0,
                        help="rate of the canonical frame built from recordings, Hz (default 1)")
    parser.add_argument("--lowpass-s", type=positive("s"), default=None,
                        help="low-pass cutoff period, s (default 1800; apply: the calibration's)")
    parser.add_argument("--omega0", choices=("given", "segment"), default=None,
                        help="Omega_0 from table angles / omega0_dph column (given, default) or "
                             "estimated as the mean of each segment (segment: for data without a reference "
                             "rate; it removes any plateau-to-plateau or orientation bias, so acceptance "
                             "never uses it: the report always takes Omega_0 from the table geometry)")
    parser.add_argument("--sensor", choices=SENSOR_CHOICES, default="t1_c",
                        help="model (1)'s temperature column (default t1_c)")


def sensor_choice(text: str) -> tuple[str, ...]:
    """argparse type: T1,T2[,T_K] as frame columns (a logger channel's name becomes logger.<name>)."""
    names = [n.strip() for n in text.split(",")]
    if len(names) not in (2, 3) or not all(names):
        raise argparse.ArgumentTypeError(f"expected T1,T2 or T1,T2,T_K, got {text!r}")
    columns = tuple(n if n in SENSOR_CHOICES else f"logger.{n}" for n in names)   # compensation.inputs.LOGGER_PREFIX
    return columns if len(columns) == 3 else (*columns, "housing_c")


def positive(unit: str):
    """argparse type: a finite number above zero, in `unit`."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"must be a positive number of {unit}, got {text!r}")
        return value
    return parse


@contextlib.contextmanager
def reported_warnings() -> Iterator[None]:
    """Show library warnings (data gaps, collinearity) as plain `warning:` lines on the console."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(f"warning: {w.message}", file=sys.stderr)


def load_inputs(paths: list[Path], args: argparse.Namespace) -> list:
    from compensation import load, parse_column_map
    mapping = parse_column_map(args.map)
    return [load(p, rate_hz=args.rate_hz, column_map=mapping) for p in paths]


def run(args: argparse.Namespace) -> int:
    import compensation as comp
    from compensation.row_file import ScratchError
    from reports.unit_types import UnitTypeError
    from reports.validation import validated_drifts
    sensors = {} if args.sensors is None else {"model1_sensor": args.sensors[0], "dt_pair": args.sensors[:2],
                                               "housing_sensor": args.sensors[2]}
    processing = comp.Processing(lowpass=comp.LowPass(args.lowpass_s or comp.LowPass().cutoff_period_s),
                                 **{"model1_sensor": args.sensor, **sensors}, omega0=args.omega0 or "given")
    models = ("1", "3", "4") if args.model == "all" else (args.model,)
    try:
        with reported_warnings():
            frames = load_inputs(args.inputs, args)
            held_back = load_inputs(args.validate, args)
            results = {}
            for model in models:
                fitted = comp.fit(frames, model, processing)
                results[model] = (fitted, comp.evaluate(fitted, frames),
                                  comp.evaluate(fitted, held_back) if held_back else None,
                                  comp.leave_one_run_out(frames, model, processing)
                                  if args.leave_one_out or len(frames) >= 2 else None)
    except (comp.LoadError, ValueError, KeyError) as failure:
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except ScratchError as failure:
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    print(processing.lowpass.describe())
    print_comparison(results)
    # Choose without looking at the held-back runs, so their figures stay an honest cross-check.
    chosen = min(results, key=lambda m: (results[m][3] or results[m][1]).worst.compensated.drift_pp_dph)
    fitted, on_fit, on_validation, _ = results[chosen]
    print_fit(fitted)
    print_segments(f"model ({chosen}), fit data", on_fit)
    if on_validation is not None:
        print_segments(f"model ({chosen}), validation data", on_validation)
    try:
        validated, skipped = validated_drifts(fitted, held_back, args.unit_types)
    except (UnitTypeError, ValueError) as failure:
        print(f"error: {failure}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    for reason in skipped:
        print(f"warning: {reason}", file=sys.stderr)
    print_validated(chosen, validated)
    reasons = comp.unusable_reasons(fitted, frames)
    if reasons and not args.force:
        print(refusal(args, chosen, reasons), file=sys.stderr)
        return ExitCode.BAD_INPUT
    for reason in reasons:
        print(f"warning: --force: writing a meaningless calibration: {reason}", file=sys.stderr)
    record = comp.calibration_record(fitted, on_fit, [s for f in frames for s in f.attrs["sources"]],
                                     on_validation, [s for f in held_back for s in f.attrs["sources"]],
                                     [v.as_dict() for v in validated] if held_back else None)
    try:
        comp.write_calibration(args.out, record)
    except OSError as failure:
        print(f"error: cannot write {args.out}: {failure}", file=sys.stderr)
        return ExitCode.ERROR
    print(f"wrote {args.out} (model ({chosen}))")
    return ExitCode.OK


def refusal(args: argparse.Namespace, model: str, reasons: list[str]) -> str:
    """Why the calibration is not written, and what to do instead."""
    inputs = ", ".join(map(str, args.inputs))
    return (f"error: not writing {args.out}: model ({model}) fitted on {inputs} is numerically "
            f"meaningless: {'; '.join(reasons)}. Record longer runs (hours, sweeping temperature), "
            "or fit fewer terms with --model 1; --force writes it anyway.")


def _cell(value: float, fmt: str = "{:.4f}") -> str:
    return "-" if value != value else fmt.format(value)


def print_comparison(results: dict) -> None:
    """Raw vs each model, fit and validation data side by side (worst run), deg/h."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="raw vs compensated, worst run (deg/h unless noted)")
    table.add_column("data")
    table.add_column("signal")
    for _, title, _ in METRICS:
        table.add_column(title, justify="right")
    table.add_column("gain", justify="right")
    sections = (("fit", 1), ("valid.", 2), ("LOO", 3))
    for name, index in sections:
        evaluations = {m: r[index] for m, r in results.items() if r[index] is not None}
        if not evaluations:
            continue
        first = next(iter(evaluations.values())).worst
        table.add_row(name, "raw", *(_cell(getattr(first.raw, k), f) for k, _, f in METRICS), "")
        for model, evaluation in evaluations.items():
            worst = evaluation.worst
            table.add_row("", f"({model})",
                          *(_cell(getattr(worst.compensated, k), f) for k, _, f in METRICS),
                          _cell(worst.improvement, "{:.1f}x"))
        table.add_section()
    Console().print(table)


def print_fit(fitted) -> None:
    """Coefficients with standard errors, F(t) and the collinearity figure."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"model ({fitted.model.name}): {fitted.model.formula}")
    for column in ("coefficient", "term", "value", "std. error", "unit"):
        table.add_column(column, justify="right" if column in ("value", "std. error") else "left")
    for c in fitted.coefficients:
        table.add_row(c.name, c.regressor, f"{c.value:.6g}", f"{c.stderr:.3g}", c.unit)
    console = Console()
    console.print(table)
    if fitted.warmup is not None:
        console.print(f"F(t) = {fitted.warmup.formula}, tau = {fitted.warmup.tau_s:.0f} s "
                      f"(form chosen by {fitted.warmup_chosen_by})")
    console.print(f"condition number {fitted.condition_number:.3g}, {fitted.n_samples} samples, "
                  f"residual rms {fitted.residual_rms_dph:.4f} deg/h")


def print_validated(model: str, validated: list) -> None:
    """The validated residual: the acceptance's drift measurand of each held-out run, deg/h."""
    if not validated:
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"model ({model}), validated residual on held-out runs: acceptance drift (deg/h p-p)",
                  caption="; ".join(dict.fromkeys(v.measurand for v in validated)))
    for column in ("run", "drift", "U (k=2)"):
        table.add_column(column, justify="left" if column == "run" else "right")
    for v in validated:
        d = v.as_dict()
        table.add_row(v.run, _cell(d["drift_dph"]), _cell(d["expanded_dph"]))
    Console().print(table)


def print_segments(title: str, evaluation) -> None:
    """Per run and per segment drift, raw and compensated, deg/h."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{title}: drift pp per segment (deg/h)")
    for column in ("run", "segment", "raw", "compensated", "improvement"):
        table.add_column(column, justify="left" if column in ("run", "segment") else "right")
    for run in evaluation.runs:
        for comparison in (run.whole, *run.segments):
            table.add_row(run.run, comparison.label, _cell(comparison.raw.drift_pp_dph),
                          _cell(comparison.compensated.drift_pp_dph),
                          _cell(comparison.improvement, "{:.1f}x"))
        table.add_section()
    Console().print(table)
