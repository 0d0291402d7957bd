"""The data sheet's noise parameters from a real run of the shipped 4+4 procedure on the simulated
bench (dwells cut to a quarter, speed 2000, seed 7): the twin's quantization and angle random walk
are recovered within their U, what 7.5 min dwells cannot resolve is an upper bound, and a run
without static data is refused by name (a note on the data sheet, the other characterizations go on)."""

import math
import warnings

import pytest

import compensation as comp
from bench.config import load_bench_config
from bench.engine.start import start_run
from compensation.characterize import characterize_each
from compensation.datasheet import CharacterizedRun
from compensation.noise_datasheet import characterize_noise, static_pieces
from compensation.noise_model import NoiseFitError
from drivers.sim.gyro_physics import GyroParams
from tests.conftest import REPO, UNIT, write_bench_config

TWIN = GyroParams()     # the test bench's world file is empty: the code defaults are the truth


@pytest.fixture(scope="module")
def orientation_run(tmp_path_factory) -> CharacterizedRun:
    folder = tmp_path_factory.mktemp("noise")
    outcome = start_run(load_bench_config(write_bench_config(folder)), REPO / "procedures/orientation_4x4.yaml",
                        UNIT, runs_dir=folder / "runs")   # the shipped 4+4: 30 min dwells
    assert outcome.exit_code == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", comp.LoadWarning)    # no lost frames: the noise is the twin's own
        frame = comp.load(outcome.run_dir)
    return CharacterizedRun(outcome.run_dir.name, "orientation_4x4", frame)


@pytest.fixture(scope="module")
def parameters(orientation_run):
    found, notes = characterize_each([(orientation_run, ["acceptance", "noise"])])
    assert notes == []
    return {p.key: p for p in found}


def test_quantization_is_recovered_within_its_u(parameters):
    q = parameters["quantization_arcsec"]
    assert abs(q.value - TWIN.pulse_weight_arcsec / math.sqrt(12.0)) <= q.u_k2


def test_angle_random_walk_is_recovered_within_its_u(parameters):
    n = parameters["arw_deg_per_rt_h"]
    assert abs(n.value - TWIN.arw_deg_per_rt_h) <= n.u_k2


def test_short_dwells_give_the_bias_instability_as_an_upper_bound_above_the_truth(parameters):
    b = parameters["bias_instability_deg_per_h"]
    assert b.name.endswith("(upper bound)") and math.isnan(b.u_k2) and "upper bound" in b.method
    assert b.value > 0.0033   # B the twin's Gauss-Markov terms give a long record (tests/test_noise_model.py)


def test_every_parameter_names_its_run_procedure_and_method(parameters, orientation_run):
    assert len(parameters) == 6
    for p in parameters.values():
        assert p.runs == (orientation_run.name,) and p.procedure == "orientation_4x4"
        assert p.method.startswith("IEEE Std")


def test_in_run_bias_stability_comes_with_its_u(parameters):
    s = parameters["bias_stability_100s_deg_per_h"]
    # white rate alone: 0.18 deg/h per 1 s sample / sqrt(100); the Gauss-Markov terms add a little
    assert 0.018 - s.u_k2 <= s.value <= 0.025 + s.u_k2


def test_a_run_without_static_segments_is_refused_by_name(orientation_run):
    frame = orientation_run.frame.copy()
    frame.attrs = {**frame.attrs, "segment_labels": {k: "warmup" for k in frame.attrs["segment_labels"]}}
    found, notes = characterize_each([(CharacterizedRun(orientation_run.name, "orientation_4x4", frame), ["noise"])])
    assert found == [] and len(notes) == 1
    assert notes[0].startswith(f"noise: {orientation_run.name}: no static segment")


def test_a_run_without_omega0_is_refused_by_name(orientation_run):
    frame = orientation_run.frame.drop(columns="omega0_dph")
    with pytest.raises(NoiseFitError, match=f"{orientation_run.name}: no omega0_dph"):
        characterize_noise([CharacterizedRun(orientation_run.name, "orientation_4x4", frame)])


def test_a_hold_inside_a_dwell_splits_it_so_no_allan_window_spans_the_gap(orientation_run):
    frame = orientation_run.frame.copy()
    whole = static_pieces(orientation_run)
    first = frame.index[frame["segment"] == 1]          # the N dwell, 7.5 min
    frame.loc[first[210:240], "valid"] = False          # 30 s on hold: two pieces of 3.5 min
    split = static_pieces(CharacterizedRun(orientation_run.name, "orientation_4x4", frame))
    assert len(split) == len(whole) + 1
    assert sum(map(len, split)) == sum(map(len, whole)) - 30
