"""The data sheet's plumbing: limits in the unit type, conformity by the decision rule, a
characterization that cannot measure says why, the JSON round trip of a parameter."""

import math

import pytest

from compensation import characterize
from compensation.characterize import characterize_each
from compensation.datasheet import CharacterizationError, CharacterizedRun, Parameter
from reports.datasheet import NOT_SPECIFIED, DataSheetRow, conformity
from reports.unit_types import DataSheetLimit, UnitTypeError, load_unit_types
from reports.verdict import Verdict


def parameter(value: float, u: float = 0.1, key: str = "x_ppm") -> Parameter:
    return Parameter(key=key, name="x", value=value, unit="ppm", u_k2=u, method="test", procedure="p", runs=("r",))


@pytest.mark.parametrize("limit, value, rule, expected", [
    (DataSheetLimit(max=1.0), 0.8, "guarded", Verdict.PASS),
    (DataSheetLimit(max=1.0), 0.95, "guarded", Verdict.CONDITIONAL_PASS),
    (DataSheetLimit(max=1.0), 1.05, "guarded", Verdict.CONDITIONAL_FAIL),
    (DataSheetLimit(max=1.0), 1.2, "guarded", Verdict.FAIL),
    (DataSheetLimit(min=1.0), 1.2, "guarded", Verdict.PASS),
    (DataSheetLimit(min=1.0), 0.95, "guarded", Verdict.CONDITIONAL_FAIL),
    (DataSheetLimit(min=-1.0, max=1.0), -1.2, "guarded", Verdict.FAIL),
    (DataSheetLimit(min=-1.0, max=1.0), 0.95, "guarded", Verdict.CONDITIONAL_PASS),
    (DataSheetLimit(max_abs=1.0), -1.2, "guarded", Verdict.FAIL),
    (DataSheetLimit(max_abs=1.0), -0.5, "guarded", Verdict.PASS),
    (DataSheetLimit(max=1.0), 0.95, "simple", Verdict.PASS),
])
def test_a_parameter_conforms_to_its_limit_by_the_specs_decision_rule(limit, value, rule, expected):
    assert conformity(parameter(value), limit, rule) == expected


def test_a_parameter_without_a_limit_is_reported_not_specified():
    row = DataSheetRow(parameter(3.0), None, conformity(parameter(3.0), None, "guarded"))
    assert row.conformity is None and row.conformity_text == NOT_SPECIFIED


def test_a_parameter_whose_uncertainty_was_not_evaluated_is_incomplete_under_guarded_acceptance():
    assert conformity(parameter(0.1, u=math.nan), DataSheetLimit(max=1.0), "guarded") == Verdict.INCOMPLETE


def test_a_parameter_round_trips_through_json_with_an_unevaluated_uncertainty():
    p = parameter(2.0, u=math.nan)
    d = p.as_dict()
    assert d["u_k2"] is None
    back = Parameter.from_dict(d)
    assert math.isnan(back.u_k2) and back.runs == p.runs and back.value == p.value


@pytest.mark.parametrize("body, says", [
    ("{max_abs: 1, max: 2}", "not both"),
    ("{}", "needs max, min or max_abs"),
    ("{min: 3, max: 2}", "not below max"),
    ("{maximum: 2}", "Extra inputs"),
])
def test_a_bad_data_sheet_limit_names_the_unit_type_and_the_parameter(tmp_path, body, says):
    shipped = (load_unit_types.__globals__["DEFAULT_UNIT_TYPES"]).read_text()
    path = tmp_path / "unit_types.yaml"
    path.write_text(shipped.replace("RL-16:\n", f"RL-16:\n  datasheet:\n    scale_factor_ppm: {body}\n", 1))
    with pytest.raises(UnitTypeError, match=f"{path}: RL-16.datasheet.scale_factor_ppm.*{says}"):
        load_unit_types(path)


def test_a_characterization_that_cannot_measure_is_a_note_and_the_others_still_measure(monkeypatch):
    def fails(runs):
        raise CharacterizationError(f"{runs[0].name}: no rate plateau recorded")

    def measures(runs):
        return [parameter(1.0, key=f"n_{len(runs)}")]

    monkeypatch.setattr(characterize, "CHARACTERIZATIONS", {"scale_factor": fails, "noise": measures})
    run = CharacterizedRun("20261223T000000Z_x", "x", frame=None)
    params, notes = characterize_each([(run, ("scale_factor", "noise")), (run, ("noise",))])
    assert [p.key for p in params] == ["n_2"]
    assert notes == ["scale_factor: 20261223T000000Z_x: no rate plateau recorded"]


def test_an_upper_bound_conforms_to_an_upper_limit_above_it_and_is_incomplete_otherwise():
    bound = Parameter(key="b_dph", name="bias instability (upper bound)", value=0.02, unit="deg/h", u_k2=math.nan,
                      method="not resolved", procedure="p", runs=("r",), upper_bound=True)
    assert conformity(bound, DataSheetLimit(max=0.05), "guarded") == Verdict.PASS
    assert conformity(bound, DataSheetLimit(max=0.01), "guarded") == Verdict.INCOMPLETE   # cannot tell
    assert conformity(bound, DataSheetLimit(min=0.001), "guarded") == Verdict.INCOMPLETE
    back = Parameter.from_dict(bound.as_dict())
    assert back.upper_bound and math.isnan(back.u_k2) and back.value == bound.value


@pytest.mark.parametrize("value, u, shown, u_shown", [
    (0.99999998, 8.02e-8, "0.999999980", "8e-08"),
    (0.000452, 0.0802, "0.000", "0.08"),
    (0.2872, 0.0364, "0.287", "0.036"),
    (0.003183, 0.000252, "0.00318", "0.00025"),
    (300.0, math.nan, "300", "n/a"),
])
def test_a_value_is_printed_to_the_decimal_of_its_uncertaintys_second_digit(value, u, shown, u_shown):
    from reports.datasheet import u_text, value_text
    assert (value_text(parameter(value, u=u)), u_text(parameter(value, u=u))) == (shown, u_shown)
