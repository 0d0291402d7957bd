"""Bias parameters of the data sheet (IEEE Std 647) as known answers on the twin: procedures run on the
simulated bench at high speed (fixed seed), the truth derived from the twin's own bias law without
noise (drivers/sim/offline.py), the recovered value within its stated U; data that cannot give a
parameter is refused, naming the run."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import compensation as comp
from bench.config import load_bench_config
from bench.engine.start import start_run
from compensation.bias_temperature import NotAtEquilibrium, bias_temperature
from compensation.characterize import characterize_each
from compensation.datasheet import CharacterizedRun
from compensation.repeatability import repeatability
from compensation.warmup import SETTLED_S, WARMUP_BAND_DPH, NotSettled, warmup
from drivers.sim import offline
from drivers.sim.gyro_physics import GyroParams
from tests.conftest import REPO, UNIT, write_bench_config

SPEED = 2000               # bench s per wall s (8000 on a loaded 2-core machine let samples lag the clock)
TURN_ON_SIGMA_DPH = 0.05   # ten times the default, far above a 10 min bias mean's noise
# A unit whose thermal network and warm-up run ten times faster than the default's (slowest lag about
# 6 min instead of 1 h): equilibrium at each plateau within a short run. The truth is read off the
# same parameters.
FAST_LAGS = {"housing_tau_s": 120.0, "housing_from_block_tau_s": 480.0, "block_tau_s": 240.0,
             "block_from_source_tau_s": 960.0, "source_tau_s": 60.0, "convection_tau_s": 120.0,
             "warmup_fast_tau_s": 90.0, "warmup_slow_tau_s": 180.0}
FAST_UNIT = GyroParams(**FAST_LAGS)
FAST_WORLD = "gyro:\n" + "".join(f"  {key}: {value}\n" for key, value in FAST_LAGS.items())

# One switch-on, then plateaus held long enough (40 min, about 7 of the fast unit's slowest lags) for
# the monoblock to reach equilibrium.
PLATEAUS = """\
procedure:
  name: bias_plateaus
  version: "0.1"
  characterization: [bias_temperature]
steps:
  - move: {orientation: N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 3}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 60}
  - power_gyro: {power: on}
  - record: {duration_min: 30, segment: warmup_+20}
  - record: {duration_min: 10, segment: plateau_+20}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 3}
  - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 200, segment: ramp_down_-40}
  - record: {duration_min: 40, segment: approach_-40}
  - record: {duration_min: 10, segment: plateau_-40}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 3}
  - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 200, segment: ramp_up_+50}
  - record: {duration_min: 40, segment: approach_+50}
  - record: {duration_min: 10, segment: plateau_+50}
"""

WARMUP_RECORD_MIN = 180
WARMUP = f"""\
procedure:
  name: warmup_short
  version: "0.1"
  characterization: [warmup]
steps:
  - move: {{orientation: N}}
  - set_temperature: {{setpoint_c: 20, ramp_c_per_min: 3}}
  - soak: {{tolerance_c: 0.5, hold_min: 10, timeout_min: 60}}
  - power_gyro: {{power: on}}
  - record: {{duration_min: {WARMUP_RECORD_MIN}, segment: warmup_+20}}
"""

# Six power cycles of the fast unit at +20 degC: 5 min off, 10 min warm-up, 10 min settled bias.
CYCLES = """\
procedure:
  name: turn_on_short
  version: "0.1"
  characterization: [repeatability]
steps:
  - move: {orientation: N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 3}
  - loop:
      over: {n: [1, 2, 3, 4, 5, 6]}
      steps:
        - power_gyro: {power: off}
        - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 60}
        - power_gyro: {power: on}
        - record: {duration_min: 10, segment: "warmup_+20_${n}"}
        - record: {duration_min: 10, segment: "settled_+20_${n}"}
"""


def bench_run(folder: Path, procedure: str | Path, world: str = "", duration_scale: float = 1.0,
              seed: int = 7) -> CharacterizedRun:
    """`procedure` (YAML text or a path) run on the simulated bench with `world` as its world model."""
    folder.mkdir(parents=True, exist_ok=True)
    config = write_bench_config(folder, speed=SPEED, sample_rate_hz=0.5)
    config.write_text(config.read_text().replace("seed: 7", f"seed: {seed}"))   # another night's twin
    (folder / "world_sim.yaml").write_text(world)
    if isinstance(procedure, str):
        path = folder / "procedure.yaml"
        path.write_text(procedure)
        procedure = path
    outcome = start_run(load_bench_config(config), procedure, UNIT, runs_dir=folder / "runs",
                        duration_scale=duration_scale)
    assert outcome.status == "completed", outcome.message
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", comp.LoadWarning)
        frame = comp.load(outcome.run_dir)
    return CharacterizedRun(outcome.run_dir.name, frame.attrs["metadata"]["procedure"]["name"], frame)


def settled_law(air_c: float, params: GyroParams = GyroParams(), hours: float = 20.0) -> tuple[float, float]:
    """(bias deg/h, monoblock T1/T2 mean degC) of the twin's noise-free law at equilibrium at `air_c`,
    the switch-on's draw taken off."""
    run = offline.simulate_with_truth([offline.Phase(hours * 3600.0, air_c, 0.0)], gyro_params=params,
                                      seed=1, sample_rate_hz=1.0)
    end = slice(-1800, None)
    bias = run.truth["bias_true_dph"].to_numpy()[end].mean() - run.turn_on.bias_offset_dph
    block = 0.5 * (run.frame["t1_c"].to_numpy() + run.frame["t2_c"].to_numpy())[end].mean()
    return float(bias), float(block)


# --- bias temperature sensitivity ----------------------------------------------------------------

@pytest.fixture(scope="module")
def plateau_run(tmp_path_factory) -> CharacterizedRun:
    return bench_run(tmp_path_factory.mktemp("plateaus"), PLATEAUS, world=FAST_WORLD)


def test_the_sensitivity_of_the_twins_settled_bias_law_is_recovered_within_U(plateau_run):
    law = [settled_law(t, FAST_UNIT, hours=3.0) for t in (-40.0, 20.0, 50.0)]
    truth = np.polyfit([block for _, block in law], [bias for bias, _ in law], 1)[0]
    parameters, notes = characterize_each([(plateau_run, ["bias_temperature"])])   # as registered
    sensitivity, change = parameters
    print(f"sensitivity {sensitivity.value:.6f} +/- {sensitivity.u_k2:.6f} deg/h/degC, truth {truth:.6f}; "
          f"change {change.value:.4f} +/- {change.u_k2:.4f} deg/h")
    assert sensitivity.key == "bias_temperature_sensitivity_dph_per_c" and sensitivity.runs == (plateau_run.name,)
    assert abs(sensitivity.value - truth) <= sensitivity.u_k2
    assert sensitivity.u_k2 < 0.2 * truth   # a measurement, not a shrug
    true_change = max(b for b, _ in law) - min(b for b, _ in law)
    assert abs(change.value - true_change) <= change.u_k2


def test_plateaus_not_at_equilibrium_are_refused_naming_the_run(tmp_path):
    """The shipped short sweep's 30 min plateaus (cut to 1 %) follow a chamber that just stopped moving."""
    run = bench_run(tmp_path, REPO / "procedures/short_sweep.yaml", duration_scale=0.01)
    with pytest.warns(NotAtEquilibrium) as left_out, pytest.raises(match=run.name):
        bias_temperature([run])
    assert {str(w.message).split(": ")[1].split()[0] for w in left_out} == {"plateau_-40", "plateau_+50",
                                                                              "plateau_+20"}


# --- warm-up time --------------------------------------------------------------------------------

def true_warmup_s(params: GyroParams) -> float:
    """The warm-up time of the twin's noise-free bias law over the same record, by the same definition."""
    run = offline.simulate_with_truth([offline.Phase(WARMUP_RECORD_MIN * 60.0, 20.0, 0.0)], gyro_params=params,
                                      seed=1, sample_rate_hz=1.0)
    t, bias = run.frame["time_s"].to_numpy(), run.truth["bias_true_dph"].to_numpy()
    outside = np.abs(bias - bias[t > t[-1] - SETTLED_S].mean()) > WARMUP_BAND_DPH
    return float(t[np.flatnonzero(outside)[-1]])


def test_the_warm_up_time_of_known_warm_up_exponentials_is_recovered_within_U(tmp_path):
    params = GyroParams(turn_on_warmup_sigma=0.0)   # the switch-on draws nominal exponentials
    run = bench_run(tmp_path, WARMUP, world="gyro:\n  turn_on_warmup_sigma: 0.0\n")
    (time,) = warmup([run])
    truth = true_warmup_s(params)
    # the exponentials alone: 0.3 exp(-t/900) + 0.15 exp(-t/1800) = band
    t = np.arange(0.0, 20000.0)
    alone = t[np.flatnonzero(params.warmup_fast_dph * np.exp(-t / params.warmup_fast_tau_s)
                             + params.warmup_slow_dph * np.exp(-t / params.warmup_slow_tau_s)
                             > WARMUP_BAND_DPH)[-1]]
    print(f"warm-up {time.value:.0f} +/- {time.u_k2:.0f} s, truth (law) {truth:.0f} s, "
          f"exponentials alone {alone:.0f} s")
    assert time.key == "warmup_time_s_20c"
    assert abs(time.value - truth) <= time.u_k2
    assert time.u_k2 < truth   # one switch-on: the noise at a slow crossing leaves U about half the value


def test_a_record_too_short_to_settle_gives_no_warm_up_time(tmp_path):
    run = bench_run(tmp_path, WARMUP.replace(f"duration_min: {WARMUP_RECORD_MIN}", "duration_min: 50"))
    with pytest.warns(NotSettled), pytest.raises(match=run.name):
        warmup([run])


# --- turn-on repeatability -----------------------------------------------------------------------

def test_a_switch_on_scatter_set_in_the_world_is_recovered_as_the_repeatability(tmp_path):
    run = bench_run(tmp_path, CYCLES, world=FAST_WORLD + f"  turn_on_bias_sigma_dph: {TURN_ON_SIGMA_DPH}\n")
    (figure,) = repeatability([run])
    print(f"repeatability {figure.value:.4f} +/- {figure.u_k2:.4f} deg/h, truth {TURN_ON_SIGMA_DPH}; {figure.method}")
    assert figure.key == "turn_on_repeatability_dph_20c"
    assert abs(figure.value - TURN_ON_SIGMA_DPH) <= figure.u_k2
    low, high = (float(x) for x in figure.method.split("interval")[1].split("dof)")[1].split("deg/h")[0].split("..."))
    assert low <= TURN_ON_SIGMA_DPH <= high


def test_one_switch_on_is_refused_as_repeatability_naming_the_run(plateau_run):
    with pytest.raises(match=plateau_run.name):
        repeatability([plateau_run])



def test_repeatability_pools_the_switch_ons_of_several_nights(tmp_path):
    world = FAST_WORLD + f"  turn_on_bias_sigma_dph: {TURN_ON_SIGMA_DPH}\n"
    three = CYCLES.replace("[1, 2, 3, 4, 5, 6]", "[1, 2, 3]")
    nights = [bench_run(tmp_path / f"night{seed}", three, world=world, seed=seed) for seed in (11, 12)]
    (figure,) = repeatability(nights)
    print(f"two nights: repeatability {figure.value:.4f} +/- {figure.u_k2:.4f} deg/h, truth {TURN_ON_SIGMA_DPH}")
    assert figure.runs == tuple(night.name for night in nights) and "of 6 switch-ons" in figure.method
    assert abs(figure.value - TURN_ON_SIGMA_DPH) <= figure.u_k2
