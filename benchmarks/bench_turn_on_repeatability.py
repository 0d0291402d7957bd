"""The shipped turn-on repeatability procedure on the shipped simulated bench (its speed, 1000x unless
given; duration scale 1.0 unless given): the bench time at 1x, the wall time of the run, and the bias
parameters its data gives, beside the twin's truth where the default world states one.

    .venv/bin/python benchmarks/bench_turn_on_repeatability.py [SPEED] [DURATION_SCALE]
"""

import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import yaml

import compensation as comp
from bench.config import load_bench_config
from bench.engine.start import start_run
from compensation.characterize import characterize_each
from compensation.datasheet import CharacterizedRun
from drivers.sim.gyro_physics import GyroParams

ROOT = Path(__file__).resolve().parents[1]


def main(speed: float, duration_scale: float) -> None:
    folder = tempfile.mkdtemp(prefix="bench_repeatability_")   # kept: the run folder is worth a look
    config = yaml.safe_load((ROOT / "config/bench.yaml").read_text())
    config.update(station=f"bench-repeatability-{os.getpid()}", speed=speed, runs_dir=str(Path(folder) / "runs"))
    config["simulator"]["world"] = str(ROOT / "config/world_sim.yaml")
    path = Path(folder) / "bench.yaml"
    path.write_text(yaml.safe_dump(config))
    procedure = ROOT / "procedures/turn_on_repeatability.yaml"
    wall = time.perf_counter()
    outcome = start_run(load_bench_config(path), procedure, "RL16-0042", duration_scale=duration_scale)
    wall = time.perf_counter() - wall
    print(f"{procedure.name}: {outcome.status}, speed {speed:g}, duration scale {duration_scale:g}: "
          f"{wall:.0f} s wall; {outcome.message} ({outcome.run_dir})")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        frame = comp.load(outcome.run_dir)
        bench_s = frame.attrs["chamber"].time_s
        run = CharacterizedRun(outcome.run_dir.name, "turn_on_repeatability", frame)
        parameters, notes = characterize_each([(run, ["repeatability", "warmup", "bias_temperature"])])
    print(f"{len(frame)} rows of 1 s; chamber profile {len(bench_s)} points")
    for w in seen:
        print(f"warning: {w.message}")
    for note in notes:
        print(f"refused: {note}")
    for p in parameters:
        print(f"{p.key}: {p.value:.6g} +/- {p.u_k2:.3g} {p.unit}   [{p.method}]")
    print(f"truth: turn_on_bias_sigma_dph {GyroParams().turn_on_bias_sigma_dph} (switch-on offsets; the "
          f"warm-up scale {GyroParams().turn_on_warmup_sigma} adds a little); the settled law's sensitivity: "
          "tests/test_bias_parameters.py (settled_law; 0.003057 deg/h/degC on main at 0febe1c)")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1000.0, float(sys.argv[2]) if len(sys.argv) > 2 else 1.0)
