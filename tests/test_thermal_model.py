"""Thermal profiles identify the model (issue 13): known answers on the twin.

Shortened profiles (+5 -> +20 -> +35 -> +20 degC, +20 degC reached from below and from above) at
three ramp rates, on a twin whose thermal lags are a tenth of the shipped unit's and whose noise is
a third, so a profile settles in bench minutes and runs in seconds; the hysteresis is a known truth
set in the world config. Fixed seeds (the bench config's simulator seed).
"""

import json
from pathlib import Path

import pytest

import compensation as comp
from bench.commands import invoke
from bench.config import load_bench_config
from bench.engine.runner import RunStatus
from bench.engine.start import start_run
from compensation.characterize import characterize_each
from compensation.datasheet import CharacterizationError, CharacterizedRun
from tests.conftest import UNIT, write_bench_config

FAST_THERMAL_WORLD = """\
gyro:
  housing_tau_s: 120.0
  housing_from_block_tau_s: 480.0
  block_tau_s: 240.0
  block_from_source_tau_s: 960.0
  source_tau_s: 60.0
  convection_tau_s: 120.0
  warmup_fast_tau_s: 90.0
  warmup_slow_tau_s: 180.0
  arw_deg_per_rt_h: 0.001
  instability_sigma_dph: [0.001, 0.001, 0.001]
  hysteresis_dph: {hysteresis}
"""

PROFILE = """\
procedure:
  name: profile_{name}
  version: "0.1"
  characterization: [thermal_model]
steps:
  - move: {{orientation: N}}
  - set_temperature: {{setpoint_c: 5, ramp_c_per_min: 3}}
  - soak: {{tolerance_c: 0.5, hold_min: 30, timeout_min: 60}}
  - power_gyro: {{power: on}}
  - record: {{duration_min: 20, segment: warmup}}
  - set_temperature: {{setpoint_c: 20, ramp_c_per_min: {rate}}}
  - soak: {{tolerance_c: 0.5, hold_min: 2, timeout_min: 60, segment: ramp_up_+20}}
  - soak: {{tolerance_c: 0.5, hold_min: 20, timeout_min: 60}}
  - record: {{duration_min: 30, segment: plateau_up_+20}}
  - set_temperature: {{setpoint_c: 35, ramp_c_per_min: {rate}}}
  - soak: {{tolerance_c: 0.5, hold_min: 2, timeout_min: 60, segment: ramp_up_+35}}
  - record: {{duration_min: 10, segment: plateau_+35}}
  - set_temperature: {{setpoint_c: 20, ramp_c_per_min: {rate}}}
  - soak: {{tolerance_c: 0.5, hold_min: 2, timeout_min: 60, segment: ramp_down_+20}}
  - soak: {{tolerance_c: 0.5, hold_min: 20, timeout_min: 60}}
  - record: {{duration_min: 30, segment: plateau_down_+20}}
"""
RATES = {"slow": 1, "medium": 2, "fast": 3}   # degC/min
HYSTERESIS_DPH = 0.03                         # the twin's truth: up pass minus down pass, deg/h


def run_profiles(folder: Path, hysteresis_dph: float, names: tuple[str, ...]) -> list[Path]:
    config = write_bench_config(folder, speed=2000)
    (folder / "world_sim.yaml").write_text(FAST_THERMAL_WORLD.format(hysteresis=hysteresis_dph))
    loaded = load_bench_config(config)
    out = []
    for name in names:
        procedure = folder / f"profile_{name}.yaml"
        procedure.write_text(PROFILE.format(name=name, rate=RATES[name]))
        outcome = start_run(loaded, procedure, UNIT, unattended=True)
        assert outcome.status == RunStatus.COMPLETED, outcome.message
        out.append(outcome.run_dir)
    return out


def characterized(folders: list[Path]) -> list[CharacterizedRun]:
    frames = [comp.load(f) for f in folders]
    return [CharacterizedRun(f.attrs["name"], f.attrs["metadata"]["procedure"]["name"], f) for f in frames]


@pytest.fixture(scope="module")
def profiles(tmp_path_factory) -> list[Path]:
    return run_profiles(tmp_path_factory.mktemp("hysteresis"), HYSTERESIS_DPH, tuple(RATES))


@pytest.fixture(scope="module")
def datasheet(profiles) -> dict:
    runs = characterized(profiles)
    parameters, notes = characterize_each([(r, ("thermal_model",)) for r in runs])
    assert notes == []
    return {p.key: p for p in parameters}


def test_the_twins_hysteresis_is_recovered_within_its_uncertainty(datasheet):
    h = datasheet["thermal_hysteresis_dph"]
    assert h.unit == "deg/h" and 0 < h.u_k2 < HYSTERESIS_DPH
    assert abs(h.value - HYSTERESIS_DPH) <= h.u_k2


def test_a_twin_without_hysteresis_reads_none_within_its_uncertainty(tmp_path):
    runs = characterized(run_profiles(tmp_path, 0.0, ("medium",)))
    from compensation.thermal_model import hysteresis
    h = hysteresis(runs, comp.Processing())
    assert abs(h.value) <= h.u_k2


def test_each_profile_held_out_gives_the_validated_residual_with_its_uncertainty(datasheet):
    v = datasheet["thermal_model_validated_drift_dph"]
    assert v.value > 0 and v.u_k2 > 0
    assert "model (4) fitted on the other profiles" in v.method and len(v.runs) == 3


def test_the_ramp_rates_covered_are_the_profiles_ramp_rates(datasheet):
    slowest, fastest = (datasheet[f"thermal_ramp_rate_{end}_c_per_min"] for end in ("min", "max"))
    assert abs(slowest.value - 1.0) <= slowest.u_k2
    # the air lags its ramped set point by 90 s: over these 15 degC ramps at 2 and 3 degC/min it never
    # reaches the full rate (the shipped profiles' 45 degC ramps read within their U of theirs), and the
    # figure is the rate the unit saw, not the one asked for
    assert slowest.value < fastest.value <= 3.0 + fastest.u_k2


def test_one_profile_alone_is_refused_naming_the_run(profiles):
    runs = characterized(profiles[:1])
    parameters, notes = characterize_each([(r, ("thermal_model",)) for r in runs])
    assert parameters == [] and len(notes) == 1
    assert notes[0].startswith(f"thermal_model: {runs[0].name}: one thermal profile only"), notes


def test_a_profile_without_up_and_down_plateaus_is_refused_naming_it(profiles):
    from compensation.thermal_model import hysteresis
    run = characterized(profiles[:1])[0]
    run.frame.attrs["segment_labels"] = {n: label.replace("plateau", "dwell")
                                         for n, label in run.frame.attrs["segment_labels"].items()}
    with pytest.raises(CharacterizationError, match=f"{run.name}: no pair of plateaus"):
        hysteresis([run], comp.Processing())


def test_bench_fit_on_two_profiles_validated_on_a_third_prints_and_writes_the_validated_residual(
        profiles, tmp_path, capsys):
    out = tmp_path / "calibration.json"
    status = invoke("fit", [str(profiles[0]), str(profiles[1]), "--model", "4", "--validate", str(profiles[2]),
                            "--out", str(out)])
    assert status == 0
    assert "validated residual on held-out runs" in capsys.readouterr().out
    (validated,) = json.loads(out.read_text())["validated_drift"]
    assert validated["run"] == profiles[2].name
    assert validated["drift_dph"] > 0 and validated["expanded_dph"] == pytest.approx(2 * validated["u_dph"])
    assert "RL-16 spec" in validated["measurand"]
    comp.read_calibration(out)   # the schema takes the file it wrote, integrity included
