"""Judged quantities of a verification run and their budgets, on the twin (known answers)."""

import math
import warnings

import numpy as np
import pytest

import compensation as comp
from compensation.measurands import RunResidual
from drivers.sim import offline

LAT, TILT = 50.45, 55.0
POSITIONS = ("N", "E", "S", "W", "R0", "R90", "R180", "R270")


@pytest.fixture(scope="module")
def calibration():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return comp.fit(offline.simulate_run(offline.sweep_plan(), seed=1, sample_rate_hz=1.0), "4")


@pytest.fixture(scope="module")
def verification():
    """A 4+4 run after its own switch-on (another seed: another turn-on draw and noise)."""
    return offline.simulate_run(offline.orientation_4x4_plan(), seed=2, sample_rate_hz=1.0)


def dwell_rows(rr, frame):
    labels = frame.groupby("segment")["label"].first()
    return {name: rr.rows_of(int(labels.index[labels == name][0])) for name in POSITIONS}


def test_levels_of_a_good_unit_are_small_and_carry_a_budget(calibration, verification):
    rr = RunResidual(verification, calibration, comp.Processing(), LAT, TILT, pulse_weight_arcsec=1.0)
    for name, rows in dwell_rows(rr, verification).items():
        m = rr.measure(f"level {name}", rr.level(rows))
        assert abs(m.value) < 0.05, name
        names = [c.name for c in m.budget.components]
        assert len(names) == 4 and all(c.standard_uncertainty >= 0 for c in m.budget.components)
        assert 0 < m.expanded < 0.05


def test_a_unit_whose_levels_differ_by_0_1_fails_the_spread_while_each_dwell_stays_flat(calibration,
                                                                                        verification):
    shifted = verification.copy()
    east = (shifted["label"] == "E").to_numpy()
    shifted.loc[east, "rate_dph"] += 0.1          # deg/h: an orientation-dependent bias at E only
    rr = RunResidual(shifted, calibration, comp.Processing(), LAT, TILT, pulse_weight_arcsec=1.0)
    rows = dwell_rows(rr, shifted)
    spread = rr.measure("spread", rr.spread(list(rows.values())))
    assert spread.value - spread.expanded > 0.05                     # a FAIL under guarded acceptance
    dwell_drift = rr.drift_pp(rows["E"])(rr.residual)
    assert dwell_drift < 0.03                                        # the dwell itself is flat


def test_a_window_of_one_row_leaves_the_drift_unmeasured_rather_than_failing(calibration, verification):
    """A run cut one sample into its judged window: the drift is not measured (NaN), the report goes on."""
    rr = RunResidual(verification, calibration, comp.Processing(), LAT, TILT, pulse_weight_arcsec=1.0)
    one = np.zeros(len(rr.residual), dtype=bool)
    one[len(one) // 2] = True
    assert math.isnan(rr.drift_pp(one)(rr.residual))
    assert math.isnan(rr.measure("drift", rr.drift_pp(one)).value)


def test_the_metric_filter_is_the_specifications_not_the_calibrations(calibration, verification):
    """Refitting with another low-pass changes B_TC, never how the drift is read."""
    spec = comp.Processing()
    rr = RunResidual(verification, calibration, spec, LAT, TILT, pulse_weight_arcsec=1.0)
    assert rr.processing.lowpass == spec.lowpass
    raw = RunResidual(verification, comp.fit(verification, "3", comp.Processing(lowpass=comp.LowPass(9000.0))),
                      spec, LAT, TILT, pulse_weight_arcsec=1.0)
    assert raw.smooth.shape == rr.smooth.shape
    assert raw.processing.lowpass.cutoff_period_s == 1800.0
