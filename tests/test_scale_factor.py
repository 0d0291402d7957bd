"""Scale factor on the rate table (issue 13), known answers on the twin: a shortened plateau
procedure runs on the simulated bench (speed 2000, fixed seed), and the data sheet's scale factor,
temperature coefficient, nonlinearity and asymmetry are recovered within their U (k = 2) of the
truth set in the twin's world config (TRUTH_WORLD). A counter that saturates is named as
such; data that cannot give a parameter is refused, naming the run."""

import dataclasses
import warnings

import numpy as np
import pytest

import compensation as comp
from bench.config import load_bench_config
from bench.engine.start import start_run
from compensation.characterize import CHARACTERIZATIONS
from compensation.datasheet import CharacterizedRun
from compensation.scale_factor import ScaleFactorRefused, characterize_scale_factor, datasheet, plateaus
from drivers.gyro_frames import PULSES_MAX
from drivers.sim.gyro_physics import GyroParams, GyroPhysics
from tests.conftest import UNIT, write_bench_config

# A navigation-grade unit's scale factor (the code defaults are exact, so the acceptance runs stay)
TRUTH = dataclasses.replace(GyroParams(), sf_error_ppm=15.0, sf_tc_ppm_per_c=0.05, sf_asymmetry_ppm=2.0,
                            sf_nonlinearity_ppm=3.0)
TRUTH_WORLD = ("gyro: {sf_error_ppm: 15.0, sf_tc_ppm_per_c: 0.05, sf_asymmetry_ppm: 2.0, "
               "sf_nonlinearity_ppm: 3.0}\n")
RATES_DPS = (1, 10, 100, 300)


def plateau_steps(temperature: int, minutes: float = 1.0) -> str:
    name = f"{temperature:+d}"
    steps = [f"  - rate: {{dps: 0, duration_min: {minutes}, segment: sf_rest_{name}}}"]
    steps += [f"  - rate: {{dps: {s * r}, duration_min: {minutes}, segment: sf_{s * r:+d}_{name}}}"
              for r in RATES_DPS for s in (1, -1)]
    steps.append(f"  - rate: {{dps: 0, duration_min: {minutes}, segment: sf_restend_{name}}}")
    return "\n".join(steps) + "\n"


# Two temperatures, 1 min plateaus: about 2 bench hours, a few wall seconds at speed 2000.
SHORT_SCALE_FACTOR = f"""\
procedure:
  name: short_scale_factor
  version: "0.1"
  characterization: [scale_factor]
steps:
  - set_temperature: {{setpoint_c: 20, ramp_c_per_min: 3}}
  - soak: {{tolerance_c: 0.5, hold_min: 10, timeout_min: 60}}
  - move: {{orientation: R0}}
  - power_gyro: {{power: on}}
  - record: {{duration_min: 20, label: warm-up}}
{plateau_steps(20)}\
  - set_temperature: {{setpoint_c: 40, ramp_c_per_min: 3}}
  - soak: {{tolerance_c: 0.5, hold_min: 30, timeout_min: 120}}
{plateau_steps(40)}\
  - move: {{orientation: R0}}
"""


def run_on_twin(folder, procedure: str, world: str = TRUTH_WORLD, sample_rate_hz: float = 2) -> CharacterizedRun:
    config = write_bench_config(folder, speed=2000, sample_rate_hz=sample_rate_hz)
    config.write_text(config.read_text() + "table: {max_rate_dps: 300}\n")
    (folder / "world_sim.yaml").write_text(world)
    (folder / "procedure.yaml").write_text(procedure)
    outcome = start_run(load_bench_config(config), folder / "procedure.yaml", UNIT, runs_dir=folder / "runs")
    assert outcome.status == "completed", outcome.message
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return CharacterizedRun(outcome.run_dir.name, "short_scale_factor", comp.load(outcome.run_dir))


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> CharacterizedRun:
    return run_on_twin(tmp_path_factory.mktemp("scale_factor"), SHORT_SCALE_FACTOR)


@pytest.fixture(scope="module")
def recovered(run) -> dict:
    return {p.key: p for p in characterize_scale_factor([run])}


def true_output_dph(p) -> float:
    """The twin's noise-free output for the plateau's input at its block temperature (read as the
    mean of T1 and T2: the true block mean is the twin's alone), bias left out (the fit takes it)."""
    error_ppm = (TRUTH.sf_error_ppm + TRUTH.sf_tc_ppm_per_c * (p.block_c - TRUTH.reference_c)
                 + 0.5 * TRUTH.sf_asymmetry_ppm * np.sign(p.x_dph)
                 + TRUTH.sf_nonlinearity_ppm * (p.x_dph / (3600.0 * TRUTH.sf_full_scale_dps)) ** 2)
    return p.x_dph * (1.0 + 1e-6 * error_ppm)


@pytest.fixture(scope="module")
def by_definition(run) -> dict:
    """The standard's definitions evaluated on the twin's true input-output curve at the same inputs:
    what the scale factor and nonlinearity of this unit are over these plateaus."""
    found, _ = plateaus(run)
    truth = [dataclasses.replace(p, y_dph=true_output_dph(p)) for p in found]
    return {p.key: p for p in datasheet(truth, TRUTH.pulse_weight_arcsec, [run.name], ["short_scale_factor"])}


def test_scale_factor_is_registered_under_its_tag():
    assert CHARACTERIZATIONS["scale_factor"] is characterize_scale_factor


@pytest.mark.parametrize("key", ["scale_factor_arcsec_per_pulse", "scale_factor_error_ppm",
                                 "scale_factor_nonlinearity_ppm"])
def test_recovered_within_u_of_the_definition_on_the_true_curve(recovered, by_definition, key):
    got, truth = recovered[key], by_definition[key]
    assert abs(got.value - truth.value) <= got.u_k2, (got.value, got.u_k2, truth.value)


def test_temperature_coefficient_recovered_within_u(recovered):
    got = recovered["scale_factor_tc_ppm_per_degc"]
    assert abs(got.value - TRUTH.sf_tc_ppm_per_c) <= got.u_k2, (got.value, got.u_k2)


def test_asymmetry_recovered_within_u(recovered):
    got = recovered["scale_factor_asymmetry_ppm"]
    assert abs(got.value - TRUTH.sf_asymmetry_ppm) <= got.u_k2, (got.value, got.u_k2)


def test_the_verified_range_is_the_top_plateau_in_both_directions(recovered):
    assert recovered["input_rate_range_dps"].value == 300.0


def test_every_parameter_names_its_method_procedure_and_run(recovered, run):
    for p in recovered.values():
        assert p.method and p.procedure == "short_scale_factor" and p.runs == (run.name,)


def test_one_temperature_cannot_give_the_coefficient_and_is_refused_naming_the_run(run):
    labels = {n: name for n, name in run.frame.attrs["segment_labels"].items() if name.endswith("_+20")}
    frame = run.frame.copy()
    frame.attrs = {**run.frame.attrs, "segment_labels": labels}
    with pytest.raises(ScaleFactorRefused, match=rf"runs {run.name}: plateaus at 1 temperature group"):
        characterize_scale_factor([dataclasses.replace(run, frame=frame)])


def test_a_run_without_table_read_backs_is_refused_naming_the_run(run):
    frame = run.frame.drop(columns="outer_rate_dps")
    with pytest.raises(ScaleFactorRefused, match=rf"run {run.name}: no table read-backs"):
        characterize_scale_factor([dataclasses.replace(run, frame=frame)])


def test_the_pulse_counter_saturates_at_the_frames_i32_instead_of_wrapping():
    # 300 deg/s over 100 s samples in 0.0001 arcsec pulses: 1.1e12 pulses a sample
    gyro = GyroPhysics(dataclasses.replace(TRUTH, pulse_weight_arcsec=1e-4), seed=1, sample_rate_hz=0.01)
    gyro.switch_on()
    gyro.advance(1000.0, air_c=20.0, omega_in_dph=300 * 3600.0, up_body=np.array([0.0, 0.0, 1.0]))
    _, pulses = gyro.take_samples()
    assert pulses.size and (pulses == PULSES_MAX).all()


def test_saturated_plateaus_are_named_and_left_out_not_read_as_a_scale_factor(tmp_path):
    # The unit counts in finer pulses than the bench config states (1 arcsec, what its overflow guard
    # checks), so 300 deg/s gets through: at 0.5 Hz that is 4.3e9 pulses a sample, 100 deg/s 1.4e9.
    procedure = ('procedure: {name: saturating, version: "0.1", characterization: [scale_factor]}\n'
                 "steps:\n  - move: {orientation: R0}\n  - power_gyro: {power: on}\n" + plateau_steps(20))
    finer = TRUTH_WORLD.replace("{", "{pulse_weight_arcsec: 0.0005, ")
    run = run_on_twin(tmp_path, procedure, world=finer, sample_rate_hz=0.5)
    found, saturated = plateaus(run)
    assert saturated == ["sf_+300_+20 (+300 deg/s)", "sf_-300_+20 (-300 deg/s)"]
    assert {p.segment for p in found} == {"sf_rest_+20", "sf_restend_+20"} | {
        f"sf_{s * r:+d}_+20" for r in (1, 10, 100) for s in (1, -1)}
    spinning = [p for p in found if p.table_dps]
    # the recording carries the weight the unit reports (0.0005 arcsec): the plateaus kept are unclipped
    assert all(abs(p.y_dph / p.x_dph - 1.0) < 1e-3 for p in spinning)   # 1e-3: the switch-on bias at 1 deg/s


def test_a_plateau_whose_output_does_not_follow_the_table_is_named_and_left_out(run):
    # the read-backs of the +10 deg/s plateau turned round: the gyro rows and the table disagree, as when
    # the recorded gyro data lags the table by a plateau
    number = next(n for n, name in run.frame.attrs["segment_labels"].items() if name == "sf_+10_+20")
    frame = run.frame.copy()
    mine = frame["segment"] == number
    frame.loc[mine, "outer_rate_dps"] = -frame.loc[mine, "outer_rate_dps"]
    with pytest.warns(UserWarning, match=r"sf_\+10_\+20: output .* does not follow the table"):
        found, _ = plateaus(dataclasses.replace(run, frame=frame))
    assert "sf_+10_+20" not in {p.segment for p in found} and "sf_-10_+20" in {p.segment for p in found}
